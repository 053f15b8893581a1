#include "server/engines/memory_model.h"

#include <algorithm>
#include <cmath>

#include "model/stereoanywhere/config.h"

namespace depth::server {
namespace {

int64_t RoundUp(int64_t x, int64_t multiple) { return (x + multiple - 1) / multiple * multiple; }

// The network's peak is the largest of three stages' (their memory is
// reused between them), each including the allocator's fragmentation of its blocks
// as bench/memory_bench measures it. Precision does not enter: the volumes
// stay fp32 by design and the 3D convolutions under autocast too (measured:
// bf16 peaks equal fp32 ones within 3%).
//
// The hourglass stage, at its last aggregation at 1/4, in units of
// V x 4 bytes: one-channel fp32 volumes around the hourglass (the stereo
// volume, the mono volume, the classified disparity / confidence volumes
// (with vol_downsample interpolated back to 1/4), pyramids and softmax
// temporaries) ...
constexpr double kFp32VolumesOutsideHourglass = 14;
// ... plus the 8-channel hourglass volumes (units of 8 V elements at
// vol_downsample 0; / 8^v): the masked mono volume, its permuted copy, the
// 16-channel 1/8 volume upsampled to 1/4 (two units), the two halves of the
// 1x1x1 convolution and the normalisation / activation / 3x3x3 convolution
// outputs. Measured in all: 126-169 units from 256 x 512 to 720 x 1280
// (one size varies by up to 25% between runs).
constexpr double kHourglassVolumes = 20;
// The guidance stage after the hourglass, in units of V x 4 bytes: the
// classified volumes at 1/4 and the softmax / expectation / entropy
// temporaries of the coarse disparities and confidences of both views. It is
// the peak with vol_downsample >= 1 on wide pairs (measured 67-71 units at
// 512 x 1024 and 720 x 1280).
constexpr double kGuidanceVolumes = 75;
// The encoder stage, per padded input pixel: both views' feature encoder and
// the context encoder at 1/2 and 1/4 (instance / batch norm and residual
// temporaries). It is the peak with vol_downsample >= 1 on small pairs
// (measured 3.9-4.3 KB per pixel at 256 x 512 and 384 x 768).
constexpr double kEncoderBytesPerPixel = 4800;
// Per pair, whatever the size: the intra-op threads' workspaces and the
// allocator arenas' slack. The same 256 x 512 pair measured 475-647 MiB
// across runs (32 iterations on a quieter machine gave the most).
constexpr double kPerPairBytes = 128.0 * (1 << 20);

// Depth Anything v2 encoders' embedding width.
int64_t VitDim(const std::string& encoder) {
  if (encoder == "vits") return 384;
  if (encoder == "vitb") return 768;
  return 1024;
}
// Peak bytes per patch token and embedding channel of one image: measured
// (bench/memory_bench, input size 518, fp32) 370-390 for vits at 1370-2739
// tokens and vitl at 2739, with a margin. The attention runs in row blocks
// (model/depth_anything_v2/row_products), so nothing grows with tokens^2.
constexpr double kVfmBytesPerTokenChannel = 420;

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
  const double hourglass_scale = std::pow(8.0, -std::clamp(q.vol_downsample, 0, model::kMaxVolDownsample));
  const double volume_stage =
      (kFp32VolumesOutsideHourglass + kHourglassVolumes * 8 * hourglass_scale) * volume * 4;
  const double guidance_stage = kGuidanceVolumes * volume * 4;
  const double encoder_stage = kEncoderBytesPerPixel * double(batch * padded_h * padded_w);
  return int64_t(std::ceil(std::max({volume_stage, guidance_stage, encoder_stage}) +
                           kPerPairBytes * double(batch))) +
         std::max<int64_t>(q.autocast_weight_bytes, 0) * std::max(q.batch, 1);
}

int64_t DepthAnythingV2PeakBytes(const std::string& encoder, int input_size, int width,
                                 int height, int images) {
  // The lower-bound resize to multiples of 14 (REFERENCE.md section 2.2).
  const double s = std::max(double(input_size) / std::max(height, 1),
                            double(input_size) / std::max(width, 1));
  const auto side = [&](int x) {
    return std::max<int64_t>(RoundUp(int64_t(std::ceil(s * x)), 14), RoundUp(input_size, 14));
  };
  const double tokens = double(side(width) / 14) * double(side(height) / 14) + 1;
  const double per_image = kVfmBytesPerTokenChannel * double(VitDim(encoder)) * tokens +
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

}  // namespace depth::server
