// Serving benchmarks over loopback gRPC against an in-process server. Prints
// key=value lines.
//   --mode=overhead: end-to-end latency at concurrency 1 vs the engine's own
//                    compute time, measured around the in-process engine call
//                    in the worker (serving overhead: gRPC, decode, queue, encode).
//   --mode=stream:   StreamStereo frames/s with the pools pipelined (window 4)
//                    vs one frame at a time (window 1).
//   --mode=budget:   p99 latency at a given concurrency with a latency budget
//                    vs the fixed iteration count (neural engine).
//   --mode=batching: per-request latency and throughput at a given concurrency
//                    with batches of up to --concurrency requests vs no batching.
//   --mode=completion: throughput of --concurrency unary calls on the pair
//                    resized to 640x480 whose responses cost the most to
//                    complete: PNG16 disparity, confidence and depth, and
//                    FLOAT32 disparity, confidence and point cloud (PNG16
//                    cannot carry a point cloud), with a rectified calibration.
// Engine: SGBM by default; --stereo_weights (and --vfm_weights) for neural.
#include <grpcpp/grpcpp.h>

#include <algorithm>
#include <atomic>
#include <cstdio>
#include <thread>
#include <vector>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "absl/flags/flag.h"
#include "absl/flags/parse.h"
#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"
#include "depth/v1/depth_service.grpc.pb.h"
#include "model/cpu_kernels.h"
#include "model/host_memory.h"
#include "server/app/depth_server.h"
#include "server/app/engine_builder.h"

ABSL_FLAG(std::string, mode, "overhead", "overhead | stream | budget | batching | completion");
ABSL_FLAG(std::string, left, "/usr/share/doc/opencv-doc/examples/data/aloeL.jpg", "Left image");
ABSL_FLAG(std::string, right, "/usr/share/doc/opencv-doc/examples/data/aloeR.jpg", "Right image");
ABSL_FLAG(double, scale, 1.0, "Resize factor applied to both images");
ABSL_FLAG(std::string, stereo_weights, "", "Stereo Anywhere checkpoint (neural engine)");
ABSL_FLAG(std::string, vfm_weights, "", "Depth Anything v2 checkpoint");
ABSL_FLAG(std::string, vfm_torchscript, "", "TorchScript VFM");
ABSL_FLAG(int, vfm_input_size, 518, "VFM input size");
ABSL_FLAG(int, iters, 32, "Iterations per request");
ABSL_FLAG(int, requests, 10, "Requests (overhead, budget) or frames (stream)");
ABSL_FLAG(int, concurrency, 4, "Budget, batching and completion modes: calls in flight");
ABSL_FLAG(int, budget_ms, 0, "Budget mode: latency budget per request");
ABSL_FLAG(int, threads, 2, "Intra-op threads per worker");
ABSL_FLAG(double, return_memory_after_idle_s,
          absl::ToDoubleSeconds(depth::server::DepthServerOptions().return_memory_after_idle),
          "As depth_server's flag: malloc_trim once idle this long (0 = never; a tiny value "
          "trims between calls: the worst case)");

