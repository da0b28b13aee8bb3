#pragma once
/// \file mujoco_env.hpp
/// The base of pcrl's MuJoCo environments (MO-Reacher, MO-Hopper, MO-Ant) on the MuJoCo
/// 2.2 C API: model loading with clean errors, RAII ownership of mjModel / mjData, the
/// step loop (ctrl, frame_skip x mj_step, mj_rnePostConstraint), the time limit and
/// pcrl's own reset random stream.
///
/// Errors. MuJoCo's default error handler calls exit(). pcrl installs its own handlers
/// (mju_user_error, mju_user_warning) once, before the first model is loaded:
///  - mj_loadXML reports parse and compile errors through its error buffer; load_model()
///    throws MujocoError (Python: RuntimeError) with that text, and std::invalid_argument
///    (Python: ValueError) for a path that is not a readable file.
///  - Every call that steps or resets the simulation runs under an error trap: a
///    thread_local jmp_buf armed with setjmp right around the MuJoCo calls. pcrl's error
///    handler longjmps back to it (only C frames of MuJoCo lie in between, so no C++
///    destructor is skipped), and the env then throws MujocoError with MuJoCo's message
///    and requires a reset() before the next step. An error raised outside any trap is
///    recorded (last_mujoco_error()) and the handler returns, as MuJoCo allows.
///  - Warnings never throw: the handler keeps the last message per thread
///    (last_mujoco_warning()), and MuJoCo counts them per kind in mjData::warning, which
///    MujocoEnv::warning_counts() exposes (e.g. mjWARN_BADQACC when the simulation went
///    unstable and MuJoCo reset the state itself).
///
/// Reset randomness. Each env owns a std::mt19937_64 seeded with the value given to
/// seed() (0 until then). A uniform draw on [lo, hi) is lo + (hi - lo) * u with
/// u = (engine() >> 11) * 2^-53; a standard normal is the Box-Muller transform of two
/// such draws (both values are used, in order). The stream is pcrl's own: it does not
/// reproduce numpy's, so bitwise parity with MO-Gymnasium is tested by setting the initial
/// state explicitly with set_state(), and the reset-noise distributions are compared with
/// MO-Gymnasium's statistically (tests/python/test_mujoco_envs.py).
///
/// Gymnasium semantics. Two details follow Gymnasium's MujocoEnv exactly, so that the same
/// call sequence gives the same bits whatever it is:
///  - set_state() writes qpos and qvel and runs mj_forward, nothing else: the solver's warm
///    start, time, ctrl and the last step's mj_rnePostConstraint outputs (MO-Ant observes
///    cfrc_ext) stay as the previous step left them;
///  - the control cost reads the action in the precision it arrived in: the float32 step
///    overload squares and sums in float32 (np.square of a float32 array), the float64 one
///    in float64 (np.square of a float64 array, what np.array([...]) gives).

#include <mujoco/mujoco.h>

#include <array>
#include <cstdint>
#include <memory>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "pcrl/env/spec.hpp"

namespace pcrl::env {

/// An error reported by MuJoCo (an invalid model file, a failed simulation step).
/// Python sees it as RuntimeError.
class MujocoError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

namespace detail {

/// Deletes an mjModel with MuJoCo's own function.
struct ModelDeleter {
  void operator()(mjModel* m) const noexcept { mj_deleteModel(m); }
};

/// Deletes an mjData with MuJoCo's own function.
struct DataDeleter {
  void operator()(mjData* d) const noexcept { mj_deleteData(d); }
};

/// An owned mjData.
using DataPtr = std::unique_ptr<mjData, DataDeleter>;

/// The floating-point type an action arrived in (which step() overload was called).
enum class ActionPrecision { Float32, Float64 };

/// Installs pcrl's MuJoCo error and warning handlers; safe to call from any thread, any
/// number of times (the first call installs them).
void install_mujoco_handlers();

/// Runs fn(ctx) with MuJoCo errors trapped. Returns true when fn finished; false when
/// MuJoCo raised an error, whose message is then written to `message`. fn must not
/// create C++ objects with non-trivial destructors (a trapped error longjmps out of it).
bool call_trapped(void (*fn)(void*), void* ctx, std::string* message);

/// Resets an mjData the way mj_resetData does, except that it does not clear the whole
/// buffer: the header (stack pointer, statistics, diagnostics, constraint counts, time,
/// energy), every array mj_forward reads without writing (qpos = qpos0, qvel, act, ctrl,
/// applied forces, qacc, the warm start, act_dot, user and sensor data, mocap poses) and
/// the outputs of mj_rnePostConstraint (cacc, cfrc_int, cfrc_ext) get mj_resetData's values. The rest of the buffer is
/// recomputed by mj_forward before it is read (MuJoCo's mj_resetDataDebug exists to check exactly that), so the
/// simulation is bitwise the same; clearing MuJoCo 2.2's default 3 MB buffer would cost ~200 us a reset.
void reset_state(const mjModel* m, mjData* d);

/// pcrl's reset random stream (see the file comment).
class ResetRng {
 public:
  /// Re-seeds the stream.
  void seed(std::uint64_t s) {
    engine_.seed(s);
    has_spare_ = false;
  }
  /// Returns a uniform draw on [lo, hi).
  double uniform(double lo, double hi) {
    const double u = static_cast<double>(engine_() >> 11) * 0x1.0p-53;
    return lo + (hi - lo) * u;
  }
  /// Returns a standard normal draw (Box-Muller, both values used in turn).
  double normal();
  /// Appends the stream's full state to `out` as doubles (each 64-bit engine word as two
  /// exact 32-bit halves).
  void save(std::vector<double>& out) const;
  /// Restores a state written by save() starting at out[pos]; returns the position after it.
  /// Throws std::invalid_argument for a malformed state.
  std::size_t load(const std::vector<double>& in, std::size_t pos);

