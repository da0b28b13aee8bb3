// MO-Ant: torso x / y speeds and energy, with healthy bonus and contact cost on every objective.
#include "pcrl/env/mo_ant.hpp"

#include <cmath>
#include <limits>

#include "pcrl/check.hpp"

namespace pcrl::env {
namespace {

// Default time limit, reset noise, cost weights; the torso is body 1 (the reference's
// main_body).
constexpr int kDefaultMaxSteps = 1000;
constexpr double kResetNoise = 0.1;
constexpr double kCtrlCostWeight = 0.5;
constexpr double kContactCostWeight = 5e-4;
constexpr int kTorso = 1;
// Sizes: 15 qpos, 14 qvel, 8 motors, 14 bodies.
constexpr int kNq = 15, kNv = 14, kNu = 8, kNbody = 14;

// The id of either version.
const char* ant_id(bool cost_objective) { return cost_objective ? "mo-ant-v5" : "mo-ant-2obj-v5"; }

// Loads the user's model or pcrl's own.
std::shared_ptr<const mjModel> ant_model(const MujocoOptions& o) {
  return load_model(o.model_path.empty() ? model_file("mo_ant.xml") : o.model_path);
}

// np.clip(x, -1, 1), NaN passing through.
double clip_unit(double x) { return x < -1.0 ? -1.0 : (x > 1.0 ? 1.0 : x); }

}  // namespace

EnvSpec MoAnt::make_spec(bool cost_objective, int max_episode_steps) {
  const double inf = std::numeric_limits<double>::infinity();
  EnvSpec s;
  s.id = ant_id(cost_objective);
  s.obs_dim = 105;
  s.obs_low.assign(105, -inf);
  s.obs_high.assign(105, inf);
  s.action_kind = ActionKind::Continuous;
  s.num_actions = 0;
  s.action_dim = kNu;
  s.action_low.assign(kNu, -1.0);
  s.action_high.assign(kNu, 1.0);
  s.reward_dim = cost_objective ? 3 : 2;
  s.reward_low.assign(s.reward_dim, -inf);
  s.reward_high.assign(s.reward_dim, inf);
  s.max_episode_steps = max_episode_steps;
  s.min_envs_per_thread = 1;
  return s;
}

MoAnt::MoAnt(bool cost_objective, const EnvOptions& options)
    : MoAnt(cost_objective, parse_mujoco_options(ant_id(cost_objective), options, kDefaultMaxSteps)) {}

MoAnt::MoAnt(bool cost_objective, const MujocoOptions& options)
    : MoAnt(cost_objective, ant_model(options), options.max_episode_steps) {}

MoAnt::MoAnt(bool cost_objective, std::shared_ptr<const mjModel> model, int max_episode_steps)
    : MujocoEnv(make_spec(cost_objective, max_episode_steps), std::move(model), 5), cost_objective_(cost_objective) {
  check_model_dims(ant_id(cost_objective), this->model(), kNq, kNv, kNu);
  PCRL_CHECK(this->model().nbody == kNbody, "model_path: ", ant_id(cost_objective), " expects a model with ", kNbody,
             " bodies, got ", this->model().nbody);
}

std::unique_ptr<Env> MoAnt::clone() const { return std::unique_ptr<Env>(new MoAnt(*this)); }

void MoAnt::sample_initial_state(double* qpos, double* qvel) {
  // Uniform noise on every qpos entry (quaternion included), normal noise on qvel.
  const mjModel& m = model();
  for (int i = 0; i < kNq; ++i) qpos[i] = m.qpos0[i] + rng().uniform(-kResetNoise, kResetNoise);
  for (int i = 0; i < kNv; ++i) qvel[i] = kResetNoise * rng().normal();
}

bool MoAnt::healthy() const {
  const mjData& d = data();
  for (int i = 0; i < kNq; ++i) {
    if (!std::isfinite(d.qpos[i])) return false;
  }
  for (int i = 0; i < kNv; ++i) {
    if (!std::isfinite(d.qvel[i])) return false;
  }
  return 0.2 <= d.qpos[2] && d.qpos[2] <= 1.0;
}

bool MoAnt::act(const double* action, detail::ActionPrecision precision, float* reward) {
  // Torso speed from xpos (one substep behind qpos), (after - before) / dt.
  const double x_before = data().xpos[3 * kTorso];
  const double y_before = data().xpos[3 * kTorso + 1];
  simulate(action);
  const mjData& d = data();
  const double step_dt = dt();
  const double x_velocity = (d.xpos[3 * kTorso] - x_before) / step_dt;
  const double y_velocity = (d.xpos[3 * kTorso + 1] - y_before) / step_dt;
  // Control cost: np.sum(np.square(action)) in the action's precision, numpy's order.
  const double reward_ctrl = -(kCtrlCostWeight * detail::action_sum_of_squares(action, kNu, precision));
  // Contact cost: squares of the clipped external forces of every body, float64.
  double forces[6 * kNbody];
  for (int i = 0; i < 6 * kNbody; ++i) {
    const double f = clip_unit(d.cfrc_ext[i]);
    forces[i] = f * f;
  }
  const double reward_contact = -(kContactCostWeight * (0.0 + detail::numpy_sum(forces, 6 * kNbody)));
  const bool is_healthy = healthy();
  const float survive = is_healthy ? 1.0f : 0.0f;
  const float contact32 = static_cast<float>(reward_contact);
  // The vector, cast to float32, then the shared terms added in float32, in order.
  reward[0] = static_cast<float>(x_velocity);
  reward[1] = static_cast<float>(y_velocity);
  if (cost_objective_) {
    reward[2] = static_cast<float>(reward_ctrl / kCtrlCostWeight);
    for (int i = 0; i < 3; ++i) reward[i] = (reward[i] + survive) + contact32;
  } else {
    const float ctrl32 = static_cast<float>(reward_ctrl);
    for (int i = 0; i < 2; ++i) reward[i] = ((reward[i] + ctrl32) + survive) + contact32;
  }
  return !is_healthy;
}

void MoAnt::write_observation(double* obs) const {
  const mjData& d = data();
  for (int i = 2; i < kNq; ++i) obs[i - 2] = d.qpos[i];
  for (int i = 0; i < kNv; ++i) obs[13 + i] = d.qvel[i];
  for (int i = 6; i < 6 * kNbody; ++i) obs[27 + i - 6] = clip_unit(d.cfrc_ext[i]);
}

}  // namespace pcrl::env
