#pragma once
/// \file mo_hopper.hpp
/// MO-Hopper (pcrl ids "mo-hopper-v5" and "mo-hopper-2obj-v5"), matching MO-Gymnasium's
/// mo-hopper-v5 and mo-hopper-2obj-v5.
///
/// Description: a planar one-legged robot hops forward; the objectives trade forward
/// speed, jump height and energy.
/// Observation Space: 11 float64 = qpos[1:6] (torso height, pitch, thigh, leg, foot
/// angles), then qvel[0:6] clipped to [-10, 10].
/// Action Space: Box(-1, 1, (3,)) torques of the thigh, leg and foot motors (the env does
/// not clip; MuJoCo clamps ctrl to [-1, 1]).
/// Reward Space (float32): 3 objectives [v_x, 10 (z - 1.25), -sum a^2], plus h added to
/// each; 2 objectives [v_x, 10 (z - 1.25)], plus -1e-3 sum a^2 + h added to each. v_x is
/// (qpos[0] after - before) / dt, h is 1 when healthy after the step, else 0. As in the
/// reference, sum a^2 is a float32 sum of the float32 action, and the added terms are
/// float32 additions after the float32 cast.
/// Starting State: qpos = (0, 1.25, 0, 0, 0, 0) + U(+-5e-3), qvel = U(+-5e-3).
/// Termination: when unhealthy: z <= 0.7, |pitch| >= 0.2, or an entry of
/// [qpos[2:], qvel] outside (-100, 100); truncated after max_episode_steps (default 1000).
/// Physics: timestep 0.002, RK4, frame_skip 4 (dt 0.008).
/// Version History: v5 follows MO-Gymnasium 1.3.2's mo-hopper-v5 / mo-hopper-2obj-v5.

#include <memory>
#include <string>

#include "pcrl/env/mujoco_env.hpp"

namespace pcrl::env {

/// The MO-Hopper env (3 objectives, or 2 with the energy cost folded in).
class MoHopper final : public MujocoEnv {
 public:
  /// Builds the env from options (max_episode_steps, model_path); `cost_objective`
  /// selects the 3-objective version.
  explicit MoHopper(bool cost_objective, const EnvOptions& options = {});
  /// Builds the env around an already compiled model.
  MoHopper(bool cost_objective, std::shared_ptr<const mjModel> model, int max_episode_steps);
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
  MoHopper(bool cost_objective, const MujocoOptions& options);
  MoHopper(const MoHopper& other) = default;
  // Whether the health rules hold in the current state.
  bool healthy() const;
  bool cost_objective_;
};

}  // namespace pcrl::env
