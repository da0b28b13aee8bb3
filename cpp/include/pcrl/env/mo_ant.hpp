#pragma once
/// \file mo_ant.hpp
/// MO-Ant (pcrl ids "mo-ant-v5" and "mo-ant-2obj-v5"), matching MO-Gymnasium's mo-ant-v5
/// and mo-ant-2obj-v5.
///
/// Description: a quadruped walks on a plane; the objectives are the x and y speeds of
/// its torso (and the energy it spends).
/// Observation Space: 105 float64 = qpos[2:15] (torso height, orientation quaternion,
/// 8 joint angles), qvel (14), then clip(cfrc_ext, -1, 1) of bodies 1..13 (78).
/// Action Space: Box(-1, 1, (8,)) motor torques in the order hip_4, ankle_4, hip_1,
/// ankle_1, hip_2, ankle_2, hip_3, ankle_3 (not clipped by the env; MuJoCo clamps ctrl).
/// Reward Space (float32): 3 objectives [v_x, v_y, -sum a^2], plus h + c added to each;
/// 2 objectives [v_x, v_y], plus -0.5 sum a^2 + h + c added to each. h is 1 when healthy
/// after the step, c = -5e-4 sum clip(cfrc_ext, -1, 1)^2 over all 14 bodies. The speeds
/// are differences of the torso's xpos over dt; xpos is the kinematics of the start of
/// the last physics substep, so the speed lags qpos by one substep, as in the reference.
/// Starting State: qpos = (0, 0, 0.75, 1, 0 x 11) + U(+-0.1) on all 15 entries (the
/// quaternion is not renormalized), qvel = 0.1 N(0, 1).
/// Termination: when unhealthy: a non-finite qpos / qvel entry, or the torso height
/// outside [0.2, 1.0]; truncated after max_episode_steps (default 1000).
/// Physics: timestep 0.01, RK4, frame_skip 5 (dt 0.05).
/// Version History: v5 follows MO-Gymnasium 1.3.2's mo-ant-v5 / mo-ant-2obj-v5.

#include <memory>
#include <string>

#include "pcrl/env/mujoco_env.hpp"

namespace pcrl::env {

/// The MO-Ant env (3 objectives, or 2 with the energy cost folded in).
class MoAnt final : public MujocoEnv {
 public:
  /// Builds the env from options (max_episode_steps, model_path); `cost_objective`
  /// selects the 3-objective version.
  explicit MoAnt(bool cost_objective, const EnvOptions& options = {});
  /// Builds the env around an already compiled model.
  MoAnt(bool cost_objective, std::shared_ptr<const mjModel> model, int max_episode_steps);
  /// Returns a fresh env sharing the compiled model, not yet reset.
  std::unique_ptr<Env> clone() const override;
  /// Returns the static spec of the 3- or 2-objective version with the given time limit.
  static EnvSpec make_spec(bool cost_objective, int max_episode_steps);

 protected:
  /// Writes the initial state of a new episode (see the file comment), drawing from rng().
  void sample_initial_state(double* qpos, double* qvel) override;
  /// Applies a validated action, writes the reward vector (the control cost in the action's
  /// precision), returns whether it terminated.
  bool act(const double* action, detail::ActionPrecision precision, float* reward) override;
  /// Writes the observation of the current state.
  void write_observation(double* obs) const override;

 private:
  MoAnt(bool cost_objective, const MujocoOptions& options);
  MoAnt(const MoAnt& other) = default;
  // Whether the health rules hold in the current state.
  bool healthy() const;
  bool cost_objective_;
};

}  // namespace pcrl::env
