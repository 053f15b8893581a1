#include "model/cpu_kernels.h"

#include <gtest/gtest.h>

#include <cstdlib>
#include <string>

namespace depth::model {
namespace {

bool HasAvx512() {
  return __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512bw") &&
         __builtin_cpu_supports("avx512dq") && __builtin_cpu_supports("avx512vl");
}

TEST(CpuKernelsTest, Avx512IsChosenOnlyWhereTheCpuHasItAndNotOverAUsersChoice) {
  unsetenv("ATEN_CPU_CAPABILITY");
  EXPECT_EQ(std::string(PreferAvx512Kernels()), HasAvx512() ? "avx512" : "");
  setenv("ATEN_CPU_CAPABILITY", "avx2", /*overwrite=*/1);
  EXPECT_EQ(std::string(PreferAvx512Kernels()), "avx2");
  EXPECT_EQ(std::string(std::getenv("ATEN_CPU_CAPABILITY")), "avx2");
  unsetenv("ATEN_CPU_CAPABILITY");
}

}  // namespace
}  // namespace depth::model
