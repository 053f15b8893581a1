#include "model/cpu_kernels.h"

#include <cstdlib>

namespace depth::model {

bool CpuHasAvx512() {
#if defined(__x86_64__)
  static const bool has = __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512bw") &&
                          __builtin_cpu_supports("avx512dq") && __builtin_cpu_supports("avx512vl");
  return has;
#else
  return false;
#endif
}

const char* PreferAvx512Kernels() {
  if (std::getenv("ATEN_CPU_CAPABILITY") == nullptr && CpuHasAvx512()) {
    setenv("ATEN_CPU_CAPABILITY", "avx512", /*overwrite=*/0);
  }
  const char* value = std::getenv("ATEN_CPU_CAPABILITY");
  return value == nullptr ? "" : value;
}

}  // namespace depth::model
