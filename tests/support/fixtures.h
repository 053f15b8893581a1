// Locating ../shared (the fixtures every test may use) from the repository root.
#ifndef DEPTH_TESTS_SUPPORT_FIXTURES_H_
#define DEPTH_TESTS_SUPPORT_FIXTURES_H_

#include <filesystem>
#include <string>

#include <gtest/gtest.h>

#include "tests/support/build_paths.h"

namespace depth::testing {

// The shared folder beside the checkout, or "" when it is absent.
inline std::string SharedDir() {
  const std::filesystem::path dir =
      std::filesystem::path(SourceDir()).parent_path() / "shared";
  return std::filesystem::is_directory(dir) ? dir.string() : std::string();
}

// Path of a file under shared/fixtures/stereoanywhere/, or "" when absent.
inline std::string StereoAnywhereFixture(const std::string& name) {
  const std::string shared = SharedDir();
  if (shared.empty()) return "";
  const auto path =
      std::filesystem::path(shared) / "fixtures" / "stereoanywhere" / name;
  return std::filesystem::exists(path) ? path.string() : std::string();
}

// Path of an executable built into <build>/bin.
inline std::string BuiltBinary(const std::string& name) {
  return (std::filesystem::path(BinaryDir()) / "bin" / name).string();
}

}  // namespace depth::testing

// Skips the current test, saying why, when a shared fixture is missing.
#define DEPTH_REQUIRE_FIXTURE(var, name)                                    \
  const std::string var = ::depth::testing::StereoAnywhereFixture(name);    \
  if (var.empty())                                                          \
  GTEST_SKIP() << "../shared/fixtures/stereoanywhere/" << name              \
               << " is absent (a fresh clone without shared/): skipped"

#endif  // DEPTH_TESTS_SUPPORT_FIXTURES_H_
