#pragma once
// Decodes a libFuzzer input into the numbers a target needs: small integers, doubles that are
// mostly "interesting" (zero, signed zero, tiny, huge, inf, NaN, integers, uniform values) and
// sometimes raw bit patterns. Reading past the end gives zeros, so every input is valid.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <limits>

namespace pcrl::fuzz {

/// A cursor over the fuzzer's bytes.
class Input {
 public:
  /// Wraps `size` bytes at `data` (not copied).
  Input(const std::uint8_t* data, std::size_t size) : data_(data), size_(size) {}

  /// Returns the next byte, or 0 past the end.
  std::uint8_t byte() { return pos_ < size_ ? data_[pos_++] : 0; }

  /// Returns an integer in [lo, hi] from one or two bytes.
  int integer(int lo, int hi) {
    const unsigned span = static_cast<unsigned>(hi - lo) + 1u;
    const unsigned raw = span > 256 ? (static_cast<unsigned>(byte()) << 8) | byte() : byte();
    return lo + static_cast<int>(raw % span);
  }

  /// Returns a double chosen by a mode byte: special values, integers, uniform in a range,
  /// or 8 raw bytes.
  double real() {
    const std::uint8_t mode = byte();
    switch (mode % 16) {
      case 0: return 0.0;
      case 1: return -0.0;
      case 2: return std::numeric_limits<double>::infinity() * (byte() & 1 ? -1.0 : 1.0);
      case 3: return std::numeric_limits<double>::quiet_NaN();
      case 4: return std::numeric_limits<double>::denorm_min() * (1 + byte());
      case 5: return std::ldexp(1.0 + byte() / 256.0, integer(-1074, 1023)) * (byte() & 1 ? -1.0 : 1.0);
      case 6: {
        double v;
        std::uint8_t raw[8];
        for (auto& b : raw) b = byte();
        std::memcpy(&v, raw, sizeof(v));
        return v;
      }
      case 7:
      case 8: return static_cast<double>(integer(-4, 4));
      default:
        // A value in [-2, 2) with 16 bits of resolution (most inputs: ordinary numbers).
        return (static_cast<double>((static_cast<unsigned>(byte()) << 8) | byte()) / 65536.0) * 4.0 - 2.0;
    }
  }

  /// Returns a finite double in [-scale, scale).
  double finite(double scale) {
    const double u = static_cast<double>((static_cast<unsigned>(byte()) << 8) | byte()) / 65536.0;
    return (2.0 * u - 1.0) * scale;
  }

  /// Whether every byte was used.
  bool exhausted() const { return pos_ >= size_; }

 private:
  const std::uint8_t* data_;
  std::size_t size_;
  std::size_t pos_ = 0;
};

}  // namespace pcrl::fuzz
