// Tests of pcrl's thread pool: every task runs once, exceptions come back, nested and
// concurrent regions run correctly, and a forked child gets a working pool.
#include "pcrl/parallel.hpp"

#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <catch2/catch.hpp>
#include <stdexcept>
#include <thread>
#include <vector>

using pcrl::detail::parallel_for;
using pcrl::detail::parallel_run;

TEST_CASE("parallel_for runs every chunk exactly once, for any thread count", "[parallel]") {
  for (int threads : {1, 2, 3, 8}) {
    for (std::int64_t n : {0, 1, 7, 64, 1000, 4097}) {
      for (std::int64_t chunk : {1, 5, 64}) {
        INFO("threads " << threads << ", n " << n << ", chunk " << chunk);
        std::vector<std::atomic<int>> hits(static_cast<std::size_t>(n));
        std::atomic<int> calls{0}, bad_chunks{0};
        parallel_for(threads, n, chunk, [&](std::int64_t begin, std::int64_t end, int worker) {
          // Each call gets exactly one aligned chunk and a worker id in range.
          if (begin % chunk != 0 || end - begin > chunk || end > n || worker < 0 || worker >= threads) ++bad_chunks;
          ++calls;
          for (std::int64_t i = begin; i < end; ++i) ++hits[static_cast<std::size_t>(i)];
        });
        CHECK(bad_chunks == 0);
        CHECK(calls == (n + chunk - 1) / chunk);
        for (std::int64_t i = 0; i < n; ++i) REQUIRE(hits[static_cast<std::size_t>(i)] == 1);
      }
    }
  }
}

TEST_CASE("parallel_run starts every worker id once and reuses its threads", "[parallel]") {
  for (int round = 0; round < 200; ++round) {
    std::vector<std::atomic<int>> seen(4);
    parallel_run(4, [&](int w) { ++seen[static_cast<std::size_t>(w)]; });
    for (int w = 0; w < 4; ++w) REQUIRE(seen[static_cast<std::size_t>(w)] == 1);
  }
  // More workers than the pool serves: every id still runs once (serially).
  std::vector<std::atomic<int>> many(5000);
  parallel_run(5000, [&](int w) { ++many[static_cast<std::size_t>(w)]; });
  for (auto& count : many) REQUIRE(count == 1);
  // Three helpers serve every four-thread region.
  CHECK(pcrl::detail::pool_workers() >= 3);
  CHECK(pcrl::detail::pool_workers() < 64);
}

TEST_CASE("the first exception of a region is rethrown after all bodies finished", "[parallel]") {
  std::atomic<int> finished{0};
  CHECK_THROWS_WITH(parallel_run(3,
                                 [&](int w) {
                                   ++finished;
                                   if (w == 2) throw std::invalid_argument("worker two failed");
                                 }),
                    "worker two failed");
  CHECK(finished == 3);
  // The pool still works afterwards.
  std::atomic<int> count{0};
  parallel_for(2, 100, 1, [&](std::int64_t b, std::int64_t e, int) { count += static_cast<int>(e - b); });
  CHECK(count == 100);
}

TEST_CASE("nested and concurrent regions give the same results", "[parallel]") {
  // A region inside a region runs its bodies one after another on the calling thread.
  std::atomic<int> inner{0};
  parallel_run(2, [&](int) {
    parallel_for(2, 50, 1, [&](std::int64_t b, std::int64_t e, int) { inner += static_cast<int>(e - b); });
  });
  CHECK(inner == 100);
  // Regions from several threads at once: one uses the pool, the others run serially.
  std::vector<std::thread> callers;
  std::vector<long long> sums(4, 0);
  for (int c = 0; c < 4; ++c) {
    callers.emplace_back([&sums, c] {
      for (int round = 0; round < 50; ++round) {
        std::vector<long long> part(10, 0);
        parallel_for(3, 10000, 1000, [&](std::int64_t b, std::int64_t e, int) {
          long long s = 0;
          for (std::int64_t i = b; i < e; ++i) s += i;
          part[static_cast<std::size_t>(b / 1000)] = s;
        });
        long long total = 0;
        for (long long s : part) total += s;
        sums[static_cast<std::size_t>(c)] += total;
      }
    });
  }
  for (auto& t : callers) t.join();
  for (long long s : sums) CHECK(s == 50LL * (9999LL * 10000LL / 2));
}

TEST_CASE("a forked child gets a working pool", "[parallel]") {
  // Start the pool's workers in the parent, then use the pool in a child.
  parallel_run(2, [](int) {});
  const pid_t pid = fork();
  REQUIRE(pid >= 0);
  if (pid == 0) {
    std::atomic<int> count{0};
    parallel_for(2, 1000, 10, [&](std::int64_t b, std::int64_t e, int) { count += static_cast<int>(e - b); });
    _exit(count == 1000 ? 0 : 1);
  }
  int status = 0;
  REQUIRE(waitpid(pid, &status, 0) == pid);
  CHECK(WIFEXITED(status));
  CHECK(WEXITSTATUS(status) == 0);
}
