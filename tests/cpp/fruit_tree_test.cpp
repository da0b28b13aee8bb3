// Tests of the native Fruit-Tree env and of the env registry.
#include "pcrl/env/fruit_tree.hpp"

#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>
#include <string>

#include "pcrl/env/spec.hpp"

using pcrl::env::EnvOptions;
using pcrl::env::FruitTreeEnv;

namespace {

// Walks the tree with the d-bit binary form of `leaf` and returns the last reward.
std::vector<float> reach_leaf(FruitTreeEnv& env, int leaf) {
  const int d = env.depth();
  double obs[2];
  std::vector<float> reward(static_cast<std::size_t>(env.reward_dim()));
  env.reset(obs);
  for (int t = 0; t < d; ++t) {
    const double a = static_cast<double>((leaf >> (d - 1 - t)) & 1);
    const auto r = env.step(&a, obs, reward.data());
    REQUIRE(r.terminated == (t == d - 1));
    REQUIRE_FALSE(r.truncated);
  }
  return reward;
}

}  // namespace

TEST_CASE("fruit-tree spec matches MO-Gymnasium's spaces", "[fruit_tree]") {
  for (int d : {5, 6, 7}) {
    for (int k = 3; k <= 6; ++k) {
      const FruitTreeEnv env(d, k);
      const auto& s = env.spec();
      CHECK(s.id == "fruit-tree-v0");
      CHECK(s.obs_dim == 2);
      CHECK(s.obs_integer);
      CHECK(s.obs_high == std::vector<double>{std::pow(2.0, d) - 1, std::pow(2.0, d) - 1});
      CHECK(s.obs_low == std::vector<double>{0.0, 0.0});
      CHECK(s.action_kind == pcrl::env::ActionKind::Discrete);
      CHECK(s.num_actions == 2);
      CHECK(s.action_dim == 1);
      CHECK(s.reward_dim == k);
      CHECK(s.reward_low == std::vector<double>(k, 0.0));
      CHECK(s.reward_high == std::vector<double>(k, 10.0));
      CHECK(s.max_episode_steps == 0);
    }
  }
}

TEST_CASE("fruit-tree golden leaves at depth 6", "[fruit_tree]") {
  // Depth-6 leaf 3 (LLLLRR) and leaf 63 (RRRRRR), values typed from the reference table.
  FruitTreeEnv env(6);
  const auto r3 = reach_leaf(env, 3);
  const double leaf3[6] = {4.01332296, 7.17080888, 1.46983043, 3.82182158, 2.20659648, 3.29195217};
  for (int j = 0; j < 6; ++j) CHECK(r3[j] == static_cast<float>(leaf3[j]));
  const auto r63 = reach_leaf(env, 63);
  CHECK(r63[0] == static_cast<float>(4.72502594));
  CHECK(r63[1] == static_cast<float>(5.38532887));
  CHECK(r63[2] == static_cast<float>(5.40386645));
  // reward_dim = 3 keeps the first three nutrients.
  FruitTreeEnv env3(6, 3);
  const auto r3k = reach_leaf(env3, 3);
  REQUIRE(r3k.size() == 3);
  for (int j = 0; j < 3; ++j) CHECK(r3k[j] == static_cast<float>(leaf3[j]));
}

TEST_CASE("fruit-tree: every leaf's path gives its float32 row and the right observations", "[fruit_tree]") {
  for (int d : {5, 6, 7}) {
    const auto table = FruitTreeEnv::leaves(d);
    REQUIRE(table.rows() == (1 << d));
    REQUIRE(table.cols() == 6);
    for (int k : {3, 6}) {
      FruitTreeEnv env(d, k);
      for (int leaf = 0; leaf < (1 << d); ++leaf) {
        double obs[2];
        std::vector<float> reward(static_cast<std::size_t>(k));
        env.reset(obs);
        REQUIRE(obs[0] == 0.0);
        REQUIRE(obs[1] == 0.0);
        int col = 0;
        for (int t = 0; t < d; ++t) {
          const int bit = (leaf >> (d - 1 - t)) & 1;
          const double a = bit;
          const auto r = env.step(&a, obs, reward.data());
          col = 2 * col + bit;
          INFO("depth " << d << " leaf " << leaf << " step " << t);
          REQUIRE(obs[0] == t + 1);
          REQUIRE(obs[1] == col);
          REQUIRE(r.terminated == (t == d - 1));
          for (int j = 0; j < k; ++j) {
            const float expected = t == d - 1 ? static_cast<float>(table(leaf, j)) : 0.0f;
            REQUIRE(reward[static_cast<std::size_t>(j)] == expected);
          }
        }
        REQUIRE(col == leaf);
        REQUIRE(env.terminated());
      }
    }
  }
}

