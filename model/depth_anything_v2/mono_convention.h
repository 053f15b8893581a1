// Which Depth Anything v2 pre- and post-processing a prediction follows.
//
// kStereoAnywhere: Stereo Anywhere's copy, which its stereo network was
//   trained with: torch bicubic resize (align_corners=false) of the float
//   image, the DPT head's last upsampling and the resize back to the image
//   with bilinear align_corners=false.
// kUpstream: Depth-Anything-V2's own infer_image: OpenCV INTER_CUBIC resize of
//   the float image, the same two upsamplings with align_corners=true.
// Both take the lower-bound multiple-of-14 size and ImageNet normalisation.
#ifndef DEPTH_MODEL_DEPTH_ANYTHING_V2_MONO_CONVENTION_H_
#define DEPTH_MODEL_DEPTH_ANYTHING_V2_MONO_CONVENTION_H_

namespace depth::model {

enum class MonoConvention { kStereoAnywhere, kUpstream };

// "stereo_anywhere" / "upstream", as reported to clients.
inline const char* MonoConventionName(MonoConvention convention) {
  return convention == MonoConvention::kUpstream ? "upstream" : "stereo_anywhere";
}

}  // namespace depth::model

#endif  // DEPTH_MODEL_DEPTH_ANYTHING_V2_MONO_CONVENTION_H_
