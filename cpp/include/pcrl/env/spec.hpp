#pragma once
/// \file spec.hpp
/// The contract every native pcrl environment follows: a static spec, a single-env
/// interface that writes into caller memory, and a registry that builds envs by id.
///
/// Observations are written as float64 (Fruit-Tree's integer [row, col] are exact in
/// float64; its Python wrapper casts them to int32). Rewards are float32 vectors, as
/// MO-Gymnasium emits them. Actions arrive as float64 or float32 (step() has an overload
/// for each): a discrete action is its index stored as a number (it must be integral and
/// in range, or step() throws). The two overloads exist because Gymnasium's reward
/// arithmetic on the action follows the action's numpy dtype (np.square(action) rounds in
/// float32 for a float32 action, in float64 for a float64 one): an env whose reward reads
/// the action (MuJoCo's control costs) computes it in the precision of the overload called.

#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

namespace pcrl::env {

/// Whether an env takes a discrete index or a continuous vector.
enum class ActionKind { Discrete, Continuous };

/// The static description of an environment: dimensions, bounds and limits.
/// C++ and Python both read an env's spaces from here and nowhere else.
struct EnvSpec {
  /// The registered id without the "pcrl/" namespace, e.g. "fruit-tree-v0".
  std::string id;
  /// Length of the observation vector.
  int obs_dim = 0;
  /// True when observations are integers (exposed as int32 in Python).
  bool obs_integer = false;
  /// Lower and upper bounds of each observation entry (may be +-inf).
  std::vector<double> obs_low, obs_high;
  /// Discrete or continuous actions.
  ActionKind action_kind = ActionKind::Discrete;
  /// Number of discrete actions (0 for continuous envs).
  int num_actions = 0;
  /// Length of one action as stored in a buffer: 1 for discrete envs.
  int action_dim = 1;
  /// Bounds of each continuous action entry (empty for discrete envs).
  std::vector<double> action_low, action_high;
  /// Number of objectives, i.e. the length of the reward vector.
  int reward_dim = 0;
  /// Bounds of each reward entry, as the reference's reward_space states them.
  std::vector<double> reward_low, reward_high;
  /// Steps after which an episode is truncated; 0 means no limit.
  int max_episode_steps = 0;
  /// How many envs one thread should step at least for threading to pay off: a
  /// hint for VectorEnv's automatic thread count (1 for costly envs such as MuJoCo ones,
  /// thousands for envs whose step takes nanoseconds).
  int min_envs_per_thread = 1;
};

/// What one step reports besides the observation and reward.
struct StepResult {
  /// The episode ended inside the MDP (a leaf was reached, the robot fell).
  bool terminated = false;
  /// The episode was cut by the time limit.
  bool truncated = false;
};

/// One environment. Implementations write into the caller's buffers and never allocate
/// per step. Errors (bad action, stepping a finished episode) throw std::invalid_argument
/// or std::logic_error with a message that names the problem.
class Env {
 public:
  virtual ~Env() = default;
  /// Returns the env's static spec.
  virtual const EnvSpec& spec() const = 0;
  /// Re-seeds the env's own reset stream (pcrl's, documented per env).
  virtual void seed(std::uint64_t seed) = 0;
  /// Starts a new episode and writes the first observation (spec().obs_dim doubles).
  virtual void reset(double* obs) = 0;
  /// Applies one action (spec().action_dim doubles), writes the next observation and the
  /// reward (spec().reward_dim floats), and says whether the episode ended.
  virtual StepResult step(const double* action, double* obs, float* reward) = 0;
  /// Applies one float32 action, as step(const double*, ...) does; an env whose reward
  /// reads the action computes that part in float32 arithmetic, as Gymnasium does for a
  /// float32 action. The default widens the action to float64 and calls the other
  /// overload (right for envs whose rewards do not read the action).
  virtual StepResult step(const float* action, double* obs, float* reward);
  /// Returns a fresh env of the same kind and options (sharing immutable data such as a
  /// compiled mjModel), not yet reset.
  virtual std::unique_ptr<Env> clone() const = 0;
  /// Whether snapshot() and restore() are implemented (pickling mid-episode needs them).
  virtual bool supports_snapshot() const { return false; }
  /// Returns the env's full dynamic state (episode position, RNG state, ...) as numbers;
  /// the default throws std::logic_error.
  virtual std::vector<double> snapshot() const;
  /// Restores a state returned by snapshot() of an env with the same spec; the default
  /// throws std::logic_error.
  virtual void restore(const std::vector<double>& state);
};

/// Throws std::invalid_argument unless `action` (spec.action_dim doubles) is valid for
/// `spec`: an integral index in [0, num_actions) for a discrete env, finite entries for a
/// continuous one. `where` prefixes the message (e.g. "actions[3]").
void check_action(const EnvSpec& spec, const double* action, const char* where = "action");

/// Checks a float32 action as check_action(const EnvSpec&, const double*, const char*) does.
void check_action(const EnvSpec& spec, const float* action, const char* where = "action");

/// Constructor options of an env, by name: numbers (depth, reward_dim, max_episode_steps)
/// and strings (a model path). Unknown names are an error for the env that receives them.
struct EnvOptions {
  std::map<std::string, double> numbers;
  std::map<std::string, std::string> strings;
};

/// Builds an env from options.
using EnvFactory = std::function<std::unique_ptr<Env>(const EnvOptions&)>;

/// Registers a factory under an id (without "pcrl/"); a second registration of the same
/// id throws std::logic_error.
void register_env(const std::string& id, EnvFactory factory);

/// Builds the env registered under `id` (a leading "pcrl/" is ignored); an unknown id
/// throws std::invalid_argument listing the known ids.
std::unique_ptr<Env> make_env(const std::string& id, const EnvOptions& options = {});

/// The registered ids, sorted.
std::vector<std::string> registered_envs();

#ifdef PCRL_WITH_MUJOCO
/// Registers the MuJoCo envs (mo-reacher-v5, mo-hopper-v5, mo-hopper-2obj-v5, mo-ant-v5,
/// mo-ant-2obj-v5). Defined with the MuJoCo envs; called once by the registry.
void register_mujoco_envs();
#endif

/// Registers the envs that need no MuJoCo (fruit-tree-v0, ...). Defined with them;
/// called once by the registry.
void register_builtin_envs();

}  // namespace pcrl::env
