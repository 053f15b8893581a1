#include "server/codec/mono_request.h"

#include <cmath>
#include <cstdint>

#include "absl/strings/str_cat.h"
#include "server/codec/image_decoding.h"

namespace depth::server {

absl::StatusOr<cv::Mat> PrepareMono(const depth::v1::MonoRequest& request,
                                    const RequestLimits& limits) {
  if (!depth::v1::MapEncoding_IsValid(request.encoding())) {
    return absl::InvalidArgumentError(absl::StrCat("encoding: unknown value ", request.encoding()));
  }
  if (!(request.png16_scale() >= 0) || !std::isfinite(request.png16_scale())) {
    return absl::InvalidArgumentError("png16_scale: must be finite and >= 0");
  }
  if (!request.has_image()) return absl::InvalidArgumentError("image: missing");
  absl::StatusOr<cv::Mat> image = DecodeImage(request.image(), "image", limits.image);
  if (!image.ok()) return image.status();
  if (absl::Status fits = CheckResponseFits(1, request.encoding(), image->cols, image->rows,
                                            int64_t(request.tag().size()), limits);
      !fits.ok()) {
    return fits;
  }
  return image;
}

}  // namespace depth::server
