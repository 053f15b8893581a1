// depth_server: serves DepthService until SIGTERM/SIGINT, then drains.
#include <pthread.h>
#include <signal.h>

#include <algorithm>
#include <cstdio>
#include <thread>

#include "absl/flags/flag.h"
#include "absl/flags/parse.h"
#include "absl/flags/usage.h"
#include "absl/strings/str_cat.h"
#include "absl/time/time.h"
#include "model/host_memory.h"
#include "server/scheduling/memory_limit.h"
#include "server/service/depth_server.h"

ABSL_FLAG(std::string, host, "0.0.0.0", "Address to listen on");
ABSL_FLAG(int, port, 50051, "gRPC port (0 picks a free one, printed at start)");
ABSL_FLAG(int, metrics_port, 9464,
          "Prometheus /metrics port; 0 disables it, -1 picks a free one (printed at start)");
ABSL_FLAG(std::string, stereo_engine, "auto",
          "auto | sgbm | stereoanywhere (auto: stereoanywhere when --stereo_weights is set)");
ABSL_FLAG(std::string, stereo_weights, "", "Stereo Anywhere checkpoint (.pth or .safetensors)");
ABSL_FLAG(std::string, vfm_weights, "", "Depth Anything v2 checkpoint (vits/vitb/vitl .pth)");
ABSL_FLAG(std::string, vfm_torchscript, "", "Any TorchScript monocular model (see README)");
ABSL_FLAG(int, vfm_input_size, 518, "VFM input size (shorter side, multiple of 14)");
ABSL_FLAG(int, iters, 32, "Default refinement iterations of the neural engine");
ABSL_FLAG(int, min_iters, 4, "Fewest iterations a latency budget may cut a request to");
ABSL_FLAG(int, max_iters, 256, "Largest iteration count a request may ask for");
ABSL_FLAG(int, max_batch_size, 0,
          "Largest batch per pool; 0: 1 on the CPU (where a batch only loses the overlap of "
          "the VFM and stereo pools: measured slower per request), 4 on a GPU");
ABSL_FLAG(int64_t, max_queue_delay_us, 2000, "Longest wait for batch companions");
ABSL_FLAG(int, max_queue, 64, "Requests queued per pool before UNAVAILABLE");
ABSL_FLAG(int, stereo_workers, 1, "Stereo worker threads");
ABSL_FLAG(int, vfm_workers, 1, "VFM worker threads");
ABSL_FLAG(int, stereo_threads, 0, "Intra-op threads per stereo worker (0: cores / workers)");
ABSL_FLAG(int, vfm_threads, 0, "Intra-op threads per VFM worker (0: cores / workers)");
ABSL_FLAG(int64_t, max_pixels, 4096ll * 4096ll, "Largest width x height accepted");
ABSL_FLAG(int64_t, max_message_bytes, 64ll << 20, "Largest gRPC message");
ABSL_FLAG(int64_t, max_memory_mb, -1,
          "Memory budget in MiB for the batches computing at once: a request reserves its "
          "estimated peak while it computes, waits while others hold the room and is refused "
          "(RESOURCE_EXHAUSTED) when it can never fit; -1: 80% of the memory this process may "
          "use (cgroup limit, else MemTotal); 0: no memory admission");
ABSL_FLAG(int, vol_downsample, 0,
          "Default vol_downsample of the neural engine (the mono volume aggregated at 1/2^v of "
          "the 1/4 resolution: less memory); requests may set their own");
ABSL_FLAG(int, stream_window, 4, "Frames of a stream outstanding before reading pauses");
ABSL_FLAG(std::string, device, "cpu", "cpu, cuda or cuda:N");
ABSL_FLAG(std::string, precision, "fp32",
          "Native networks' precision: fp32 (exact), bf16 (autocast; faster on AVX-512 BF16 "
          "CPUs) or fp16 (CUDA autocast)");
ABSL_FLAG(std::string, tls_cert, "", "PEM server certificate chain (enables TLS)");
ABSL_FLAG(std::string, tls_key, "", "PEM server private key");
ABSL_FLAG(std::string, tls_client_ca, "", "PEM CA bundle: require client certificates (mTLS)");
ABSL_FLAG(std::string, auth_token_file, "", "Accepted bearer tokens, one per line (needs TLS)");
ABSL_FLAG(double, drain_timeout_s, 30, "On SIGTERM, how long accepted calls may take to finish");
ABSL_FLAG(int, lame_duck_ms, 1000,
          "On SIGTERM, how long new calls are refused with UNAVAILABLE (retryable on another "
          "replica) before the transport closes; part of the drain timeout");

