#pragma once
/// \file version.hpp
/// The version of the pcrl core and what it was built with.

#include <string>

namespace pcrl {

/// Returns a one-line description of the build: compiler, the thread pool's default thread count
/// (and whether OpenMP supplies it) and MuJoCo support.
std::string build_info();

}  // namespace pcrl
