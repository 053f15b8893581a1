// --warmup_sizes's text forms: lists, "none", the errors, the flag hooks.
#include "server/app/pair_sizes.h"

#include <gtest/gtest.h>

#include <string>

#include "absl/flags/marshalling.h"
#include "server/app/depth_server.h"

namespace depth::server {
namespace {

TEST(PairSizesTest, ListsAndNoneRoundTrip) {
  absl::StatusOr<PairSizes> parsed = ParsePairSizes("640x480,1280x720");
  ASSERT_TRUE(parsed.ok()) << parsed.status();
  ASSERT_EQ(parsed->sizes.size(), 2u);
  EXPECT_EQ(parsed->sizes[0], cv::Size(640, 480));
  EXPECT_EQ(parsed->sizes[1], cv::Size(1280, 720));
  EXPECT_EQ(PairSizesText(*parsed), "640x480,1280x720");
  parsed = ParsePairSizes("none");
  ASSERT_TRUE(parsed.ok()) << parsed.status();
  EXPECT_TRUE(parsed->sizes.empty());
  EXPECT_EQ(PairSizesText(*parsed), "none");
  // The server's default, as --help prints it.
  EXPECT_EQ(PairSizesText(PairSizes{DepthServerOptions().pipeline.warm_up.sizes}), "640x480");
}

TEST(PairSizesTest, BadEntriesAreNamed) {
  for (const char* text : {"", "640", "640x", "x480", "0x480", "640x-1", "640x480,", "640*480",
                           "640x480x3", "a x b"}) {
    const absl::StatusOr<PairSizes> parsed = ParsePairSizes(text);
    EXPECT_EQ(parsed.status().code(), absl::StatusCode::kInvalidArgument) << text;
    EXPECT_NE(parsed.status().message().find("is not WIDTHxHEIGHT"), absl::string_view::npos)
        << parsed.status();
  }
  EXPECT_NE(ParsePairSizes("640x480,64").status().message().find("'64'"), absl::string_view::npos);
}

TEST(PairSizesTest, AbseilFlagHooksParseAndPrintTheSameText) {
  PairSizes sizes;
  std::string error;
  ASSERT_TRUE(absl::ParseFlag("320x240", &sizes, &error)) << error;
  EXPECT_EQ(absl::UnparseFlag(sizes), "320x240");
  EXPECT_FALSE(absl::ParseFlag("big", &sizes, &error));
  EXPECT_NE(error.find("'big'"), std::string::npos) << error;
}

}  // namespace
}  // namespace depth::server
