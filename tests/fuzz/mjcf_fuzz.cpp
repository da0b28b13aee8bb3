// libFuzzer target: MJCF loading from arbitrary bytes (the corpus starts from pcrl's three
// model files), then building each MuJoCo env on the model and stepping it. A file that does
// not compile must be a MujocoError, a model that does not fit an env a std::invalid_argument;
// a model that builds must reset and step (or report MujocoError) without crashing.
#include <unistd.h>

#include <cstdio>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "fuzz_input.hpp"
#include "pcrl/env/mujoco_env.hpp"
#include "pcrl/env/spec.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  // One file per fuzzing process, rewritten for every input.
  static const std::string path = "/tmp/pcrl_mjcf_fuzz_" + std::to_string(getpid()) + ".xml";
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (f == nullptr) return 0;
  std::fwrite(data, 1, size, f);
  std::fclose(f);
  // Loading alone.
  try {
    pcrl::env::load_model(path);
  } catch (const pcrl::env::MujocoError&) {
    return 0;
  } catch (const std::invalid_argument&) {
    return 0;
  }
  // Every MuJoCo env on the model: most reject it; the ones that build take a few steps.
  pcrl::fuzz::Input in(data, size);
  for (const char* id : {"mo-reacher-v5", "mo-hopper-v5", "mo-ant-v5"}) {
    pcrl::env::EnvOptions options;
    options.strings["model_path"] = path;
    std::unique_ptr<pcrl::env::Env> env;
    try {
      env = pcrl::env::make_env(id, options);
    } catch (const std::invalid_argument&) {
      continue;
    } catch (const pcrl::env::MujocoError&) {
      continue;
    }
    const pcrl::env::EnvSpec& s = env->spec();
    std::vector<double> obs(static_cast<std::size_t>(s.obs_dim)), action(static_cast<std::size_t>(s.action_dim));
    std::vector<float> reward(static_cast<std::size_t>(s.reward_dim));
    try {
      env->reset(obs.data());
      for (int t = 0; t < 20; ++t) {
        for (double& a : action)
          a = s.action_kind == pcrl::env::ActionKind::Discrete ? t % s.num_actions : in.finite(1.0);
        const pcrl::env::StepResult r = env->step(action.data(), obs.data(), reward.data());
        if (r.terminated || r.truncated) env->reset(obs.data());
      }
    } catch (const pcrl::env::MujocoError&) {
      // MuJoCo failed inside reset or a step (for example a stack overflow).
    }
  }
  return 0;
}
