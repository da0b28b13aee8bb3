#pragma once
// Small helpers shared by the Catch2 tests of the pcrl core.

#include <stdexcept>
#include <string>

namespace pcrl::test {

/// Returns whether calling `f` throws std::invalid_argument whose message contains `needle`.
template <typename F>
bool throws_with(F&& f, const std::string& needle) {
  try {
    f();
  } catch (const std::invalid_argument& e) {
    return std::string(e.what()).find(needle) != std::string::npos;
  }
  return false;
}

}  // namespace pcrl::test