 private:
  std::mt19937_64 engine_{0};
  bool has_spare_ = false;
  double spare_ = 0.0;
};

/// Sums a[0..n) in numpy's order (np.sum of a contiguous 1-D array: pairwise blocks of 8,
/// a sequential loop below 8 entries), in T's own arithmetic. Reproducing the order keeps
/// pcrl's reward sums bitwise equal to the reference's.
template <typename T>
T numpy_sum(const T* a, int n) {
  if (n < 8) {
    T res = T(0);
    for (int i = 0; i < n; ++i) res += a[i];
    return res;
  }
  if (n <= 128) {
    T r[8];
    for (int j = 0; j < 8; ++j) r[j] = a[j];
    int i = 8;
    for (; i < n - n % 8; i += 8) {
      for (int j = 0; j < 8; ++j) r[j] += a[i + j];
    }
    T res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
    for (; i < n; ++i) res += a[i];
    return res;
  }
  int half = n / 2;
  half -= half % 8;
  return numpy_sum(a, half) + numpy_sum(a + half, n - half);
}

/// Returns np.sum(np.square(a)) of n action entries as numpy computes it for an action of
/// the given precision: float32 squares summed in float32 (returned widened to double), or
/// float64 squares summed in float64; numpy's pairwise order either way.
double action_sum_of_squares(const double* a, int n, ActionPrecision precision);

}  // namespace detail

/// Loads and compiles an MJCF file. Throws std::invalid_argument when `path` is not a
/// readable file and MujocoError with MuJoCo's message when the file does not compile.
std::shared_ptr<const mjModel> load_model(const std::string& path);

/// Sets the directory where pcrl's own model files (mo_reacher.xml, ...) are looked up
/// when an env gets no model_path option; the Python package sets it on import.
void set_model_dir(const std::string& dir);

/// Returns the full path of one of pcrl's model files: the directory given to
/// set_model_dir(), else $PCRL_MODEL_DIR, else the source tree's python/pcrl/models.
std::string model_file(const std::string& name);

/// Returns the last MuJoCo error raised outside an error trap in this thread ("" if none).
std::string last_mujoco_error();

/// Returns the last MuJoCo warning message seen in this thread ("" if none).
std::string last_mujoco_warning();

/// The options every MuJoCo env accepts, read from EnvOptions.
struct MujocoOptions {
  /// The MJCF file to load; empty selects pcrl's own model of the env.
  std::string model_path;
  /// Steps after which an episode is truncated (0: never).
  int max_episode_steps = 0;
};

/// Reads model_path and max_episode_steps from `options` (default time limit
/// `default_max_steps`) and rejects any other option, naming env `id`.
MujocoOptions parse_mujoco_options(const std::string& id, const EnvOptions& options, int default_max_steps);

/// A MuJoCo environment: shared compiled model, own mjData, pcrl's reset stream and the
/// time limit. Subclasses say how to sample the initial state, how to act and reward, and
/// what to observe. Copies made by clone() share the mjModel and own a fresh mjData.
class MujocoEnv : public Env {
 public:
  ~MujocoEnv() override = default;

  /// Returns the env's static spec.
  const EnvSpec& spec() const override { return spec_; }
  /// Re-seeds the reset stream.
  void seed(std::uint64_t seed) override { rng_.seed(seed); }
  /// Starts an episode: detail::reset_state (mj_resetData's effect), the env's
  /// initial-state noise, mj_forward; writes the first observation.
  void reset(double* obs) override;
  /// Applies one float64 action and advances the simulation by frame_skip physics steps;
  /// an action-dependent reward term is computed in float64 (see the file comment).
  /// Throws std::logic_error before the first reset() or after the episode ended,
  /// std::invalid_argument for an invalid action and MujocoError when MuJoCo fails.
  StepResult step(const double* action, double* obs, float* reward) override;
  /// Applies one float32 action as the float64 overload does, computing an
  /// action-dependent reward term in float32 (see the file comment).
  StepResult step(const float* action, double* obs, float* reward) override;

