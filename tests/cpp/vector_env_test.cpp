// Tests of the batched VectorEnv: equality with N single envs, thread independence, seeding,
// SAME_STEP autoreset bookkeeping and bad actions.
#include "pcrl/env/vector_env.hpp"

#include <catch2/catch.hpp>

#include <atomic>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <memory>
#include <new>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "pcrl/env/fruit_tree.hpp"

using pcrl::env::BatchMatrixXd;
using pcrl::env::BatchMatrixXf;
using pcrl::env::Env;
using pcrl::env::EnvOptions;
using pcrl::env::EnvSpec;
using pcrl::env::make_env;
using pcrl::env::StepResult;
using pcrl::env::VectorEnv;

// Every C++ heap allocation of this test program is counted (replacing the global operator new),
// so a test can assert that a step allocates nothing. Every plain, array and nothrow form is
// replaced, so that each allocation and its delete meet in malloc / free (a sanitizer runtime
// interposes the forms a program leaves alone, and its new must not reach this free).
namespace {
std::atomic<long> g_allocations{0};

void* counted_malloc(std::size_t n) noexcept {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  return std::malloc(n == 0 ? 1 : n);
}
}  // namespace

void* operator new(std::size_t n) {
  if (void* p = counted_malloc(n)) return p;
  throw std::bad_alloc();
}

void* operator new[](std::size_t n) {
  if (void* p = counted_malloc(n)) return p;
  throw std::bad_alloc();
}

void* operator new(std::size_t n, const std::nothrow_t&) noexcept { return counted_malloc(n); }

void* operator new[](std::size_t n, const std::nothrow_t&) noexcept { return counted_malloc(n); }

void operator delete(void* p) noexcept { std::free(p); }

void operator delete[](void* p) noexcept { std::free(p); }

void operator delete(void* p, std::size_t) noexcept { std::free(p); }

void operator delete[](void* p, std::size_t) noexcept { std::free(p); }

void operator delete(void* p, const std::nothrow_t&) noexcept { std::free(p); }

void operator delete[](void* p, const std::nothrow_t&) noexcept { std::free(p); }

namespace {

// A seeded continuous test env: a 1-D random walk whose start and step noise come from the
// env's own RNG; it terminates beyond |x| > 3 and truncates after 7 steps.
class RandomWalkEnv final : public Env {
 public:
  RandomWalkEnv() {
    spec_.id = "test-random-walk";
    spec_.obs_dim = 2;
    spec_.obs_low = {-10.0, 0.0};
    spec_.obs_high = {10.0, 100.0};
    spec_.action_kind = pcrl::env::ActionKind::Continuous;
    spec_.action_dim = 2;
    spec_.action_low = {-1.0, -1.0};
    spec_.action_high = {1.0, 1.0};
    spec_.reward_dim = 3;
    spec_.reward_low = {-10.0, -10.0, -10.0};
    spec_.reward_high = {10.0, 10.0, 10.0};
    spec_.max_episode_steps = 7;
  }
  const EnvSpec& spec() const override { return spec_; }
  void seed(std::uint64_t seed) override { rng_.seed(seed); }
  void reset(double* obs) override {
    x_ = std::uniform_real_distribution<double>(-1.0, 1.0)(rng_);
    t_ = 0;
    obs[0] = x_;
    obs[1] = t_;
  }
  StepResult step(const double* action, double* obs, float* reward) override {
    const double noise = std::normal_distribution<double>(0.0, 0.5)(rng_);
    x_ += action[0] + 0.5 * action[1] + noise;
    t_ += 1;
    obs[0] = x_;
    obs[1] = t_;
    reward[0] = static_cast<float>(x_);
    reward[1] = static_cast<float>(-x_ * x_);
    reward[2] = static_cast<float>(noise);
    StepResult r;
    r.terminated = std::abs(x_) > 3.0;
    r.truncated = !r.terminated && t_ >= spec_.max_episode_steps;
    return r;
  }
  std::unique_ptr<Env> clone() const override { return std::make_unique<RandomWalkEnv>(); }

 private:
  EnvSpec spec_;
  std::mt19937_64 rng_{0};
  double x_ = 0.0;
  int t_ = 0;
};

// Registers the test env once per process.
void register_test_env() {
  static const bool done = [] {
    pcrl::env::register_env("test-random-walk", [](const EnvOptions&) { return std::make_unique<RandomWalkEnv>(); });
    return true;
  }();
  (void)done;
}

// Random actions valid for the spec.
BatchMatrixXd random_actions(const EnvSpec& s, int n, std::mt19937_64& rng) {
  BatchMatrixXd a(n, s.action_dim);
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < s.action_dim; ++j) {
      if (s.action_kind == pcrl::env::ActionKind::Discrete) {
        a(i, j) = static_cast<double>(std::uniform_int_distribution<int>(0, s.num_actions - 1)(rng));
      } else {
        a(i, j) = std::uniform_real_distribution<double>(-1.0, 1.0)(rng);
      }
    }
  }
  return a;
}

