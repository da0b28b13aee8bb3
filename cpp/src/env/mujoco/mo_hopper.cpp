// MO-Hopper: forward speed, height and energy, with the healthy bonus on every objective.
#include "pcrl/env/mo_hopper.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace pcrl::env {
namespace {

// The default time limit, reset noise and control-cost weight.
constexpr int kDefaultMaxSteps = 1000;
constexpr double kResetNoise = 5e-3;
constexpr double kCtrlCostWeight = 1e-3;

// The id of either version.
const char* hopper_id(bool cost_objective) { return cost_objective ? "mo-hopper-v5" : "mo-hopper-2obj-v5"; }

// Loads the user's model or pcrl's own.
std::shared_ptr<const mjModel> hopper_model(const MujocoOptions& o) {
  return load_model(o.model_path.empty() ? model_file("mo_hopper.xml") : o.model_path);
}

}  // namespace

EnvSpec MoHopper::make_spec(bool cost_objective, int max_episode_steps) {
  const double inf = std::numeric_limits<double>::infinity();
  EnvSpec s;
  s.id = hopper_id(cost_objective);
  s.obs_dim = 11;
  s.obs_low.assign(11, -inf);
  s.obs_high.assign(11, inf);
  s.action_kind = ActionKind::Continuous;
  s.num_actions = 0;
  s.action_dim = 3;
  s.action_low.assign(3, -1.0);
  s.action_high.assign(3, 1.0);
  s.reward_dim = cost_objective ? 3 : 2;
  s.reward_low.assign(s.reward_dim, -inf);
  s.reward_high.assign(s.reward_dim, inf);
  s.max_episode_steps = max_episode_steps;
  s.min_envs_per_thread = 1;
  return s;
}

MoHopper::MoHopper(bool cost_objective, const EnvOptions& options)
    : MoHopper(cost_objective, parse_mujoco_options(hopper_id(cost_objective), options, kDefaultMaxSteps)) {}

MoHopper::MoHopper(bool cost_objective, const MujocoOptions& options)
    : MoHopper(cost_objective, hopper_model(options), options.max_episode_steps) {}

MoHopper::MoHopper(bool cost_objective, std::shared_ptr<const mjModel> model, int max_episode_steps)
    : MujocoEnv(make_spec(cost_objective, max_episode_steps), std::move(model), 4), cost_objective_(cost_objective) {
  check_model_dims(hopper_id(cost_objective), this->model(), 6, 6, 3);
}

std::unique_ptr<Env> MoHopper::clone() const { return std::unique_ptr<Env>(new MoHopper(*this)); }

void MoHopper::sample_initial_state(double* qpos, double* qvel) {
  // Uniform noise around the model's rest pose, positions first.
  const mjModel& m = model();
  for (int i = 0; i < m.nq; ++i) qpos[i] = m.qpos0[i] + rng().uniform(-kResetNoise, kResetNoise);
  for (int i = 0; i < m.nv; ++i) qvel[i] = rng().uniform(-kResetNoise, kResetNoise);
}

bool MoHopper::healthy() const {
  const mjData& d = data();
  const int nq = model().nq, nv = model().nv;
  // Every entry of [qpos[2:], qvel] strictly inside (-100, 100).
  for (int i = 2; i < nq; ++i) {
    if (!(-100.0 < d.qpos[i] && d.qpos[i] < 100.0)) return false;
  }
  for (int i = 0; i < nv; ++i) {
    if (!(-100.0 < d.qvel[i] && d.qvel[i] < 100.0)) return false;
  }
  // Height above 0.7, pitch inside (-0.2, 0.2).
  const double z = d.qpos[1], angle = d.qpos[2];
  return 0.7 < z && z < std::numeric_limits<double>::infinity() && -0.2 < angle && angle < 0.2;
}

bool MoHopper::act(const double* action, detail::ActionPrecision precision, float* reward) {
  // Forward speed from the root x slide, (after - before) / dt.
  const double x_before = data().qpos[0];
  simulate(action);
  const mjData& d = data();
  const double x_velocity = (d.qpos[0] - x_before) / dt();
  const double height = 10 * (d.qpos[1] - model().qpos0[1]);
  // Control cost: np.sum(np.square(action)) in the action's precision, numpy's order.
  const double reward_ctrl = -(kCtrlCostWeight * detail::action_sum_of_squares(action, 3, precision));
  const bool is_healthy = healthy();
  const float survive = is_healthy ? 1.0f : 0.0f;
  // The vector, cast to float32, then the shared terms added in float32.
  reward[0] = static_cast<float>(x_velocity);
  reward[1] = static_cast<float>(height);
  if (cost_objective_) {
    reward[2] = static_cast<float>(reward_ctrl / kCtrlCostWeight);
    for (int i = 0; i < 3; ++i) reward[i] = reward[i] + survive;
  } else {
    const float ctrl32 = static_cast<float>(reward_ctrl);
    for (int i = 0; i < 2; ++i) reward[i] = (reward[i] + ctrl32) + survive;
  }
  return !is_healthy;
}

void MoHopper::write_observation(double* obs) const {
  const mjData& d = data();
  for (int i = 1; i < 6; ++i) obs[i - 1] = d.qpos[i];
  for (int i = 0; i < 6; ++i) obs[5 + i] = std::clamp(d.qvel[i], -10.0, 10.0);
}

}  // namespace pcrl::env