namespace {

using depth::server::DepthServer;
using depth::server::DepthServerOptions;

cv::Mat LoadRgb(const std::string& path, double scale) {
  cv::Mat bgr = cv::imread(path, cv::IMREAD_COLOR), rgb;
  if (bgr.empty()) {
    std::fprintf(stderr, "cannot read %s\n", path.c_str());
    std::exit(1);
  }
  if (scale != 1.0) cv::resize(bgr, bgr, cv::Size(), scale, scale, cv::INTER_AREA);
  cv::cvtColor(bgr, rgb, cv::COLOR_BGR2RGB);
  return rgb;
}

void SetRaw(const cv::Mat& rgb, depth::v1::Image* image) {
  image->set_format(depth::v1::PIXEL_FORMAT_RGB8);
  image->set_width(uint32_t(rgb.cols));
  image->set_height(uint32_t(rgb.rows));
  image->set_data(reinterpret_cast<const char*>(rgb.data), rgb.total() * 3);
}

std::unique_ptr<DepthServer> StartServer(int stream_window, size_t max_batch_size = 4,
                                         int64_t max_queue_delay_us = 0) {
  DepthServerOptions options;
  options.host = "127.0.0.1";
  options.port = 0;
  options.metrics_port = 0;
  options.stereo_weights = absl::GetFlag(FLAGS_stereo_weights);
  options.vfm.depth_anything_v2_weights = absl::GetFlag(FLAGS_vfm_weights);
  options.vfm.torchscript_path = absl::GetFlag(FLAGS_vfm_torchscript);
  options.vfm.input_size = absl::GetFlag(FLAGS_vfm_input_size);
  options.service.limits.default_iterations = uint32_t(absl::GetFlag(FLAGS_iters));
  options.service.limits.min_iterations = 1;
  options.service.stream_window = uint32_t(stream_window);
  for (auto* pool : {&options.pipeline.stereo_pool, &options.pipeline.vfm_pool}) {
    pool->threads_per_worker = absl::GetFlag(FLAGS_threads);
    pool->batching.max_batch_size = max_batch_size;
    pool->batching.max_queue_delay_us = max_queue_delay_us;
  }
  options.return_memory_after_idle =
      absl::Seconds(absl::GetFlag(FLAGS_return_memory_after_idle_s));
  options.return_memory = [] { depth::model::ReturnFreedMemory(); };
  options.build_engines = depth::server::BuildEngines;
  auto server = DepthServer::Start(std::move(options));
  if (!server.ok()) {
    std::fprintf(stderr, "%s\n", server.status().ToString().c_str());
    std::exit(1);
  }
  return std::move(*server);
}

std::unique_ptr<depth::v1::DepthService::Stub> Connect(const DepthServer& server) {
  grpc::ChannelArguments args;
  args.SetMaxReceiveMessageSize(256 << 20);
  args.SetMaxSendMessageSize(256 << 20);
  return depth::v1::DepthService::NewStub(grpc::CreateCustomChannel(
      absl::StrCat("127.0.0.1:", server.port()), grpc::InsecureChannelCredentials(), args));
}

double Percentile(std::vector<double> v, double p) {
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, size_t(p * double(v.size() - 1) + 0.5))];
}

double Median(std::vector<double> v) { return Percentile(std::move(v), 0.5); }

void Overhead(const depth::v1::StereoRequest& request) {
  std::unique_ptr<DepthServer> server = StartServer(4);
  auto stub = Connect(*server);
  const int n = absl::GetFlag(FLAGS_requests);
  std::vector<double> e2e, engine;
  for (int i = 0; i < n; ++i) {
    depth::v1::StereoResponse response;
    grpc::ClientContext context;
    const absl::Time start = absl::Now();
    grpc::Status s = stub->EstimateStereo(&context, request, &response);
    if (!s.ok()) {
      std::fprintf(stderr, "request failed: %s\n", s.error_message().c_str());
      std::exit(1);
    }
    e2e.push_back(absl::ToDoubleMilliseconds(absl::Now() - start));
    engine.push_back(response.timings().vfm_ms() + response.timings().stereo_ms());
  }
  const double e2e_ms = Median(e2e), engine_ms = Median(engine);
  std::printf("engine=%s\nrequests=%d\nengine_ms=%.2f\ne2e_ms=%.2f\noverhead_ms=%.2f\noverhead_pct=%.2f\n",
              server->info().stereo_model().engine().c_str(), n, engine_ms, e2e_ms,
              e2e_ms - engine_ms, 100.0 * (e2e_ms - engine_ms) / engine_ms);
}

