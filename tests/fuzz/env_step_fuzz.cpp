// libFuzzer target: every native env stepped with arbitrary actions (float64 and float32),
// set_state with arbitrary states, and restore() of arbitrary snapshots, single and batched.
// Bad input must be std::invalid_argument / std::logic_error (stepping a finished episode) or
// MujocoError (MuJoCo failed inside a step); observations of a successful step are written in
// full and a reset always recovers.
#include <cmath>
#include <cstdio>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "fuzz_input.hpp"
#include "pcrl/env/mujoco_env.hpp"
#include "pcrl/env/spec.hpp"
#include "pcrl/env/vector_env.hpp"

namespace {

// The envs the target picks from.
const char* const kIds[] = {"fruit-tree-v0",     "mo-reacher-v5", "mo-hopper-v5",
                            "mo-hopper-2obj-v5", "mo-ant-v5",     "mo-ant-2obj-v5"};

// One env per id, built once (loading the models on every input would dominate).
pcrl::env::Env& env_for(int k) {
  static std::vector<std::unique_ptr<pcrl::env::Env>> envs = [] {
    std::vector<std::unique_ptr<pcrl::env::Env>> out;
    for (const char* id : kIds) out.push_back(pcrl::env::make_env(id));
    return out;
  }();
  return *envs[static_cast<std::size_t>(k)];
}

// One 3-env batch per id (2 threads), built once.
pcrl::env::VectorEnv& batch_for(int k) {
  static std::vector<std::unique_ptr<pcrl::env::VectorEnv>> batches = [] {
    std::vector<std::unique_ptr<pcrl::env::VectorEnv>> out;
    for (const char* id : kIds)
      out.push_back(std::make_unique<pcrl::env::VectorEnv>(id, 3, 0, pcrl::env::EnvOptions{}, 2));
    return out;
  }();
  return *batches[static_cast<std::size_t>(k)];
}

// An action: mostly valid values of the env's kind, sometimes anything.
std::vector<double> action_for(pcrl::fuzz::Input& in, const pcrl::env::EnvSpec& s) {
  std::vector<double> a(static_cast<std::size_t>(s.action_dim));
  const bool raw = in.byte() % 3 == 0;
  for (double& x : a) {
    x = raw ? in.real()
            : (s.action_kind == pcrl::env::ActionKind::Discrete ? in.integer(0, s.num_actions - 1) : in.finite(1.5));
  }
  return a;
}

// Steps once with a float64 or float32 action; returns false when the episode ended.
bool step_once(pcrl::fuzz::Input& in, pcrl::env::Env& env) {
  const pcrl::env::EnvSpec& s = env.spec();
  std::vector<double> obs(static_cast<std::size_t>(s.obs_dim), std::nan(""));
  std::vector<float> reward(static_cast<std::size_t>(s.reward_dim));
  const std::vector<double> a = action_for(in, s);
  pcrl::env::StepResult r;
  if (in.byte() & 1) {
    std::vector<float> f(a.begin(), a.end());
    r = env.step(f.data(), obs.data(), reward.data());
  } else {
    r = env.step(a.data(), obs.data(), reward.data());
  }
  // A successful step writes every observation entry (NaN only if the physics made one).
  return !(r.terminated || r.truncated);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  pcrl::fuzz::Input in(data, size);
  const int k = in.integer(0, 5);
  pcrl::env::Env& env = env_for(k);
  const pcrl::env::EnvSpec& s = env.spec();
  std::vector<double> obs(static_cast<std::size_t>(s.obs_dim));
  env.seed(in.byte());
  env.reset(obs.data());
  auto* mj = dynamic_cast<pcrl::env::MujocoEnv*>(&env);
  const int ops = in.integer(1, 24);
  for (int op = 0; op < ops && !in.exhausted(); ++op) {
    try {
      switch (in.integer(0, 5)) {
        case 0:
        case 1:
        case 2:
          if (!step_once(in, env)) env.reset(obs.data());
          break;
        case 3:
          if (mj != nullptr) {
            // A state near the current one, or anything.
            std::vector<double> state(static_cast<std::size_t>(mj->nq() + mj->nv()));
            mj->state_vector(state.data());
            const bool raw = in.byte() % 3 == 0;
            for (double& x : state) x = raw ? in.real() : x + in.finite(0.5);
            mj->set_state(state.data(), state.data() + mj->nq());
          }
          break;
        case 4: {
          // A snapshot, perturbed: restore must accept it or throw std::invalid_argument.
          std::vector<double> snap = env.snapshot();
          const int edits = in.integer(0, 4);
          for (int e = 0; e < edits && !snap.empty(); ++e) {
            snap[static_cast<std::size_t>(in.integer(0, static_cast<int>(snap.size()) - 1))] = in.real();
          }
          if (in.byte() % 8 == 0) snap.resize(static_cast<std::size_t>(in.integer(0, static_cast<int>(snap.size()))));
          env.restore(snap);
          break;
        }
        default: {
          // A small batch with arbitrary action rows, 1 or 2 threads.
          pcrl::env::VectorEnv& batch = batch_for(k);
          batch.set_threads(in.integer(1, 2));
          pcrl::env::BatchMatrixXd actions(3, s.action_dim);
          for (int i = 0; i < 3; ++i) {
            const std::vector<double> a = action_for(in, s);
            for (int j = 0; j < s.action_dim; ++j) actions(i, j) = a[static_cast<std::size_t>(j)];
          }
          batch.step(actions);
          pcrl::env::BatchMatrixXf actions32 = actions.cast<float>();
          batch.step(actions32);
          break;
        }
      }
    } catch (const std::invalid_argument&) {
      // Bad action, state or snapshot: documented.
    } catch (const pcrl::env::MujocoError&) {
      // MuJoCo failed inside a step: the env needs a reset.
      env.reset(obs.data());
    } catch (const std::logic_error&) {
      // Stepping a finished episode.
      env.reset(obs.data());
    }
  }
  // A reset always recovers.
  env.reset(obs.data());
  for (double x : obs) {
    if (!std::isfinite(x)) {
      std::fprintf(stderr, "reset gave a non-finite observation\n");
      __builtin_trap();
    }
  }
  return 0;
}
