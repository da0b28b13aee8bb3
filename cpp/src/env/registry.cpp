// The env registry: ids to factories, filled with the builtin (and MuJoCo) envs on first use.
#include <cmath>
#include <mutex>
#include <sstream>
#include <stdexcept>
#include <utility>

#include "pcrl/check.hpp"
#include "pcrl/env/spec.hpp"

namespace pcrl::env {
namespace detail {

// The table of factories and the mutex that guards it.
std::map<std::string, EnvFactory>& factory_table() {
  static std::map<std::string, EnvFactory> table;
  return table;
}

std::mutex& registry_mutex() {
  static std::mutex m;
  return m;
}

// True on the thread that is running the one-time registration of the shipped envs.
thread_local bool registering_shipped_envs = false;

// Registers the envs pcrl ships, exactly once per process.
void ensure_shipped_envs() {
  static std::once_flag once;
  std::call_once(once, [] {
    registering_shipped_envs = true;
    try {
      register_builtin_envs();
#ifdef PCRL_WITH_MUJOCO
      register_mujoco_envs();
#endif
    } catch (...) {
      registering_shipped_envs = false;
      throw;
    }
    registering_shipped_envs = false;
  });
}

}  // namespace detail

// ---- the registry ----

void register_env(const std::string& id, EnvFactory factory) {
  // A user registration first lets the shipped envs claim their ids.
  if (!detail::registering_shipped_envs) detail::ensure_shipped_envs();
  PCRL_CHECK(!id.empty(), "id: expected a non-empty env id, got \"\"");
  PCRL_CHECK(static_cast<bool>(factory), "factory: expected a callable, got an empty function");
  std::lock_guard<std::mutex> lock(detail::registry_mutex());
  auto& table = detail::factory_table();
  if (table.count(id) != 0) {
    throw std::logic_error("register_env: the id \"" + id + "\" is already registered");
  }
  table.emplace(id, std::move(factory));
}

std::unique_ptr<Env> make_env(const std::string& id, const EnvOptions& options) {
  detail::ensure_shipped_envs();
  // The Gymnasium namespace is optional: "pcrl/fruit-tree-v0" names "fruit-tree-v0".
  const std::string key = id.rfind("pcrl/", 0) == 0 ? id.substr(5) : id;
  EnvFactory factory;
  {
    std::lock_guard<std::mutex> lock(detail::registry_mutex());
    const auto& table = detail::factory_table();
    const auto it = table.find(key);
    if (it == table.end()) {
      std::ostringstream known;
      for (const auto& entry : table) known << (known.tellp() > 0 ? ", " : "") << entry.first;
      pcrl::detail::throw_invalid("id: expected a registered env id (", known.str(), "), got \"", id, "\"");
    }
    factory = it->second;
  }
  // Build outside the lock: a factory may load files.
  std::unique_ptr<Env> env = factory(options);
  if (!env) throw std::logic_error("make_env: the factory of \"" + id + "\" returned no env");
  return env;
}

std::vector<std::string> registered_envs() {
  detail::ensure_shipped_envs();
  std::lock_guard<std::mutex> lock(detail::registry_mutex());
  std::vector<std::string> ids;
  for (const auto& entry : detail::factory_table()) ids.push_back(entry.first);
  return ids;
}

// ---- defaults of the Env interface and action checks ----

std::vector<double> Env::snapshot() const {
  throw std::logic_error(spec().id + ": this env does not support snapshot()");
}

void Env::restore(const std::vector<double>& state) {
  (void)state;
  throw std::logic_error(spec().id + ": this env does not support restore()");
}

StepResult Env::step(const float* action, double* obs, float* reward) {
  // Widen (exactly) and take the float64 path; an action longer than the stack buffer is rare.
  const int n = spec().action_dim;
  double small[16];
  std::vector<double> large;
  double* wide = small;
  if (n > 16) {
    large.resize(static_cast<std::size_t>(n));
    wide = large.data();
  }
  for (int j = 0; j < n; ++j) wide[j] = static_cast<double>(action[j]);
  return step(static_cast<const double*>(wide), obs, reward);
}

void check_action(const EnvSpec& spec, const float* action, const char* where) {
  // Every float32 value is exact in float64: check the widened entries one by one.
  if (spec.action_kind == ActionKind::Discrete) {
    const double v = static_cast<double>(action[0]);
    check_action(spec, &v, where);
    return;
  }
  for (int j = 0; j < spec.action_dim; ++j) {
    const double v = static_cast<double>(action[j]);
    PCRL_CHECK(std::isfinite(v), where, ": expected finite action entries, got ", v, " at index ", j);
  }
}

void check_action(const EnvSpec& spec, const double* action, const char* where) {
  if (spec.action_kind == ActionKind::Discrete) {
    const double v = action[0];
    PCRL_CHECK(std::isfinite(v) && v == std::floor(v) && v >= 0.0 && v < spec.num_actions, where,
               ": expected an integer action in [0, ", spec.num_actions, "), got ", v);
    return;
  }
  for (int j = 0; j < spec.action_dim; ++j) {
    PCRL_CHECK(std::isfinite(action[j]), where, ": expected finite action entries, got ", action[j], " at index ", j);
  }
}

}  // namespace pcrl::env