// Compares a VectorEnv with N single envs stepped in a loop with SAME_STEP autoreset.
void check_against_loop(const std::string& id, const EnvOptions& options, int n, std::uint64_t seed, int threads,
                        int steps, std::uint64_t action_seed) {
  INFO("id " << id << " n " << n << " seed " << seed << " threads " << threads << " action_seed " << action_seed);
  VectorEnv venv(id, n, seed, options, threads);
  const EnvSpec& s = venv.spec();
  std::vector<std::unique_ptr<Env>> singles;
  BatchMatrixXd obs(n, s.obs_dim);
  for (int i = 0; i < n; ++i) {
    singles.push_back(pcrl::env::make_env(id, options));
    singles.back()->seed(seed + static_cast<std::uint64_t>(i));
    singles.back()->reset(obs.row(i).data());
  }
  REQUIRE(std::memcmp(obs.data(), venv.obs().data(), sizeof(double) * obs.size()) == 0);
  std::mt19937_64 rng(action_seed);
  std::vector<float> reward(static_cast<std::size_t>(s.reward_dim));
  std::vector<double> ret(static_cast<std::size_t>(n * s.reward_dim), 0.0);
  std::vector<long long> len(static_cast<std::size_t>(n), 0);
  int episodes = 0;
  for (int t = 0; t < steps; ++t) {
    const BatchMatrixXd actions = random_actions(s, n, rng);
    venv.step(actions);
    for (int i = 0; i < n; ++i) {
      INFO("step " << t << " env " << i);
      double o[8];
      const StepResult r = singles[static_cast<std::size_t>(i)]->step(actions.row(i).data(), o, reward.data());
      REQUIRE(venv.terminated()(i) == r.terminated);
      REQUIRE(venv.truncated()(i) == r.truncated);
      REQUIRE(venv.done()(i) == (r.terminated || r.truncated));
      REQUIRE(std::memcmp(reward.data(), venv.rewards().row(i).data(), sizeof(float) * s.reward_dim) == 0);
      for (int j = 0; j < s.reward_dim; ++j)
        ret[static_cast<std::size_t>(i * s.reward_dim + j)] += reward[static_cast<std::size_t>(j)];
      len[static_cast<std::size_t>(i)] += 1;
      if (r.terminated || r.truncated) {
        ++episodes;
        REQUIRE(std::memcmp(o, venv.final_obs().row(i).data(), sizeof(double) * s.obs_dim) == 0);
        REQUIRE(venv.final_lengths()(i) == len[static_cast<std::size_t>(i)]);
        for (int j = 0; j < s.reward_dim; ++j) {
          REQUIRE(venv.final_returns()(i, j) == ret[static_cast<std::size_t>(i * s.reward_dim + j)]);
          ret[static_cast<std::size_t>(i * s.reward_dim + j)] = 0.0;
        }
        len[static_cast<std::size_t>(i)] = 0;
        singles[static_cast<std::size_t>(i)]->reset(o);
      }
      REQUIRE(std::memcmp(o, venv.obs().row(i).data(), sizeof(double) * s.obs_dim) == 0);
      REQUIRE(venv.episode_lengths()(i) == len[static_cast<std::size_t>(i)]);
    }
  }
  CHECK(episodes > 0);
}

}  // namespace

TEST_CASE("vector env equals N single fruit-trees stepped in a loop, any thread count", "[vector_env]") {
  for (int threads : {1, 2, 3}) {
    for (int d : {5, 6, 7}) {
      EnvOptions o;
      o.numbers["depth"] = d;
      o.numbers["reward_dim"] = 3 + d % 4;
      check_against_loop("fruit-tree-v0", o, 37, 11, threads, 40, 1000 + static_cast<std::uint64_t>(d));
    }
  }
}

TEST_CASE("vector env equals N seeded single envs (continuous actions, truncation)", "[vector_env]") {
  register_test_env();
  for (std::uint64_t seed : {0u, 5u, 123u}) {
    for (int threads : {1, 2, 4}) check_against_loop("test-random-walk", {}, 19, seed, threads, 60, seed + 7);
  }
}

