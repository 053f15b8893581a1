#include "client/cli/frame_source.h"

#include <filesystem>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

namespace depth::client::cli {
namespace {

namespace fs = std::filesystem;

TEST(OpenImageGlobsTest, PairsFilesInSortedOrder) {
  const fs::path dir = fs::path(::testing::TempDir()) / "globs";
  fs::create_directories(dir);
  for (const char* name : {"l2.png", "l1.png", "r1.png", "r2.png"}) {
    ASSERT_TRUE(cv::imwrite((dir / name).string(), cv::Mat(2, 2, CV_8UC1, cv::Scalar(name[1]))));
  }
  absl::StatusOr<std::unique_ptr<FrameSource>> source =
      OpenImageGlobs((dir / "l*.png").string(), (dir / "r*.png").string());
  ASSERT_TRUE(source.ok()) << source.status();
  EXPECT_EQ((*source)->size(), 2);
  for (char index : {'1', '2'}) {
    absl::StatusOr<std::optional<StereoFrame>> frame = (*source)->Next();
    ASSERT_TRUE(frame.ok() && frame->has_value());
    EXPECT_EQ((*frame)->left.format(), v1::PIXEL_FORMAT_ENCODED);
    const cv::Mat left = cv::imdecode(
        cv::Mat(1, int((*frame)->left.data().size()), CV_8UC1, (*frame)->left.mutable_data()->data()),
        cv::IMREAD_GRAYSCALE);
    EXPECT_EQ(left.at<uint8_t>(0, 0), uint8_t(index));
  }
  EXPECT_FALSE((*source)->Next()->has_value());
}

TEST(OpenImageGlobsTest, RejectsEmptyOrUnevenMatches) {
  EXPECT_EQ(OpenImageGlobs("/no/such/*.png", "/no/*.png").status().code(),
            absl::StatusCode::kInvalidArgument);
  const fs::path dir = fs::path(::testing::TempDir()) / "uneven";
  fs::create_directories(dir);
  ASSERT_TRUE(cv::imwrite((dir / "l1.png").string(), cv::Mat(2, 2, CV_8UC1)));
  EXPECT_EQ(OpenImageGlobs((dir / "l*.png").string(), (dir / "r*.png").string()).status().code(),
            absl::StatusCode::kInvalidArgument);
}

TEST(OpenVideoTest, NamesAMissingFile) {
  absl::StatusOr<std::unique_ptr<FrameSource>> source = OpenSideBySideVideo("/no/video.avi");
  EXPECT_EQ(source.status().code(), absl::StatusCode::kNotFound);
  EXPECT_NE(source.status().message().find("/no/video.avi"), std::string::npos);
}

}  // namespace
}  // namespace depth::client::cli
