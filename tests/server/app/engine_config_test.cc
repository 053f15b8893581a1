// --stereo_engine's text forms: parse/print round trips, the error for a bad
// value, and the Abseil flag hooks depth_server's flag uses.
#include <gtest/gtest.h>

#include <string>

#include "absl/flags/marshalling.h"
#include "server/app/depth_server.h"
#include "server/app/engine_config.h"

namespace depth::server {
namespace {

TEST(StereoEngineKindTest, NamesRoundTrip) {
  for (StereoEngineKind kind :
       {StereoEngineKind::kAuto, StereoEngineKind::kSgbm, StereoEngineKind::kStereoAnywhere}) {
    const absl::StatusOr<StereoEngineKind> parsed =
        ParseStereoEngineKind(StereoEngineKindName(kind));
    ASSERT_TRUE(parsed.ok()) << parsed.status();
    EXPECT_EQ(*parsed, kind);
  }
  EXPECT_EQ(StereoEngineKindName(StereoEngineKind::kAuto), "auto");
  EXPECT_EQ(StereoEngineKindName(StereoEngineKind::kSgbm), "sgbm");
  EXPECT_EQ(StereoEngineKindName(StereoEngineKind::kStereoAnywhere), "stereoanywhere");
  EXPECT_EQ(DepthServerOptions().stereo_engine, StereoEngineKind::kAuto);
}

TEST(StereoEngineKindTest, BadNamesNameTheFlagAndTheAcceptedValues) {
  for (const char* text : {"", "SGBM", "raft", "stereo_anywhere"}) {
    const absl::StatusOr<StereoEngineKind> kind = ParseStereoEngineKind(text);
    ASSERT_FALSE(kind.ok()) << "'" << text << "'";
    EXPECT_EQ(kind.status().code(), absl::StatusCode::kInvalidArgument);
    EXPECT_EQ(std::string(kind.status().message()),
              "--stereo_engine: unknown engine '" + std::string(text) +
                  "' (auto, sgbm, stereoanywhere)");
  }
}

TEST(StereoEngineKindTest, AbseilFlagHooksParseAndPrintTheSameText) {
  StereoEngineKind kind = StereoEngineKind::kAuto;
  std::string error;
  ASSERT_TRUE(absl::ParseFlag("sgbm", &kind, &error)) << error;
  EXPECT_EQ(kind, StereoEngineKind::kSgbm);
  EXPECT_EQ(absl::UnparseFlag(kind), "sgbm");
  EXPECT_FALSE(absl::ParseFlag("nonsense", &kind, &error));
  EXPECT_EQ(error, "--stereo_engine: unknown engine 'nonsense' (auto, sgbm, stereoanywhere)");
  EXPECT_EQ(kind, StereoEngineKind::kSgbm) << "a refused value leaves the flag as it was";
}

}  // namespace
}  // namespace depth::server
