#pragma once
/// \file vector_env.hpp
/// A batch of N copies of one native env, stepped in one call (pcrl's thread pool across envs when the
/// work is worth a thread), writing into preallocated row-major buffers.
///
/// Autoreset follows Gymnasium 1.x's AutoresetMode.SAME_STEP: an env whose episode ends in
/// a step is reset inside that same step, so obs() holds the reset observation, while
/// final_obs() holds the observation the episode ended in (rows where done() is true).
/// Env i is seeded seed + i. Results are bitwise identical whatever the thread count.

#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "pcrl/env/spec.hpp"

namespace pcrl::env {

/// Row-major float64 batch buffer (N x dim).
using BatchMatrixXd = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
/// Row-major float32 batch buffer (N x dim).
using BatchMatrixXf = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
/// One flag per env.
using BatchFlags = Eigen::Array<bool, Eigen::Dynamic, 1>;

/// N copies of one env, stepped together, with SAME_STEP autoreset.
class VectorEnv {
 public:
  /// Builds `num_envs` envs of the registered `id` with `options`, seeds env i with
  /// seed + i and resets them. `threads` <= 0 picks a count from the spec's
  /// min_envs_per_thread and max_threads(); 1 steps serially.
  VectorEnv(const std::string& id, int num_envs, std::uint64_t seed, const EnvOptions& options = {}, int threads = 0);

  /// Returns the spec shared by every env of the batch.
  const EnvSpec& spec() const { return envs_.front()->spec(); }
  /// Returns the registered id the batch was built from.
  const std::string& id() const { return id_; }
  /// Returns the options the batch was built with.
  const EnvOptions& options() const { return options_; }
  /// Returns N.
  int num_envs() const { return static_cast<int>(envs_.size()); }
  /// Returns the number of threads a step uses.
  int threads() const { return threads_; }
  /// Sets the thread count (<= 0: automatic, as in the constructor).
  void set_threads(int threads);
  /// Returns the seed of env 0 given at construction or at the last seed().
  std::uint64_t base_seed() const { return seed_; }

  /// Re-seeds env i with seed + i (takes effect at the next reset of each env).
  void seed(std::uint64_t seed);
  /// Re-seeds env i with seeds[i]; seeds must hold N values.
  void seed(const std::vector<std::uint64_t>& seeds);
  /// Resets every env and writes obs(); clears done(), rewards and episode statistics.
  void reset();

  /// Steps env i with row i of `actions` (N x action_dim), autoresetting the ones that end.
  /// All actions are checked before any env moves; a bad one throws std::invalid_argument
  /// naming its row, and the batch is left unchanged.
  void step(Eigen::Ref<const BatchMatrixXd> actions);
  /// Same as step(Ref), reading N * action_dim contiguous doubles.
  void step(const double* actions);
  /// Steps with float32 actions (N x action_dim): each env takes its float32 step()
  /// overload, so action-dependent rewards round as Gymnasium's do for float32 actions.
  void step(Eigen::Ref<const BatchMatrixXf> actions);
  /// Same as step(Ref of float32), reading N * action_dim contiguous floats.
  void step(const float* actions);

  /// Observations after the last reset or step (N x obs_dim).
  const BatchMatrixXd& obs() const { return obs_; }
  /// Rewards of the last step (N x reward_dim, float32).
  const BatchMatrixXf& rewards() const { return rewards_; }
  /// Whether env i terminated in the last step.
  const BatchFlags& terminated() const { return terminated_; }
  /// Whether env i was truncated in the last step.
  const BatchFlags& truncated() const { return truncated_; }
  /// terminated | truncated of the last step: the rows of final_obs() that are valid.
  const BatchFlags& done() const { return done_; }
  /// The observation each env's episode ended in (valid where done()).
  const BatchMatrixXd& final_obs() const { return final_obs_; }
  /// The undiscounted return of each env's current episode so far (N x reward_dim).
  const BatchMatrixXd& episode_returns() const { return episode_returns_; }
  /// The number of steps of each env's current episode so far.
  const Eigen::Array<std::int64_t, Eigen::Dynamic, 1>& episode_lengths() const { return episode_lengths_; }
  /// The return of the episode each env finished in the last step (valid where done()).
  const BatchMatrixXd& final_returns() const { return final_returns_; }
  /// The length of the episode each env finished in the last step (valid where done()).
  const Eigen::Array<std::int64_t, Eigen::Dynamic, 1>& final_lengths() const { return final_lengths_; }

  /// Returns env i (for inspection and snapshots).
  Env& env(int i);
  /// Returns env i (for inspection and snapshots).
  const Env& env(int i) const;
  /// Overwrites the observation row and episode statistics of env i (used when restoring a
  /// pickled batch after env(i).restore()).
  void restore_row(int i, const double* obs, const double* episode_return, std::int64_t episode_length);

 private:
  // Checks every action, then steps the batch (T: double or float).
  template <typename T>
  void step_all(const T* actions);
  // Steps envs [begin, end) (actions already checked), then autoresets the ones that ended.
  template <typename T>
  void step_range(int begin, int end, const T* actions);

  std::string id_;
  EnvOptions options_;
  std::uint64_t seed_;
  int threads_ = 1;
  std::vector<std::unique_ptr<Env>> envs_;
  BatchMatrixXd obs_;
  BatchMatrixXf rewards_;
  BatchFlags terminated_, truncated_, done_;
  BatchMatrixXd final_obs_;
  BatchMatrixXd episode_returns_, final_returns_;
  Eigen::Array<std::int64_t, Eigen::Dynamic, 1> episode_lengths_, final_lengths_;
};

}  // namespace pcrl::env
