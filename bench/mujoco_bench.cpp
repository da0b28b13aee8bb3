// Benchmark of pcrl's MuJoCo envs in C++: env steps per second of one env, of the batched
// VectorEnv on 1 and 2 threads, and of raw MuJoCo stepping the same model through the
// same actions and the same reset schedule (ctrl, frame_skip x mj_step,
// mj_rnePostConstraint; mj_resetData + qpos/qvel + mj_forward where the env reset).
//
//   build-mj/mujoco_bench [scale]     (scale multiplies the step counts; default 1)
//
// Prints one markdown row per env and measurement: the median over 5 alternating
// repetitions, and the ratio to raw MuJoCo measured in the same run.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "pcrl/env/mujoco_env.hpp"
#include "pcrl/env/spec.hpp"
#include "pcrl/env/vector_env.hpp"

using namespace pcrl::env;

namespace {

using Clock = std::chrono::steady_clock;

// Seconds since `start`.
double seconds_since(Clock::time_point start) { return std::chrono::duration<double>(Clock::now() - start).count(); }

// The median of a few timings.
double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

// One env's workload: the actions, and where the env reset (step index, initial state).
struct Workload {
  std::vector<double> actions;  // steps x action_dim
  std::vector<int> reset_steps;
  std::vector<std::vector<double>> reset_states;  // [qpos, qvel] after each reset
  std::vector<double> first_state;
};

// Draws the actions of `steps` env steps: random indices, or uniform [-1, 1) float32 values.
std::vector<double> draw_actions(const EnvSpec& s, int steps, std::uint64_t seed) {
  std::mt19937_64 gen(seed);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  std::vector<double> a(static_cast<std::size_t>(steps) * s.action_dim);
  for (double& x : a) {
    x = s.action_kind == ActionKind::Discrete ? static_cast<double>(gen() % s.num_actions) : u(gen);
  }
  return a;
}

// Steps one env through the workload (resetting on episode end); returns seconds.
double time_single(Env& env, Workload& w, int steps, bool record) {
  auto& mj = dynamic_cast<MujocoEnv&>(env);
  const EnvSpec& s = env.spec();
  std::vector<double> obs(s.obs_dim), state(mj.nq() + mj.nv());
  std::vector<float> reward(s.reward_dim);
  env.seed(0);
  env.reset(obs.data());
  if (record) {
    mj.state_vector(state.data());
    w.first_state = state;
  }
  const auto start = Clock::now();
  for (int t = 0; t < steps; ++t) {
    const StepResult r = env.step(&w.actions[static_cast<std::size_t>(t) * s.action_dim], obs.data(), reward.data());
    if (r.terminated || r.truncated) {
      env.reset(obs.data());
      if (record) {
        mj.state_vector(state.data());
        w.reset_steps.push_back(t);
        w.reset_states.push_back(state);
      }
    }
  }
  return seconds_since(start);
}

// Raw MuJoCo through the same actions and reset schedule; returns seconds.
double time_raw(const mjModel* m, const Workload& w, const EnvSpec& s, int frame_skip, int steps) {
  mjData* d = mj_makeData(m);
  const int nq = m->nq, nv = m->nv, nu = m->nu;
  // The env's first state.
  mj_resetData(m, d);
  std::memcpy(d->qpos, w.first_state.data(), sizeof(double) * nq);
  std::memcpy(d->qvel, w.first_state.data() + nq, sizeof(double) * nv);
  mj_forward(m, d);
  const double levels[3] = {-1.0, 0.0, 1.0};
  std::size_t next_reset = 0;
  const auto start = Clock::now();
  for (int t = 0; t < steps; ++t) {
    const double* a = &w.actions[static_cast<std::size_t>(t) * s.action_dim];
    if (s.action_kind == ActionKind::Discrete) {
      const int k = static_cast<int>(a[0]);
      d->ctrl[0] = levels[k / 3];
      d->ctrl[1] = levels[k % 3];
    } else {
      std::memcpy(d->ctrl, a, sizeof(double) * nu);
    }
    for (int k = 0; k < frame_skip; ++k) mj_step(m, d);
    mj_rnePostConstraint(m, d);
    if (next_reset < w.reset_steps.size() && w.reset_steps[next_reset] == t) {
      const std::vector<double>& st = w.reset_states[next_reset++];
      mj_resetData(m, d);
      std::memcpy(d->qpos, st.data(), sizeof(double) * nq);
      std::memcpy(d->qvel, st.data() + nq, sizeof(double) * nv);
      mj_forward(m, d);
    }
  }
  const double elapsed = seconds_since(start);
  mj_deleteData(d);
  return elapsed;
}

// The batched env, num_envs copies on `threads` threads, `batches` steps; returns seconds.
double time_vector(const std::string& id, int num_envs, int threads, int batches, const std::vector<double>& actions) {
  VectorEnv v(id, num_envs, 0, {}, threads);
  const int dim = v.spec().action_dim;
  const auto start = Clock::now();
  for (int b = 0; b < batches; ++b) {
    v.step(&actions[static_cast<std::size_t>(b) * num_envs * dim]);
  }
  return seconds_since(start);
}

}  // namespace

int main(int argc, char** argv) {
  const double scale = argc > 1 ? std::atof(argv[1]) : 1.0;
  struct Case {
    const char* id;
    int steps;
    int num_envs;
  };
  const Case cases[] = {{"mo-reacher-v5", 20000, 16}, {"mo-hopper-v5", 8000, 16}, {"mo-ant-v5", 2500, 16}};
  const int repeats = 5;
  std::printf("MuJoCo %d; %d repetitions, medians; steps/s are env steps per second\n", mj_version(), repeats);
  std::printf(
      "| env | raw MuJoCo 1 env | pcrl 1 env | pcrl / raw | VectorEnv N=16, 1 thread | per thread / raw | "
      "VectorEnv N=16, 2 threads | 2 threads / 1 thread |\n|---|---|---|---|---|---|---|---|\n");
  for (const Case& c : cases) {
    const int steps = std::max(100, static_cast<int>(c.steps * scale));
    std::unique_ptr<Env> env = make_env(c.id);
    auto& mj = dynamic_cast<MujocoEnv&>(*env);
    const EnvSpec& s = env->spec();
    Workload w;
    w.actions = draw_actions(s, steps, 1);
    // Record the reset schedule once (and warm up), then alternate the measurements.
    time_single(*env, w, steps, true);
    const int batches = std::max(10, steps / c.num_envs);
    const std::vector<double> batch_actions = draw_actions(s, batches * c.num_envs, 2);
    std::vector<double> t_raw, t_single, t_vec1, t_vec2;
    for (int r = 0; r < repeats; ++r) {
      t_raw.push_back(time_raw(&mj.model(), w, s, mj.frame_skip(), steps));
      t_single.push_back(time_single(*env, w, steps, false));
      t_vec1.push_back(time_vector(c.id, c.num_envs, 1, batches, batch_actions));
      t_vec2.push_back(time_vector(c.id, c.num_envs, 2, batches, batch_actions));
    }
    const double raw = steps / median(t_raw), single = steps / median(t_single);
    const double vec1 = batches * c.num_envs / median(t_vec1), vec2 = batches * c.num_envs / median(t_vec2);
    std::printf("| %s | %.0f | %.0f | %.2f | %.0f | %.2f | %.0f | %.2f |\n", c.id, raw, single, single / raw, vec1,
                vec1 / raw, vec2, vec2 / vec1);
    std::fflush(stdout);
  }
  return 0;
}
