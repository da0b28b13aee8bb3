// Benchmark of pcrl's MuJoCo envs in C++: env steps per second of one env, of the batched
// VectorEnv (N = 1 and 32 on one thread, N = 32 on two), and of raw MuJoCo stepping the same
// model through the same actions and the same reset schedule (ctrl, frame_skip x mj_step,
// mj_rnePostConstraint; mj_resetData + qpos/qvel + mj_forward where the env reset): one mjData
// in a C loop, and 32 mjData stepped round-robin (the raw counterpart of a 32-env batch, replaying
// the batch's own actions and resets).
//
//   build-mj/mujoco_bench [scale]     (scale multiplies the step counts; default 1)
//
// Prints two markdown tables, one row per env: medians over 5 repetitions that alternate the
// measurements, and ratios of the medians measured in the same run.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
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

// Process CPU seconds (all threads) so far.
double cpu_now() {
  timespec ts;
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

// The start of a timed span: wall clock and process CPU time.
struct Start {
  Clock::time_point wall = Clock::now();
  double cpu = cpu_now();
};

// Wall and process CPU seconds of a span. On a loaded machine the CPU time is the per-thread
// cost (Linux shares CPU between sessions, so the wall time mostly says what the others took).
struct Span {
  double wall, cpu;
};

// The span since `start`.
Span since(const Start& start) {
  return {std::chrono::duration<double>(Clock::now() - start.wall).count(), cpu_now() - start.cpu};
}

// The median of a few timings.
double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

// The medians of the wall and CPU times of a few spans.
Span median(const std::vector<Span>& spans) {
  std::vector<double> wall, cpu;
  for (const Span& s : spans) {
    wall.push_back(s.wall);
    cpu.push_back(s.cpu);
  }
  return {median(wall), median(cpu)};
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

// Steps one env through the workload (resetting on episode end); returns its span.
Span time_single(Env& env, Workload& w, int steps, bool record) {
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
  const Start start;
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
  return since(start);
}

// Writes one env action into ctrl: the discrete index's two torque levels, or the continuous action.
void apply_ctrl(const EnvSpec& s, const double* a, int nu, mjData* d) {
  static const double levels[3] = {-1.0, 0.0, 1.0};
  if (s.action_kind == ActionKind::Discrete) {
    const int k = static_cast<int>(a[0]);
    d->ctrl[0] = levels[k / 3];
    d->ctrl[1] = levels[k % 3];
  } else {
    std::memcpy(d->ctrl, a, sizeof(double) * nu);
  }
}

// mj_resetData, then the recorded qpos and qvel, then mj_forward: a plain MuJoCo reset.
void raw_reset(const mjModel* m, mjData* d, const std::vector<double>& state) {
  mj_resetData(m, d);
  std::memcpy(d->qpos, state.data(), sizeof(double) * m->nq);
  std::memcpy(d->qvel, state.data() + m->nq, sizeof(double) * m->nv);
  mj_forward(m, d);
}

// Raw MuJoCo through the same actions and reset schedule; returns its span.
Span time_raw(const mjModel* m, const Workload& w, const EnvSpec& s, int frame_skip, int steps) {
  mjData* d = mj_makeData(m);
  raw_reset(m, d, w.first_state);
  std::size_t next_reset = 0;
  const Start start;
  for (int t = 0; t < steps; ++t) {
    apply_ctrl(s, &w.actions[static_cast<std::size_t>(t) * s.action_dim], m->nu, d);
    for (int k = 0; k < frame_skip; ++k) mj_step(m, d);
    mj_rnePostConstraint(m, d);
    if (next_reset < w.reset_steps.size() && w.reset_steps[next_reset] == t) {
      raw_reset(m, d, w.reset_states[next_reset++]);
    }
  }
  const Span elapsed = since(start);
  mj_deleteData(d);
  return elapsed;
}

// Runs a VectorEnv once through `actions` and records, per env, its first state and each
// autoreset (batch index, state after the reset): what the raw round-robin loop replays.
std::vector<Workload> record_batch(const std::string& id, int num_envs, int batches,
                                   const std::vector<double>& actions) {
  VectorEnv v(id, num_envs, 0, {}, 1);
  const int dim = v.spec().action_dim;
  std::vector<Workload> w(static_cast<std::size_t>(num_envs));
  auto state_of = [&](int i) {
    auto& mj = dynamic_cast<MujocoEnv&>(v.env(i));
    std::vector<double> st(static_cast<std::size_t>(mj.nq() + mj.nv()));
    mj.state_vector(st.data());
    return st;
  };
  for (int i = 0; i < num_envs; ++i) w[static_cast<std::size_t>(i)].first_state = state_of(i);
  for (int b = 0; b < batches; ++b) {
    v.step(&actions[static_cast<std::size_t>(b) * num_envs * dim]);
    for (int i = 0; i < num_envs; ++i) {
      if (!v.done()(i)) continue;
      w[static_cast<std::size_t>(i)].reset_steps.push_back(b);
      w[static_cast<std::size_t>(i)].reset_states.push_back(state_of(i));
    }
  }
  return w;
}

// Raw MuJoCo with one mjData per env, stepped round-robin through the batch's actions and
// resets (env i takes row i of each batch); returns its span.
Span time_raw_batch(const mjModel* m, const std::vector<Workload>& w, const EnvSpec& s, int frame_skip, int batches,
                    const std::vector<double>& actions) {
  const int n = static_cast<int>(w.size());
  std::vector<mjData*> data(static_cast<std::size_t>(n));
  std::vector<std::size_t> next(static_cast<std::size_t>(n), 0);
  for (int i = 0; i < n; ++i) {
    data[static_cast<std::size_t>(i)] = mj_makeData(m);
    raw_reset(m, data[static_cast<std::size_t>(i)], w[static_cast<std::size_t>(i)].first_state);
  }
  const Start start;
  for (int b = 0; b < batches; ++b) {
    for (int i = 0; i < n; ++i) {
      mjData* d = data[static_cast<std::size_t>(i)];
      const Workload& wi = w[static_cast<std::size_t>(i)];
      apply_ctrl(s, &actions[(static_cast<std::size_t>(b) * n + i) * s.action_dim], m->nu, d);
      for (int k = 0; k < frame_skip; ++k) mj_step(m, d);
      mj_rnePostConstraint(m, d);
      std::size_t& r = next[static_cast<std::size_t>(i)];
      if (r < wi.reset_steps.size() && wi.reset_steps[r] == b) raw_reset(m, d, wi.reset_states[r++]);
    }
  }
  const Span elapsed = since(start);
  for (mjData* d : data) mj_deleteData(d);
  return elapsed;
}

// The batched env, num_envs copies on `threads` threads, `batches` steps; returns its span.
Span time_vector(const std::string& id, int num_envs, int threads, int batches, const std::vector<double>& actions) {
  VectorEnv v(id, num_envs, 0, {}, threads);
  const int dim = v.spec().action_dim;
  const Start start;
  for (int b = 0; b < batches; ++b) {
    v.step(&actions[static_cast<std::size_t>(b) * num_envs * dim]);
  }
  return since(start);
}

}  // namespace

int main(int argc, char** argv) {
  const double scale = argc > 1 ? std::atof(argv[1]) : 1.0;
  struct Case {
    const char* id;
    int steps;
  };
  const Case cases[] = {{"mo-reacher-v5", 20000}, {"mo-hopper-v5", 8000}, {"mo-ant-v5", 2500}};
  constexpr int kBatch = 32;
  const int repeats = 5;
  std::printf("MuJoCo %d; %d repetitions, medians; steps/s are env steps per second (all envs together)\n",
              mj_version(), repeats);
  // Env steps per second of wall time (w) and per CPU second (c) of each measurement.
  struct Rate {
    double w, c;
  };
  struct Row {
    std::string id;
    Rate raw1, single, vec1, raw32, vec32, vec32_2;
    double cpu_per_wall_2;
  };
  auto rate = [](double n, const std::vector<Span>& t) {
    const Span m = median(t);
    return Rate{n / m.wall, n / m.cpu};
  };
  std::vector<Row> rows;
  for (const Case& c : cases) {
    const int steps = std::max(kBatch * 10, static_cast<int>(c.steps * scale));
    std::unique_ptr<Env> env = make_env(c.id);
    auto& mj = dynamic_cast<MujocoEnv&>(*env);
    const EnvSpec& s = env->spec();
    Workload w;
    w.actions = draw_actions(s, steps, 1);
    // Record the reset schedules once (and warm up), then alternate the measurements.
    time_single(*env, w, steps, true);
    const int batches = steps / kBatch;
    const std::vector<double> batch_actions = draw_actions(s, batches * kBatch, 2);
    const std::vector<Workload> bw = record_batch(c.id, kBatch, batches, batch_actions);
    std::vector<Span> t_raw, t_single, t_vec1, t_raw32, t_vec32, t_vec32_2;
    for (int r = 0; r < repeats; ++r) {
      t_raw.push_back(time_raw(&mj.model(), w, s, mj.frame_skip(), steps));
      t_single.push_back(time_single(*env, w, steps, false));
      t_vec1.push_back(time_vector(c.id, 1, 1, steps, w.actions));
      t_raw32.push_back(time_raw_batch(&mj.model(), bw, s, mj.frame_skip(), batches, batch_actions));
      t_vec32.push_back(time_vector(c.id, kBatch, 1, batches, batch_actions));
      t_vec32_2.push_back(time_vector(c.id, kBatch, 2, batches, batch_actions));
    }
    const double n32 = static_cast<double>(batches) * kBatch;
    const Span m2 = median(t_vec32_2);
    rows.push_back({c.id, rate(steps, t_raw), rate(steps, t_single), rate(steps, t_vec1), rate(n32, t_raw32),
                    rate(n32, t_vec32), rate(n32, t_vec32_2), m2.cpu / m2.wall});
  }
  // One thread, per CPU second and per wall second: pcrl against raw MuJoCo at 1 and 32 envs.
  for (int cpu = 1; cpu >= 0; --cpu) {
    auto pick = [cpu](const Rate& r) { return cpu ? r.c : r.w; };
    std::printf("\nOne thread, env steps per %s second:\n", cpu ? "CPU" : "wall");
    std::printf(
        "\n| env | raw MuJoCo, 1 mjData | pcrl Env, 1 env | VectorEnv N=1 | N=1 / raw | raw MuJoCo, 32 mjData "
        "round-robin | VectorEnv N=32 | N=32 / raw 32 | N=32 / N=1 |\n|---|---|---|---|---|---|---|---|---|\n");
    for (const Row& r : rows) {
      std::printf("| %s | %.0f | %.0f | %.0f | %.3f | %.0f | %.0f | %.3f | %.3f |\n", r.id.c_str(), pick(r.raw1),
                  pick(r.single), pick(r.vec1), pick(r.vec1) / pick(r.raw1), pick(r.raw32), pick(r.vec32),
                  pick(r.vec32) / pick(r.raw32), pick(r.vec32) / pick(r.vec1));
    }
  }
  // Two threads: wall rate, the CPU the process got, and the per-thread (per CPU second) rate.
  std::printf(
      "\nTwo threads, N=32:\n\n| env | steps/s (wall) | / 1 thread (wall) | / raw 32 (wall) | CPU seconds per wall "
      "second | steps per CPU second | / 1 thread (per CPU second) |\n|---|---|---|---|---|---|---|\n");
  for (const Row& r : rows) {
    std::printf("| %s | %.0f | %.2f | %.2f | %.2f | %.0f | %.2f |\n", r.id.c_str(), r.vec32_2.w,
                r.vec32_2.w / r.vec32.w, r.vec32_2.w / r.raw32.w, r.cpu_per_wall_2, r.vec32_2.c,
                r.vec32_2.c / r.vec32.c);
  }
  return 0;
}
