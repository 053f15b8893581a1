#include "server/engines/sgbm_engine.h"

#include <algorithm>
#include <cmath>

#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "absl/strings/str_cat.h"
#include "server/base/lru_cache.h"
#include "server/engines/memory_model.h"
#include "server/base/resolution_key.h"

namespace depth::server {
namespace {

// SGBM reports disparities in 1/16 pixel.
constexpr float kDisparityScale = 16.0f;

// What is derived from an input size and search range: the configured matcher (OpenCV reuses its
// internal buffers across calls of the same size) and padded-view buffers.
struct SgbmMatchers {
  cv::Ptr<cv::StereoSGBM> matcher;
  int num_disparities = 0;
  // Reused buffers for the left-padded views and their disparity.
  cv::Mat padded_reference, padded_other, padded_disparity;
};

int NumDisparities(int width, const SgbmOptions& options, int requested) {
  if (requested <= 0) requested = options.max_disparity;
  const int wanted = requested > 0
                         ? requested
                         : std::max(16, int(std::ceil(width * options.max_disparity_fraction)));
  return (wanted + 15) / 16 * 16;
}

// SGBM matches 8-bit gray: RGB is converted, 16-bit pairs are stretched
// jointly (one range for both views keeps their intensities comparable).
void ToMatchingGray(const cv::Mat& left, const cv::Mat& right, cv::Mat* left_gray,
                    cv::Mat* right_gray) {
  if (left.channels() == 3) {
    cv::cvtColor(left, *left_gray, cv::COLOR_RGB2GRAY);
    cv::cvtColor(right, *right_gray, cv::COLOR_RGB2GRAY);
    return;
  }
  if (left.depth() == CV_8U) {
    *left_gray = left;
    *right_gray = right;
    return;
  }
  double lo_l, hi_l, lo_r, hi_r;
  cv::minMaxLoc(left, &lo_l, &hi_l);
  cv::minMaxLoc(right, &lo_r, &hi_r);
  const double lo = std::min(lo_l, lo_r), hi = std::max(hi_l, hi_r);
  const double scale = hi > lo ? 255.0 / (hi - lo) : 0.0;
  left.convertTo(*left_gray, CV_8U, scale, -lo * scale);
  right.convertTo(*right_gray, CV_8U, scale, -lo * scale);
}

cv::Ptr<cv::StereoSGBM> MakeMatcher(const SgbmOptions& options, int num_disparities) {
  const int block = options.block_size;
  const int channels = 1;
  return cv::StereoSGBM::create(/*minDisparity=*/0, num_disparities, block,
                                /*P1=*/8 * channels * block * block,
                                /*P2=*/32 * channels * block * block,
                                /*disp12MaxDiff=*/-1, /*preFilterCap=*/63,
                                /*uniquenessRatio=*/10, /*speckleWindowSize=*/100,
                                /*speckleRange=*/2, cv::StereoSGBM::MODE_SGBM_3WAY);
}

// Fixed-point SGBM output to float pixels; negative (invalid) becomes -1.
cv::Mat ToPixels(const cv::Mat& fixed) {
  cv::Mat out;
  fixed.convertTo(out, CV_32F, 1.0 / kDisparityScale);
  out.setTo(-1.0f, fixed < 0);
  return out;
}

class SgbmEngine final : public StereoEngine {
 public:
  explicit SgbmEngine(const SgbmOptions& options)
      : options_(options), cache_(CacheOptions(options)) {}

  absl::StatusOr<std::vector<StereoOutput>> Run(
      absl::Span<const StereoInput* const> batch) override {
    std::vector<StereoOutput> outputs;
    outputs.reserve(batch.size());
    for (const StereoInput* input : batch) {
      try {
        outputs.push_back(RunOne(*input));
      } catch (const cv::Exception& e) {
        return absl::InternalError(absl::StrCat("SGBM failed: ", e.what()));
      }
    }
    return outputs;
  }

