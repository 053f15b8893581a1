// Configuration of the Stereo Anywhere network (test mode), with the defaults of
// the official implementation and its released checkpoints.
#ifndef DEPTH_MODEL_STEREOANYWHERE_CONFIG_H_
#define DEPTH_MODEL_STEREOANYWHERE_CONFIG_H_

#include <cstdint>

namespace depth::model {

// The largest PrepareOptions.vol_downsample the network takes (the mono
// volume aggregated at 1 / 64 of the low resolution).
inline constexpr int kMaxVolDownsample = 6;

struct StereoAnywhereConfig {
  // Features, volumes and GRU iterations run at 1 / 2^n_downsample of the
  // (padded) input resolution.
  int64_t n_downsample = 2;
  // Correlation pyramid: levels pooled by 2 along the right-pixel axis, and
  // 2 * radius + 1 samples per level around the current match.
  int64_t corr_levels = 4;
  int64_t corr_radius = 4;
  // Hidden and context channels of each of the three GRU levels.
  int64_t hidden_dim = 128;
  // Output channels of the motion encoder (including the 2 flow channels).
  int64_t encoder_output_dim = 128;
  // Depth bins of the monocular map that split the mono volume into channels.
  int64_t vol_n_masks = 8;
  // Channels of the aggregated mono volume.
  int64_t volume_channels = 8;
  // Attenuates the stereo volume behind likely mirrors / transparent surfaces.
  bool use_truncate_vol = true;
  double mirror_conf_th = 0.98;
  double mirror_attenuation = 0.9;
  // Disparity difference at which the soft left-right check halves.
  double lrc_th = 1.0;
  // Normals are taken from the low-res mono map scaled by width / normal_gain.
  double normal_gain = 10.0;
};

}  // namespace depth::model

#endif  // DEPTH_MODEL_STEREOANYWHERE_CONFIG_H_
