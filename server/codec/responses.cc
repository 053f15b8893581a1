#include "server/codec/responses.h"

#include <utility>

#include <google/protobuf/descriptor.h>

namespace depth::server {

absl::Status CompleteStereoResponse(StereoJobResult& result, const ResponsePlan& plan,
                                    const CallTimes& times, const depth::v1::ServerInfo& info,
                                    const Clock& clock, depth::v1::StereoResponse* response) {
  const absl::Time encode_start = clock.Now();
  RestoreFullSize(&result);
  if (absl::Status s = FillStereoResponse(result, plan, response); !s.ok()) return s;
  depth::v1::Timings* t = response->mutable_timings();
  t->set_decode_ms(times.decode_ms);
  t->set_queue_ms(result.queue_ms);
  t->set_vfm_ms(result.vfm_ms);
  t->set_stereo_ms(result.stereo_ms);
  t->set_encode_ms(MillisSince(clock, encode_start));
  t->set_total_ms(MillisSince(clock, times.start));
  *response->mutable_stereo_model() = info.stereo_model();
  if (result.vfm_ms > 0) *response->mutable_vfm_model() = info.vfm_model();
  return absl::OkStatus();
}

absl::Status CompleteMonoResponse(const MonoJobResult& result, depth::v1::MapEncoding encoding,
                                  float png16_scale, const CallTimes& times,
                                  const depth::v1::ServerInfo& info, const Clock& clock,
                                  depth::v1::MonoResponse* response) {
  const absl::Time encode_start = clock.Now();
  absl::StatusOr<depth::v1::Map> mono = EncodeResponseMap(result.mono, encoding, png16_scale, "mono");
  if (!mono.ok()) return mono.status();
  *response->mutable_mono() = *std::move(mono);
  response->set_raw_min(result.raw_min);
  response->set_raw_max(result.raw_max);
  depth::v1::Timings* t = response->mutable_timings();
  t->set_decode_ms(times.decode_ms);
  t->set_queue_ms(result.queue_ms);
  t->set_vfm_ms(result.vfm_ms);
  t->set_encode_ms(MillisSince(clock, encode_start));
  t->set_total_ms(MillisSince(clock, times.start));
  *response->mutable_vfm_model() = info.vfm_model();
  return absl::OkStatus();
}

void AddTimings(const depth::v1::Timings& t, double weight, depth::v1::Timings* sum) {
  // Through the descriptor, so that a stage added to Timings is summed too.
  const google::protobuf::Descriptor* descriptor = depth::v1::Timings::descriptor();
  const google::protobuf::Reflection* reflection = depth::v1::Timings::GetReflection();
  for (int i = 0; i < descriptor->field_count(); ++i) {
    const google::protobuf::FieldDescriptor* field = descriptor->field(i);
    reflection->SetDouble(sum, field,
                          reflection->GetDouble(*sum, field) + weight * reflection->GetDouble(t, field));
  }
}

}  // namespace depth::server
