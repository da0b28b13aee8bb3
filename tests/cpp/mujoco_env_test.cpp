// Tests of pcrl's MuJoCo envs: compiled-model equality with the reference models, the
// error trap and handlers, spec facts, determinism, clones, invalid input and time limits.
#include <mujoco/mjxmacro.h>
#include <mujoco/mujoco.h>

#include <catch2/catch.hpp>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <random>
#include <sstream>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "pcrl/env/mo_ant.hpp"
#include "pcrl/env/mo_hopper.hpp"
#include "pcrl/env/mo_reacher.hpp"
#include "pcrl/env/mujoco_env.hpp"

namespace fs = std::filesystem;
using namespace pcrl::env;

namespace {

// The reference venv's site-packages: $PCRL_REF_SITE_PACKAGES, else <repo>/.venv-ref/lib/python3.*/site-packages.
std::string reference_site_packages() {
  const char* from_env = std::getenv("PCRL_REF_SITE_PACKAGES");
  if (from_env != nullptr && from_env[0] != '\0') return from_env;
  const fs::path lib = fs::path(PCRL_SOURCE_MODEL_DIR) / ".." / ".." / ".." / ".venv-ref" / "lib";
  std::error_code ec;
  if (fs::is_directory(lib, ec)) {
    for (const auto& entry : fs::directory_iterator(lib)) {
      const fs::path site = entry.path() / "site-packages";
      if (fs::is_directory(site / "gymnasium", ec)) return site.string();
    }
  }
  FAIL(
      "the MuJoCo reference venv is missing: create it with\n"
      "  python3.11 -m venv .venv-ref && .venv-ref/bin/pip install mo-gymnasium==1.3.2 "
      "mujoco==2.3.3 'numpy<2' imageio packaging\n"
      "in the repository root (or set PCRL_REF_SITE_PACKAGES to its site-packages)");
  return {};
}

// Loads one of pcrl's own model files.
std::shared_ptr<const mjModel> pcrl_model(const char* name) {
  return load_model(std::string(PCRL_SOURCE_MODEL_DIR) + "/" + name);
}

// Array fields that only name, draw or annotate things: they do not enter the physics.
bool is_cosmetic(const std::string& field) {
  static const char* const prefixes[] = {"name_", "names", "cam_",     "light_", "tex",   "mat_",
                                         "skin_", "key_",  "numeric_", "text_",  "tuple_"};
  for (const char* p : prefixes) {
    if (field.rfind(p, 0) == 0) return true;
  }
  static const char* const exact[] = {"geom_rgba",    "geom_matid",   "geom_group", "site_rgba",
                                      "site_matid",   "site_group",   "jnt_group",  "actuator_group",
                                      "tendon_group", "tendon_matid", "tendon_rgba"};
  for (const char* e : exact) {
    if (field == e) return true;
  }
  return false;
}

// Compares two arrays entry by entry; records the first difference of each field.
template <typename T>
void compare_field(const char* field, const T* a, const T* b, long long n_a, long long n_b,
                   std::vector<std::string>& diffs) {
  if (is_cosmetic(field)) return;
  if (n_a != n_b) {
    diffs.push_back(std::string(field) + ": sizes " + std::to_string(n_a) + " vs " + std::to_string(n_b));
    return;
  }
  for (long long i = 0; i < n_a; ++i) {
    if (!(a[i] == b[i])) {
      std::ostringstream os;
      os.precision(17);
      os << field << "[" << i << "]: pcrl " << +a[i] << " vs reference " << +b[i];
      diffs.push_back(os.str());
      return;
    }
  }
}

// Every physics-relevant difference between two compiled models.
std::vector<std::string> model_differences(const mjModel* a, const mjModel* b) {
  std::vector<std::string> diffs;
  // Sizes, except those of names, textures, materials, lights, cameras, keys, custom data.
#define X(name)                                                                                             \
  if (!is_cosmetic(#name) && std::string(#name) != "nnames" && std::string(#name) != "nbuffer" &&           \
      std::string(#name) != "ntex" && std::string(#name) != "ntexdata" && std::string(#name) != "nmat" &&   \
      std::string(#name) != "nlight" && std::string(#name) != "ncam" && std::string(#name) != "nnumeric" && \
      std::string(#name) != "nnumericdata" && a->name != b->name)                                           \
    diffs.push_back(std::string(#name) + ": " + std::to_string(a->name) + " vs " + std::to_string(b->name));
  MJMODEL_INTS
#undef X
  // Solver options, scalar and vector.
#define X(type, name) compare_field("opt." #name, &a->opt.name, &b->opt.name, 1, 1, diffs);
  MJOPTION_SCALARS
#undef X
#define X(name, n) compare_field("opt." #name, a->opt.name, b->opt.name, n, n, diffs);
  MJOPTION_VECTORS
#undef X
  // Model statistics (meaninertia scales the solver).
  compare_field("stat.meaninertia", &a->stat.meaninertia, &b->stat.meaninertia, 1, 1, diffs);
  compare_field("stat.meanmass", &a->stat.meanmass, &b->stat.meanmass, 1, 1, diffs);
  compare_field("stat.meansize", &a->stat.meansize, &b->stat.meansize, 1, 1, diffs);
  compare_field("stat.extent", &a->stat.extent, &b->stat.extent, 1, 1, diffs);
  compare_field("stat.center", a->stat.center, b->stat.center, 3, 3, diffs);
  // Every array of the model whose size agrees.
  if (diffs.empty()) {
    const mjModel* m = a;
    MJMODEL_POINTERS_PREAMBLE(m)
#define X(type, name, nr, nc) \
  compare_field(#name, a->name, b->name, (long long)a->nr*(nc), (long long)b->nr*(nc), diffs);
    MJMODEL_POINTERS
#undef X
  }
  return diffs;
}

// Writes text to a fresh file in the temp directory and returns its path.
std::string write_temp(const std::string& name, const std::string& text) {
  const fs::path p = fs::temp_directory_path() / ("pcrl_mujoco_test_" + name);
  std::ofstream(p) << text;
  return p.string();
}

// Runs an env from reset with a seeded stream of actions; returns every number it emitted.
std::vector<double> rollout(Env& env, std::uint64_t seed, int steps, std::uint64_t action_seed) {
  const EnvSpec& s = env.spec();
  std::vector<double> out, obs(s.obs_dim), action(s.action_dim);
  std::vector<float> reward(s.reward_dim);
  std::mt19937_64 gen(action_seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  env.seed(seed);
  env.reset(obs.data());
  out.insert(out.end(), obs.begin(), obs.end());
  for (int t = 0; t < steps; ++t) {
    if (s.action_kind == ActionKind::Discrete) {
      action[0] = static_cast<double>(gen() % s.num_actions);
    } else {
      for (double& a : action) a = u(gen);
    }
    const StepResult r = env.step(action.data(), obs.data(), reward.data());
    out.insert(out.end(), obs.begin(), obs.end());
    out.insert(out.end(), reward.begin(), reward.end());
    out.push_back(r.terminated);
    out.push_back(r.truncated);
    if (r.terminated || r.truncated) env.reset(obs.data());
  }
  return out;
}

// Continues an env's episode (and the following ones) through fixed actions; returns every
// number it emitted, the reset observations included.
std::vector<double> rollout_from_here(Env& env, int steps) {
  const EnvSpec& s = env.spec();
  std::vector<double> out, obs(s.obs_dim), action(s.action_dim);
  std::vector<float> reward(s.reward_dim);
  for (int t = 0; t < steps; ++t) {
    for (int j = 0; j < s.action_dim; ++j) {
      action[j] = s.action_kind == ActionKind::Discrete ? (t * 7) % 9 : std::cos(0.3 * t + j);
    }
    const StepResult r = env.step(action.data(), obs.data(), reward.data());
    out.insert(out.end(), obs.begin(), obs.end());
    out.insert(out.end(), reward.begin(), reward.end());
    if (r.terminated || r.truncated || t % 25 == 24) {
      env.reset(obs.data());
      out.insert(out.end(), obs.begin(), obs.end());
    }
  }
  return out;
}

}  // namespace

TEST_CASE("pcrl's compiled models equal the reference models", "[mujoco][model]") {
  const std::string site = reference_site_packages();
  const std::pair<const char*, std::string> pairs[] = {
      {"mo_reacher.xml", site + "/mo_gymnasium/envs/mujoco/assets/mo_reacher.xml"},
      {"mo_hopper.xml", site + "/gymnasium/envs/mujoco/assets/hopper.xml"},
      {"mo_ant.xml", site + "/gymnasium/envs/mujoco/assets/ant.xml"},
  };
  for (const auto& [ours, reference] : pairs) {
    INFO("model " << ours << " vs " << reference);
    const auto a = pcrl_model(ours);
    const auto b = load_model(reference);
    const std::vector<std::string> diffs = model_differences(a.get(), b.get());
    std::string all;
    for (const auto& d : diffs) all += d + "\n";
    INFO(all);
    CHECK(diffs.empty());
    // A sanity check that the comparison looks at real data: a perturbed copy differs.
    mjModel* c = mj_copyModel(nullptr, b.get());
    c->body_mass[1] *= 1.0 + 1e-15;
    CHECK_FALSE(model_differences(a.get(), c).empty());
    mj_deleteModel(c);
  }
}

TEST_CASE("compiled geometry matches the facts table", "[mujoco][model]") {
  const auto hopper = pcrl_model("mo_hopper.xml");
  double total = 0.0;
  for (int i = 0; i < hopper->nbody; ++i) total += hopper->body_mass[i];
  CHECK(total == Approx(15.820013405927003).epsilon(1e-12));
  CHECK(hopper->opt.timestep == 0.002);
  CHECK(hopper->opt.integrator == mjINT_RK4);
  CHECK(hopper->actuator_gear[0] == 200.0);
  const auto ant = pcrl_model("mo_ant.xml");
  CHECK(ant->body_mass[1] == Approx(0.327249).epsilon(1e-6));
  CHECK(ant->actuator_gear[6 * 7] == 150.0);
  CHECK(ant->jnt_range[2 * 2 + 1] == Approx(70.0 * M_PI / 180.0).epsilon(1e-15));
  const auto reacher = pcrl_model("mo_reacher.xml");
  CHECK(reacher->nq == 10);
  CHECK(reacher->body_mass[3] == Approx(0.004189).epsilon(1e-4));
}

TEST_CASE("model loading errors are exceptions with MuJoCo's message", "[mujoco][errors]") {
  // A path that does not exist.
  CHECK_THROWS_AS(load_model("/nonexistent/pcrl/model.xml"), std::invalid_argument);
  CHECK_THROWS_WITH(load_model("/nonexistent/pcrl/model.xml"), Catch::Contains("model_path"));
  // Broken XML, and a well-formed file MuJoCo rejects.
  const std::string broken = write_temp("broken.xml", "<mujoco><worldbody><body></worldbody>");
  CHECK_THROWS_AS(load_model(broken), MujocoError);
  CHECK_THROWS_WITH(load_model(broken), Catch::Contains("XML") || Catch::Contains("Error"));
  const std::string bad_attr = write_temp("bad_attr.xml",
                                          "<mujoco><worldbody><geom type=\"sphere\" size=\"-1\" "
                                          "bogus=\"1\"/></worldbody></mujoco>");
  CHECK_THROWS_AS(load_model(bad_attr), MujocoError);
  CHECK_THROWS_WITH(load_model(bad_attr), Catch::Contains("bogus"));
  // A valid model of the wrong robot, passed to an env.
  EnvOptions o;
  o.strings["model_path"] = std::string(PCRL_SOURCE_MODEL_DIR) + "/mo_hopper.xml";
  CHECK_THROWS_WITH(MoAnt(true, o), Catch::Contains("nq=15"));
  CHECK_THROWS_WITH(MoReacher(o), Catch::Contains("mo-reacher-v5"));
}

TEST_CASE("options are checked", "[mujoco][errors]") {
  EnvOptions unknown;
  unknown.numbers["frame_skip"] = 3;
  CHECK_THROWS_WITH(MoHopper(true, unknown), Catch::Contains("frame_skip"));
  EnvOptions negative;
  negative.numbers["max_episode_steps"] = -1;
  CHECK_THROWS_AS(MoReacher(negative), std::invalid_argument);
  EnvOptions fractional;
  fractional.numbers["max_episode_steps"] = 2.5;
  CHECK_THROWS_AS(MoReacher(fractional), std::invalid_argument);
}

TEST_CASE("MuJoCo errors inside a trap come back as a message, outside as a record", "[mujoco][errors]") {
  detail::install_mujoco_handlers();
  std::string message;
  const bool ok = detail::call_trapped([](void*) { mju_error("pcrl test error 42"); }, nullptr, &message);
  CHECK_FALSE(ok);
  CHECK(message.find("pcrl test error 42") != std::string::npos);
  // A trap that sees no error returns true and leaves the message alone.
  std::string untouched = "unchanged";
  CHECK(detail::call_trapped([](void*) {}, nullptr, &untouched));
  CHECK(untouched == "unchanged");
  // Outside a trap the handler records the error and returns instead of exiting.
  mju_error("pcrl untrapped error");
  CHECK(last_mujoco_error().find("pcrl untrapped error") != std::string::npos);
  // Warnings are recorded, never thrown.
  mju_warning("pcrl test warning");
  CHECK(last_mujoco_warning().find("pcrl test warning") != std::string::npos);
}

TEST_CASE("an unstable simulation is reported through the warning counters", "[mujoco][errors]") {
  MoHopper env(true);
  std::vector<double> obs(11), qpos(6, 0.0), qvel(6, 0.0), action(3, 0.0);
  std::vector<float> reward(3);
  env.reset(obs.data());
  qpos[1] = 1.25;
  qvel[3] = 1e11;  // beyond MuJoCo's mjMAXVAL: MuJoCo resets the state and warns
  env.set_state(qpos.data(), qvel.data());
  env.step(action.data(), obs.data(), reward.data());
  const auto counts = env.warning_counts();
  CHECK(counts[mjWARN_BADQVEL] + counts[mjWARN_BADQACC] + counts[mjWARN_BADQPOS] > 0);
  CHECK_FALSE(last_mujoco_warning().empty());
}

TEST_CASE("specs state the reference spaces and limits", "[mujoco][spec]") {
  MoReacher reacher;
  CHECK(reacher.spec().id == "mo-reacher-v5");
  CHECK(reacher.spec().obs_dim == 6);
  CHECK(reacher.spec().num_actions == 9);
  CHECK(reacher.spec().reward_dim == 4);
  CHECK(reacher.spec().max_episode_steps == 50);
  CHECK(reacher.dt() == 0.02);
  MoHopper hopper(true), hopper2(false);
  CHECK(hopper.spec().obs_dim == 11);
  CHECK(hopper.spec().action_dim == 3);
  CHECK(hopper.spec().reward_dim == 3);
  CHECK(hopper2.spec().reward_dim == 2);
  CHECK(hopper2.spec().id == "mo-hopper-2obj-v5");
  CHECK(hopper.spec().max_episode_steps == 1000);
  CHECK(hopper.frame_skip() == 4);
  MoAnt ant(true), ant2(false);
  CHECK(ant.spec().obs_dim == 105);
  CHECK(ant.spec().action_dim == 8);
  CHECK(ant.spec().reward_dim == 3);
  CHECK(ant2.spec().reward_dim == 2);
  CHECK(ant.frame_skip() == 5);
}

TEST_CASE("the reacher starts where the reference does and rewards the pre-step state", "[mujoco][reacher]") {
  MoReacher env;
  std::vector<double> obs(6);
  std::vector<float> r0(4), r1(4);
  env.seed(3);
  env.reset(obs.data());
  // Arm at (0, 3.1415 / 2): cos/sin in the observation, velocities within 0.1 * 0.005.
  CHECK(obs[0] == 1.0);
  CHECK(obs[1] == std::cos(3.1415 / 2));
  CHECK(obs[2] == 0.0);
  CHECK(std::abs(obs[4]) <= 0.0005);
  CHECK(std::abs(obs[5]) <= 0.0005);
  // Fingertip at (0.1, 0.11) up to the elbow's cos: the first rewards follow by hand.
  const double tip_x = 0.1 + 0.11 * std::cos(3.1415 / 2), tip_y = 0.11 * std::sin(3.1415 / 2);
  const double targets[4][2] = {{0.14, 0}, {-0.14, 0}, {0, 0.14}, {0, -0.14}};
  const double action = 8;
  env.step(&action, obs.data(), r0.data());
  for (int i = 0; i < 4; ++i) {
    const double dist = std::hypot(tip_x - targets[i][0], tip_y - targets[i][1]);
    CHECK(r0[i] == Approx(1.0 - 4.0 * dist).margin(1e-6));
  }
  CHECK(r0[0] == Approx(0.532).margin(1e-3));
  CHECK(r0[3] == Approx(-0.077).margin(1e-3));
  // The second reward is from the state after the first step: the arm has moved.
  env.step(&action, obs.data(), r1.data());
  CHECK(r1[0] != r0[0]);
}

TEST_CASE("the time limit truncates and is configurable", "[mujoco][spec]") {
  EnvOptions o;
  o.numbers["max_episode_steps"] = 7;
  MoReacher env(o);
  std::vector<double> obs(6);
  std::vector<float> reward(4);
  const double action = 4;
  env.reset(obs.data());
  for (int t = 1; t <= 7; ++t) {
    const StepResult r = env.step(&action, obs.data(), reward.data());
    CHECK_FALSE(r.terminated);
    CHECK(r.truncated == (t == 7));
  }
  // Stepping a finished episode is an error until the next reset.
  CHECK_THROWS_AS(env.step(&action, obs.data(), reward.data()), std::logic_error);
  env.reset(obs.data());
  CHECK_NOTHROW(env.step(&action, obs.data(), reward.data()));
}

TEST_CASE("invalid actions and calls are rejected", "[mujoco][errors]") {
  MoReacher reacher;
  std::vector<double> obs(105);
  std::vector<float> reward(4);
  const double a = 1;
  CHECK_THROWS_AS(reacher.step(&a, obs.data(), reward.data()), std::logic_error);  // before reset
  reacher.reset(obs.data());
  for (double bad : {9.0, -1.0, 2.5, std::nan("")}) {
    INFO("action " << bad);
    CHECK_THROWS_AS(reacher.step(&bad, obs.data(), reward.data()), std::invalid_argument);
  }
  MoHopper hopper(true);
  hopper.reset(obs.data());
  const double nan_action[3] = {0.0, std::nan(""), 0.0};
  CHECK_THROWS_AS(hopper.step(nan_action, obs.data(), reward.data()), std::invalid_argument);
  const double inf_action[3] = {0.0, 0.0, INFINITY};
  CHECK_THROWS_AS(hopper.step(inf_action, obs.data(), reward.data()), std::invalid_argument);
  // Non-finite states are rejected before they reach MuJoCo.
  std::vector<double> qpos(6, 0.0), qvel(6, 0.0);
  qpos[2] = std::nan("");
  CHECK_THROWS_AS(hopper.set_state(qpos.data(), qvel.data()), std::invalid_argument);
}

TEST_CASE("equal seeds give bitwise equal rollouts; clones share the model", "[mujoco][determinism]") {
  for (const char* id : {"mo-reacher-v5", "mo-hopper-v5", "mo-hopper-2obj-v5", "mo-ant-v5", "mo-ant-2obj-v5"}) {
    INFO("env " << id);
    std::unique_ptr<Env> a, b;
    if (std::string(id) == "mo-reacher-v5") a.reset(new MoReacher());
    if (std::string(id) == "mo-hopper-v5") a.reset(new MoHopper(true));
    if (std::string(id) == "mo-hopper-2obj-v5") a.reset(new MoHopper(false));
    if (std::string(id) == "mo-ant-v5") a.reset(new MoAnt(true));
    if (std::string(id) == "mo-ant-2obj-v5") a.reset(new MoAnt(false));
    b = a->clone();
    CHECK(dynamic_cast<MujocoEnv&>(*a).shared_model().get() == dynamic_cast<MujocoEnv&>(*b).shared_model().get());
    CHECK(&dynamic_cast<MujocoEnv&>(*a).data() != &dynamic_cast<MujocoEnv&>(*b).data());
    for (std::uint64_t seed : {0u, 1u, 12345u}) {
      INFO("seed " << seed);
      const std::vector<double> ra = rollout(*a, seed, 120, seed + 7);
      const std::vector<double> rb = rollout(*b, seed, 120, seed + 7);
      REQUIRE(ra.size() == rb.size());
      CHECK(std::memcmp(ra.data(), rb.data(), sizeof(double) * ra.size()) == 0);
    }
    // Different seeds give different initial states.
    std::vector<double> o1(a->spec().obs_dim), o2(a->spec().obs_dim);
    a->seed(1);
    a->reset(o1.data());
    a->seed(2);
    a->reset(o2.data());
    CHECK(o1 != o2);
  }
}

TEST_CASE("set_state writes qpos and qvel only, as Gymnasium's does", "[mujoco][state]") {
  MoAnt env(true);
  std::vector<double> obs(105), state(29), action(8, 0.3);
  std::vector<float> reward(3);
  env.seed(1);
  env.reset(obs.data());
  for (int t = 0; t < 8; ++t) env.step(action.data(), obs.data(), reward.data());
  // Time, controls and the last step's contact forces survive a set_state of another state.
  const double time = env.data().time;
  const std::vector<double> ctrl(env.data().ctrl, env.data().ctrl + 8);
  const std::vector<double> cfrc(env.data().cfrc_ext, env.data().cfrc_ext + 6 * 14);
  env.state_vector(state.data());
  state[2] += 0.01;
  env.set_state(state.data(), state.data() + 15);
  CHECK(time > 0.0);
  CHECK(env.data().time == time);
  CHECK(std::vector<double>(env.data().ctrl, env.data().ctrl + 8) == ctrl);
  CHECK(std::vector<double>(env.data().cfrc_ext, env.data().cfrc_ext + 6 * 14) == cfrc);
  // mj_forward wrote the warm start of the new state (Gymnasium's next step starts from it).
  CHECK(std::memcmp(env.data().qacc_warmstart, env.data().qacc, sizeof(double) * 14) == 0);
}

TEST_CASE("after reset, set_state depends on the seed and (qpos, qvel) only", "[mujoco][state]") {
  std::vector<double> obs_a(105), obs_b(105), state(29), action(8, 0.3);
  std::vector<float> ra(3), rb(3);
  MoAnt a(true), b(true);
  // Different histories, then the same seeded reset and the same state: identical futures.
  a.seed(1);
  a.reset(obs_a.data());
  for (int t = 0; t < 5; ++t) a.step(action.data(), obs_a.data(), ra.data());
  a.state_vector(state.data());
  b.seed(9);
  b.reset(obs_b.data());
  a.seed(4);
  a.reset(obs_a.data());
  b.seed(4);
  b.reset(obs_b.data());
  a.set_state(state.data(), state.data() + 15);
  b.set_state(state.data(), state.data() + 15);
  for (int t = 0; t < 20; ++t) {
    a.step(action.data(), obs_a.data(), ra.data());
    b.step(action.data(), obs_b.data(), rb.data());
    REQUIRE(obs_a == obs_b);
    REQUIRE(ra == rb);
  }
}

TEST_CASE("the control cost rounds in the precision of the action", "[mujoco][action]") {
  // Hand-made sums: float32 squares summed in float32, float64 squares in float64.
  const double a[3] = {0.1, -0.7, 0.30000001};
  float f = 0.0f;
  for (double x : a) f += static_cast<float>(x) * static_cast<float>(x);
  double g = 0.0;
  for (double x : a) g += x * x;
  CHECK(detail::action_sum_of_squares(a, 3, detail::ActionPrecision::Float32) == static_cast<double>(f));
  CHECK(detail::action_sum_of_squares(a, 3, detail::ActionPrecision::Float64) == g);
  // Through the envs: the float32 overload equals the float64 one on the float32-rounded
  // action except in the energy objective, which differs for some actions.
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  int differing = 0;
  for (int trial = 0; trial < 40; ++trial) {
    MoHopper h32(true), h64(true);
    std::vector<double> o32(11), o64(11);
    std::vector<float> r32(3), r64(3);
    h32.reset(o32.data());
    h64.reset(o64.data());
    float action32[3];
    double action64[3];
    for (int i = 0; i < 3; ++i) {
      action32[i] = static_cast<float>(u(rng));
      action64[i] = action32[i];
    }
    h32.step(action32, o32.data(), r32.data());
    h64.step(action64, o64.data(), r64.data());
    REQUIRE(o32 == o64);
    REQUIRE(r32[0] == r64[0]);
    REQUIRE(r32[1] == r64[1]);
    // The float32 path is np.square of a float32 array: one float32 rounding per square.
    float s32 = 0.0f;
    for (float x : action32) s32 += x * x;
    REQUIRE(r32[2] == static_cast<float>(-(1e-3 * static_cast<double>(s32)) / 1e-3) + 1.0f);
    differing += r32[2] != r64[2];
  }
  CHECK(differing > 0);
}

TEST_CASE("hopper and ant terminate when unhealthy", "[mujoco][termination]") {
  // A hopper pushed over by strong constant torques falls within a few hundred steps.
  MoHopper hopper(true);
  std::vector<double> obs(105);
  std::vector<float> reward(3);
  hopper.reset(obs.data());
  const double push[3] = {1.0, -1.0, 1.0};
  int steps = 0;
  StepResult r;
  do {
    r = hopper.step(push, obs.data(), reward.data());
    ++steps;
  } while (!r.terminated && !r.truncated);
  CHECK(r.terminated);
  // On the terminal step the healthy bonus is 0: the height objective is 10 (z - 1.25) alone.
  CHECK(reward[1] == static_cast<float>(10 * (obs[0] - 1.25)));
  // An ant started above the healthy height range terminates at once.
  MoAnt ant(true);
  std::vector<double> qpos(15, 0.0), qvel(14, 0.0), action(8, 0.0);
  ant.reset(obs.data());
  qpos[2] = 1.5;
  qpos[3] = 1.0;
  ant.set_state(qpos.data(), qvel.data());
  CHECK(ant.step(action.data(), obs.data(), reward.data()).terminated);
}

TEST_CASE("numpy_sum follows numpy's pairwise order", "[mujoco][sum]") {
  // Sequential below 8 entries, pairwise blocks of 8 with a sequential tail above.
  const float a3[3] = {1e8f, 1.0f, -1e8f};
  CHECK(detail::numpy_sum(a3, 3) == (1e8f + 1.0f) + -1e8f);
  float a8[8] = {1e8f, 1.0f, -1e8f, 1.0f, 0.5f, 0.25f, 0.125f, 4.0f};
  const float pairwise = ((a8[0] + a8[1]) + (a8[2] + a8[3])) + ((a8[4] + a8[5]) + (a8[6] + a8[7]));
  CHECK(detail::numpy_sum(a8, 8) == pairwise);
  std::vector<double> many(84);
  for (int i = 0; i < 84; ++i) many[i] = 1.0 / (i + 1);
  double r[8];
  for (int j = 0; j < 8; ++j) r[j] = many[j];
  for (int i = 8; i < 80; i += 8) {
    for (int j = 0; j < 8; ++j) r[j] += many[i + j];
  }
  double expected = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
  for (int i = 80; i < 84; ++i) expected += many[i];
  CHECK(detail::numpy_sum(many.data(), 84) == expected);
}

TEST_CASE("a snapshot restored into a fresh clone continues bit for bit", "[mujoco][snapshot]") {
  std::vector<std::unique_ptr<Env>> envs;
  envs.emplace_back(new MoReacher());
  envs.emplace_back(new MoHopper(false));
  envs.emplace_back(new MoAnt(true));
  for (auto& env : envs) {
    INFO("env " << env->spec().id);
    REQUIRE(env->supports_snapshot());
    const EnvSpec& s = env->spec();
    std::vector<double> obs(s.obs_dim), action(s.action_dim, 0.0);
    std::vector<float> reward(s.reward_dim);
    env->seed(5);
    env->reset(obs.data());
    for (int t = 0; t < 7; ++t) {
      action[0] = s.action_kind == ActionKind::Discrete ? (t * 5) % 9 : 0.3 * std::sin(t);
      if (env->step(action.data(), obs.data(), reward.data()).terminated) env->reset(obs.data());
    }
    const std::vector<double> snap = env->snapshot();
    std::unique_ptr<Env> copy = env->clone();
    copy->restore(snap);
    // Both continue through steps and resets identically.
    const std::vector<double> a = rollout_from_here(*env, 60);
    const std::vector<double> b = rollout_from_here(*copy, 60);
    REQUIRE(a.size() == b.size());
    CHECK(std::memcmp(a.data(), b.data(), sizeof(double) * a.size()) == 0);
    // A snapshot of another model's size is rejected.
    std::vector<double> bad = snap;
    bad[1] += 1;
    CHECK_THROWS_AS(copy->restore(bad), std::invalid_argument);
    bad = snap;
    bad.pop_back();
    CHECK_THROWS_AS(copy->restore(bad), std::invalid_argument);
    // Every header, physics and reset-stream field outside its range is rejected, never converted: the
    // stream starts after 9 header numbers, qpos, qvel, act, ctrl, the warm start and 3 per body.
    const double nan = std::numeric_limits<double>::quiet_NaN(), inf = std::numeric_limits<double>::infinity();
    const auto stream = static_cast<std::size_t>(9 + snap[1] + 2 * snap[2] + snap[3] + snap[4] + 3 * snap[5]);
    const std::vector<std::pair<std::size_t, double>> edits = {
        {6, nan},           {6, -1.0},        {6, 2.5},          {6, 1e300},    {7, nan},          {7, 0.5},
        {8, inf},           {9, nan},         {stream - 1, inf}, {stream, 0.5}, {stream + 1, nan}, {stream + 2, 1e300},
        {stream + 2, -1.0}, {stream + 2, nan}};
    const std::vector<double> before = copy->snapshot();
    for (const auto& [at, value] : edits) {
      INFO("entry " << at << " = " << value);
      bad = snap;
      bad[at] = value;
      CHECK_THROWS_AS(copy->restore(bad), std::invalid_argument);
    }
    // A rejected snapshot leaves the env as it was.
    CHECK(copy->snapshot() == before);
  }
}

TEST_CASE("the Eigen overloads check sizes and agree with the pointer forms", "[mujoco][state]") {
  MoHopper env(true);
  std::vector<double> obs(11);
  env.reset(obs.data());
  Eigen::VectorXd qpos = Eigen::VectorXd::Zero(6), qvel = Eigen::VectorXd::Constant(6, 0.01);
  qpos[1] = 1.25;
  env.set_state(qpos, qvel);
  const Eigen::VectorXd s = env.state_vector();
  CHECK(s.head(6) == qpos);
  CHECK(s.tail(6) == qvel);
  std::vector<double> direct(11);
  env.observe(direct.data());
  const Eigen::VectorXd o = env.observe();
  CHECK(std::equal(direct.begin(), direct.end(), o.data()));
  CHECK(o[0] == 1.25);
  CHECK_THROWS_AS(env.set_state(Eigen::VectorXd::Zero(5), qvel), std::invalid_argument);
  CHECK_THROWS_AS(env.set_state(qpos, Eigen::VectorXd::Zero(7)), std::invalid_argument);
}

TEST_CASE("a MuJoCo error inside mj_step becomes MujocoError and the env recovers on reset", "[mujoco][errors]") {
  // Hopper variants with a shrinking MuJoCo stack: some compile but overflow once the foot
  // touches the floor (contacts need stack), which MuJoCo reports through mju_error.
  std::ifstream in(std::string(PCRL_SOURCE_MODEL_DIR) + "/mo_hopper.xml");
  const std::string xml((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const std::string option = "<option timestep=\"0.002\" integrator=\"RK4\"/>";
  REQUIRE(xml.find(option) != std::string::npos);
  int trapped = 0;
  for (int nstack = 200; nstack <= 400 && trapped == 0; nstack += 10) {
    std::string variant = xml;
    variant.replace(variant.find(option), option.size(), option + "<size nstack=\"" + std::to_string(nstack) + "\"/>");
    EnvOptions o;
    o.strings["model_path"] = write_temp("nstack.xml", variant);
    o.numbers["max_episode_steps"] = 0;
    std::unique_ptr<MoHopper> env;
    try {
      env.reset(new MoHopper(true, o));
    } catch (const MujocoError& e) {
      continue;  // too small even to compile: reported by mj_loadXML
    }
    std::vector<double> obs(11);
    std::vector<float> reward(3);
    const double push[3] = {1.0, -1.0, 1.0};
    try {
      env->reset(obs.data());
      for (int t = 0; t < 300; ++t) {
        if (env->step(push, obs.data(), reward.data()).terminated) env->reset(obs.data());
      }
    } catch (const MujocoError& e) {
      ++trapped;
      INFO("nstack " << nstack << ": " << e.what());
      CHECK(std::string(e.what()).find("Stack") != std::string::npos);
      // Stepping again needs a reset; after it the env works.
      CHECK_THROWS_AS(env->step(push, obs.data(), reward.data()), std::logic_error);
      env->reset(obs.data());
      CHECK(std::isfinite(obs[0]));
    }
  }
  CHECK(trapped == 1);
}

TEST_CASE("error traps are per thread", "[mujoco][errors]") {
  // Two threads raising errors under their own traps each get their own message back.
  detail::install_mujoco_handlers();
  std::vector<std::string> got(2);
  std::vector<int> failures(2, 0);
  auto work = [&](int k) {
    for (int i = 0; i < 2000; ++i) {
      std::string message;
      const bool ok = detail::call_trapped(
          [](void* p) { mju_error(*static_cast<int*>(p) == 0 ? "thread zero" : "thread one"); }, &k, &message);
      if (ok || message != (k == 0 ? "thread zero" : "thread one")) ++failures[k];
    }
  };
  std::thread a(work, 0), b(work, 1);
  a.join();
  b.join();
  CHECK(failures[0] == 0);
  CHECK(failures[1] == 0);
}

TEST_CASE("reset_state simulates bitwise like mj_resetData, even over a poisoned buffer", "[mujoco][reset]") {
  for (const char* name : {"mo_reacher.xml", "mo_hopper.xml", "mo_ant.xml"}) {
    INFO("model " << name);
    const auto model = pcrl_model(name);
    const mjModel* m = model.get();
    detail::DataPtr a(mj_makeData(m)), b(mj_makeData(m));
    // Fill b's whole buffer with 0xFF bytes (NaNs): anything read before written shows.
    mj_resetDataDebug(m, b.get(), 0xFF);
    std::mt19937_64 gen(42);
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    int differences = 0;
    for (int episode = 0; episode < 4; ++episode) {
      // Same start: a by mj_resetData, b by reset_state; then the same noisy state.
      mj_resetData(m, a.get());
      detail::reset_state(m, b.get());
      for (int i = 0; i < m->nv; ++i) a->qvel[i] = b->qvel[i] = 0.2 * u(gen);
      mj_forward(m, a.get());
      mj_forward(m, b.get());
      // The contact forces an observation reads right after a reset are zero in both.
      differences += std::memcmp(a->cfrc_ext, b->cfrc_ext, sizeof(double) * 6 * m->nbody) != 0;
      for (int t = 0; t < 150; ++t) {
        for (int i = 0; i < m->nu; ++i) a->ctrl[i] = b->ctrl[i] = u(gen);
        mj_step(m, a.get());
        mj_step(m, b.get());
        mj_rnePostConstraint(m, a.get());
        mj_rnePostConstraint(m, b.get());
        differences += std::memcmp(a->qpos, b->qpos, sizeof(double) * m->nq) != 0;
        differences += std::memcmp(a->qvel, b->qvel, sizeof(double) * m->nv) != 0;
        differences += std::memcmp(a->xpos, b->xpos, sizeof(double) * 3 * m->nbody) != 0;
        differences += std::memcmp(a->cfrc_ext, b->cfrc_ext, sizeof(double) * 6 * m->nbody) != 0;
        differences += std::memcmp(a->qacc_warmstart, b->qacc_warmstart, sizeof(double) * m->nv) != 0;
      }
      CHECK(std::isfinite(a->qpos[0]));
    }
    CHECK(differences == 0);
  }
}