  /// Sets the physics state as Gymnasium's MujocoEnv.set_state does: qpos (nq doubles) and
  /// qvel (nv doubles), then mj_forward. Everything else in mjData is kept (the solver's
  /// warm start, time, ctrl, the last step's cfrc_ext), so the state afterwards depends on
  /// the history as Gymnasium's does; after reset() it depends on (qpos, qvel) only. The
  /// episode's step count is kept. Throws std::invalid_argument for a non-finite entry.
  void set_state(const double* qpos, const double* qvel);
  /// Sets the physics state as set_state(const double*, const double*) does, checking that
  /// qpos has nq entries and qvel nv (std::invalid_argument otherwise).
  void set_state(Eigen::Ref<const Eigen::VectorXd> qpos, Eigen::Ref<const Eigen::VectorXd> qvel);
  /// Writes [qpos, qvel] (nq + nv doubles).
  void state_vector(double* out) const;
  /// Returns [qpos, qvel] as a new vector.
  Eigen::VectorXd state_vector() const;
  /// Writes the observation of the current state (spec().obs_dim doubles).
  void observe(double* obs) const { write_observation(obs); }
  /// Returns the observation of the current state as a new vector.
  Eigen::VectorXd observe() const;

  /// Returns the number of generalized coordinates.
  int nq() const { return model_->nq; }
  /// Returns the number of degrees of freedom.
  int nv() const { return model_->nv; }
  /// Returns the number of actuators.
  int nu() const { return model_->nu; }
  /// Returns the physics steps per env step.
  int frame_skip() const { return frame_skip_; }
  /// Returns the env step duration, timestep * frame_skip, as Gymnasium computes it.
  double dt() const { return model_->opt.timestep * frame_skip_; }
  /// Returns the steps taken in the current episode.
  int elapsed_steps() const { return elapsed_; }
  /// Returns the compiled model (shared by all clones).
  const mjModel& model() const { return *model_; }
  /// Returns the shared pointer to the compiled model.
  const std::shared_ptr<const mjModel>& shared_model() const { return model_; }
  /// Returns this env's simulation data.
  const mjData& data() const { return *data_; }
  /// Returns how often each MuJoCo warning kind (mjtWarning order) fired since the last
  /// reset (set_state keeps the counts, as it keeps the rest of mjData).
  std::array<int, mjNWARNING> warning_counts() const;

  /// Snapshots are supported: pickling mid-episode continues bit for bit.
  bool supports_snapshot() const override { return true; }
  /// Returns the dynamic state: episode position, time, qpos, qvel, act, ctrl, the solver
  /// warm start, the body positions the next reward reads (xpos lags qpos by a substep),
  /// and the reset stream.
  std::vector<double> snapshot() const override;
  /// Restores a snapshot() of an env with the same model sizes; throws
  /// std::invalid_argument for one that does not fit.
  void restore(const std::vector<double>& state) override;

 protected:
  /// Builds the env around a compiled model; `spec.max_episode_steps` is the time limit.
  MujocoEnv(EnvSpec spec, std::shared_ptr<const mjModel> model, int frame_skip);
  /// Copies options and the shared model; makes a fresh mjData (the clone needs reset()).
  MujocoEnv(const MujocoEnv& other);
  MujocoEnv& operator=(const MujocoEnv&) = delete;

  /// Writes the initial qpos (nq) and qvel (nv) of a new episode, drawing from rng().
  virtual void sample_initial_state(double* qpos, double* qvel) = 0;
  /// Applies a validated action: writes the reward and returns whether the episode
  /// terminated. `precision` says which step() overload the action came through (an
  /// action-dependent reward term is computed in it). Implementations call simulate() once.
  virtual bool act(const double* action, detail::ActionPrecision precision, float* reward) = 0;
  /// Writes the observation of the current state.
  virtual void write_observation(double* obs) const = 0;

  /// Sets ctrl (nu doubles), runs frame_skip x mj_step and mj_rnePostConstraint under the
  /// error trap; throws MujocoError when MuJoCo fails.
  void simulate(const double* ctrl);
  /// Returns the reset stream.
  detail::ResetRng& rng() { return rng_; }
  /// Returns the mutable simulation data.
  mjData* mutable_data() { return data_.get(); }

  /// Checks that a user model fits the env: nq, nv and nu as expected.
  static void check_model_dims(const std::string& id, const mjModel& m, int nq, int nv, int nu);
  /// Returns the id of a named body, or throws std::invalid_argument naming the env.
  static int require_body(const std::string& id, const mjModel& m, const char* name);

 private:
  // Runs mj_forward under the error trap.
  void forward();
  // The checks, act(), the observation and the time limit shared by both step() overloads.
  StepResult step_checked(const double* action, detail::ActionPrecision precision, double* obs, float* reward);

  EnvSpec spec_;
  std::shared_ptr<const mjModel> model_;
  detail::DataPtr data_;
  int frame_skip_;
  detail::ResetRng rng_;
  int elapsed_ = 0;
  // Whether an episode is running (reset() was called and it has not ended).
  bool running_ = false;
  // The widened float32 action of the current step (action_dim doubles, allocated once).
  std::vector<double> wide_action_;
};

}  // namespace pcrl::env
