// pcrl's thread pool: spin briefly, then block; tasks handed out from a shared counter.
#include "pcrl/parallel.hpp"

#include <pthread.h>
#ifdef PCRL_WITH_OPENMP
#include <omp.h>
#endif

#include <algorithm>
#include <chrono>
#include <condition_variable>
#include <cstdlib>
#include <exception>
#include <mutex>
#include <thread>
#include <vector>

namespace pcrl {

int max_threads() {
#ifdef PCRL_WITH_OPENMP
  return std::max(1, omp_get_max_threads());
#else
  return std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
#endif
}

namespace detail {
namespace {

// The most helpers a region can use (the state word keeps the count in 16 bits); a larger
// request runs serially.
constexpr int kMaxWorkers = 4095;

// One CPU hint while polling.
inline void cpu_relax() {
#if defined(__x86_64__) || defined(__i386__)
  __builtin_ia32_pause();
#else
  std::this_thread::yield();
#endif
}

// Polls ready() for up to spin_us microseconds; returns whether it became true.
template <typename Ready>
bool spin_until(Ready ready, int spin_us) {
  if (ready()) return true;
  if (spin_us <= 0) return false;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::microseconds(spin_us);
  for (;;) {
    // Check the clock only every 64 polls: reading it costs more than a poll.
    for (int k = 0; k < 64; ++k) {
      if (ready()) return true;
      cpu_relax();
    }
    if (std::chrono::steady_clock::now() >= deadline) return ready();
  }
}

// The spin time: PCRL_SPIN_US if set to a number >= 0, else the default.
int read_spin_us() {
  const char* text = std::getenv("PCRL_SPIN_US");
  if (text == nullptr || text[0] == '\0') return kDefaultSpinMicroseconds;
  char* end = nullptr;
  const long value = std::strtol(text, &end, 10);
  if (end == text || *end != '\0' || value < 0) return kDefaultSpinMicroseconds;
  return static_cast<int>(std::min<long>(value, 1000000));
}

// True on a thread that is running a body of a region (the caller's included).
thread_local bool tl_in_region = false;

// The pool. A region publishes (generation << 16 | participants) in one atomic word, so a
// worker reads both at once; workers 1 .. participants run the body.
class Pool {
 public:
  Pool() : spin_us_(read_spin_us()) {}
  Pool(const Pool&) = delete;
  Pool& operator=(const Pool&) = delete;

  // Runs one region (see parallel_run).
  void run(int threads, const std::function<void(int)>& body) {
    // A region inside a region, or while another thread's region runs: serially, here.
    std::unique_lock<std::mutex> region(region_mutex_, std::defer_lock);
    if (tl_in_region || threads - 1 > kMaxWorkers || !region.try_lock()) {
      run_serially(threads, body);
      return;
    }
    const int helpers = threads - 1;
    start_workers(helpers);
    // Publish the region: body, error slot, the count of helpers still running.
    body_ = &body;
    error_ = nullptr;
    remaining_.store(helpers, std::memory_order_relaxed);
    const std::uint64_t generation = (state_.load(std::memory_order_relaxed) >> 16) + 1;
    state_.store((generation << 16) | static_cast<std::uint64_t>(helpers), std::memory_order_seq_cst);
    if (sleeping_.load(std::memory_order_seq_cst) > 0) {
      { std::lock_guard<std::mutex> lock(mutex_); }
      wake_.notify_all();
    }
    // The caller is worker 0.
    tl_in_region = true;
    run_body(body, 0);
    tl_in_region = false;
    // Wait for the helpers: spin, then block.
    if (!spin_until([this] { return remaining_.load(std::memory_order_acquire) == 0; }, spin_us_)) {
      std::unique_lock<std::mutex> lock(mutex_);
      caller_sleeping_.store(true, std::memory_order_seq_cst);
      done_.wait(lock, [this] { return remaining_.load(std::memory_order_seq_cst) == 0; });
      caller_sleeping_.store(false, std::memory_order_relaxed);
    }
    body_ = nullptr;
    std::exception_ptr error = error_;
    region.unlock();
    if (error) std::rethrow_exception(error);
  }

  // The number of worker threads started.
  int workers() const { return started_.load(std::memory_order_relaxed); }

 private:
  // Runs every body in turn on the calling thread, keeping the first exception.
  static void run_serially(int threads, const std::function<void(int)>& body) {
    std::exception_ptr error;
    const bool outer = tl_in_region;
    tl_in_region = true;
    for (int w = 0; w < threads; ++w) {
      try {
        body(w);
      } catch (...) {
        if (!error) error = std::current_exception();
      }
    }
    tl_in_region = outer;
    if (error) std::rethrow_exception(error);
  }

