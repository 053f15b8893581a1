#include "tests/client/fake_depth_service.h"

#include <chrono>
#include <cmath>
#include <optional>
#include <thread>

#include <grpcpp/health_check_service_interface.h>
#include <grpcpp/security/server_credentials.h>
#include <grpcpp/server_builder.h>
#include <opencv2/imgcodecs.hpp>

#include "absl/strings/str_cat.h"
#include "client/file_bytes.h"
#include "proto/wire/map_codec.h"
#include "tests/support/build_paths.h"

namespace depth::client::testing {
namespace {

cv::Mat Pattern(int width, int height, float (*value)(int x, int y, int w, int h)) {
  cv::Mat map(height, width, CV_32FC1);
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) map.at<float>(y, x) = value(x, y, width, height);
  }
  return map;
}

cv::Size ImageSize(const v1::Image& image) {
  if (image.format() == v1::PIXEL_FORMAT_RGB8 || image.format() == v1::PIXEL_FORMAT_GRAY8) {
    return cv::Size(image.width(), image.height());
  }
  const cv::Mat decoded = cv::imdecode(
      cv::Mat(1, static_cast<int>(image.data().size()), CV_8UC1,
              const_cast<char*>(image.data().data())),
      cv::IMREAD_COLOR);
  return decoded.size();
}

cv::Mat MonoFromWire(const v1::MonoMap& map) {
  return cv::Mat(map.height(), map.width(), CV_32FC1, const_cast<char*>(map.data().data()))
      .clone();
}

bool Wants(const v1::StereoOptions& options, v1::Output output) {
  if (options.outputs().empty()) {
    return output == v1::OUTPUT_DISPARITY || output == v1::OUTPUT_CONFIDENCE ||
           (output == v1::OUTPUT_DEPTH && options.focal_baseline() > 0);
  }
  for (int o : options.outputs()) {
    if (o == output) return true;
  }
  return false;
}

// Depth and points of a calibrated request by the rectified-pair formulas
// (Z = fx |T| / (d + doffs)); a raw calibration gets an identity
// rectification with the left camera as P1.
void AnswerGeometry(const v1::StereoCalibration& c, const cv::Mat& disparity,
                    const v1::StereoOptions& options, v1::StereoResponse* response) {
  const double fx = c.left().fx(), fy = c.left().fy(), cx = c.left().cx(), cy = c.left().cy();
  const double doffs = c.rectified() ? c.right().cx() - cx : 0.0;
  const double baseline = std::sqrt(c.translation(0) * c.translation(0) +
                                    c.translation(1) * c.translation(1) +
                                    c.translation(2) * c.translation(2));
  cv::Mat depth(disparity.size(), CV_32FC1), points(disparity.size(), CV_32FC3);
  for (int y = 0; y < disparity.rows; ++y) {
    for (int x = 0; x < disparity.cols; ++x) {
      const float z = static_cast<float>(fx * baseline / (disparity.at<float>(y, x) + doffs));
      depth.at<float>(y, x) = z;
      points.at<cv::Vec3f>(y, x) = cv::Vec3f(static_cast<float>((x - cx) * z / fx),
                                             static_cast<float>((y - cy) * z / fy), z);
    }
  }
  if (Wants(options, v1::OUTPUT_DEPTH)) {
    *response->mutable_depth() = *wire::EncodeMap(depth, options.encoding(), options.png16_scale());
  }
  if (Wants(options, v1::OUTPUT_POINT_CLOUD)) {
    *response->mutable_point_cloud() = *wire::EncodeMap(points, options.encoding(), 0);
  }
  if (c.rectified()) return;
  v1::Rectification& r = *response->mutable_rectification();
  for (int i = 0; i < 9; ++i) {
    r.add_r1(i % 4 == 0);
    r.add_r2(i % 4 == 0);
  }
  for (double v : {fx, 0.0, cx, 0.0, 0.0, fy, cy, 0.0, 0.0, 0.0, 1.0, 0.0}) r.add_p1(v);
  for (double v : {fx, 0.0, cx, -fx * baseline, 0.0, fy, cy, 0.0, 0.0, 0.0, 1.0, 0.0}) r.add_p2(v);
  for (double v : {1.0, 0.0, 0.0, -cx, 0.0, 1.0, 0.0, -cy, 0.0, 0.0, 0.0, fx, 0.0, 0.0,
                   1.0 / baseline, 0.0}) {
    r.add_q(v);
  }
  r.set_width(disparity.cols);
  r.set_height(disparity.rows);
}