double StreamFps(const depth::v1::StereoRequest& frame, int window) {
  std::unique_ptr<DepthServer> server = StartServer(window);
  auto stub = Connect(*server);
  const int n = absl::GetFlag(FLAGS_requests);
  grpc::ClientContext context;
  auto stream = stub->StreamStereo(&context);
  int received = 0;
  const absl::Time start = absl::Now();
  std::thread reader([&] {
    depth::v1::StereoResponse r;
    while (stream->Read(&r)) received += !r.has_stream_stats();
  });
  for (int i = 0; i < n; ++i) stream->Write(frame);
  stream->WritesDone();
  reader.join();
  const grpc::Status s = stream->Finish();
  if (!s.ok() || received != n) {
    std::fprintf(stderr, "stream failed: %s (%d frames)\n", s.error_message().c_str(), received);
    std::exit(1);
  }
  return n / absl::ToDoubleSeconds(absl::Now() - start);
}

struct LoadResult {
  std::vector<double> latencies_ms;
  std::vector<int> iterations;
  int failed = 0;
  double seconds = 0;
};

// `n` calls of `request`, `c` in flight at once.
LoadResult RunLoad(depth::v1::DepthService::Stub& stub, const depth::v1::StereoRequest& request,
                   int n, int c) {
  LoadResult result;
  absl::Mutex mu;
  std::atomic<int> next{0}, failed{0};
  std::vector<std::thread> clients;
  const absl::Time start = absl::Now();
  for (int k = 0; k < c; ++k) {
    clients.emplace_back([&] {
      while (next++ < n) {
        depth::v1::StereoResponse response;
        grpc::ClientContext context;
        const absl::Time call_start = absl::Now();
        if (!stub.EstimateStereo(&context, request, &response).ok()) ++failed;
        absl::MutexLock lock(&mu);
        result.latencies_ms.push_back(absl::ToDoubleMilliseconds(absl::Now() - call_start));
        result.iterations.push_back(int(response.iterations_run()));
      }
    });
  }
  for (std::thread& t : clients) t.join();
  result.seconds = absl::ToDoubleSeconds(absl::Now() - start);
  result.failed = failed.load();
  return result;
}

void Batching(const depth::v1::StereoRequest& request) {
  const int n = absl::GetFlag(FLAGS_requests), c = absl::GetFlag(FLAGS_concurrency);
  for (size_t max_batch : {size_t{1}, size_t(c)}) {
    std::unique_ptr<DepthServer> server = StartServer(4, max_batch, /*max_queue_delay_us=*/2000);
    auto stub = Connect(*server);
    RunLoad(*stub, request, c, c);  // warm-up: the first batch of this size
    const LoadResult r = RunLoad(*stub, request, n, c);
    double mean = 0;
    for (double l : r.latencies_ms) mean += l / double(r.latencies_ms.size());
    std::printf("max_batch_size=%zu concurrency=%d requests=%d errors=%d mean_ms=%.1f p50_ms=%.1f "
                "requests_per_s=%.3f\n",
                max_batch, c, n, r.failed, mean, Percentile(r.latencies_ms, 0.5),
                double(n) / r.seconds);
  }
}

// A rectified calibration of a W x H pair: f = 0.9 W, baseline 0.12 m.
depth::v1::StereoCalibration RectifiedCalibration(int width, int height) {
  depth::v1::StereoCalibration c;
  for (depth::v1::CameraIntrinsics* camera : {c.mutable_left(), c.mutable_right()}) {
    camera->set_fx(0.9 * width);
    camera->set_fy(0.9 * width);
    camera->set_cx(width / 2.0);
    camera->set_cy(height / 2.0);
  }
  for (double r : {1, 0, 0, 0, 1, 0, 0, 0, 1}) c.add_rotation(r);
  for (double t : {-0.12, 0.0, 0.0}) c.add_translation(t);
  c.set_rectified(true);
  return c;
}

