// Where this build's sources and outputs are. CMake writes them into one
// generated file (build_paths.cc.in), so that no other test object embeds an
// absolute path and ccache can share those objects between clones.
#ifndef DEPTH_TESTS_SUPPORT_BUILD_PATHS_H_
#define DEPTH_TESTS_SUPPORT_BUILD_PATHS_H_

namespace depth::testing {

// The repository root.
const char* SourceDir();
// The CMake build directory (executables are in its bin/).
const char* BinaryDir();

}  // namespace depth::testing

#endif  // DEPTH_TESTS_SUPPORT_BUILD_PATHS_H_
