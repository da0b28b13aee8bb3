#pragma once
/// \file parallel.hpp
/// pcrl's own thread pool, which runs every parallel region of the core (the vector env,
/// hypervolume, non-dominated filtering, the Gram matrix, grouped directions, the toy
/// problem's batch).
///
/// Why not OpenMP's team: libgomp lets idle workers spin (up to ~300 000 polls) before they
/// sleep, and its wait policy can only be set by OMP_WAIT_POLICY before the library loads.
/// On a machine whose cores are busy with other processes, spinning workers take the core
/// the calling thread needs, and a region waits for a descheduled partner: the vector env
/// ran 3-14x slower with 2 threads than with 1 (bench/RESULTS.md, "Threads on a busy
/// machine"). pcrl's pool instead
///  - spins only briefly (kDefaultSpinMicroseconds = 10 us, chosen by measurement among 0, 10,
///    50 and 300 us: 50 and 300 lost up to 2x with two busy processes, 0 and 10 were within
///    noise of each other) and then blocks on a condition variable, both while idle between
///    regions and while the caller waits for the last worker;
///  - hands tasks out dynamically from a shared counter, so a worker that has not woken up
///    yet leaves its tasks to the threads that run: the calling thread never waits for a
///    worker that has not started.
/// No environment variable is needed. PCRL_SPIN_US (microseconds, read once when the pool
/// starts) overrides the spin time; it exists for benchmarks (bench/oversubscription_bench.py).
///
/// Results: every region in pcrl writes each task's result to its own place and combines
/// them in a fixed order, so results are bitwise identical for any thread count and any
/// assignment of tasks to threads.
///
/// Thread counts: a request <= 0 means max_threads(), which is OpenMP's
/// omp_get_max_threads() (so OMP_NUM_THREADS and omp_set_num_threads() still apply; no
/// OpenMP thread is ever started). One region runs at a time: a region started while
/// another runs (from a second thread, or from inside a region) runs its bodies one after
/// another on the calling thread, with the same results. After fork() the child gets a
/// fresh pool.

#include <atomic>
#include <cstdint>
#include <functional>

namespace pcrl {

/// Returns the thread count a request of "automatic" (<= 0) gets: omp_get_max_threads().
int max_threads();

namespace detail {

/// The spin time, in microseconds, of an idle worker (and of a caller waiting for its
/// workers) before it blocks.
constexpr int kDefaultSpinMicroseconds = 10;

/// Runs body(worker) for worker = 0 .. threads - 1 concurrently, the calling thread being
/// worker 0, and returns when every body has returned. The first exception a body throws is
/// rethrown once all have finished. Bodies must not wait for each other (they may run one
/// after another, see the file comment). threads <= 0 means max_threads().
void parallel_run(int threads, const std::function<void(int worker)>& body);

/// Hands out the index ranges [begin, end) of n tasks in chunks of `chunk`, in increasing
/// order, to whichever thread asks next (dynamic scheduling).
class TaskQueue {
 public:
  /// A queue over tasks [0, n) in chunks of `chunk` (at least 1).
  TaskQueue(std::int64_t n, std::int64_t chunk) : n_(n), chunk_(chunk < 1 ? 1 : chunk) {}
  /// Takes the next chunk; returns false when none is left.
  bool next(std::int64_t& begin, std::int64_t& end) {
    begin = next_.fetch_add(chunk_, std::memory_order_relaxed);
    if (begin >= n_) return false;
    end = begin + chunk_ < n_ ? begin + chunk_ : n_;
    return true;
  }

 private:
  std::atomic<std::int64_t> next_{0};
  std::int64_t n_;
  std::int64_t chunk_;
};

/// Runs body(begin, end, worker) over the chunks of tasks [0, n) on up to `threads`
/// threads (dynamic scheduling; threads <= 0 means max_threads()); serially on the calling
/// thread, chunk by chunk, when one thread or one chunk is asked for. Every call of body
/// gets exactly one chunk: [k * chunk, min(n, (k + 1) * chunk)) for some k.
void parallel_for(int threads, std::int64_t n, std::int64_t chunk,
                  const std::function<void(std::int64_t begin, std::int64_t end, int worker)>& body);

/// Returns the number of worker threads the pool has started so far (0 before the first
/// parallel region); the calling thread is not counted.
int pool_workers();

}  // namespace detail
}  // namespace pcrl
