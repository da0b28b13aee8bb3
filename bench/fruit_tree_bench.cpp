// Env steps per second of the native Fruit-Tree from C++: one env in a loop, and the
// batched VectorEnv at several batch sizes and thread counts. Prints medians of repeats.
//
// Usage: fruit_tree_bench [seconds_per_case=0.3] [repeats=5]
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <vector>

#include "pcrl/env/fruit_tree.hpp"
#include "pcrl/env/vector_env.hpp"

namespace {

using Clock = std::chrono::steady_clock;

// Runs `body` (which performs `steps_per_call` env steps) for about `seconds`; returns steps/s.
template <typename Body>
double steps_per_second(Body&& body, double steps_per_call, double seconds) {
  long long calls = 0;
  const auto start = Clock::now();
  double elapsed = 0.0;
  do {
    for (int k = 0; k < 64; ++k) body(calls + k);
    calls += 64;
    elapsed = std::chrono::duration<double>(Clock::now() - start).count();
  } while (elapsed < seconds);
  return calls * steps_per_call / elapsed;
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

}  // namespace

int main(int argc, char** argv) {
  const double seconds = argc > 1 ? std::atof(argv[1]) : 0.3;
  const int repeats = argc > 2 ? std::atoi(argv[2]) : 5;
  const int depth = 6;
  std::mt19937_64 rng(0);

  // One env stepped in a plain loop, resetting at each leaf.
  {
    pcrl::env::FruitTreeEnv env(depth);
    std::vector<double> actions(4096);
    for (double& a : actions) a = static_cast<double>(rng() & 1u);
    double obs[2];
    float reward[6];
    env.reset(obs);
    std::vector<double> runs;
    for (int r = 0; r < repeats; ++r) {
      runs.push_back(steps_per_second(
          [&](long long i) {
            if (env.step(&actions[static_cast<std::size_t>(i & 4095)], obs, reward).terminated) env.reset(obs);
          },
          1.0, seconds));
    }
    std::printf("single env loop          depth %d: %12.0f steps/s (median of %d)\n", depth, median(runs), repeats);
  }

  // The batch, stepping precomputed random actions.
  for (int n : {1, 64, 1024, 16384}) {
    for (int threads : {1, 2}) {
      if (n < 1024 && threads > 1) continue;
      pcrl::env::EnvOptions options;
      options.numbers["depth"] = depth;
      pcrl::env::VectorEnv venv("fruit-tree-v0", n, 0, options, threads);
      const int batches = 16;
      pcrl::env::BatchMatrixXd actions(batches * n, 1);
      for (Eigen::Index i = 0; i < actions.rows(); ++i) actions(i, 0) = static_cast<double>(rng() & 1u);
      std::vector<double> runs;
      for (int r = 0; r < repeats; ++r) {
        runs.push_back(steps_per_second([&](long long i) { venv.step(actions.data() + (i % batches) * n); },
                                        static_cast<double>(n), seconds));
      }
      std::printf("VectorEnv N=%-6d threads %d depth %d: %12.0f steps/s (median of %d)\n", n, venv.threads(), depth,
                  median(runs), repeats);
    }
  }
  return 0;
}
