#include "server/codec/responses.h"

#include <utility>

#include "absl/time/clock.h"
#include "proto/wire/map_codec.h"

namespace depth::server {
namespace {

double MillisSince(absl::Time start) { return absl::ToDoubleMilliseconds(absl::Now() - start); }

}  // namespace

absl::Status CompleteStereoResponse(const StereoJobResult& result, const ResponsePlan& plan,
                                    const CallTimes& times, const depth::v1::ServerInfo& info,
                                    depth::v1::StereoResponse* response) {
  const absl::Time encode_start = absl::Now();
  if (absl::Status s = FillStereoResponse(result, plan, response); !s.ok()) return s;
  depth::v1::Timings* t = response->mutable_timings();
  t->set_decode_ms(times.decode_ms);
  t->set_queue_ms(result.queue_ms);
  t->set_vfm_ms(result.vfm_ms);
  t->set_stereo_ms(result.stereo_ms);
  t->set_encode_ms(MillisSince(encode_start));
  t->set_total_ms(MillisSince(times.start));
  *response->mutable_stereo_model() = info.stereo_model();
  if (result.vfm_ms > 0) *response->mutable_vfm_model() = info.vfm_model();
  return absl::OkStatus();
}

absl::Status CompleteMonoResponse(const MonoJobResult& result, depth::v1::MapEncoding encoding,
                                  float png16_scale, const CallTimes& times,
                                  const depth::v1::ServerInfo& info,
                                  depth::v1::MonoResponse* response) {
  const absl::Time encode_start = absl::Now();
  absl::StatusOr<depth::v1::Map> mono = wire::EncodeMap(result.mono, encoding, png16_scale);
  if (!mono.ok()) return mono.status();
  *response->mutable_mono() = *std::move(mono);
  response->set_raw_min(result.raw_min);
  response->set_raw_max(result.raw_max);
  depth::v1::Timings* t = response->mutable_timings();
  t->set_decode_ms(times.decode_ms);
  t->set_queue_ms(result.queue_ms);
  t->set_vfm_ms(result.vfm_ms);
  t->set_encode_ms(MillisSince(encode_start));
  t->set_total_ms(MillisSince(times.start));
  *response->mutable_vfm_model() = info.vfm_model();
  return absl::OkStatus();
}

}  // namespace depth::server
