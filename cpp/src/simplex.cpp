// Preferences: simplex projection, uniform sampling and the App. D test grid.
#include "pcrl/simplex.hpp"

#include <cmath>
#include <cstdint>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

#include "pcrl/check.hpp"

namespace pcrl {
namespace detail {

// Formats a short vector as "[a, b, c]" for error messages (long ones are elided).
std::string format_vector(const Eigen::Ref<const Eigen::VectorXd>& x) {
  std::ostringstream os;
  os.precision(17);
  os << '[';
  const Eigen::Index shown = std::min<Eigen::Index>(x.size(), 8);
  for (Eigen::Index i = 0; i < shown; ++i) os << (i ? ", " : "") << x[i];
  if (shown < x.size()) os << ", ... (" << x.size() << " entries)";
  os << ']';
  return os.str();
}

namespace {

// splitmix64: expands the user's seed into the generator state.
std::uint64_t splitmix64(std::uint64_t& s) {
  std::uint64_t z = (s += 0x9E3779B97F4A7C15ull);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

// xoshiro256**: a small, portable generator, so a seed means the same rows everywhere.
struct Xoshiro256 {
  std::uint64_t s[4];
  explicit Xoshiro256(std::uint64_t seed) {
    for (auto& w : s) w = splitmix64(seed);
  }
  static std::uint64_t rotl(std::uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }
  std::uint64_t next() {
    const std::uint64_t result = rotl(s[1] * 5, 7) * 9;
    const std::uint64_t t = s[1] << 17;
    s[2] ^= s[0];
    s[3] ^= s[1];
    s[1] ^= s[2];
    s[0] ^= s[3];
    s[2] ^= t;
    s[3] = rotl(s[3], 45);
    return result;
  }
  // Uniform on the open interval (0, 1): the 53-bit grid shifted by half a step.
  double uniform_open() { return (static_cast<double>(next() >> 11) + 0.5) * 0x1.0p-53; }
};

// Resolves resolution = 1/k to the integer k, or throws.
Eigen::Index grid_steps(double resolution) {
  PCRL_CHECK(std::isfinite(resolution) && resolution > 0.0 && resolution <= 1.0,
             "resolution: expected a number in (0, 1] of the form 1/k, got ", resolution);
  const double k = std::round(1.0 / resolution);
  PCRL_CHECK(std::abs(k * resolution - 1.0) <= 1e-9,
             "resolution: expected 1/k for an integer k (e.g. 0.1, 0.05, 0.25), got ", resolution);
  return static_cast<Eigen::Index>(k);
}

}  // namespace
}  // namespace detail

void check_preference(const Eigen::Ref<const Eigen::VectorXd>& p, const char* arg) {
  PCRL_CHECK(p.size() >= 2, arg, ": expected a preference with m >= 2 entries, got ", p.size(), " entries");
  // Every entry finite and non-negative, the sum within tolerance of 1.
  double sum = 0.0;
  for (Eigen::Index i = 0; i < p.size(); ++i) {
    PCRL_CHECK(std::isfinite(p[i]) && p[i] >= 0.0, arg,
               ": expected a preference on the simplex (finite entries >= 0), got entry ", i, " = ", p[i], " in ",
               detail::format_vector(p));
    sum += p[i];
  }
  PCRL_CHECK(std::abs(sum - 1.0) <= kSimplexTolerance, arg,
             ": expected a preference on the simplex (entries summing to 1 within ", kSimplexTolerance, "), got sum ",
             sum, " for ", detail::format_vector(p));
}

void project_simplex(const Eigen::Ref<const Eigen::VectorXd>& x, Eigen::Ref<Eigen::VectorXd> out) {
  const Eigen::Index m = x.size();
  PCRL_CHECK(m >= 2, "x: expected m >= 2 entries, got ", m);
  PCRL_CHECK(out.size() == m, "out: expected ", m, " entries, got ", out.size());
  PCRL_CHECK(x.allFinite(), "x: expected finite entries, got ", detail::format_vector(x));
  // Michelot's method: the threshold theta of the active set {x_i > theta} shrinks the set
  // monotonically until it is stable (at most m rounds, no sort and no allocation).
  const double mean_shift = (x.sum() - 1.0) / static_cast<double>(m);
  double theta = mean_shift;
  for (Eigen::Index round = 0; round <= m; ++round) {
    double sum = 0.0;
    Eigen::Index count = 0;
    for (Eigen::Index i = 0; i < m; ++i) {
      if (x[i] > theta) {
        sum += x[i];
        ++count;
      }
    }
    const double next = (sum - 1.0) / static_cast<double>(count);
    if (next <= theta) break;
    theta = next;
  }
  // Write after theta is known, so x and out may alias.
  for (Eigen::Index i = 0; i < m; ++i) out[i] = std::max(x[i] - theta, 0.0);
}

Eigen::VectorXd project_simplex(const Eigen::Ref<const Eigen::VectorXd>& x) {
  Eigen::VectorXd out(x.size());
  project_simplex(x, out);
  return out;
}

void sample_preferences(std::uint64_t seed, Eigen::Ref<RowMatrixXd> out) {
  PCRL_CHECK(out.cols() >= 2, "m: expected m >= 2 objectives, got ", out.cols());
  detail::Xoshiro256 rng(seed);
  // Normalised standard exponentials are Dirichlet(1, ..., 1): uniform on the simplex.
  for (Eigen::Index r = 0; r < out.rows(); ++r) {
    double sum = 0.0;
    for (Eigen::Index i = 0; i < out.cols(); ++i) {
      const double e = -std::log(rng.uniform_open());
      out(r, i) = e;
      sum += e;
    }
    out.row(r) /= sum;
  }
}

RowMatrixXd sample_preferences(Eigen::Index n, Eigen::Index m, std::uint64_t seed) {
  PCRL_CHECK(n >= 0, "n: expected n >= 0 preferences, got ", n);
  PCRL_CHECK(m >= 2, "m: expected m >= 2 objectives, got ", m);
  RowMatrixXd out(n, m);
  sample_preferences(seed, out);
  return out;
}

Eigen::Index preference_grid_size(Eigen::Index m, double resolution) {
  PCRL_CHECK(m >= 2, "m: expected m >= 2 objectives, got ", m);
  const Eigen::Index k = detail::grid_steps(resolution);
  // C(k + m - 1, m - 1) built as a running product that stays an exact integer.
  double count = 1.0;
  for (Eigen::Index i = 1; i < m; ++i) {
    count = count * static_cast<double>(k + i) / static_cast<double>(i);
    if (count > 1e15) break;
  }
  return count > 1e15 ? std::numeric_limits<Eigen::Index>::max() : static_cast<Eigen::Index>(std::llround(count));
}

RowMatrixXd preference_grid(Eigen::Index m, double resolution) {
  const Eigen::Index rows = preference_grid_size(m, resolution);
  PCRL_CHECK(rows <= 10000000, "resolution: expected a grid of at most 10^7 points, got ", rows, " points for m = ", m,
             " and resolution ", resolution);
  const Eigen::Index k = detail::grid_steps(resolution);
  RowMatrixXd grid(rows, m);
  // Integer compositions a of k into m parts, in ascending lexicographic order.
  std::vector<Eigen::Index> a(static_cast<size_t>(m), 0);
  a[m - 1] = k;
  for (Eigen::Index r = 0; r < rows; ++r) {
    for (Eigen::Index i = 0; i < m; ++i) grid(r, i) = static_cast<double>(a[i]) / static_cast<double>(k);
    // Next composition: bump the rightmost entry that still has mass to its right.
    Eigen::Index tail = a[m - 1];
    Eigen::Index i = m - 2;
    while (i >= 0 && tail == 0) {
      tail += a[i];
      --i;
    }
    if (i < 0) break;
    ++a[i];
    for (Eigen::Index j = i + 1; j < m - 1; ++j) a[j] = 0;
    a[m - 1] = tail - 1;
  }
  return grid;
}

}  // namespace pcrl
