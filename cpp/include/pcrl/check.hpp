#pragma once
/// \file check.hpp
/// Argument checks of the pcrl core.
///
/// PCRL_CHECK is always on: it throws std::invalid_argument (Python sees ValueError)
/// with a message naming the argument, what was expected and what was got.
/// PCRL_ASSERT guards internal invariants in debug builds only. Library code never aborts.

#include <cassert>
#include <sstream>
#include <stdexcept>
#include <string>

namespace pcrl {
namespace detail {

/// Builds the message of a failed check from stream-able parts and throws it.
template <typename... Parts>
[[noreturn]] void throw_invalid(const Parts&... parts) {
  std::ostringstream os;
  (os << ... << parts);
  throw std::invalid_argument(os.str());
}

}  // namespace detail
}  // namespace pcrl

/// Throws std::invalid_argument built from the message parts when `cond` is false.
/// Write the parts so they read "arg: expected X, got Y".
#define PCRL_CHECK(cond, ...)                                \
  do {                                                       \
    if (!(cond)) ::pcrl::detail::throw_invalid(__VA_ARGS__); \
  } while (0)

/// Debug-only check of an internal invariant.
#define PCRL_ASSERT(cond) assert(cond)
