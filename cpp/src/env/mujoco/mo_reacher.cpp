// MO-Reacher: 9 discrete torques, four distance objectives taken before the step.
#include "pcrl/env/mo_reacher.hpp"

#include <cmath>
#include <limits>

namespace pcrl::env {
namespace {

// The env's id and default time limit.
constexpr const char* kId = "mo-reacher-v5";
constexpr int kDefaultMaxSteps = 50;
// The four target positions (x, y), in objective order.
constexpr double kTargets[4][2] = {{0.14, 0.0}, {-0.14, 0.0}, {0.0, 0.14}, {0.0, -0.14}};
// Per-joint control levels of the discrete actions.
constexpr double kLevels[3] = {-1.0, 0.0, 1.0};

// Loads the user's model or pcrl's own.
std::shared_ptr<const mjModel> reacher_model(const MujocoOptions& o) {
  return load_model(o.model_path.empty() ? model_file("mo_reacher.xml") : o.model_path);
}

}  // namespace

EnvSpec MoReacher::make_spec(int max_episode_steps) {
  const double inf = std::numeric_limits<double>::infinity();
  EnvSpec s;
  s.id = kId;
  s.obs_dim = 6;
  s.obs_low.assign(6, -inf);
  s.obs_high.assign(6, inf);
  s.action_kind = ActionKind::Discrete;
  s.num_actions = 9;
  s.action_dim = 1;
  s.reward_dim = 4;
  s.reward_low.assign(4, -1.0);
  s.reward_high.assign(4, 1.0);
  s.max_episode_steps = max_episode_steps;
  s.min_envs_per_thread = 1;
  return s;
}

MoReacher::MoReacher(const EnvOptions& options) : MoReacher(parse_mujoco_options(kId, options, kDefaultMaxSteps)) {}

MoReacher::MoReacher(const MujocoOptions& options) : MoReacher(reacher_model(options), options.max_episode_steps) {}

MoReacher::MoReacher(std::shared_ptr<const mjModel> model, int max_episode_steps)
    : MujocoEnv(make_spec(max_episode_steps), std::move(model), 2) {
  // The model must have the arm (2 joints, 2 motors) and the four targets (8 slides).
  check_model_dims(kId, this->model(), 10, 10, 2);
  fingertip_ = require_body(kId, this->model(), "fingertip");
  const char* names[4] = {"target1", "target2", "target3", "target4"};
  for (int i = 0; i < 4; ++i) targets_[i] = require_body(kId, this->model(), names[i]);
}

std::unique_ptr<Env> MoReacher::clone() const { return std::unique_ptr<Env>(new MoReacher(*this)); }

void MoReacher::sample_initial_state(double* qpos, double* qvel) {
  // Arm at (0, 3.1415 / 2), targets at their coordinates.
  qpos[0] = 0.0;
  qpos[1] = 3.1415 / 2;
  for (int i = 0; i < 4; ++i) {
    qpos[2 + 2 * i] = kTargets[i][0];
    qpos[3 + 2 * i] = kTargets[i][1];
  }
  // Only the arm's joint velocities are random; the targets stay put.
  qvel[0] = rng().uniform(-0.005, 0.005);
  qvel[1] = rng().uniform(-0.005, 0.005);
  for (int i = 2; i < 10; ++i) qvel[i] = 0.0;
}

bool MoReacher::act(const double* action, detail::ActionPrecision precision, float* reward) {
  // A discrete index: its precision changes nothing.
  (void)precision;
  // Rewards from the pre-step fingertip position.
  const mjData& d = data();
  const double tip_x = d.xpos[3 * fingertip_];
  const double tip_y = d.xpos[3 * fingertip_ + 1];
  for (int i = 0; i < 4; ++i) {
    const double dx = tip_x - d.xpos[3 * targets_[i]];
    const double dy = tip_y - d.xpos[3 * targets_[i] + 1];
    reward[i] = static_cast<float>(1.0 - 4.0 * std::sqrt(std::fma(dy, dy, dx * dx)));
  }
  // The discrete index picks one control level per joint.
  const int k = static_cast<int>(action[0]);
  const double ctrl[2] = {kLevels[k / 3], kLevels[k % 3]};
  simulate(ctrl);
  return false;
}

void MoReacher::write_observation(double* obs) const {
  const mjData& d = data();
  obs[0] = std::cos(d.qpos[0]);
  obs[1] = std::cos(d.qpos[1]);
  obs[2] = std::sin(d.qpos[0]);
  obs[3] = std::sin(d.qpos[1]);
  obs[4] = d.qvel[0] * 0.1;
  obs[5] = d.qvel[1] * 0.1;
}

}  // namespace pcrl::env