// Answers one frame with the deterministic maps in the requested encoding.
grpc::Status Answer(const v1::StereoRequest& request, const v1::StereoOptions& options,
                    const v1::StereoCalibration* calibration, v1::StereoResponse* response) {
  const cv::Size size = ImageSize(request.left());
  if (size.empty() || size != ImageSize(request.right())) {
    return grpc::Status(grpc::StatusCode::INVALID_ARGUMENT, "undecodable or mismatched images");
  }
  const int w = size.width, h = size.height;
  const cv::Mat disparity = FakeDepthService::Disparity(w, h);
  const bool client_mono = request.has_mono_left();
  const cv::Mat mono_left =
      client_mono ? MonoFromWire(request.mono_left()) : FakeDepthService::MonoLeft(w, h);
  const cv::Mat mono_right =
      client_mono ? MonoFromWire(request.mono_right()) : FakeDepthService::MonoRight(w, h);
  const std::pair<v1::Output, std::pair<v1::Map*, cv::Mat>> maps[] = {
      {v1::OUTPUT_DISPARITY, {response->mutable_disparity(), disparity}},
      {v1::OUTPUT_CONFIDENCE, {response->mutable_confidence(), FakeDepthService::Confidence(w, h)}},
      {v1::OUTPUT_SCALED_MONO_LEFT, {response->mutable_scaled_mono_left(), mono_left * 10}},
      {v1::OUTPUT_SCALED_MONO_RIGHT, {response->mutable_scaled_mono_right(), mono_right * 10}},
      {v1::OUTPUT_MONO_LEFT, {response->mutable_mono_left(), mono_left}},
      {v1::OUTPUT_MONO_RIGHT, {response->mutable_mono_right(), mono_right}},
      {v1::OUTPUT_DEPTH, {response->mutable_depth(), options.focal_baseline() / disparity}},
      {v1::OUTPUT_DISPARITY_RIGHT, {response->mutable_disparity_right(), disparity + 0.5}},
      {v1::OUTPUT_STEREO_CONFIDENCE,
       {response->mutable_stereo_confidence(), FakeDepthService::Confidence(w, h) * 0.5}},
  };
  for (const auto& [output, target] : maps) {
    if (!Wants(options, output)) continue;
    *target.first = *wire::EncodeMap(target.second, options.encoding(), options.png16_scale());
  }
  if (calibration != nullptr) AnswerGeometry(*calibration, disparity, options, response);
  response->set_tag(request.tag());
  response->set_iterations_run(options.iterations() > 0 ? options.iterations() : 32);
  response->mutable_stereo_model()->set_engine("fake");
  response->mutable_timings()->set_total_ms(1.5);
  return grpc::Status::OK;
}

}  // namespace

cv::Mat FakeDepthService::Disparity(int width, int height) {
  return Pattern(width, height, [](int x, int, int, int) { return 1.0f + x % 16; });
}

cv::Mat FakeDepthService::Confidence(int width, int height) {
  return Pattern(width, height, [](int x, int, int, int) { return x % 2 ? 0.75f : 0.25f; });
}

cv::Mat FakeDepthService::MonoLeft(int width, int height) {
  return Pattern(width, height, [](int x, int, int w, int) { return float(x) / w; });
}

cv::Mat FakeDepthService::MonoRight(int width, int height) {
  return Pattern(width, height, [](int, int y, int, int h) { return float(y) / h; });
}