TEST_CASE("vector env: same seed gives the same bits, threads do not matter", "[vector_env]") {
  register_test_env();
  for (std::uint64_t seed : {3u, 99u}) {
    INFO("seed " << seed);
    VectorEnv a("test-random-walk", 64, seed, {}, 1);
    VectorEnv b("test-random-walk", 64, seed, {}, 2);
    VectorEnv c("test-random-walk", 64, seed + 1, {}, 1);
    CHECK(a.threads() == 1);
    CHECK(b.threads() == 2);
    // Env i of a equals env i - 1 of c shifted by one seed: c's env 0 has seed + 1 = a's env 1.
    CHECK(a.obs().row(1) == c.obs().row(0));
    std::mt19937_64 rng(seed);
    for (int t = 0; t < 30; ++t) {
      const BatchMatrixXd actions = random_actions(a.spec(), 64, rng);
      a.step(actions);
      b.step(actions);
      REQUIRE(std::memcmp(a.obs().data(), b.obs().data(), sizeof(double) * a.obs().size()) == 0);
      REQUIRE(std::memcmp(a.rewards().data(), b.rewards().data(), sizeof(float) * a.rewards().size()) == 0);
      REQUIRE((a.done() == b.done()).all());
    }
    // Re-seeding and resetting replays the first observations.
    VectorEnv fresh("test-random-walk", 64, seed, {}, 1);
    a.seed(seed);
    a.reset();
    CHECK(a.obs() == fresh.obs());
    CHECK((a.done() == false).all());
    CHECK((a.episode_lengths() == 0).all());
  }
}

TEST_CASE("vector env rejects bad actions before any env moves", "[vector_env]") {
  EnvOptions o;
  o.numbers["depth"] = 5;
  VectorEnv venv("fruit-tree-v0", 8, 0, o, 1);
  BatchMatrixXd a = BatchMatrixXd::Ones(8, 1);
  venv.step(a);
  const BatchMatrixXd before = venv.obs();
  for (double bad : {2.0, -1.0, 0.25, std::nan("")}) {
    a(5, 0) = bad;
    CHECK_THROWS_AS(venv.step(a), std::invalid_argument);
    CHECK_THROWS_WITH(venv.step(a), Catch::Contains("actions[5]"));
    CHECK(venv.obs() == before);
  }
  CHECK_THROWS_WITH(venv.step(BatchMatrixXd::Zero(7, 1)), Catch::Contains("actions: expected shape (8, 1)"));
  CHECK_THROWS_AS(VectorEnv("fruit-tree-v0", 0, 0), std::invalid_argument);
  CHECK_THROWS_AS(VectorEnv("no-such-env", 4, 0), std::invalid_argument);
  CHECK_THROWS_WITH(venv.env(8), Catch::Contains("i: expected an env index in [0, 8)"));
  register_test_env();
  VectorEnv walk("test-random-walk", 4, 0, {}, 1);
  BatchMatrixXd ca = BatchMatrixXd::Zero(4, 2);
  ca(2, 1) = std::numeric_limits<double>::infinity();
  CHECK_THROWS_WITH(walk.step(ca), Catch::Contains("actions[2]: expected finite"));
}

TEST_CASE("vector env autoreset: a depth-d tree ends every d steps", "[vector_env]") {
  for (int d : {5, 6, 7}) {
    EnvOptions o;
    o.numbers["depth"] = d;
    VectorEnv venv("fruit-tree-v0", 4, 0, o);
    const BatchMatrixXd right = BatchMatrixXd::Ones(4, 1);
    for (int t = 1; t <= 3 * d; ++t) {
      venv.step(right);
      const bool end = t % d == 0;
      INFO("depth " << d << " step " << t);
      REQUIRE((venv.terminated() == end).all());
      REQUIRE((venv.truncated() == false).all());
      if (end) {
        // The reset observation is the root; the final one is the rightmost leaf.
        CHECK(venv.obs()(0, 0) == 0.0);
        CHECK(venv.final_obs()(0, 0) == d);
        CHECK(venv.final_obs()(0, 1) == (1 << d) - 1);
        CHECK(venv.final_lengths()(0) == d);
        CHECK(venv.final_returns()(0, 0) ==
              static_cast<double>(static_cast<float>(pcrl::env::FruitTreeEnv::leaves(d)((1 << d) - 1, 0))));
      } else {
        CHECK(venv.obs()(3, 0) == t % d);
      }
    }
  }
}

TEST_CASE("vector env automatic thread count follows the spec's hint", "[vector_env]") {
  // Fruit-Tree asks for 8192 envs per thread, so small batches stay serial.
  VectorEnv small("fruit-tree-v0", 1024, 0);
  CHECK(small.threads() == 1);
  small.set_threads(2);
  CHECK(small.threads() == 2);
  // More threads than envs are capped at the number of envs.
  VectorEnv tiny("fruit-tree-v0", 2, 0, {}, 8);
  CHECK(tiny.threads() == 2);
}

