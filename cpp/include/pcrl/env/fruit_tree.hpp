#pragma once
/// \file fruit_tree.hpp
/// Fruit-Tree: a full binary tree of depth 5, 6 or 7 whose leaves carry six nutrient
/// values (Protein, Carbs, Fats, Vitamins, Minerals, Water). It is step for step the
/// MO-Gymnasium `fruit-tree-v0` environment, with one extra option: `reward_dim` keeps the
/// first k nutrients (3 <= k <= 6).
///
/// The observation is [row, col] (written as doubles); action 0 goes left (col -> 2 col),
/// action 1 goes right (col -> 2 col + 1). Every step returns a zero reward except the
/// d-th, which enters row d and returns float32(leaf vector). The episode then terminates;
/// it is never truncated. Reset is deterministic and the seed is unused.

#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <vector>

#include "pcrl/env/spec.hpp"

namespace pcrl::env {

/// A row-major matrix of doubles (the layout that crosses into Python without a copy).
using FruitMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

/// The Fruit-Tree environment (MO-Gymnasium fruit-tree-v0, plus the reward_dim option).
class FruitTreeEnv final : public Env {
 public:
  /// Number of nutrients stored per leaf.
  static constexpr int kNutrients = 6;

  /// Builds a tree of `depth` 5, 6 or 7 that rewards the first `reward_dim` (3..6)
  /// nutrients; anything else throws std::invalid_argument.
  explicit FruitTreeEnv(int depth = 6, int reward_dim = kNutrients);

  /// Builds the env from options "depth" and "reward_dim" (integers); other names throw.
  static std::unique_ptr<Env> from_options(const EnvOptions& options);

  /// Returns the spec of a tree of this depth and reward dimension.
  static EnvSpec make_spec(int depth, int reward_dim);

  /// Returns the env's spec.
  const EnvSpec& spec() const override { return spec_; }
  /// Does nothing: Fruit-Tree has no randomness.
  void seed(std::uint64_t seed) override { (void)seed; }
  /// Moves back to the root and writes [0, 0].
  void reset(double* obs) override;
  /// Takes one branch; throws std::invalid_argument for an action other than 0 or 1 and
  /// std::logic_error when the episode has already terminated.
  StepResult step(const double* action, double* obs, float* reward) override;
  // The float32 overload of Env (widens the index and calls the one above).
  using Env::step;
  /// Returns a fresh tree with the same depth and reward_dim.
  std::unique_ptr<Env> clone() const override;
  /// Returns true: the state is [row, col, terminated].
  bool supports_snapshot() const override { return true; }
  /// Returns [row, col, terminated].
  std::vector<double> snapshot() const override;
  /// Restores [row, col, terminated]; throws std::invalid_argument for an impossible state.
  void restore(const std::vector<double>& state) override;

  /// Returns the tree depth d.
  int depth() const { return depth_; }
  /// Returns the number of objectives k.
  int reward_dim() const { return reward_dim_; }
  /// Returns the current row (0 at the root, d at a leaf).
  int row() const { return row_; }
  /// Returns the current column inside the row.
  int col() const { return col_; }
  /// Returns whether a leaf has been reached since the last reset.
  bool terminated() const { return terminated_; }

  /// Returns the 2^d x 6 leaf table of a depth (float64, as the reference lists it).
  static FruitMatrix leaves(int depth);

  /// Writes every leaf's first k nutrients times gamma^(d-1) into `out` (2^d x k), the
  /// discounted return of each leaf: MO-Gymnasium's pareto_front(gamma) for k = 6.
  void leaf_returns(double gamma, Eigen::Ref<FruitMatrix> out) const;
  /// Returns every leaf's discounted return (2^d x k).
  FruitMatrix leaf_returns(double gamma) const;
  /// Returns the non-dominated rows of leaf_returns(gamma), in leaf order (for k = 6 all
  /// 2^d leaves, exactly MO-Gymnasium's pareto_front(gamma)).
  FruitMatrix pareto_front(double gamma) const;

 private:
  // The members step() reads come first, so they share a cache line.
  const double* leaves_;  // the static table of this depth, 2^d rows of kNutrients
  int depth_;
  int reward_dim_;
  int row_ = 0;
  int col_ = 0;
  bool terminated_ = false;
  EnvSpec spec_;
};

}  // namespace pcrl::env