  // Runs body(worker), recording the first exception.
  void run_body(const std::function<void(int)>& body, int worker) {
    try {
      body(worker);
    } catch (...) {
      std::lock_guard<std::mutex> lock(error_mutex_);
      if (!error_) error_ = std::current_exception();
    }
  }

  // Starts workers until `count` exist (called with the region mutex held).
  void start_workers(int count) {
    // A new worker starts from the state before this region is published, so it sees it.
    const std::uint64_t before = state_.load(std::memory_order_relaxed);
    while (static_cast<int>(threads_.size()) < count) {
      const int id = static_cast<int>(threads_.size()) + 1;
      threads_.emplace_back([this, id, before] { worker_loop(id, before); });
      started_.store(static_cast<int>(threads_.size()), std::memory_order_relaxed);
    }
  }

  // A worker: wait for a new region (spin, then block), run the body if it takes part.
  void worker_loop(int id, std::uint64_t seen) {
    for (;;) {
      const auto changed = [this, seen] { return state_.load(std::memory_order_acquire) != seen; };
      if (!spin_until(changed, spin_us_)) {
        std::unique_lock<std::mutex> lock(mutex_);
        sleeping_.fetch_add(1, std::memory_order_seq_cst);
        wake_.wait(lock, [this, seen] { return state_.load(std::memory_order_seq_cst) != seen; });
        sleeping_.fetch_sub(1, std::memory_order_relaxed);
      }
      seen = state_.load(std::memory_order_acquire);
      const int participants = static_cast<int>(seen & 0xffffu);
      if (id > participants) continue;
      tl_in_region = true;
      run_body(*body_, id);
      tl_in_region = false;
      // The last helper to finish wakes a blocked caller.
      if (remaining_.fetch_sub(1, std::memory_order_seq_cst) == 1 && caller_sleeping_.load(std::memory_order_seq_cst)) {
        { std::lock_guard<std::mutex> lock(mutex_); }
        done_.notify_one();
      }
    }
  }

  const int spin_us_;
  std::mutex region_mutex_;
  std::mutex mutex_;
  std::condition_variable wake_, done_;
  std::atomic<std::uint64_t> state_{0};
  std::atomic<int> remaining_{0};
  std::atomic<int> sleeping_{0};
  std::atomic<bool> caller_sleeping_{false};
  std::atomic<int> started_{0};
  const std::function<void(int)>* body_ = nullptr;
  std::mutex error_mutex_;
  std::exception_ptr error_;
  std::vector<std::thread> threads_;
};

// The process's pool: made on first use, never destroyed (its workers block until exit);
// a forked child, which has none of the parent's threads, starts a new one.
std::atomic<Pool*> g_pool{nullptr};
std::mutex g_pool_mutex;

void forget_pool_in_child() { g_pool.store(nullptr, std::memory_order_relaxed); }

Pool& pool() {
  Pool* p = g_pool.load(std::memory_order_acquire);
  if (p != nullptr) return *p;
  std::lock_guard<std::mutex> lock(g_pool_mutex);
  p = g_pool.load(std::memory_order_relaxed);
  if (p == nullptr) {
    static std::once_flag atfork_once;
    std::call_once(atfork_once, [] { pthread_atfork(nullptr, nullptr, forget_pool_in_child); });
    p = new Pool();  // intentionally never deleted (see above)
    g_pool.store(p, std::memory_order_release);
  }
  return *p;
}

}  // namespace

void parallel_run(int threads, const std::function<void(int worker)>& body) {
  if (threads <= 0) threads = max_threads();
  if (threads == 1) {
    body(0);
    return;
  }
  pool().run(threads, body);
}

void parallel_for(int threads, std::int64_t n, std::int64_t chunk,
                  const std::function<void(std::int64_t begin, std::int64_t end, int worker)>& body) {
  if (n <= 0) return;
  if (chunk < 1) chunk = 1;
  if (threads <= 0) threads = max_threads();
  const std::int64_t chunks = (n + chunk - 1) / chunk;
  // One thread per chunk at most; a single chunk or thread runs here without the pool.
  const int used = static_cast<int>(std::min<std::int64_t>(threads, chunks));
  if (used <= 1) {
    for (std::int64_t begin = 0; begin < n; begin += chunk) body(begin, std::min(n, begin + chunk), 0);
    return;
  }
  TaskQueue queue(n, chunk);
  pool().run(used, [&](int worker) {
    std::int64_t begin = 0, end = 0;
    while (queue.next(begin, end)) body(begin, end, worker);
  });
}

int pool_workers() {
  Pool* p = g_pool.load(std::memory_order_acquire);
  return p != nullptr ? p->workers() : 0;
}

}  // namespace detail
}  // namespace pcrl