void FakeDepthService::FailNext(int count, grpc::StatusCode code, const std::string& message) {
  std::lock_guard<std::mutex> lock(mu_);
  failures_left_ = count;
  failure_code_ = code;
  failure_message_ = message;
}

void FakeDepthService::SetDelayMs(int delay_ms) {
  std::lock_guard<std::mutex> lock(mu_);
  delay_ms_ = delay_ms;
}

void FakeDepthService::AllowStreamAnswers(int count) {
  {
    std::lock_guard<std::mutex> lock(mu_);
    stream_answers_allowed_ = count;
  }
  stream_gate_.notify_all();
}

int FakeDepthService::calls() const {
  std::lock_guard<std::mutex> lock(mu_);
  return calls_;
}

int FakeDepthService::stream_frames() const {
  std::lock_guard<std::mutex> lock(mu_);
  return stream_frames_;
}

std::vector<v1::StereoRequest> FakeDepthService::stereo_requests() const {
  std::lock_guard<std::mutex> lock(mu_);
  return stereo_requests_;
}

std::vector<v1::StereoRequest> FakeDepthService::stream_requests() const {
  std::lock_guard<std::mutex> lock(mu_);
  return stream_requests_;
}

std::vector<std::string> FakeDepthService::authorizations() const {
  std::lock_guard<std::mutex> lock(mu_);
  return authorizations_;
}

std::vector<std::string> FakeDepthService::client_ids() const {
  std::lock_guard<std::mutex> lock(mu_);
  return client_ids_;
}

grpc::Status FakeDepthService::BeginCall(grpc::ServerContext* context) {
  std::lock_guard<std::mutex> lock(mu_);
  ++calls_;
  const auto value = [context](const char* key) {
    const auto it = context->client_metadata().find(key);
    return it == context->client_metadata().end() ? std::string()
                                                  : std::string(it->second.data(), it->second.size());
  };
  authorizations_.push_back(value("authorization"));
  client_ids_.push_back(value("depth-client-id"));
  if (failures_left_ == 0) return grpc::Status::OK;
  --failures_left_;
  return grpc::Status(failure_code_, failure_message_);
}