 private:
  StereoOutput RunOne(const StereoInput& input) {
    const int width = input.left_rgb.cols, height = input.left_rgb.rows;
    const int num_disparities =
        NumDisparities(width, options_, input.max_disparity);
    // Matchers are cached per size and search range; pairs run one at a time.
    SgbmMatchers& matchers = cache_.GetOrCreate({width, height, 1, num_disparities}, [&] {
      SgbmMatchers m;
      m.num_disparities = num_disparities;
      m.matcher = MakeMatcher(options_, m.num_disparities);
      return m;
    });

    cv::Mat left_gray, right_gray;
    ToMatchingGray(input.left_rgb, input.right_rgb, &left_gray, &right_gray);

    const cv::Mat left_disp = Match(matchers, left_gray, right_gray);
    // Right-view disparities: match the mirrored pair, then mirror back.
    cv::Mat left_flipped, right_flipped, right_disp;
    cv::flip(left_gray, left_flipped, 1);
    cv::flip(right_gray, right_flipped, 1);
    cv::flip(Match(matchers, right_flipped, left_flipped), right_disp, 1);

    StereoOutput out;
    out.disparity = cv::Mat::zeros(height, width, CV_32F);
    out.confidence = cv::Mat::zeros(height, width, CV_32F);
    const float tolerance = float(options_.lr_tolerance_px);
    for (int y = 0; y < height; ++y) {
      const float* dl = left_disp.ptr<float>(y);
      const float* dr = right_disp.ptr<float>(y);
      float* disparity = out.disparity.ptr<float>(y);
      float* confidence = out.confidence.ptr<float>(y);
      for (int x = 0; x < width; ++x) {
        const float d = dl[x];
        if (d < 0) continue;  // hole: disparity 0, confidence 0
        disparity[x] = d;
        const int xr = int(std::lround(x - d));
        if (xr < 0 || xr >= width || dr[xr] < 0) continue;
        confidence[x] = std::max(0.0f, 1.0f - std::abs(d - dr[xr]) / tolerance);
      }
    }
    if (input.want_right_view) {
      out.stereo_confidence = out.confidence;
      cv::max(right_disp, 0.0f, out.disparity_right);
    }
    return out;
  }

  // SGBM cannot match the leftmost num_disparities columns; padding both
  // views on the left by that much (replicated) lets it, then we crop.
  // Returns float pixels, -1 where invalid.
  static cv::Mat Match(SgbmMatchers& matchers, const cv::Mat& reference, const cv::Mat& other) {
    const int pad = matchers.num_disparities;
    cv::copyMakeBorder(reference, matchers.padded_reference, 0, 0, pad, 0, cv::BORDER_REPLICATE);
    cv::copyMakeBorder(other, matchers.padded_other, 0, 0, pad, 0, cv::BORDER_REPLICATE);
    matchers.matcher->compute(matchers.padded_reference, matchers.padded_other,
                              matchers.padded_disparity);
    return ToPixels(matchers.padded_disparity.colRange(pad, matchers.padded_disparity.cols));
  }

  using MatcherCache = LruCache<ResolutionKey, SgbmMatchers>;

  static MatcherCache::Options CacheOptions(const SgbmOptions& options) {
    MatcherCache::Options cache;
    cache.max_entries = options.cache_capacity;
    cache.on_event = options.on_cache_event;
    return cache;
  }

  SgbmOptions options_;
  MatcherCache cache_;  // unsynchronised: an instance runs on one worker thread
};

}  // namespace

absl::StatusOr<std::unique_ptr<SgbmEngineFactory>> SgbmEngineFactory::Create(
    const SgbmOptions& options) {
  if (options.block_size < 1 || options.block_size % 2 == 0) {
    return absl::InvalidArgumentError("sgbm block_size must be odd and positive");
  }
  if (!(options.max_disparity_fraction > 0 && options.max_disparity_fraction <= 1)) {
    return absl::InvalidArgumentError("sgbm max_disparity_fraction must be in (0, 1]");
  }
  if (!(options.lr_tolerance_px > 0)) {
    return absl::InvalidArgumentError("sgbm lr_tolerance_px must be positive");
  }
  return std::unique_ptr<SgbmEngineFactory>(new SgbmEngineFactory(options));
}

absl::StatusOr<std::unique_ptr<StereoEngine>> SgbmEngineFactory::CreateInstance() {
  return std::make_unique<SgbmEngine>(options_);
}

std::optional<int64_t> SgbmEngineFactory::EstimatePeakBytes(int width, int height, int batch,
                                                            const StereoInput& options) const {
  const int range =
      NumDisparities(width, options_, options.max_disparity);
  return int64_t(batch) * SgbmPeakBytes(width, height, range, cv::getNumThreads());
}

EngineIdentity SgbmEngineFactory::Identity() const {
  EngineIdentity id;
  id.engine = "sgbm";
  id.model = options_.max_disparity > 0
                 ? absl::StrCat("opencv-sgbm-3way block=", options_.block_size,
                                " range=", options_.max_disparity, "px")
                 : absl::StrCat("opencv-sgbm-3way block=", options_.block_size,
                                " range=", options_.max_disparity_fraction, "w");
  return id;
}

}  // namespace depth::server
