#include "client/cli/eval_dataset.h"

#include <filesystem>
#include <fstream>
#include <limits>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "client/map_io.h"

namespace depth::client::cli {
namespace {

namespace fs = std::filesystem;

fs::path FreshDir(const std::string& name) {
  const fs::path dir = fs::path(::testing::TempDir()) / name;
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

void Touch(const fs::path& path) { std::ofstream(path.string()) << "x"; }

TEST(EvalDatasetTest, MiddleburyScenesInNameOrderWithNdispAndInfAsUnknown) {
  const fs::path dir = FreshDir("middlebury");
  for (const std::string scene : {"Piano", "Adirondack"}) {
    fs::create_directories(dir / scene);
    Touch(dir / scene / "im0.png");
    Touch(dir / scene / "im1.png");
    const cv::Mat gt = (cv::Mat_<float>(1, 3) << 12.5f, std::numeric_limits<float>::infinity(), 0);
    ASSERT_TRUE(WritePfm((dir / scene / "disp0GT.pfm").string(), gt).ok());
  }
  std::ofstream((dir / "Piano" / "calib.txt").string())
      << "cam0=[700 0 300; 0 700 200; 0 0 1]\ncam1=[700 0 310; 0 700 200; 0 0 1]\n"
         "doffs=10\nbaseline=100\nndisp=96\n";
  fs::create_directories(dir / "not_a_scene");
  absl::StatusOr<std::vector<EvalPair>> pairs = ListDataset(dir.string(), DatasetFormat::kMiddlebury);
  ASSERT_TRUE(pairs.ok()) << pairs.status();
  ASSERT_EQ(pairs->size(), 2u);
  EXPECT_EQ((*pairs)[0].name, "Adirondack");
  EXPECT_EQ((*pairs)[0].disparity_levels, 0);
  EXPECT_EQ((*pairs)[1].name, "Piano");
  EXPECT_EQ((*pairs)[1].disparity_levels, 96);
  EXPECT_EQ((*pairs)[1].right_path, (dir / "Piano" / "im1.png").string());
  absl::StatusOr<cv::Mat> gt = ReadDatasetGroundTruth((*pairs)[1], DatasetFormat::kMiddlebury);
  ASSERT_TRUE(gt.ok()) << gt.status();
  EXPECT_EQ(gt->at<float>(0), 12.5f);
  EXPECT_EQ(gt->at<float>(1), 0.f);

  fs::remove(dir / "Piano" / "im1.png");
  absl::StatusOr<std::vector<EvalPair>> missing = ListDataset(dir.string(), DatasetFormat::kMiddlebury);
  EXPECT_EQ(missing.status().code(), absl::StatusCode::kNotFound);
  EXPECT_NE(missing.status().message().find("Piano/im1.png"), std::string::npos) << missing.status();
}

TEST(EvalDatasetTest, KittiFramesTenWithDisparityTimes256) {
  const fs::path dir = FreshDir("kitti");
  for (const char* sub : {"image_2", "image_3", "disp_occ_0"}) fs::create_directories(dir / sub);
  for (const std::string id : {"000001", "000000"}) {
    Touch(dir / "image_2" / (id + "_10.png"));
    Touch(dir / "image_2" / (id + "_11.png"));  // No ground truth: not listed.
    Touch(dir / "image_3" / (id + "_10.png"));
    const cv::Mat stored = (cv::Mat_<uint16_t>(1, 2) << 0, 256 * 7 + 128);
    ASSERT_TRUE(cv::imwrite((dir / "disp_occ_0" / (id + "_10.png")).string(), stored));
  }
  absl::StatusOr<std::vector<EvalPair>> pairs = ListDataset(dir.string(), DatasetFormat::kKitti);
  ASSERT_TRUE(pairs.ok()) << pairs.status();
  ASSERT_EQ(pairs->size(), 2u);
  EXPECT_EQ((*pairs)[0].name, "000000_10");
  EXPECT_EQ((*pairs)[1].gt_path, (dir / "disp_occ_0" / "000001_10.png").string());
  absl::StatusOr<cv::Mat> gt = ReadDatasetGroundTruth((*pairs)[0], DatasetFormat::kKitti);
  ASSERT_TRUE(gt.ok()) << gt.status();
  EXPECT_EQ(gt->at<float>(0), 0.f);
  EXPECT_EQ(gt->at<float>(1), 7.5f);
}

TEST(EvalDatasetTest, BothMiddleburyLayoutsAndTheNonOccludedMask) {
  const fs::path dir = FreshDir("middlebury_layouts");
  const cv::Mat gt = (cv::Mat_<float>(1, 3) << 12.5f, 30.f, 7.f);
  for (const std::string scene : {"MiddEval3Scene", "Scene2014"}) {
    fs::create_directories(dir / scene);
    Touch(dir / scene / "im0.png");
    Touch(dir / scene / "im1.png");
    const std::string gt_name = scene == "Scene2014" ? "disp0.pfm" : "disp0GT.pfm";
    ASSERT_TRUE(WritePfm((dir / scene / gt_name).string(), gt).ok());
  }
  // 255 not occluded, 128 occluded, 0 unknown.
  ASSERT_TRUE(cv::imwrite((dir / "MiddEval3Scene" / "mask0nocc.png").string(),
                          cv::Mat((cv::Mat_<uchar>(1, 3) << 255, 128, 0))));
  absl::StatusOr<std::vector<EvalPair>> pairs = ListDataset(dir.string(), DatasetFormat::kMiddlebury);
  ASSERT_TRUE(pairs.ok()) << pairs.status();
  ASSERT_EQ(pairs->size(), 2u);
  EXPECT_EQ((*pairs)[1].gt_path, (dir / "Scene2014" / "disp0.pfm").string());
  EXPECT_EQ((*pairs)[1].nocc_path, "");
  EXPECT_EQ((*pairs)[0].nocc_path, (dir / "MiddEval3Scene" / "mask0nocc.png").string());
  absl::StatusOr<cv::Mat> nocc = NonOccludedGroundTruth((*pairs)[0], DatasetFormat::kMiddlebury, gt);
  ASSERT_TRUE(nocc.ok()) << nocc.status();
  EXPECT_EQ(nocc->at<float>(0), 12.5f);
  EXPECT_EQ(nocc->at<float>(1), 0.f);
  EXPECT_EQ(nocc->at<float>(2), 0.f);
  EXPECT_EQ(NonOccludedGroundTruth((*pairs)[0], DatasetFormat::kMiddlebury, cv::Mat(2, 2, CV_32F))
                .status().code(),
            absl::StatusCode::kDataLoss);

  fs::remove(dir / "Scene2014" / "disp0.pfm");
  absl::StatusOr<std::vector<EvalPair>> missing = ListDataset(dir.string(), DatasetFormat::kMiddlebury);
  EXPECT_EQ(missing.status().code(), absl::StatusCode::kNotFound);
  EXPECT_NE(missing.status().message().find("disp0GT.pfm (MiddEval3) or disp0.pfm"),
            std::string::npos) << missing.status();
}

TEST(EvalDatasetTest, KittiNonOccludedGroundTruthWhenPresent) {
  const fs::path dir = FreshDir("kitti_noc");
  for (const char* sub : {"image_2", "image_3", "disp_occ_0", "disp_noc_0"}) {
    fs::create_directories(dir / sub);
  }
  Touch(dir / "image_2" / "000000_10.png");
  Touch(dir / "image_3" / "000000_10.png");
  ASSERT_TRUE(cv::imwrite((dir / "disp_occ_0" / "000000_10.png").string(),
                          cv::Mat((cv::Mat_<uint16_t>(1, 2) << 512, 768))));
  ASSERT_TRUE(cv::imwrite((dir / "disp_noc_0" / "000000_10.png").string(),
                          cv::Mat((cv::Mat_<uint16_t>(1, 2) << 512, 0))));
  absl::StatusOr<std::vector<EvalPair>> pairs = ListDataset(dir.string(), DatasetFormat::kKitti);
  ASSERT_TRUE(pairs.ok()) << pairs.status();
  absl::StatusOr<cv::Mat> gt = ReadDatasetGroundTruth((*pairs)[0], DatasetFormat::kKitti);
  ASSERT_TRUE(gt.ok());
  absl::StatusOr<cv::Mat> noc = NonOccludedGroundTruth((*pairs)[0], DatasetFormat::kKitti, *gt);
  ASSERT_TRUE(noc.ok()) << noc.status();
  EXPECT_EQ(noc->at<float>(0), 2.f);
  EXPECT_EQ(noc->at<float>(1), 0.f);
}

TEST(EvalDatasetTest, EmptyFoldersAndUnknownFormatsAreNamed) {
  const fs::path dir = FreshDir("empty");
  absl::StatusOr<std::vector<EvalPair>> none = ListDataset(dir.string(), DatasetFormat::kMiddlebury);
  EXPECT_EQ(none.status().code(), absl::StatusCode::kNotFound);
  EXPECT_NE(none.status().message().find(dir.string()), std::string::npos);
  EXPECT_EQ(ListDataset(dir.string(), DatasetFormat::kKitti).status().code(),
            absl::StatusCode::kNotFound);
  EXPECT_EQ(ParseDatasetFormat("eth3d").status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(*ParseDatasetFormat("kitti"), DatasetFormat::kKitti);
  for (DatasetFormat format : {DatasetFormat::kMiddlebury, DatasetFormat::kKitti}) {
    EXPECT_EQ(*ParseDatasetFormat(DatasetFormatName(format)), format);
  }
}

}  // namespace
}  // namespace depth::client::cli
