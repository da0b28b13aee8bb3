// The batched vector env: N envs, preallocated buffers, SAME_STEP autoreset, OpenMP.
#include "pcrl/env/vector_env.hpp"

#include <algorithm>
#include <string>

#include "pcrl/check.hpp"
#include "pcrl/parallel.hpp"

namespace pcrl::env {
namespace detail {

// Picks the thread count: the request if positive, else enough threads that each gets at
// least min_envs_per_thread envs, capped by max_threads().
int choose_threads(int requested, int num_envs, const EnvSpec& spec) {
  const int max_threads = pcrl::max_threads();
  if (requested > 0) return std::min(requested, std::max(1, num_envs));
  const int per_thread = std::max(1, spec.min_envs_per_thread);
  const int useful = std::max(1, num_envs / per_thread);
  return std::min(max_threads, useful);
}

// Envs per task of a threaded step: about four tasks per thread, so a thread that is slow
// to start leaves most of its share to the others.
std::int64_t env_chunk(int num_envs, int threads) {
  const std::int64_t tasks = 4 * static_cast<std::int64_t>(std::max(1, threads));
  return std::max<std::int64_t>(1, (num_envs + tasks - 1) / tasks);
}

}  // namespace detail

// ---- construction ----

VectorEnv::VectorEnv(const std::string& id, int num_envs, std::uint64_t seed, const EnvOptions& options, int threads)
    : id_(id), options_(options), seed_(seed) {
  PCRL_CHECK(num_envs >= 1, "num_envs: expected an integer >= 1, got ", num_envs);
  // Build one env from the registry and clone it N - 1 times (clones share immutable data).
  envs_.reserve(static_cast<std::size_t>(num_envs));
  envs_.push_back(make_env(id, options));
  for (int i = 1; i < num_envs; ++i) envs_.push_back(envs_.front()->clone());
  const EnvSpec& s = spec();
  // Preallocate every buffer once.
  obs_.setZero(num_envs, s.obs_dim);
  final_obs_.setZero(num_envs, s.obs_dim);
  rewards_.setZero(num_envs, s.reward_dim);
  terminated_.setConstant(num_envs, false);
  truncated_.setConstant(num_envs, false);
  done_.setConstant(num_envs, false);
  episode_returns_.setZero(num_envs, s.reward_dim);
  final_returns_.setZero(num_envs, s.reward_dim);
  episode_lengths_.setZero(num_envs);
  final_lengths_.setZero(num_envs);
  set_threads(threads);
  this->seed(seed);
  reset();
}

void VectorEnv::set_threads(int threads) { threads_ = detail::choose_threads(threads, num_envs(), spec()); }

Env& VectorEnv::env(int i) {
  PCRL_CHECK(i >= 0 && i < num_envs(), "i: expected an env index in [0, ", num_envs(), "), got ", i);
  return *envs_[static_cast<std::size_t>(i)];
}

const Env& VectorEnv::env(int i) const {
  PCRL_CHECK(i >= 0 && i < num_envs(), "i: expected an env index in [0, ", num_envs(), "), got ", i);
  return *envs_[static_cast<std::size_t>(i)];
}

// ---- seeding and reset ----

void VectorEnv::seed(std::uint64_t seed) {
  seed_ = seed;
  for (std::size_t i = 0; i < envs_.size(); ++i) envs_[i]->seed(seed + i);
}

void VectorEnv::seed(const std::vector<std::uint64_t>& seeds) {
  PCRL_CHECK(seeds.size() == envs_.size(), "seeds: expected ", envs_.size(), " seeds, got ", seeds.size());
  if (!seeds.empty()) seed_ = seeds.front();
  for (std::size_t i = 0; i < envs_.size(); ++i) envs_[i]->seed(seeds[i]);
}

void VectorEnv::reset() {
  const int n = num_envs();
  // Resets are independent per env; chunks handed out as in step().
  if (threads_ <= 1) {
    for (int i = 0; i < n; ++i) envs_[static_cast<std::size_t>(i)]->reset(obs_.row(i).data());
  } else {
    pcrl::detail::parallel_for(threads_, n, detail::env_chunk(n, threads_),
                               [this](std::int64_t begin, std::int64_t end, int) {
                                 for (std::int64_t i = begin; i < end; ++i) {
                                   envs_[static_cast<std::size_t>(i)]->reset(obs_.row(i).data());
                                 }
                               });
  }
  rewards_.setZero();
  terminated_.setConstant(false);
  truncated_.setConstant(false);
  done_.setConstant(false);
  episode_returns_.setZero();
  episode_lengths_.setZero();
}

void VectorEnv::restore_row(int i, const double* obs, const double* episode_return, std::int64_t episode_length) {
  PCRL_CHECK(i >= 0 && i < num_envs(), "i: expected an env index in [0, ", num_envs(), "), got ", i);
  const EnvSpec& s = spec();
  for (int j = 0; j < s.obs_dim; ++j) obs_(i, j) = obs[j];
  for (int j = 0; j < s.reward_dim; ++j) episode_returns_(i, j) = episode_return[j];
  PCRL_CHECK(episode_length >= 0, "episode_length: expected >= 0, got ", episode_length);
  episode_lengths_(i) = episode_length;
}

// ---- stepping ----

void VectorEnv::step(Eigen::Ref<const BatchMatrixXd> actions) {
  const EnvSpec& s = spec();
  PCRL_CHECK(actions.rows() == num_envs() && actions.cols() == s.action_dim, "actions: expected shape (", num_envs(),
             ", ", s.action_dim, "), got (", actions.rows(), ", ", actions.cols(), ")");
  step_all(actions.data());
}

void VectorEnv::step(Eigen::Ref<const BatchMatrixXf> actions) {
  const EnvSpec& s = spec();
  PCRL_CHECK(actions.rows() == num_envs() && actions.cols() == s.action_dim, "actions: expected shape (", num_envs(),
             ", ", s.action_dim, "), got (", actions.rows(), ", ", actions.cols(), ")");
  step_all(actions.data());
}

void VectorEnv::step(const double* actions) { step_all(actions); }

void VectorEnv::step(const float* actions) { step_all(actions); }

template <typename T>
void VectorEnv::step_all(const T* actions) {
  const EnvSpec& s = spec();
  const int n = num_envs();
  const int a_dim = s.action_dim;
  // Check every action first, so a bad one leaves the whole batch untouched.
  for (int i = 0; i < n; ++i) {
    const T* a = actions + static_cast<std::ptrdiff_t>(i) * a_dim;
    if (s.action_kind == ActionKind::Discrete) {
      const double v = static_cast<double>(a[0]);
      if (!(v >= 0.0 && v < s.num_actions && v == static_cast<double>(static_cast<long long>(v)))) {
        const std::string where = "actions[" + std::to_string(i) + "]";
        check_action(s, a, where.c_str());
      }
    } else {
      const std::string where = "actions[" + std::to_string(i) + "]";
      check_action(s, a, where.c_str());
    }
  }
  // One thread: a plain loop (a parallel region costs more than a small batch of steps).
  if (threads_ <= 1) {
    step_range(0, n, actions);
    return;
  }
  // Chunks of envs handed out dynamically; envs touch only their own rows, so any split
  // and any assignment to threads give the same bits.
  pcrl::detail::parallel_for(threads_, n, detail::env_chunk(n, threads_),
                             [this, actions](std::int64_t begin, std::int64_t end, int) {
                               step_range(static_cast<int>(begin), static_cast<int>(end), actions);
                             });
}

template <typename T>
void VectorEnv::step_range(int begin, int end, const T* actions) {
  const Eigen::Index od = obs_.cols(), rd = rewards_.cols();
  const int a_dim = static_cast<int>(envs_.front()->spec().action_dim);
  // Blocks of envs small enough to stay in L1 between the two passes.
  constexpr int kBlock = 256;
  for (int b = begin; b < end; b += kBlock) {
    const int e_end = std::min(end, b + kBlock);
    // Pass 1: step the envs.
    for (int i = b; i < e_end; ++i) {
      const StepResult r = envs_[static_cast<std::size_t>(i)]->step(actions + static_cast<std::ptrdiff_t>(i) * a_dim,
                                                                    obs_.data() + i * od, rewards_.data() + i * rd);
      terminated_(i) = r.terminated;
      truncated_(i) = r.truncated;
      done_(i) = r.terminated || r.truncated;
    }
    // Pass 2: episode statistics in float64 and SAME_STEP autoreset. A separate pass, so
    // the float32 rewards are read back long after they were stored.
    for (int i = b; i < e_end; ++i) {
      const float* reward = rewards_.data() + i * rd;
      double* ret = episode_returns_.data() + i * rd;
      for (Eigen::Index j = 0; j < rd; ++j) ret[j] += static_cast<double>(reward[j]);
      episode_lengths_(i) += 1;
      if (!done_(i)) continue;
      // Keep the final observation and statistics, then reset in place.
      double* obs = obs_.data() + i * od;
      double* fin = final_obs_.data() + i * od;
      for (Eigen::Index j = 0; j < od; ++j) fin[j] = obs[j];
      double* fret = final_returns_.data() + i * rd;
      for (Eigen::Index j = 0; j < rd; ++j) {
        fret[j] = ret[j];
        ret[j] = 0.0;
      }
      final_lengths_(i) = episode_lengths_(i);
      episode_lengths_(i) = 0;
      envs_[static_cast<std::size_t>(i)]->reset(obs);
    }
  }
}

}  // namespace pcrl::env