void Completion(const cv::Mat& left, const cv::Mat& right) {
  const cv::Size size(640, 480);
  cv::Mat l, r;
  cv::resize(left, l, size, 0, 0, cv::INTER_AREA);
  cv::resize(right, r, size, 0, 0, cv::INTER_AREA);
  depth::v1::StereoRequest base;
  SetRaw(l, base.mutable_left());
  SetRaw(r, base.mutable_right());
  *base.mutable_calibration() = RectifiedCalibration(size.width, size.height);
  std::unique_ptr<DepthServer> server = StartServer(4, /*max_batch_size=*/1);
  auto stub = Connect(*server);
  const int n = absl::GetFlag(FLAGS_requests), c = absl::GetFlag(FLAGS_concurrency);
  struct Variant {
    const char* name;
    depth::v1::MapEncoding encoding;
    depth::v1::Output geometric;
  };
  for (const Variant& v : {Variant{"png16_depth", depth::v1::MAP_ENCODING_PNG16, depth::v1::OUTPUT_DEPTH},
                           Variant{"float32_point_cloud", depth::v1::MAP_ENCODING_FLOAT32,
                                   depth::v1::OUTPUT_POINT_CLOUD}}) {
    depth::v1::StereoRequest request = base;
    depth::v1::StereoOptions* options = request.mutable_options();
    options->set_encoding(v.encoding);
    for (depth::v1::Output o : {depth::v1::OUTPUT_DISPARITY, depth::v1::OUTPUT_CONFIDENCE, v.geometric}) {
      options->add_outputs(o);
    }
    RunLoad(*stub, request, c, c);  // warm-up: matchers and rectification of this size
    const LoadResult result = RunLoad(*stub, request, n, c);
    std::printf("variant=%s concurrency=%d requests=%d errors=%d p50_ms=%.1f requests_per_s=%.3f\n",
                v.name, c, n, result.failed, Percentile(result.latencies_ms, 0.5),
                double(n) / result.seconds);
  }
}

void Budget(const depth::v1::StereoRequest& base) {
  std::unique_ptr<DepthServer> server = StartServer(4);
  auto stub = Connect(*server);
  const int n = absl::GetFlag(FLAGS_requests), c = absl::GetFlag(FLAGS_concurrency);
  for (int budget : {0, absl::GetFlag(FLAGS_budget_ms)}) {
    depth::v1::StereoRequest request = base;
    request.mutable_options()->set_latency_budget_ms(uint32_t(budget));
    const LoadResult r = RunLoad(*stub, request, n, c);
    double mean_iterations = 0;
    for (int i : r.iterations) mean_iterations += i;
    std::printf("budget_ms=%d concurrency=%d requests=%d errors=%d p50_ms=%.1f p99_ms=%.1f mean_iterations=%.1f\n",
                budget, c, n, r.failed, Percentile(r.latencies_ms, 0.5),
                Percentile(r.latencies_ms, 0.99), mean_iterations / double(r.iterations.size()));
  }
}

}  // namespace

int main(int argc, char** argv) {
  absl::ParseCommandLine(argc, argv);
  depth::model::KeepFreedTensorMemory();  // as depth_server
  depth::model::PreferAvx512Kernels();
  const double scale = absl::GetFlag(FLAGS_scale);
  const cv::Mat left = LoadRgb(absl::GetFlag(FLAGS_left), scale);
  const cv::Mat right = LoadRgb(absl::GetFlag(FLAGS_right), scale);
  depth::v1::StereoRequest request;
  SetRaw(left, request.mutable_left());
  SetRaw(right, request.mutable_right());
  std::printf("width=%d\nheight=%d\n", left.cols, left.rows);
  const std::string mode = absl::GetFlag(FLAGS_mode);
  if (mode == "overhead") {
    Overhead(request);
  } else if (mode == "stream") {
    const double pipelined = StreamFps(request, 4), sequential = StreamFps(request, 1);
    std::printf("frames=%d\npipelined_fps=%.3f\nsequential_fps=%.3f\nspeedup=%.2f\n",
                absl::GetFlag(FLAGS_requests), pipelined, sequential, pipelined / sequential);
  } else if (mode == "budget") {
    Budget(request);
  } else if (mode == "batching") {
    Batching(request);
  } else if (mode == "completion") {
    Completion(left, right);
  } else {
    std::fprintf(stderr, "--mode: overhead, stream, budget, batching or completion\n");
    return 2;
  }
  return 0;
}