TEST_CASE("fruit-tree rejects bad construction, actions and finished episodes", "[fruit_tree]") {
  CHECK_THROWS_AS(FruitTreeEnv(4), std::invalid_argument);
  CHECK_THROWS_AS(FruitTreeEnv(8), std::invalid_argument);
  CHECK_THROWS_WITH(FruitTreeEnv(4), Catch::Contains("depth: expected 5, 6 or 7, got 4"));
  CHECK_THROWS_AS(FruitTreeEnv(6, 2), std::invalid_argument);
  CHECK_THROWS_AS(FruitTreeEnv(6, 7), std::invalid_argument);
  CHECK_THROWS_WITH(FruitTreeEnv(6, 7), Catch::Contains("reward_dim"));
  CHECK_THROWS_AS(FruitTreeEnv::leaves(3), std::invalid_argument);

  FruitTreeEnv env(5);
  double obs[2];
  float reward[6];
  env.reset(obs);
  for (double bad :
       {2.0, -1.0, 0.5, std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity()}) {
    CHECK_THROWS_AS(env.step(&bad, obs, reward), std::invalid_argument);
  }
  // A rejected action leaves the env at the root.
  CHECK(env.row() == 0);
  const double left = 0.0;
  for (int t = 0; t < 5; ++t) env.step(&left, obs, reward);
  CHECK_THROWS_AS(env.step(&left, obs, reward), std::logic_error);
  CHECK_THROWS_WITH(env.step(&left, obs, reward), Catch::Contains("reset()"));
  // After a reset the env steps again.
  env.reset(obs);
  CHECK_NOTHROW(env.step(&left, obs, reward));
}

TEST_CASE("fruit-tree options", "[fruit_tree]") {
  EnvOptions o;
  o.numbers["depth"] = 7;
  o.numbers["reward_dim"] = 4;
  const auto env = FruitTreeEnv::from_options(o);
  CHECK(env->spec().reward_dim == 4);
  CHECK(env->spec().obs_high[0] == 127.0);
  CHECK(FruitTreeEnv::from_options({})->spec().obs_high[0] == 63.0);
  EnvOptions bad_name;
  bad_name.numbers["deep"] = 6;
  CHECK_THROWS_WITH(FruitTreeEnv::from_options(bad_name), Catch::Contains("deep"));
  EnvOptions fractional;
  fractional.numbers["depth"] = 6.5;
  CHECK_THROWS_WITH(FruitTreeEnv::from_options(fractional), Catch::Contains("depth: expected an integer"));
  EnvOptions string_opt;
  string_opt.strings["model_path"] = "x";
  CHECK_THROWS_AS(FruitTreeEnv::from_options(string_opt), std::invalid_argument);
}

TEST_CASE("fruit-tree Pareto front: sizes of the non-dominated sets and the discount", "[fruit_tree]") {
  // #ND of the first k nutrients (k = 3..6) at depths 5, 6, 7.
  const int expected[3][4] = {{13, 24, 30, 32}, {24, 48, 59, 64}, {29, 70, 106, 128}};
  for (int di = 0; di < 3; ++di) {
    const int d = 5 + di;
    for (int k = 3; k <= 6; ++k) {
      const FruitTreeEnv env(d, k);
      INFO("depth " << d << " k " << k);
      CHECK(env.pareto_front(1.0).rows() == expected[di][k - 3]);
      CHECK(env.pareto_front(1.0).cols() == k);
      CHECK(env.leaf_returns(1.0).rows() == (1 << d));
    }
  }
  // For k = 6 the front is every leaf times gamma^(d-1), in leaf order.
  const FruitTreeEnv env(6);
  const auto front = env.pareto_front(0.99);
  const auto table = FruitTreeEnv::leaves(6);
  REQUIRE(front.rows() == 64);
  for (int i = 0; i < 64; ++i) {
    for (int j = 0; j < 6; ++j) CHECK(front(i, j) == table(i, j) * std::pow(0.99, 5));
  }
  CHECK(std::pow(0.99, 5) == Approx(0.9509900498999999).epsilon(1e-15));
  // No kept row is dominated by another kept row (k = 3, depth 7).
  const auto f3 = FruitTreeEnv(7, 3).pareto_front(1.0);
  for (int i = 0; i < f3.rows(); ++i) {
    for (int j = 0; j < f3.rows(); ++j) {
      if (i == j) continue;
      const bool dominates =
          (f3.row(j).array() >= f3.row(i).array()).all() && (f3.row(j).array() > f3.row(i).array()).any();
      CHECK_FALSE(dominates);
    }
  }
  CHECK_THROWS_AS(env.pareto_front(std::nan("")), std::invalid_argument);
  CHECK_THROWS_AS(env.leaf_returns(-0.5), std::invalid_argument);
  pcrl::env::FruitMatrix wrong(3, 3);
  CHECK_THROWS_WITH(env.leaf_returns(1.0, wrong), Catch::Contains("out: expected shape (64, 6)"));
}

