#pragma once
/// \file mo_reacher.hpp
/// MO-Reacher (pcrl id "mo-reacher-v5"), matching MO-Gymnasium's mo-reacher-v5.
///
/// Description: a planar two-link arm must bring its fingertip close to four fixed
/// targets at (0.14, 0), (-0.14, 0), (0, 0.14) and (0, -0.14); each target is one
/// objective.
/// Observation Space: 6 float64 = [cos q0, cos q1, sin q0, sin q1, 0.1 qdot0, 0.1 qdot1].
/// Action Space: Discrete(9); index k applies the controls (v[k / 3], v[k % 3]) with
/// v = (-1, 0, 1).
/// Reward Space: 4 float32, r_i = 1 - 4 ||tip_xy - T_i|| (Euclidean distance), taken
/// BEFORE the physics step, from the state the action was chosen in; bounds [-1, 1].
/// The norm is computed as numpy does on the reference machine: sqrt(fma(dy, dy, dx*dx)).
/// Starting State: arm qpos (0, 3.1415 / 2) exactly; arm qvel U(-0.005, 0.005); the
/// target joints at the target coordinates with zero velocity.
/// Termination: never; truncated after max_episode_steps (default 50; the paper uses 250).
/// Physics: timestep 0.01, RK4, frame_skip 2 (dt 0.02).
/// Version History: v5 follows MO-Gymnasium 1.3.2's mo-reacher-v5.

#include <memory>
#include <string>

#include "pcrl/env/mujoco_env.hpp"

namespace pcrl::env {

/// The MO-Reacher env.
class MoReacher final : public MujocoEnv {
 public:
  /// Builds the env from options (max_episode_steps, model_path).
  explicit MoReacher(const EnvOptions& options = {});
  /// Builds the env around an already compiled model.
  MoReacher(std::shared_ptr<const mjModel> model, int max_episode_steps);
  /// Returns a fresh env sharing the compiled model, not yet reset.
  std::unique_ptr<Env> clone() const override;
  /// Returns the static spec with the given time limit.
  static EnvSpec make_spec(int max_episode_steps);

 protected:
  /// Writes the initial state of a new episode (see the file comment), drawing from rng().
  void sample_initial_state(double* qpos, double* qvel) override;
  /// Applies a validated action, writes the reward vector, returns whether it terminated.
  bool act(const double* action, detail::ActionPrecision precision, float* reward) override;
  /// Writes the observation of the current state.
  void write_observation(double* obs) const override;

 private:
  explicit MoReacher(const MujocoOptions& options);
  MoReacher(const MoReacher& other) = default;
  // Body ids of the fingertip and the four targets.
  int fingertip_ = 0;
  int targets_[4] = {0, 0, 0, 0};
};

}  // namespace pcrl::env
