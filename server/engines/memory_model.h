// Each engine's estimate of the peak memory one batch needs while it computes,
// above the process's idle size (weights, libraries and allocator state are
// not part of a request). Pure functions of the shapes: the engines expose
// them through StereoEngineFactory / MonoEngineFactory::EstimatePeakBytes,
// admission (server/scheduling/memory_budget.h) reserves what they say, bench/memory_bench prints them beside
// measured peaks (VmHWM) so the coefficients below stay checked.
//
// Every estimate is linear in the batch: a batch of n items needs n times one
// item's estimate, which is what lets the batcher cut batches by summing.
#ifndef DEPTH_SERVER_ENGINES_MEMORY_MODEL_H_
#define DEPTH_SERVER_ENGINES_MEMORY_MODEL_H_

#include <cstdint>
#include <string>

namespace depth::server {

struct StereoAnywhereMemoryQuery {
  // The size the network runs at (after any inference scale), unpadded.
  int width = 0;
  int height = 0;
  int batch = 1;
  // The mono volume's hourglass at 1 / 2^vol_downsample of the 1/4 size.
  int vol_downsample = 0;
  // The right view runs the mirrored pair in the same batch: twice the work.
  bool right_view = false;
  // 16-bit autocast: the weights' 16-bit copies autocast keeps while the
  // batch runs (their bytes; 0 in fp32). Counted once per pair so that the
  // estimate stays linear in the batch (an over-estimate for larger batches).
  int64_t autocast_weight_bytes = 0;
};

// Stereo Anywhere (model/stereoanywhere), sizes padded to multiples of 32,
// V = batch x H/4 x W/4 x W/4 (one 1/4-resolution correlation volume): the
// largest of
//   the hourglass stage: fp32 volumes around the hourglass (stereo volume,
//   the mono volume, pyramids) + the 8-channel hourglass volumes at 1/4
//   (masked mono volume, its permuted copy, the upsampled 16-channel 1/8
//   volume, convolution temporaries) divided by 8^vol_downsample;
//   the guidance stage: the classified volumes at 1/4 and the softmax /
//   entropy temporaries of the coarse disparities and confidences;
//   the encoder stage: the feature and context encoders per padded pixel.
// The same at every precision (see memory_model.cc), plus the autocast
// weight copies.
int64_t StereoAnywherePeakBytes(const StereoAnywhereMemoryQuery& query);

// Depth Anything v2 on `images` images of width x height, resized to cover
// input_size x input_size (multiples of 14, REFERENCE.md section 2): patch
// tokens x embedding width x a measured constant (the ViT's activations and
// the DPT head built from its four intermediate layers; the attention runs in
// row blocks, so nothing grows with tokens^2), plus the raw map at the input
// size. Measured in fp32; reduced precisions are costed the same.
// `encoder` is "vits", "vitb" or "vitl" (anything else is costed as vitl).
int64_t DepthAnythingV2PeakBytes(const std::string& encoder, int input_size, int width,
                                 int height, int images);

// OpenCV's 3-way SGBM from both views (sgbm_engine.cc), per pair: each
// matcher's per-thread cost rows (num_disparities x width x 2 bytes for the
// cost and the aggregated cost of a few rows) and its full-size disparity,
// plus the engine's grey, disparity and confidence maps.
int64_t SgbmPeakBytes(int width, int height, int num_disparities, int threads);

}  // namespace depth::server

#endif  // DEPTH_SERVER_ENGINES_MEMORY_MODEL_H_