void FakeDepthService::Delay(grpc::ServerContext* context) const {
  int delay_ms;
  {
    std::lock_guard<std::mutex> lock(mu_);
    delay_ms = delay_ms_;
  }
  const auto end = std::chrono::steady_clock::now() + std::chrono::milliseconds(delay_ms);
  while (std::chrono::steady_clock::now() < end && !context->IsCancelled()) {
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
}

grpc::Status FakeDepthService::EstimateStereo(grpc::ServerContext* context,
                                              const v1::StereoRequest* request,
                                              v1::StereoResponse* response) {
  if (grpc::Status s = BeginCall(context); !s.ok()) return s;
  {
    std::lock_guard<std::mutex> lock(mu_);
    stereo_requests_.push_back(*request);
  }
  Delay(context);
  return Answer(*request, request->options(),
                request->has_calibration() ? &request->calibration() : nullptr, response);
}

grpc::Status FakeDepthService::EstimateMono(grpc::ServerContext* context,
                                            const v1::MonoRequest* request,
                                            v1::MonoResponse* response) {
  if (grpc::Status s = BeginCall(context); !s.ok()) return s;
  Delay(context);
  const cv::Size size = ImageSize(request->image());
  if (size.empty()) return grpc::Status(grpc::StatusCode::INVALID_ARGUMENT, "undecodable image");
  *response->mutable_mono() = *wire::EncodeMap(MonoLeft(size.width, size.height),
                                         request->encoding(), request->png16_scale());
  response->set_tag(request->tag());
  response->set_raw_min(0.5f);
  response->set_raw_max(7.5f);
  response->mutable_vfm_model()->set_engine("fake_vfm");
  return grpc::Status::OK;
}

grpc::Status FakeDepthService::StreamStereo(
    grpc::ServerContext* context,
    grpc::ServerReaderWriter<v1::StereoResponse, v1::StereoRequest>* stream) {
  if (grpc::Status s = BeginCall(context); !s.ok()) return s;
  v1::StereoRequest request;
  v1::StereoOptions stream_options;
  std::optional<v1::StereoCalibration> stream_calibration;
  uint64_t index = 0, dropped = 0;
  while (stream->Read(&request)) {
    {
      std::unique_lock<std::mutex> lock(mu_);
      ++stream_frames_;
      stream_requests_.push_back(request);
      // Polls so that a cancelled call stops waiting too.
      while (stream_answers_allowed_ >= 0 && int(index) >= stream_answers_allowed_ &&
             !context->IsCancelled()) {
        stream_gate_.wait_for(lock, std::chrono::milliseconds(10));
      }
    }
    if (context->IsCancelled()) return grpc::Status::CANCELLED;
    if (index == 0 || request.has_options()) stream_options = request.options();
    // The first frame's calibration holds for the stream, as on the server.
    if (index == 0 && request.has_calibration()) stream_calibration = request.calibration();
    v1::StereoResponse response;
    // LATEST: every odd frame counts as stale and is answered as dropped.
    if (stream_options.frame_policy() == v1::FRAME_POLICY_LATEST && index % 2 == 1) {
      response.set_tag(request.tag());
      response.set_dropped(true);
      ++dropped;
    } else if (grpc::Status s = Answer(request, stream_options,
                                       stream_calibration ? &*stream_calibration : nullptr,
                                       &response);
               !s.ok()) {
      return s;
    }
    response.set_frame_index(index++);
    stream->Write(response);
  }
  v1::StereoResponse stats;
  stats.mutable_stream_stats()->set_frames(index);
  stats.mutable_stream_stats()->set_dropped(dropped);
  stream->Write(stats);
  return grpc::Status::OK;
}

grpc::Status FakeDepthService::GetServerInfo(grpc::ServerContext* context,
                                             const v1::ServerInfoRequest*, v1::ServerInfo* info) {
  if (grpc::Status s = BeginCall(context); !s.ok()) return s;
  info->set_version("fake-1.0");
  info->mutable_stereo_model()->set_engine("fake");
  info->mutable_stereo_model()->set_device("cpu");
  info->set_default_iterations(32);
  info->set_max_iterations(64);
  info->set_stream_window(4);
  v1::PoolInfo* pool = info->add_pools();
  pool->set_name("stereo");
  pool->set_workers(2);
  return grpc::Status::OK;
}

std::string TlsFile(const std::string& name) {
  return absl::StrCat(depth::testing::SourceDir(), "/tests/client/testdata/tls/", name);
}

std::shared_ptr<grpc::ServerCredentials> MutualTlsCredentials() {
  grpc::SslServerCredentialsOptions ssl(GRPC_SSL_REQUEST_AND_REQUIRE_CLIENT_CERTIFICATE_AND_VERIFY);
  ssl.pem_root_certs = *ReadFileBytes(TlsFile("ca.pem"));
  ssl.pem_key_cert_pairs.push_back(
      {*ReadFileBytes(TlsFile("server.key")), *ReadFileBytes(TlsFile("server.pem"))});
  return grpc::SslServerCredentials(ssl);
}

FakeServer::FakeServer(std::shared_ptr<grpc::ServerCredentials> credentials) {
  grpc::EnableDefaultHealthCheckService(true);
  grpc::ServerBuilder builder;
  int port = 0;
  builder.AddListeningPort("127.0.0.1:0", std::move(credentials), &port);
  builder.RegisterService(&service_);
  builder.SetMaxReceiveMessageSize(64 << 20);
  builder.SetMaxSendMessageSize(64 << 20);
  server_ = builder.BuildAndStart();
  address_ = absl::StrCat("127.0.0.1:", port);
}

FakeServer::~FakeServer() {
  service_.AllowStreamAnswers(-1);
  server_->Shutdown(std::chrono::system_clock::now() + std::chrono::seconds(2));
}

void FakeServer::SetServing(bool serving) {
  server_->GetHealthCheckService()->SetServingStatus(serving);
}

}  // namespace depth::client::testing