TEST_CASE("fruit-tree snapshot, restore and clone", "[fruit_tree]") {
  FruitTreeEnv env(6, 5);
  double obs[2];
  float reward[5];
  env.reset(obs);
  const double right = 1.0, left = 0.0;
  env.step(&right, obs, reward);
  env.step(&left, obs, reward);
  REQUIRE(env.supports_snapshot());
  const auto snap = env.snapshot();
  CHECK(snap == std::vector<double>{2.0, 2.0, 0.0});
  FruitTreeEnv other(6, 5);
  other.restore(snap);
  CHECK(other.row() == 2);
  CHECK(other.col() == 2);
  // Both continue identically.
  double obs2[2];
  float reward2[5];
  for (int t = 0; t < 4; ++t) {
    env.step(&right, obs, reward);
    other.step(&right, obs2, reward2);
    CHECK(obs[1] == obs2[1]);
    for (int j = 0; j < 5; ++j) CHECK(reward[j] == reward2[j]);
  }
  CHECK_THROWS_AS(other.restore({7.0, 0.0, 1.0}), std::invalid_argument);
  CHECK_THROWS_AS(other.restore({2.0, 4.0, 0.0}), std::invalid_argument);
  CHECK_THROWS_AS(other.restore({6.0, 1.0, 0.0}), std::invalid_argument);
  CHECK_THROWS_AS(other.restore({1.0, 0.0}), std::invalid_argument);
  // A clone starts at the root with the same spec, independent of the original.
  const auto c = env.clone();
  CHECK(c->spec().reward_dim == 5);
  CHECK(c->snapshot() == std::vector<double>{0.0, 0.0, 0.0});
}

TEST_CASE("registry builds fruit-tree and rejects unknown or duplicate ids", "[registry]") {
  const auto ids = pcrl::env::registered_envs();
  CHECK(std::is_sorted(ids.begin(), ids.end()));
  CHECK(std::find(ids.begin(), ids.end(), "fruit-tree-v0") != ids.end());
  EnvOptions o;
  o.numbers["depth"] = 5;
  const auto env = pcrl::env::make_env("fruit-tree-v0", o);
  CHECK(env->spec().obs_high[0] == 31.0);
  CHECK(dynamic_cast<FruitTreeEnv*>(env.get()) != nullptr);
  // The Gymnasium namespace prefix is accepted.
  CHECK(pcrl::env::make_env("pcrl/fruit-tree-v0", o)->spec().obs_high[0] == 31.0);
  CHECK_THROWS_AS(pcrl::env::make_env("other/fruit-tree-v0"), std::invalid_argument);
  CHECK_THROWS_AS(pcrl::env::make_env("no-such-env"), std::invalid_argument);
  CHECK_THROWS_WITH(pcrl::env::make_env("no-such-env"), Catch::Contains("fruit-tree-v0"));
  CHECK_THROWS_AS(pcrl::env::register_env("fruit-tree-v0", &FruitTreeEnv::from_options), std::logic_error);
  CHECK_THROWS_AS(pcrl::env::register_env("", &FruitTreeEnv::from_options), std::invalid_argument);
  CHECK_THROWS_AS(pcrl::env::register_env("empty-factory", pcrl::env::EnvFactory{}), std::invalid_argument);
}

TEST_CASE("check_action accepts valid actions and names bad ones", "[registry]") {
  const auto spec = FruitTreeEnv(6).spec();
  const double ok = 1.0, bad = 3.0;
  CHECK_NOTHROW(pcrl::env::check_action(spec, &ok));
  CHECK_THROWS_WITH(pcrl::env::check_action(spec, &bad, "actions[4]"),
                    Catch::Contains("actions[4]: expected an integer action in [0, 2), got 3"));
  pcrl::env::EnvSpec cont;
  cont.action_kind = pcrl::env::ActionKind::Continuous;
  cont.action_dim = 2;
  const double finite[2] = {0.5, -3.0};
  const double nan[2] = {0.5, std::nan("")};
  CHECK_NOTHROW(pcrl::env::check_action(cont, finite));
  CHECK_THROWS_WITH(pcrl::env::check_action(cont, nan), Catch::Contains("finite"));
}