TEST_CASE("vector env float32 actions take each env's float32 step", "[vector_env]") {
  // Fruit-Tree: the float32 indices widen exactly, so both paths give the same bits.
  EnvOptions o;
  o.numbers["depth"] = 6;
  VectorEnv a("fruit-tree-v0", 8, 0, o, 2), b("fruit-tree-v0", 8, 0, o, 2);
  for (int t = 0; t < 12; ++t) {
    BatchMatrixXf f(8, 1);
    for (int i = 0; i < 8; ++i) f(i, 0) = static_cast<float>((i + t) % 2);
    a.step(f);
    b.step(BatchMatrixXd(f.cast<double>()));
    REQUIRE(a.obs() == b.obs());
    REQUIRE(a.rewards() == b.rewards());
  }
  // A bad float32 action names its row and leaves the batch alone.
  BatchMatrixXf bad = BatchMatrixXf::Zero(8, 1);
  bad(3, 0) = 0.5f;
  const BatchMatrixXd before = a.obs();
  CHECK_THROWS_WITH(a.step(bad), Catch::Contains("actions[3]"));
  CHECK(a.obs() == before);
#ifdef PCRL_WITH_MUJOCO
  // MO-Hopper: row i equals a single env's float32 step, for 1 and 2 threads.
  for (int threads : {1, 2}) {
    VectorEnv v("mo-hopper-v5", 5, 3, {}, threads);
    std::vector<std::unique_ptr<Env>> singles;
    std::vector<double> obs(11);
    for (int i = 0; i < 5; ++i) {
      singles.push_back(make_env("mo-hopper-v5"));
      singles.back()->seed(3 + static_cast<std::uint64_t>(i));
      singles.back()->reset(obs.data());
    }
    std::mt19937_64 rng(11);
    std::uniform_real_distribution<float> u(-1.0f, 1.0f);
    for (int t = 0; t < 40; ++t) {
      BatchMatrixXf actions(5, 3);
      for (int k = 0; k < actions.size(); ++k) actions.data()[k] = u(rng);
      v.step(actions);
      for (int i = 0; i < 5; ++i) {
        std::vector<float> reward(3);
        const StepResult r =
            singles[static_cast<std::size_t>(i)]->step(actions.row(i).data(), obs.data(), reward.data());
        REQUIRE(std::memcmp(reward.data(), v.rewards().row(i).data(), sizeof(float) * 3) == 0);
        if (r.terminated || r.truncated) singles[static_cast<std::size_t>(i)]->reset(obs.data());
        REQUIRE(std::memcmp(obs.data(), v.obs().row(i).data(), sizeof(double) * 11) == 0);
      }
    }
  }
#endif
}

TEST_CASE("vector env: a step allocates nothing, with autoresets, on 1 and 2 threads", "[vector_env]") {
  // Fruit-Tree (every env resets every 6 steps) and, where built, the MuJoCo envs (hopper
  // resets often under these actions); after a warm-up the step path must not touch the heap.
  // The counter itself sees an allocation.
  const long start = g_allocations.load();
  auto probe = std::make_unique<std::vector<double>>(1000);
  REQUIRE(g_allocations.load() > start);
  std::vector<std::string> ids = {"fruit-tree-v0"};
#ifdef PCRL_WITH_MUJOCO
  ids.insert(ids.end(), {"mo-reacher-v5", "mo-hopper-v5", "mo-ant-v5"});
#endif
  for (const std::string& id : ids) {
    for (int threads : {1, 2}) {
      CAPTURE(id, threads);
      VectorEnv v(id, 32, 0, {}, threads);
      const EnvSpec& s = v.spec();
      BatchMatrixXd actions(32, s.action_dim);
      std::mt19937_64 rng(5);
      auto draw = [&] {
        for (Eigen::Index k = 0; k < actions.size(); ++k) {
          actions.data()[k] = s.action_kind == pcrl::env::ActionKind::Discrete
                                  ? static_cast<double>(rng() % static_cast<std::uint64_t>(s.num_actions))
                                  : std::uniform_real_distribution<double>(-1.0, 1.0)(rng);
        }
      };
      for (int t = 0; t < 20; ++t) {
        draw();
        v.step(actions);
      }
      long resets = 0;
      long allocations = 0;
      for (int t = 0; t < 200; ++t) {
        draw();
        const long before = g_allocations.load(std::memory_order_relaxed);
        v.step(actions);
        allocations += g_allocations.load(std::memory_order_relaxed) - before;
        resets += v.done().count();
      }
      CHECK(allocations == 0);
      CHECK(resets > 0);
    }
  }
}
