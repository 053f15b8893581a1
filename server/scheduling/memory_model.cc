#include "server/scheduling/memory_model.h"

#include <algorithm>
#include <cmath>

#include "absl/strings/str_format.h"

namespace depth::server {
namespace {

int64_t RoundUp(int64_t x, int64_t multiple) { return (x + multiple - 1) / multiple * multiple; }

// Live one-channel fp32 volumes (units of V x 4 bytes) at the peak, which is
// the hourglass's last aggregation at 1/4: the stereo volume, the mono volume
// and the classifier / softmax / pyramid temporaries around them.
constexpr double kFp32VolumesOutsideHourglass = 14;
// Live 8-channel hourglass volumes at that point (units of 8 V elements):
// the masked mono volume, its permuted copy, the 16-channel 1/8 volume
// upsampled to 1/4 (two units), the two halves of the 1x1x1 convolution and
// the normalisation / activation / 3x3x3 convolution outputs; the rest of the
// measured peak is the allocator's fragmentation of these blocks.
constexpr double kHourglassVolumes = 17;
// Bytes per padded input pixel (fp32) of the encoders at 1/2 and 1/4 (both
// views' feature encoder, the context encoder, the GRU states and the
// full-resolution outputs); scales with the compute dtype.
constexpr double kEncoderBytesPerPixel = 200;

// Depth Anything v2 encoders: embedding width and DPT head features.
struct VitShape {
  int64_t dim;
  int64_t head_features;
};
VitShape VitFor(const std::string& encoder) {
  if (encoder == "vits") return {384, 64};
  if (encoder == "vitb") return {768, 128};
  return {1024, 256};
}
// Token activations: the residual stream, the 4x MLP hidden layer and the
// four intermediate layers kept for the head.
constexpr double kTokenVectorsPerDim = 12;
// The DPT head's fused maps (features channels at 1/14 .. 1/2 of the resized
// image) and its last convolutions at the resized size, per resized pixel and
// feature channel.
constexpr double kHeadBytesPerPixelFeature = 2.8;

// SGBM 3-way keeps, per worker thread, cost and aggregated-cost rows of
// width x num_disparities 16-bit values for a few rows at a time; the full
// images: the grey views, the fixed-point and float disparities of both
// views and the confidence.
constexpr double kSgbmCostRowsPerThread = 2;
constexpr double kSgbmBytesPerPixel = 38;

}  // namespace

int64_t StereoAnywherePeakBytes(const StereoAnywhereMemoryQuery& q) {
  const int64_t padded_w = RoundUp(std::max(q.width, 1), 32);
  const int64_t padded_h = RoundUp(std::max(q.height, 1), 32);
  const int64_t batch = int64_t(std::max(q.batch, 1)) * (q.right_view ? 2 : 1);
  const int64_t low_w = padded_w / 4, low_h = padded_h / 4;
  const double volume = double(batch) * double(low_h) * double(low_w) * double(low_w);
  const double hourglass_scale = std::pow(8.0, -std::clamp(q.vol_downsample, 0, 4));
  const double compute_bytes = std::clamp(q.compute_bytes, 1, 4);
  const double bytes =
      kFp32VolumesOutsideHourglass * volume * 4 +
      kHourglassVolumes * 8 * volume * hourglass_scale * compute_bytes +
      kEncoderBytesPerPixel * double(batch * padded_h * padded_w) * compute_bytes / 4;
  return int64_t(std::ceil(bytes));
}

int64_t DepthAnythingV2PeakBytes(const std::string& encoder, int input_size, int width,
                                 int height, int images, int compute_bytes) {
  const VitShape vit = VitFor(encoder);
  // The lower-bound resize to multiples of 14 (REFERENCE.md section 2.2).
  const double s = std::max(double(input_size) / std::max(height, 1),
                            double(input_size) / std::max(width, 1));
  const auto side = [&](int x) {
    return std::max<int64_t>(RoundUp(int64_t(std::ceil(s * x)), 14), RoundUp(input_size, 14));
  };
  const int64_t resized_w = width >= height ? side(width) : side(height);
  const int64_t resized_h = width >= height ? side(height) : side(width);
  const double tokens = double(resized_w / 14) * double(resized_h / 14) + 1;
  const double bytes_per = std::clamp(compute_bytes, 1, 4);
  // The attention runs in row blocks (model/depth_anything_v2/row_products):
  // measured peaks grow with the tokens, not their square.
  const double per_image =
      kTokenVectorsPerDim * double(vit.dim) * tokens * bytes_per +
      kHeadBytesPerPixelFeature * double(vit.head_features) * double(resized_w * resized_h) *
          bytes_per +
      // The raw map back at the input size, in fp32.
      double(width) * double(height) * 4;
  return int64_t(std::ceil(per_image)) * std::max(images, 1);
}

int64_t SgbmPeakBytes(int width, int height, int num_disparities, int threads) {
  // The engine pads each view on the left by the search range.
  const double padded_w = double(width) + num_disparities;
  const double cost_rows =
      kSgbmCostRowsPerThread * padded_w * double(num_disparities) * 2 * std::max(threads, 1);
  return int64_t(std::ceil(2 * cost_rows + kSgbmBytesPerPixel * padded_w * height));
}

LargestFit LargestSizeWithin(int64_t budget_bytes, int aspect_width, int aspect_height,
                             const std::function<int64_t(int, int)>& estimate) {
  const double aspect = double(std::max(aspect_width, 1)) / std::max(aspect_height, 1);
  const auto size_for = [aspect](int height) {
    return LargestFit{std::max(1, int(std::lround(height * aspect))), height};
  };
  // Estimates grow with the size: bisect the height.
  int lo = 0, hi = 1;
  while (hi < (1 << 16) && estimate(size_for(hi).width, hi) <= budget_bytes) {
    lo = hi;
    hi *= 2;
  }
  if (lo == 0 && estimate(size_for(1).width, 1) > budget_bytes) return {};
  while (hi - lo > 1) {
    const int mid = lo + (hi - lo) / 2;
    if (estimate(size_for(mid).width, mid) <= budget_bytes) {
      lo = mid;
    } else {
      hi = mid;
    }
  }
  return lo == 0 ? LargestFit{} : size_for(lo);
}

std::string FormatBytes(int64_t bytes) {
  if (bytes >= (int64_t{1} << 30)) return absl::StrFormat("%.2f GiB", double(bytes) / (1 << 30));
  return absl::StrFormat("%.0f MiB", double(bytes) / (1 << 20));
}

}  // namespace depth::server
