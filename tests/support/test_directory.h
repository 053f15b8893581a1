// A scratch directory of its own for the running test.
#ifndef DEPTH_TESTS_SUPPORT_TEST_DIRECTORY_H_
#define DEPTH_TESTS_SUPPORT_TEST_DIRECTORY_H_

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <string>

namespace depth::testing {

// An empty directory under gtest's TempDir() named after this process and the
// running test (suite and name, so parallel ctest runs never share one);
// whatever an earlier run left there is removed first.
inline std::filesystem::path FreshTestDirectory() {
  const ::testing::TestInfo* test = ::testing::UnitTest::GetInstance()->current_test_info();
  std::string name = "depth_" + std::to_string(getpid()) + "_" + test->test_suite_name() + "." +
                     test->name();
  for (char& c : name) {
    if (c == '/') c = '_';  // parameterised suites and tests
  }
  const std::filesystem::path dir = std::filesystem::path(::testing::TempDir()) / name;
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir;
}

}  // namespace depth::testing

#endif  // DEPTH_TESTS_SUPPORT_TEST_DIRECTORY_H_
