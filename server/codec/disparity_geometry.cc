#include "server/codec/disparity_geometry.h"

namespace depth::server {

void MaskBelowConfidence(const cv::Mat& confidence, float min_confidence, cv::Mat* disparity) {
  // Not in place: the engine's disparity may be shared with other outputs.
  cv::Mat masked = disparity->clone();
  masked.setTo(0.0f, confidence < min_confidence);
  *disparity = masked;
}

}  // namespace depth::server