namespace {

int DefaultThreads(int flag, int workers) {
  if (flag > 0) return flag;
  const int cores = int(std::max(1u, std::thread::hardware_concurrency()));
  return std::max(1, cores / std::max(1, workers));
}

depth::server::WorkerPoolOptions PoolOptions(const std::string& name, int workers, int threads) {
  depth::server::WorkerPoolOptions pool;
  pool.name = name;
  pool.workers = workers;
  pool.threads_per_worker = DefaultThreads(threads, workers);
  pool.batching.max_batch_size = size_t(std::max(0, absl::GetFlag(FLAGS_max_batch_size)));
  pool.batching.max_queue_delay_us = absl::GetFlag(FLAGS_max_queue_delay_us);
  pool.batching.max_queue = size_t(std::max(1, absl::GetFlag(FLAGS_max_queue)));
  return pool;
}

// --max_memory_mb in bytes; the default is this share of the process's limit.
constexpr double kDefaultMemoryShare = 0.8;

int64_t MemoryBudgetBytes() {
  const int64_t flag = absl::GetFlag(FLAGS_max_memory_mb);
  if (flag >= 0) return flag << 20;
  const absl::StatusOr<int64_t> limit = depth::server::ProcessMemoryLimitBytes();
  if (!limit.ok()) {
    std::fprintf(stderr, "depth_server: %s; no memory admission (set --max_memory_mb)\n",
                 limit.status().ToString().c_str());
    return 0;
  }
  return int64_t(double(*limit) * kDefaultMemoryShare);
}

}  // namespace

int main(int argc, char** argv) {
  absl::SetProgramUsageMessage("Stereo Anywhere depth estimation over gRPC");
  absl::ParseCommandLine(argc, argv);
  if (!depth::model::KeepFreedTensorMemory()) {
    std::fprintf(stderr, "depth_server: the allocator kept its default settings\n");
  }

  // Signals go to a dedicated sigwait below, never to a worker thread.
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGTERM);
  sigaddset(&signals, SIGINT);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);

  depth::server::DepthServerOptions options;
  options.host = absl::GetFlag(FLAGS_host);
  options.port = absl::GetFlag(FLAGS_port);
  options.metrics_port = absl::GetFlag(FLAGS_metrics_port);
  options.stereo_engine = absl::GetFlag(FLAGS_stereo_engine);
  options.stereo_weights = absl::GetFlag(FLAGS_stereo_weights);
  options.vfm_weights = absl::GetFlag(FLAGS_vfm_weights);
  options.vfm_torchscript = absl::GetFlag(FLAGS_vfm_torchscript);
  options.vfm_input_size = absl::GetFlag(FLAGS_vfm_input_size);
  options.device = absl::GetFlag(FLAGS_device);
  options.precision = absl::GetFlag(FLAGS_precision);
  options.max_message_bytes = absl::GetFlag(FLAGS_max_message_bytes);
  options.security.tls_cert = absl::GetFlag(FLAGS_tls_cert);
  options.security.tls_key = absl::GetFlag(FLAGS_tls_key);
  options.security.tls_client_ca = absl::GetFlag(FLAGS_tls_client_ca);
  options.security.auth_token_file = absl::GetFlag(FLAGS_auth_token_file);
  options.pipeline.stereo_pool = PoolOptions("stereo", absl::GetFlag(FLAGS_stereo_workers),
                                             absl::GetFlag(FLAGS_stereo_threads));
  options.pipeline.vfm_pool =
      PoolOptions("vfm", absl::GetFlag(FLAGS_vfm_workers), absl::GetFlag(FLAGS_vfm_threads));
  options.service.limits.default_iterations = uint32_t(std::max(1, absl::GetFlag(FLAGS_iters)));
  options.service.limits.min_iterations = uint32_t(std::max(1, absl::GetFlag(FLAGS_min_iters)));
  options.service.limits.max_iterations = uint32_t(std::max(1, absl::GetFlag(FLAGS_max_iters)));
  options.service.limits.image.max_pixels = uint64_t(std::max<int64_t>(1, absl::GetFlag(FLAGS_max_pixels)));
  options.service.stream_window = uint32_t(std::max(1, absl::GetFlag(FLAGS_stream_window)));
  options.service.limits.default_vol_downsample =
      uint32_t(std::max(0, absl::GetFlag(FLAGS_vol_downsample)));
  options.pipeline.memory_budget_bytes = MemoryBudgetBytes();

  auto server = depth::server::DepthServer::Start(std::move(options));
  if (!server.ok()) {
    std::fprintf(stderr, "depth_server: %s\n", server.status().ToString().c_str());
    return 1;
  }
  std::printf("depth_server listening on port %d (metrics port %d), engine %s, "
              "memory budget %lld MiB\n",
              (*server)->port(), (*server)->metrics_port(),
              (*server)->info().stereo_model().engine().c_str(),
              static_cast<long long>((*server)->info().memory_budget_bytes() >> 20));
  std::fflush(stdout);

  int signal_number = 0;
  sigwait(&signals, &signal_number);
  std::printf("depth_server: signal %d, draining\n", signal_number);
  std::fflush(stdout);
  (*server)->Shutdown(absl::Seconds(absl::GetFlag(FLAGS_drain_timeout_s)),
                      absl::Milliseconds(absl::GetFlag(FLAGS_lame_duck_ms)));
  std::printf("depth_server: stopped\n");
  return 0;
}
