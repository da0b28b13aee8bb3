// The MuJoCo env base: error handlers and trap, model loading, reset / step loop.
#include "pcrl/env/mujoco_env.hpp"

#include <cmath>
#include <csetjmp>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <mutex>
#include <sstream>

#include "pcrl/check.hpp"

namespace pcrl::env {
namespace detail {
namespace {

// Room for one MuJoCo message (MuJoCo's own messages are far shorter).
constexpr std::size_t kMessageSize = 1024;

// One armed error trap: where to jump back to and the message MuJoCo sent.
struct ErrorTrap {
  std::jmp_buf jump;
  char message[kMessageSize];
};

// The innermost armed trap of this thread (null when no MuJoCo call is guarded).
thread_local ErrorTrap* tl_trap = nullptr;
// The last untrapped error and the last warning of this thread.
thread_local char tl_last_error[kMessageSize] = "";
thread_local char tl_last_warning[kMessageSize] = "";

// Copies a C message into a fixed buffer, truncating it.
void copy_message(char* dst, const char* src) {
  std::snprintf(dst, kMessageSize, "%s", src != nullptr ? src : "(no message)");
}

// pcrl's mju_user_error: jump back to the armed trap, or record the message and return.
void pcrl_mujoco_error(const char* msg) {
  ErrorTrap* trap = tl_trap;
  if (trap != nullptr) {
    copy_message(trap->message, msg);
    std::longjmp(trap->jump, 1);
  }
  copy_message(tl_last_error, msg);
}

// pcrl's mju_user_warning: remember the message; MuJoCo counts warnings in mjData.
void pcrl_mujoco_warning(const char* msg) { copy_message(tl_last_warning, msg); }

std::once_flag g_handlers_once;
// Serializes mj_loadXML, which swaps the global handlers while it compiles.
std::mutex g_load_mutex;
std::mutex g_model_dir_mutex;
std::string g_model_dir;

}  // namespace

void install_mujoco_handlers() {
  std::call_once(g_handlers_once, [] {
    mju_user_error = pcrl_mujoco_error;
    mju_user_warning = pcrl_mujoco_warning;
  });
}

bool call_trapped(void (*fn)(void*), void* ctx, std::string* message) {
  // Arm a trap; the handler's longjmp lands at setjmp with a non-zero value.
  ErrorTrap trap;
  trap.message[0] = '\0';
  ErrorTrap* volatile previous = tl_trap;
  tl_trap = &trap;
  if (setjmp(trap.jump) == 0) {
    fn(ctx);
    tl_trap = previous;
    return true;
  }
  // MuJoCo raised an error inside fn: disarm and report it.
  tl_trap = previous;
  if (message != nullptr) *message = trap.message;
  return false;
}

void reset_state(const mjModel* m, mjData* d) {
  // Header: stack, usage statistics, diagnostics, constraint counts, time, energy.
  d->pstack = 0;
  d->maxuse_stack = 0;
  d->maxuse_con = 0;
  d->maxuse_efc = 0;
  std::memset(d->warning, 0, sizeof(d->warning));
  std::memset(d->timer, 0, sizeof(d->timer));
  std::memset(d->solver, 0, sizeof(d->solver));
  d->solver_iter = 0;
  d->solver_nnz = 0;
  d->solver_fwdinv[0] = d->solver_fwdinv[1] = 0.0;
  d->ne = d->nf = d->nefc = d->ncon = 0;
  d->time = 0.0;
  d->energy[0] = d->energy[1] = 0.0;
  // The arrays mj_forward reads but does not write, as mj_resetData leaves them.
  mju_copy(d->qpos, m->qpos0, m->nq);
  mju_zero(d->qvel, m->nv);
  mju_zero(d->act, m->na);
  mju_zero(d->ctrl, m->nu);
  mju_zero(d->qfrc_applied, m->nv);
  mju_zero(d->xfrc_applied, 6 * m->nbody);
  mju_zero(d->qacc, m->nv);
  mju_zero(d->qacc_warmstart, m->nv);
  mju_zero(d->act_dot, m->na);
  mju_zero(d->userdata, m->nuserdata);
  mju_zero(d->sensordata, m->nsensordata);
  // mj_rnePostConstraint's outputs, which mj_forward leaves alone (MO-Ant observes cfrc_ext).
  mju_zero(d->cacc, 6 * m->nbody);
  mju_zero(d->cfrc_int, 6 * m->nbody);
  mju_zero(d->cfrc_ext, 6 * m->nbody);
  // Mocap bodies at their model poses.
  mju_zero(d->mocap_pos, 3 * m->nmocap);
  mju_zero(d->mocap_quat, 4 * m->nmocap);
  for (int i = 0; i < m->nbody; ++i) {
    const int id = m->body_mocapid[i];
    if (id >= 0) {
      mju_copy3(d->mocap_pos + 3 * id, m->body_pos + 3 * i);
      mju_copy4(d->mocap_quat + 4 * id, m->body_quat + 4 * i);
    }
  }
}

double ResetRng::normal() {
  // Box-Muller: two uniforms give two independent normals; hand them out in turn.
  if (has_spare_) {
    has_spare_ = false;
    return spare_;
  }
  double u1 = uniform(0.0, 1.0);
  while (u1 <= 0.0) u1 = uniform(0.0, 1.0);
  const double u2 = uniform(0.0, 1.0);
  const double r = std::sqrt(-2.0 * std::log(u1));
  const double angle = 2.0 * mjPI * u2;
  spare_ = r * std::sin(angle);
  has_spare_ = true;
  return r * std::cos(angle);
}

void ResetRng::save(std::vector<double>& out) const {
  // The engine's words through its standard text form, split into exact 32-bit halves.
  std::ostringstream os;
  os << engine_;
  std::istringstream is(os.str());
  std::vector<std::uint64_t> words;
  std::uint64_t w = 0;
  while (is >> w) words.push_back(w);
  out.push_back(has_spare_ ? 1.0 : 0.0);
  out.push_back(spare_);
  out.push_back(static_cast<double>(words.size()));
  for (std::uint64_t word : words) {
    out.push_back(static_cast<double>(word >> 32));
    out.push_back(static_cast<double>(word & 0xffffffffu));
  }
}

std::size_t ResetRng::load(const std::vector<double>& in, std::size_t pos) {
  PCRL_CHECK(pos + 3 <= in.size(), "state: expected the reset stream at entry ", pos, ", got the end");
  const double flag = in[pos];
  const double spare = in[pos + 1];
  const double count = in[pos + 2];
  PCRL_CHECK(flag == 0.0 || flag == 1.0, "state: expected the reset stream's spare flag 0 or 1, got ", flag);
  PCRL_CHECK(std::isfinite(spare), "state: expected a finite spare normal deviate, got ", spare);
  const double words = static_cast<double>(in.size() - pos - 3) / 2.0;
  // Compared as doubles first: a count beyond size_t's range must not be converted.
  PCRL_CHECK(count >= 1 && count == std::floor(count) && count == words, "state: expected ", (in.size() - pos - 3) / 2,
             " engine words, got a count of ", count);
  const bool has_spare = flag == 1.0;
  std::ostringstream os;
  for (std::size_t k = 0; k < static_cast<std::size_t>(count); ++k) {
    const double hi = in[pos + 3 + 2 * k], lo = in[pos + 4 + 2 * k];
    PCRL_CHECK(
        hi >= 0 && lo >= 0 && hi < 4294967296.0 && lo < 4294967296.0 && hi == std::floor(hi) && lo == std::floor(lo),
        "state: expected 32-bit engine halves, got ", hi, " and ", lo);
    os << ((static_cast<std::uint64_t>(hi) << 32) | static_cast<std::uint64_t>(lo)) << ' ';
  }
  std::istringstream is(os.str());
  std::mt19937_64 engine;
  is >> engine;
  PCRL_CHECK(!is.fail(), "state: the reset stream's engine words do not form a valid engine state");
  engine_ = engine;
  has_spare_ = has_spare;
  spare_ = spare;
  return in.size();
}

double action_sum_of_squares(const double* a, int n, ActionPrecision precision) {
  // Squares in the action's own precision, then numpy's pairwise sum in the same precision.
  constexpr int kMaxAction = 64;
  if (precision == ActionPrecision::Float32) {
    float squares[kMaxAction];
    for (int i = 0; i < n; ++i) {
      const float x = static_cast<float>(a[i]);
      squares[i] = x * x;
    }
    return static_cast<double>(float(0) + numpy_sum(squares, n));
  }
  double squares[kMaxAction];
  for (int i = 0; i < n; ++i) squares[i] = a[i] * a[i];
  return 0.0 + numpy_sum(squares, n);
}

}  // namespace detail

std::shared_ptr<const mjModel> load_model(const std::string& path) {
  detail::install_mujoco_handlers();
  // A clear error for a missing or unreadable file, before MuJoCo sees it.
  std::FILE* probe = std::fopen(path.c_str(), "rb");
  PCRL_CHECK(probe != nullptr, "model_path: expected a readable MJCF file, got '", path, "'");
  std::fclose(probe);
  // Compile; MuJoCo writes parse and compile errors into the buffer.
  char error[1024] = "";
  mjModel* raw = nullptr;
  {
    std::lock_guard<std::mutex> lock(detail::g_load_mutex);
    raw = mj_loadXML(path.c_str(), nullptr, error, sizeof(error));
  }
  if (raw == nullptr) {
    throw MujocoError("MuJoCo could not load '" + path +
                      "': " + (error[0] != '\0' ? std::string(error) : std::string("unknown error")));
  }
  return std::shared_ptr<const mjModel>(raw, detail::ModelDeleter{});
}

void set_model_dir(const std::string& dir) {
  std::lock_guard<std::mutex> lock(detail::g_model_dir_mutex);
  detail::g_model_dir = dir;
}

std::string model_file(const std::string& name) {
  // The directory set at run time wins, then the environment, then the source tree.
  std::string dir;
  {
    std::lock_guard<std::mutex> lock(detail::g_model_dir_mutex);
    dir = detail::g_model_dir;
  }
  if (dir.empty()) {
    const char* from_env = std::getenv("PCRL_MODEL_DIR");
    dir = (from_env != nullptr && from_env[0] != '\0') ? from_env : PCRL_SOURCE_MODEL_DIR;
  }
  return dir + "/" + name;
}

std::string last_mujoco_error() { return detail::tl_last_error; }

std::string last_mujoco_warning() { return detail::tl_last_warning; }

MujocoOptions parse_mujoco_options(const std::string& id, const EnvOptions& options, int default_max_steps) {
  MujocoOptions parsed;
  parsed.max_episode_steps = default_max_steps;
  // Numbers: only max_episode_steps, a non-negative integer.
  for (const auto& [name, value] : options.numbers) {
    PCRL_CHECK(name == "max_episode_steps", id, ": unknown option '", name,
               "' (expected max_episode_steps or model_path)");
    PCRL_CHECK(std::isfinite(value) && value >= 0 && value == std::floor(value) && value < 2e9,
               "max_episode_steps: expected a non-negative integer, got ", value);
    parsed.max_episode_steps = static_cast<int>(value);
  }
  // Strings: only model_path.
  for (const auto& [name, value] : options.strings) {
    PCRL_CHECK(name == "model_path", id, ": unknown option '", name, "' (expected max_episode_steps or model_path)");
    parsed.model_path = value;
  }
  return parsed;
}

MujocoEnv::MujocoEnv(EnvSpec spec, std::shared_ptr<const mjModel> model, int frame_skip)
    : spec_(std::move(spec)), model_(std::move(model)), frame_skip_(frame_skip) {
  detail::install_mujoco_handlers();
  PCRL_CHECK(model_ != nullptr, "model: expected a compiled mjModel, got null");
  PCRL_CHECK(frame_skip_ >= 1, "frame_skip: expected >= 1, got ", frame_skip_);
  // mj_makeData may raise an allocation error: trap it.
  struct Ctx {
    const mjModel* m;
    mjData* d;
  } ctx{model_.get(), nullptr};
  std::string message;
  const bool ok = detail::call_trapped(
      [](void* p) {
        auto* c = static_cast<Ctx*>(p);
        c->d = mj_makeData(c->m);
      },
      &ctx, &message);
  if (!ok || ctx.d == nullptr) {
    if (ctx.d != nullptr) mj_deleteData(ctx.d);
    throw MujocoError("MuJoCo could not allocate mjData: " + message);
  }
  data_.reset(ctx.d);
  PCRL_CHECK(spec_.action_dim >= 1 && spec_.action_dim <= 64, "spec: expected an action_dim in [1, 64], got ",
             spec_.action_dim);
  wide_action_.assign(static_cast<std::size_t>(spec_.action_dim), 0.0);
}

MujocoEnv::MujocoEnv(const MujocoEnv& other) : MujocoEnv(other.spec_, other.model_, other.frame_skip_) {}

void MujocoEnv::forward() {
  struct Ctx {
    const mjModel* m;
    mjData* d;
  } ctx{model_.get(), data_.get()};
  std::string message;
  if (!detail::call_trapped(
          [](void* p) {
            auto* c = static_cast<Ctx*>(p);
            mj_forward(c->m, c->d);
          },
          &ctx, &message)) {
    running_ = false;
    throw MujocoError("MuJoCo error in mj_forward: " + message);
  }
}

void MujocoEnv::reset(double* obs) {
  // Back to the model defaults, then this env's noise around them.
  detail::reset_state(model_.get(), data_.get());
  sample_initial_state(data_->qpos, data_->qvel);
  forward();
  elapsed_ = 0;
  running_ = true;
  write_observation(obs);
}

void MujocoEnv::set_state(const double* qpos, const double* qvel) {
  // Validate everything before touching the simulation.
  for (int i = 0; i < model_->nq; ++i) {
    PCRL_CHECK(std::isfinite(qpos[i]), "qpos: expected finite entries, got ", qpos[i], " at ", i);
  }
  for (int i = 0; i < model_->nv; ++i) {
    PCRL_CHECK(std::isfinite(qvel[i]), "qvel: expected finite entries, got ", qvel[i], " at ", i);
  }
  // Gymnasium's set_state: qpos and qvel, then mj_forward; the rest of mjData is kept.
  std::memcpy(data_->qpos, qpos, sizeof(double) * model_->nq);
  std::memcpy(data_->qvel, qvel, sizeof(double) * model_->nv);
  forward();
  if (!running_) elapsed_ = 0;
  running_ = true;
}

void MujocoEnv::set_state(Eigen::Ref<const Eigen::VectorXd> qpos, Eigen::Ref<const Eigen::VectorXd> qvel) {
  PCRL_CHECK(qpos.size() == model_->nq, "qpos: expected ", model_->nq, " entries, got ", qpos.size());
  PCRL_CHECK(qvel.size() == model_->nv, "qvel: expected ", model_->nv, " entries, got ", qvel.size());
  // Contiguous copies: a Ref may carry an inner stride.
  const Eigen::VectorXd p = qpos, v = qvel;
  set_state(p.data(), v.data());
}

Eigen::VectorXd MujocoEnv::state_vector() const {
  Eigen::VectorXd out(model_->nq + model_->nv);
  state_vector(out.data());
  return out;
}

Eigen::VectorXd MujocoEnv::observe() const {
  Eigen::VectorXd out(spec_.obs_dim);
  write_observation(out.data());
  return out;
}

void MujocoEnv::state_vector(double* out) const {
  std::memcpy(out, data_->qpos, sizeof(double) * model_->nq);
  std::memcpy(out + model_->nq, data_->qvel, sizeof(double) * model_->nv);
}

std::array<int, mjNWARNING> MujocoEnv::warning_counts() const {
  std::array<int, mjNWARNING> counts{};
  for (int i = 0; i < mjNWARNING; ++i) counts[i] = data_->warning[i].number;
  return counts;
}

namespace {

// Layout tag of MujocoEnv snapshots.
constexpr double kSnapshotVersion = 1.0;

// Appends n doubles.
void append(std::vector<double>& out, const double* data, int n) { out.insert(out.end(), data, data + n); }

}  // namespace

std::vector<double> MujocoEnv::snapshot() const {
  const mjModel& m = *model_;
  const mjData& d = *data_;
  // Header: version, sizes, episode position, time.
  std::vector<double> out = {kSnapshotVersion, double(m.nq),     double(m.nv),         double(m.na), double(m.nu),
                             double(m.nbody),  double(elapsed_), running_ ? 1.0 : 0.0, d.time};
  // The physics state, the warm start and the body positions the next reward reads.
  append(out, d.qpos, m.nq);
  append(out, d.qvel, m.nv);
  append(out, d.act, m.na);
  append(out, d.ctrl, m.nu);
  append(out, d.qacc_warmstart, m.nv);
  append(out, d.xpos, 3 * m.nbody);
  rng_.save(out);
  return out;
}

void MujocoEnv::restore(const std::vector<double>& state) {
  const mjModel& m = *model_;
  // Check the header against this env's model.
  const std::size_t header = 9;
  PCRL_CHECK(state.size() > header && state[0] == kSnapshotVersion, "state: expected a MujocoEnv snapshot (version ",
             kSnapshotVersion, "), got ", state.size(), " numbers");
  PCRL_CHECK(state[1] == m.nq && state[2] == m.nv && state[3] == m.na && state[4] == m.nu && state[5] == m.nbody,
             "state: expected a snapshot of a model with nq=", m.nq, ", nv=", m.nv, ", nu=", m.nu,
             ", got nq=", state[1], ", nv=", state[2], ", nu=", state[4]);
  const std::size_t body = header + m.nq + 2 * m.nv + m.na + m.nu + 3 * m.nbody;
  PCRL_CHECK(state.size() > body, "state: expected more than ", body, " numbers, got ", state.size());
  // The episode position: a step count the int counter holds, a 0/1 flag, a finite time.
  const double elapsed = state[6], running = state[7];
  PCRL_CHECK(std::isfinite(elapsed) && elapsed >= 0 && elapsed == std::floor(elapsed) && elapsed < 2147483647.0,
             "state: expected the elapsed step count (a non-negative integer below 2^31), got ", elapsed);
  PCRL_CHECK(running == 0.0 || running == 1.0, "state: expected the running flag 0 or 1, got ", running);
  PCRL_CHECK(std::isfinite(state[8]), "state: expected a finite simulation time, got ", state[8]);
  for (std::size_t i = header; i < body; ++i) {
    PCRL_CHECK(std::isfinite(state[i]), "state: expected finite physics entries, got ", state[i], " at entry ", i);
  }
  // Validate the stream before touching anything.
  detail::ResetRng rng = rng_;
  rng.load(state, body);
  // The physics state, then mj_forward, then the saved warm start and body positions.
  mjData* d = data_.get();
  detail::reset_state(model_.get(), d);
  const double* p = state.data() + header;
  d->time = state[8];
  std::memcpy(d->qpos, p, sizeof(double) * m.nq);
  p += m.nq;
  std::memcpy(d->qvel, p, sizeof(double) * m.nv);
  p += m.nv;
  std::memcpy(d->act, p, sizeof(double) * m.na);
  p += m.na;
  std::memcpy(d->ctrl, p, sizeof(double) * m.nu);
  p += m.nu;
  const double* warmstart = p;
  p += m.nv;
  const double* xpos = p;
  std::memcpy(d->qacc_warmstart, warmstart, sizeof(double) * m.nv);
  forward();
  std::memcpy(d->qacc_warmstart, warmstart, sizeof(double) * m.nv);
  std::memcpy(d->xpos, xpos, sizeof(double) * 3 * m.nbody);
  // The episode position and the reset stream.
  elapsed_ = static_cast<int>(elapsed);
  running_ = running == 1.0;
  rng_ = rng;
}

void MujocoEnv::simulate(const double* ctrl) {
  // Controls as given (MuJoCo clamps them to ctrlrange), then the physics steps.
  std::memcpy(data_->ctrl, ctrl, sizeof(double) * model_->nu);
  struct Ctx {
    const mjModel* m;
    mjData* d;
    int n;
  } ctx{model_.get(), data_.get(), frame_skip_};
  std::string message;
  if (!detail::call_trapped(
          [](void* p) {
            auto* c = static_cast<Ctx*>(p);
            for (int k = 0; k < c->n; ++k) mj_step(c->m, c->d);
            mj_rnePostConstraint(c->m, c->d);
          },
          &ctx, &message)) {
    running_ = false;
    throw MujocoError("MuJoCo error while stepping " + spec_.id + ": " + message +
                      " (call reset() before stepping again)");
  }
}

StepResult MujocoEnv::step(const double* action, double* obs, float* reward) {
  return step_checked(action, detail::ActionPrecision::Float64, obs, reward);
}

StepResult MujocoEnv::step(const float* action, double* obs, float* reward) {
  // Widen exactly into the env's own buffer; the reward terms still round in float32.
  const int n = spec_.action_dim;
  for (int i = 0; i < n; ++i) wide_action_[static_cast<std::size_t>(i)] = static_cast<double>(action[i]);
  return step_checked(wide_action_.data(), detail::ActionPrecision::Float32, obs, reward);
}

StepResult MujocoEnv::step_checked(const double* action, detail::ActionPrecision precision, double* obs,
                                   float* reward) {
  // The episode must be running, and the action valid for the spec.
  if (!running_) {
    throw std::logic_error(
        spec_.id + ": step() called " +
        (elapsed_ == 0 ? std::string("before reset()") : std::string("after the episode ended; call reset()")));
  }
  check_action(spec_, action, "action");
  // Env-specific action, physics and reward.
  StepResult result;
  result.terminated = act(action, precision, reward);
  write_observation(obs);
  // Time limit, as Gymnasium's TimeLimit counts it.
  ++elapsed_;
  result.truncated = spec_.max_episode_steps > 0 && elapsed_ >= spec_.max_episode_steps;
  if (result.terminated || result.truncated) running_ = false;
  return result;
}

void MujocoEnv::check_model_dims(const std::string& id, const mjModel& m, int nq, int nv, int nu) {
  PCRL_CHECK(m.nq == nq && m.nv == nv && m.nu == nu, "model_path: ", id, " expects a model with nq=", nq, ", nv=", nv,
             ", nu=", nu, ", got nq=", m.nq, ", nv=", m.nv, ", nu=", m.nu);
}

int MujocoEnv::require_body(const std::string& id, const mjModel& m, const char* name) {
  const int body = mj_name2id(&m, mjOBJ_BODY, name);
  PCRL_CHECK(body >= 0, "model_path: ", id, " expects a body named '", name, "', got none");
  return body;
}

}  // namespace pcrl::env
