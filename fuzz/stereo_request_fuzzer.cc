// A StereoRequest parsed from arbitrary bytes, validated and decoded as the
// service does: every outcome is OK or a status, and an OK job is consistent.
#include <cstddef>
#include <cstdint>
#include <cstdlib>

#include "server/codec/stereo_request.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  depth::v1::StereoRequest request;
  if (!request.ParseFromArray(data, int(size))) return 0;
  depth::server::RequestLimits limits;
  limits.image.max_pixels = 512 * 512;
  const absl::StatusOr<depth::server::PreparedStereo> prepared =
      depth::server::PrepareStereo(request, request.options(), limits);
  if (!prepared.ok()) return 0;
  const depth::server::StereoInput& input = prepared->job.input;
  // RGB pairs, or gray pairs (8 or 16 bits) with RGB copies for the VFM.
  const int type = input.left_rgb.type();
  const bool gray = type == CV_8UC1 || type == CV_16UC1;
  const bool consistent =
      (type == CV_8UC3 || gray) && input.right_rgb.type() == type &&
      (!gray || prepared->job.vfm_left_rgb.type() == CV_8UC3) &&
      input.left_rgb.size() == input.right_rgb.size() &&
      uint64_t(input.left_rgb.total()) <= limits.image.max_pixels &&
      (input.mono_left.empty() || input.mono_left.size() == input.left_rgb.size()) &&
      input.iterations >= 0 && uint32_t(input.iterations) <= limits.max_iterations;
  if (!consistent) std::abort();
  return 0;
}
