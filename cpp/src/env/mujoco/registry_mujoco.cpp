// Registers the MuJoCo envs with pcrl's env registry.
#include "pcrl/env/mo_ant.hpp"
#include "pcrl/env/mo_hopper.hpp"
#include "pcrl/env/mo_reacher.hpp"

namespace pcrl::env {

void register_mujoco_envs() {
  // One factory per id; each loads its model (pcrl's own, or options' model_path).
  register_env("mo-reacher-v5", [](const EnvOptions& o) { return std::unique_ptr<Env>(new MoReacher(o)); });
  register_env("mo-hopper-v5", [](const EnvOptions& o) { return std::unique_ptr<Env>(new MoHopper(true, o)); });
  register_env("mo-hopper-2obj-v5", [](const EnvOptions& o) { return std::unique_ptr<Env>(new MoHopper(false, o)); });
  register_env("mo-ant-v5", [](const EnvOptions& o) { return std::unique_ptr<Env>(new MoAnt(true, o)); });
  register_env("mo-ant-2obj-v5", [](const EnvOptions& o) { return std::unique_ptr<Env>(new MoAnt(false, o)); });
}

}  // namespace pcrl::env
