#include "pcrl/version.hpp"

#ifdef PCRL_WITH_OPENMP
#include <omp.h>
#endif

#include <sstream>

#include "pcrl/parallel.hpp"

namespace pcrl {

std::string build_info() {
  // Compiler, the thread pool's default count (and where it comes from), MuJoCo.
  std::ostringstream os;
  os << "compiler " << __VERSION__ << "; threads: pcrl pool (max threads " << max_threads();
#ifdef PCRL_WITH_OPENMP
  os << ", from OpenMP " << _OPENMP;
#else
  os << ", from the hardware";
#endif
  os << "); MuJoCo ";
#ifdef PCRL_WITH_MUJOCO
  os << "on";
#else
  os << "off";
#endif
  return os.str();
}

}  // namespace pcrl
