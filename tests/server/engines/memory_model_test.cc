#include "server/engines/memory_model.h"

#include <gtest/gtest.h>

#include <tuple>

namespace depth::server {
namespace {

int64_t Stereo(int width, int height, int batch = 1, int vol_downsample = 0,
               bool right_view = false) {
  StereoAnywhereMemoryQuery q;
  q.width = width;
  q.height = height;
  q.batch = batch;
  q.vol_downsample = vol_downsample;
  q.right_view = right_view;
  return StereoAnywherePeakBytes(q);
}

constexpr double kGB = 1e9;

// bench/memory_bench on the 24 GB development machine (seeded weights, one
// pair, 2 threads; the peak comes before the iterations): VmHWM above the
// idle process, MiB. vol_downsample >= 1 measured with the model-fidelity
// branch's depth_model_bench (stereo_peak_above_idle_mb, the same reading).
struct StereoMeasured {
  int width, height;
  const char* precision;
  int vol_downsample;
  double request_peak_mib;
};
constexpr StereoMeasured kStereoMeasured[] = {
    {512, 256, "fp32", 0, 503.3},  {512, 256, "fp32", 0, 647.3},
    {768, 384, "fp32", 0, 1843.7}, {768, 384, "fp32", 0, 1717.7},
    {1024, 512, "fp32", 0, 4978.2}, {1024, 512, "fp32", 0, 4370.2},
    {1280, 720, "fp32", 0, 9386.0}, {1280, 720, "fp32", 0, 9148.7},
    {512, 256, "bf16", 0, 507.0},  {512, 256, "bf16", 0, 571.1},
    {768, 384, "bf16", 0, 1582.5}, {768, 384, "bf16", 0, 1833.4},
    {1024, 512, "bf16", 0, 4544.3}, {1024, 512, "bf16", 0, 5392.3},
    {1280, 720, "bf16", 0, 9518.0}, {1280, 720, "bf16", 0, 8339.9},
    {512, 256, "fp32", 1, 504.9},  {768, 384, "fp32", 1, 1281.3},
    {1024, 512, "fp32", 1, 2270.3}, {1280, 720, "fp32", 1, 4842.1},
    {512, 256, "fp32", 2, 475.7},  {768, 384, "fp32", 2, 993.3},
    {1024, 512, "fp32", 2, 2170.3}, {1280, 720, "fp32", 2, 4401.9},
};
struct VfmMeasured {
  const char* encoder;
  int width, height;
  double request_peak_mib;  // both views of a pair, input size 518
};
constexpr VfmMeasured kVfmMeasured[] = {
    {"vits", 512, 256, 753.5},
    {"vits", 512, 512, 385.4},
    {"vits", 1920, 1080, 713.8},
    {"vitl", 512, 256, 1983.5},  // randomly initialised: the same shapes
};

TEST(MemoryModelTest, StereoAnywhereGrowsWithSizeAndBatchAndShrinksWithTheKnobs) {
  int64_t previous = 0;
  for (int width = 64; width <= 2048; width += 64) {
    const int64_t bytes = Stereo(width, width / 2);
    EXPECT_GT(bytes, previous) << width;
    previous = bytes;
  }
  EXPECT_GT(Stereo(512, 512), Stereo(512, 256));
  EXPECT_GT(Stereo(1024, 256), Stereo(512, 512)) << "the volumes grow with W^2";
  EXPECT_EQ(Stereo(512, 256, 3), 3 * Stereo(512, 256));
  EXPECT_EQ(Stereo(512, 256, 1, 0, /*right_view=*/true), 2 * Stereo(512, 256));
  EXPECT_LT(Stereo(1024, 512, 1, 1), Stereo(1024, 512, 1, 0));
  EXPECT_LE(Stereo(1024, 512, 1, 2), Stereo(1024, 512, 1, 1));
  // The guidance stage stays at 1/4: about half the peak remains.
  EXPECT_LT(Stereo(1920, 1080, 1, 1), Stereo(1920, 1080, 1, 0) / 2);
  // Padding to multiples of 32: sizes in one step cost the same.
  EXPECT_EQ(Stereo(481, 250), Stereo(512, 256));
}

// The estimate must cover each measured peak and stay within 80% of it: the
// allocator's fragmentation makes repeated runs of one size differ by up to
// 35% (the 256 x 512 pair: 475-647 MiB; 512 x 1024 bf16: 4544-5392 MiB).
TEST(MemoryModelTest, StereoAnywhereCountsAutocastsWeightCopiesPerPair) {
  StereoAnywhereMemoryQuery q;
  q.width = 512;
  q.height = 256;
  q.batch = 3;
  const int64_t fp32 = StereoAnywherePeakBytes(q);
  q.autocast_weight_bytes = 23'000'000;  // the seeded network's weights in 16 bits
  EXPECT_EQ(StereoAnywherePeakBytes(q), fp32 + 3 * 23'000'000);
}

TEST(MemoryModelTest, StereoAnywhereCoversItsMeasuredPeaks) {
  for (const StereoMeasured& m : kStereoMeasured) {
    const double estimate_mib =
        double(Stereo(m.width, m.height, 1, m.vol_downsample)) / (1 << 20);
    EXPECT_GE(estimate_mib, m.request_peak_mib)
        << m.width << "x" << m.height << " " << m.precision << " v" << m.vol_downsample;
    EXPECT_LE(estimate_mib, 1.8 * m.request_peak_mib)
        << m.width << "x" << m.height << " " << m.precision << " v" << m.vol_downsample;
  }
}

// Issue 19's table (depth_model_bench, fp32, 32 iterations: whole-process
// peaks, the idle process of about 0.3 GB included). Its 256 x 512 row (1.37
// GB) is left out: memory_bench measures 0.80 GB for the whole process there.
TEST(MemoryModelTest, StereoAnywhereAgreesWithTheIssueTable) {
  struct Row {
    int width, height;
    double process_peak_gb;
  };
  for (const Row& row : {Row{768, 384, 2.40}, Row{1024, 512, 5.05}, Row{1280, 720, 10.3}}) {
    const double estimate_gb = double(Stereo(row.width, row.height)) / kGB;
    EXPECT_GE(estimate_gb, row.process_peak_gb - 0.6) << row.width << "x" << row.height;
    EXPECT_LE(estimate_gb, row.process_peak_gb * 1.3) << row.width << "x" << row.height;
  }
  // The issue's 1080 x 1920 figure: about 35 GB.
  const double full_hd = double(Stereo(1920, 1080)) / kGB;
  EXPECT_GT(full_hd, 25);
  EXPECT_LT(full_hd, 50);
}

TEST(MemoryModelTest, DepthAnythingV2GrowsWithTheEncoderAndTheResizedSize) {
  EXPECT_LT(DepthAnythingV2PeakBytes("vits", 518, 512, 256, 2),
            DepthAnythingV2PeakBytes("vitb", 518, 512, 256, 2));
  EXPECT_LT(DepthAnythingV2PeakBytes("vitb", 518, 512, 256, 2),
            DepthAnythingV2PeakBytes("vitl", 518, 512, 256, 2));
  EXPECT_LT(DepthAnythingV2PeakBytes("vits", 518, 512, 512, 2),
            DepthAnythingV2PeakBytes("vits", 518, 1024, 512, 2));
  EXPECT_LT(DepthAnythingV2PeakBytes("vits", 266, 512, 256, 2),
            DepthAnythingV2PeakBytes("vits", 518, 512, 256, 2));
  EXPECT_EQ(DepthAnythingV2PeakBytes("vits", 518, 512, 256, 2),
            2 * DepthAnythingV2PeakBytes("vits", 518, 512, 256, 1));
  // Portrait and landscape resize to the same token grid.
  EXPECT_EQ(DepthAnythingV2PeakBytes("vits", 518, 256, 512, 1),
            DepthAnythingV2PeakBytes("vits", 518, 512, 256, 1));
}

TEST(MemoryModelTest, DepthAnythingV2CoversItsMeasuredPeaks) {
  for (const VfmMeasured& m : kVfmMeasured) {
    const double estimate_mib =
        double(DepthAnythingV2PeakBytes(m.encoder, 518, m.width, m.height, 2)) / (1 << 20);
    EXPECT_GE(estimate_mib, m.request_peak_mib) << m.encoder << " " << m.width << "x" << m.height;
    EXPECT_LE(estimate_mib, 1.35 * m.request_peak_mib)
        << m.encoder << " " << m.width << "x" << m.height;
  }
}

TEST(MemoryModelTest, SgbmGrowsWithRangeAndSizeAndCoversItsMeasuredPeaks) {
  EXPECT_LT(SgbmPeakBytes(640, 480, 64, 2), SgbmPeakBytes(640, 480, 128, 2));
  EXPECT_LT(SgbmPeakBytes(640, 480, 64, 2), SgbmPeakBytes(1280, 480, 64, 2));
  EXPECT_LT(SgbmPeakBytes(640, 480, 64, 1), SgbmPeakBytes(640, 480, 64, 4));
  // bench/memory_bench --network=sgbm, two threads, the default range (w/4).
  for (const auto& [width, height, mib] :
       {std::tuple{1280, 720, 41.7}, std::tuple{1920, 1080, 91.8}}) {
    const double estimate_mib = double(SgbmPeakBytes(width, height, width / 4, 2)) / (1 << 20);
    EXPECT_GE(estimate_mib, mib) << width;
    EXPECT_LE(estimate_mib, 1.35 * mib) << width;
  }
}

}  // namespace
}  // namespace depth::server
