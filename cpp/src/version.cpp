#include "pcrl/version.hpp"

#include <omp.h>

#include <sstream>

namespace pcrl {

std::string build_info() {
  std::ostringstream os;
  os << "compiler " << __VERSION__ << "; OpenMP " << _OPENMP << " (max threads " << omp_get_max_threads()
     << "); MuJoCo ";
#ifdef PCRL_WITH_MUJOCO
  os << "on";
#else
  os << "off";
#endif
  return os.str();
}

}  // namespace pcrl
