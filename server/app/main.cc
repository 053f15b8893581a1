// depth_server: serves DepthService until SIGTERM/SIGINT, then drains;
// SIGHUP reloads the models.
#include <pthread.h>
#include <signal.h>

#include <cstdio>

#include "absl/flags/flag.h"
#include "absl/flags/parse.h"
#include "absl/flags/usage.h"
#include "absl/time/time.h"
#include "model/cpu_kernels.h"
#include "model/host_memory.h"
#include "server/app/depth_server.h"
#include "server/app/engine_builder.h"
#include "server/app/pair_sizes.h"
#include "server/engine_api/compute_options.h"

namespace {

// Every flag's default is the configuration's own (DepthServerOptions and the
// Options structs it holds).
const depth::server::DepthServerOptions& Defaults() {
  static const auto* const defaults = new depth::server::DepthServerOptions();
  return *defaults;
}

}  // namespace

ABSL_FLAG(std::string, host, Defaults().host, "Address to listen on");
ABSL_FLAG(int, port, Defaults().port, "gRPC port (0 picks a free one, printed at start)");
ABSL_FLAG(int, metrics_port, Defaults().metrics_port,
          "Prometheus /metrics port; 0 disables it, -1 picks a free one (printed at start)");
ABSL_FLAG(std::string, metrics_host, Defaults().metrics_host,
          "Address of /metrics (no TLS or token: 127.0.0.1 or a private interface keeps it "
          "off the network); empty = --host");
ABSL_FLAG(int, metrics_connections, Defaults().metrics.max_connections,
          "/metrics connections served at once; a new one beyond it closes the oldest");
ABSL_FLAG(double, metrics_timeout_s, absl::ToDoubleSeconds(Defaults().metrics.connection_timeout),
          "Longest life of a /metrics connection (request, response and close)");
ABSL_FLAG(depth::server::StereoEngineKind, stereo_engine, Defaults().stereo_engine,
          "auto | sgbm | stereoanywhere (auto: stereoanywhere when --stereo_weights is set)");
ABSL_FLAG(std::string, stereo_weights, "", "Stereo Anywhere checkpoint (.pth or .safetensors)");
ABSL_FLAG(std::string, vfm_weights, "", "Depth Anything v2 checkpoint (vits/vitb/vitl .pth)");
ABSL_FLAG(std::string, vfm_torchscript, "", "Any TorchScript monocular model (see README)");
ABSL_FLAG(int, vfm_input_size, Defaults().vfm.input_size,
          "VFM input size (shorter side, multiple of 14)");
ABSL_FLAG(uint32_t, iters, Defaults().service.limits.default_iterations,
          "Default refinement iterations of the neural engine");
ABSL_FLAG(uint32_t, min_iters, Defaults().service.limits.min_iterations,
          "Fewest iterations a latency budget may cut a request to");
ABSL_FLAG(uint32_t, max_iters, Defaults().service.limits.max_iterations,
          "Largest iteration count a request may ask for");
ABSL_FLAG(uint32_t, max_batch_size, uint32_t(Defaults().pipeline.stereo_pool.batching.max_batch_size),
          "Largest batch per pool; 0: 1 on the CPU (where a batch only loses the overlap of "
          "the VFM and stereo pools: measured slower per request), 4 on a GPU");
ABSL_FLAG(int64_t, max_queue_delay_us, Defaults().pipeline.stereo_pool.batching.max_queue_delay_us,
          "Longest wait for batch companions");
ABSL_FLAG(uint32_t, max_queue, uint32_t(Defaults().pipeline.stereo_pool.batching.max_queue),
          "Requests queued per pool before UNAVAILABLE");
ABSL_FLAG(int, stereo_workers, Defaults().pipeline.stereo_pool.workers, "Stereo worker threads");
ABSL_FLAG(int, vfm_workers, Defaults().pipeline.vfm_pool.workers, "VFM worker threads");
ABSL_FLAG(int, stereo_threads, Defaults().pipeline.stereo_pool.threads_per_worker,
          "Intra-op threads per stereo worker (0: cores / workers)");
ABSL_FLAG(int, vfm_threads, Defaults().pipeline.vfm_pool.threads_per_worker,
          "Intra-op threads per VFM worker (0: cores / workers)");
ABSL_FLAG(int, decode_threads, Defaults().executor.threads,
          "Threads decoding requests and completing responses off gRPC's and the workers' threads");
ABSL_FLAG(uint64_t, max_queued_decodes, Defaults().executor.max_queued,
          "Requests waiting for decoding beyond which new ones are refused (UNAVAILABLE)");
ABSL_FLAG(uint64_t, max_pixels, Defaults().service.limits.image.max_pixels,
          "Largest width x height accepted (at most 2^29)");
ABSL_FLAG(uint32_t, max_jpeg_scans, Defaults().service.limits.image.max_jpeg_scans,
          "Most scans a JPEG may hold (each progressive scan is a pass over the whole image; "
          "cameras write 1, libjpeg's progressive mode 10)");
ABSL_FLAG(int64_t, max_message_bytes, Defaults().max_message_bytes,
          "Largest gRPC message (at most 2147483647, gRPC's int)");
ABSL_FLAG(int64_t, grpc_memory_mb, Defaults().transport.memory_mb,
          "Memory gRPC may use for its buffers, incoming messages included (its resource "
          "quota); must hold one --max_message_bytes; 0 = no quota");
ABSL_FLAG(int, max_concurrent_streams, Defaults().transport.max_concurrent_streams,
          "Calls (HTTP/2 streams) one connection may have open at once; more wait in the "
          "client; 0 = no limit");
ABSL_FLAG(int, max_connection_idle_s, Defaults().transport.max_connection_idle_s,
          "A connection with no call open this long is closed; 0 = never");
ABSL_FLAG(int, max_connection_age_s, Defaults().transport.max_connection_age_s,
          "Connections are closed (GOAWAY; clients reconnect) this long after they opened; "
          "0 = never");
ABSL_FLAG(int, max_connection_age_grace_s, Defaults().transport.max_connection_age_grace_s,
          "Then calls still open get this long to finish; 0 = as long as they take");
ABSL_FLAG(int, min_ping_interval_ms, Defaults().transport.min_ping_interval_ms,
          "Keepalive enforcement: a client pinging more often is closed after two strikes; "
          "0 = gRPC's default (5 minutes, pings with no call open refused)");
ABSL_FLAG(int, max_open_calls, Defaults().transport.max_open_calls,
          "Calls and streams open at once server-wide (health Watch streams included); beyond "
          "it RESOURCE_EXHAUSTED; 0 = no cap");
ABSL_FLAG(double, stream_idle_timeout_s,
          absl::ToDoubleSeconds(Defaults().service.stream_idle_timeout),
          "A StreamStereo whose client has sent nothing (and waits for no answer) this long is "
          "ended with DEADLINE_EXCEEDED; 0 = never");
ABSL_FLAG(uint32_t, stream_window, Defaults().service.stream_window,
          "Frames of a stream outstanding before reading pauses");
ABSL_FLAG(uint32_t, max_inflight_per_client, Defaults().service.max_inflight_per_client,
          "Unary calls and stream frames one caller (token tenant, depth-client-id or peer "
          "address) may have in flight; beyond it RESOURCE_EXHAUSTED. 0 = no limit");
ABSL_FLAG(int64_t, max_memory_mb, Defaults().max_memory_mb,
          "Memory budget in MiB for the batches computing at once: a request reserves its "
          "estimated peak while it computes, waits while others hold the room and is refused "
          "(RESOURCE_EXHAUSTED) when it can never fit; -1: 80% of the memory this process may "
          "use (cgroup limit, else MemTotal); 0: no memory admission");
ABSL_FLAG(uint32_t, vol_downsample, Defaults().service.limits.default_vol_downsample,
          "Default vol_downsample of the neural engine (the mono volume aggregated at 1/2^v of "
          "the 1/4 resolution: less memory); requests may set their own");
ABSL_FLAG(depth::server::ComputeDevice, device, Defaults().compute.device, "cpu, cuda or cuda:N");
ABSL_FLAG(depth::model::Precision, precision, Defaults().compute.precision,
          "Native networks' precision: fp32 (exact), bf16 (autocast; faster on AVX-512 BF16 "
          "CPUs) or fp16 (CUDA autocast)");
ABSL_FLAG(std::string, tls_cert, "", "PEM server certificate chain (enables TLS)");
ABSL_FLAG(std::string, tls_key, "", "PEM server private key");
ABSL_FLAG(std::string, tls_client_ca, "", "PEM CA bundle: require client certificates (mTLS)");
ABSL_FLAG(std::string, auth_token_file, "",
          "Accepted bearer tokens, one per line: TOKEN [TENANT [WEIGHT [MAX_PRIORITY]]] "
          "(needs TLS)");
ABSL_FLAG(std::string, model_repository, Defaults().model_repository,
          "Model repository: one folder per model, each with a model.pbtxt (README \"Model "
          "repository\"); empty: one model named \"default\" from the engine flags");
ABSL_FLAG(std::string, default_model, Defaults().default_model,
          "The model of requests naming none; may be left out when the repository holds one");
ABSL_FLAG(int, model_poll_s, Defaults().model_poll_s,
          "Rescan the models (their model.pbtxt and weight files) this often and load changed "
          "versions beside the serving ones; 0 = only on SIGHUP");
ABSL_FLAG(double, return_memory_after_idle_s,
          absl::ToDoubleSeconds(Defaults().return_memory_after_idle),
          "Once no call or stream frame has been in flight this long, freed memory goes back "
          "to the system (malloc_trim; a busy server keeps it for speed); 0 = never");
ABSL_FLAG(double, drain_timeout_s, 30, "On SIGTERM, how long accepted calls may take to finish");
ABSL_FLAG(depth::server::PairSizes, warmup_sizes,
          depth::server::PairSizes{Defaults().pipeline.warm_up.sizes},
          "Pair sizes (WIDTHxHEIGHT,...) every worker computes once before the server reports "
          "SERVING, so that first calls at those sizes do not pay for lazy initialisation; "
          "none: no warm-up");
ABSL_FLAG(int, lame_duck_ms, 1000,
          "On SIGTERM, how long new calls are refused with UNAVAILABLE (retryable on another "
          "replica) before the transport closes; part of the drain timeout");

namespace {

void SetPool(int workers, int threads, depth::server::WorkerPoolOptions* pool) {
  pool->workers = workers;
  pool->threads_per_worker = threads;
  pool->batching.max_batch_size = absl::GetFlag(FLAGS_max_batch_size);
  pool->batching.max_queue_delay_us = absl::GetFlag(FLAGS_max_queue_delay_us);
  pool->batching.max_queue = absl::GetFlag(FLAGS_max_queue);
}

}  // namespace

int main(int argc, char** argv) {
  absl::SetProgramUsageMessage("Stereo Anywhere depth estimation over gRPC");
  absl::ParseCommandLine(argc, argv);
  if (!depth::model::KeepFreedTensorMemory()) {
    std::fprintf(stderr, "depth_server: the allocator kept its default settings\n");
  }
  // Before any tensor: ATen picks its CPU kernels at its first operation.
  depth::model::PreferAvx512Kernels();

  // Signals go to a dedicated sigwait below, never to a worker thread.
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGTERM);
  sigaddset(&signals, SIGINT);
  sigaddset(&signals, SIGHUP);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);

  depth::server::DepthServerOptions options;
  options.stereo_engine = absl::GetFlag(FLAGS_stereo_engine);
  options.host = absl::GetFlag(FLAGS_host);
  options.port = absl::GetFlag(FLAGS_port);
  options.metrics_port = absl::GetFlag(FLAGS_metrics_port);
  options.metrics_host = absl::GetFlag(FLAGS_metrics_host);
  options.metrics.max_connections = absl::GetFlag(FLAGS_metrics_connections);
  options.metrics.connection_timeout = absl::Seconds(absl::GetFlag(FLAGS_metrics_timeout_s));
  options.stereo_weights = absl::GetFlag(FLAGS_stereo_weights);
  options.vfm.depth_anything_v2_weights = absl::GetFlag(FLAGS_vfm_weights);
  options.vfm.torchscript_path = absl::GetFlag(FLAGS_vfm_torchscript);
  options.vfm.input_size = absl::GetFlag(FLAGS_vfm_input_size);
  options.compute.device = absl::GetFlag(FLAGS_device);
  options.compute.precision = absl::GetFlag(FLAGS_precision);
  options.max_message_bytes = absl::GetFlag(FLAGS_max_message_bytes);
  options.transport.memory_mb = absl::GetFlag(FLAGS_grpc_memory_mb);
  options.transport.max_concurrent_streams = absl::GetFlag(FLAGS_max_concurrent_streams);
  options.transport.max_connection_idle_s = absl::GetFlag(FLAGS_max_connection_idle_s);
  options.transport.max_connection_age_s = absl::GetFlag(FLAGS_max_connection_age_s);
  options.transport.max_connection_age_grace_s = absl::GetFlag(FLAGS_max_connection_age_grace_s);
  options.transport.min_ping_interval_ms = absl::GetFlag(FLAGS_min_ping_interval_ms);
  options.transport.max_open_calls = absl::GetFlag(FLAGS_max_open_calls);
  options.executor.threads = absl::GetFlag(FLAGS_decode_threads);
  options.executor.max_queued = absl::GetFlag(FLAGS_max_queued_decodes);
  options.security.tls_cert = absl::GetFlag(FLAGS_tls_cert);
  options.security.tls_key = absl::GetFlag(FLAGS_tls_key);
  options.security.tls_client_ca = absl::GetFlag(FLAGS_tls_client_ca);
  options.security.auth_token_file = absl::GetFlag(FLAGS_auth_token_file);
  SetPool(absl::GetFlag(FLAGS_stereo_workers), absl::GetFlag(FLAGS_stereo_threads),
          &options.pipeline.stereo_pool);
  SetPool(absl::GetFlag(FLAGS_vfm_workers), absl::GetFlag(FLAGS_vfm_threads),
          &options.pipeline.vfm_pool);
  options.service.limits.default_iterations = absl::GetFlag(FLAGS_iters);
  options.service.limits.min_iterations = absl::GetFlag(FLAGS_min_iters);
  options.service.limits.max_iterations = absl::GetFlag(FLAGS_max_iters);
  options.service.limits.image.max_pixels = absl::GetFlag(FLAGS_max_pixels);
  options.service.limits.image.max_jpeg_scans = absl::GetFlag(FLAGS_max_jpeg_scans);
  options.service.stream_window = absl::GetFlag(FLAGS_stream_window);
  options.service.stream_idle_timeout = absl::Seconds(absl::GetFlag(FLAGS_stream_idle_timeout_s));
  options.service.max_inflight_per_client = absl::GetFlag(FLAGS_max_inflight_per_client);
  options.service.limits.default_vol_downsample = absl::GetFlag(FLAGS_vol_downsample);
  options.max_memory_mb = absl::GetFlag(FLAGS_max_memory_mb);
  options.pipeline.warm_up.sizes = absl::GetFlag(FLAGS_warmup_sizes).sizes;
  options.return_memory_after_idle = absl::Seconds(absl::GetFlag(FLAGS_return_memory_after_idle_s));
  options.return_memory = [] { depth::model::ReturnFreedMemory(); };
  options.build_engines = depth::server::BuildEngines;
  options.model_repository = absl::GetFlag(FLAGS_model_repository);
  options.default_model = absl::GetFlag(FLAGS_default_model);
  options.model_poll_s = absl::GetFlag(FLAGS_model_poll_s);

  auto server = depth::server::DepthServer::Start(std::move(options));
  if (!server.ok()) {
    std::fprintf(stderr, "depth_server: %s\n", server.status().ToString().c_str());
    return 1;
  }
  std::printf("depth_server listening on port %d (metrics port %d), engine %s, "
              "default model %s, memory budget %lld MiB\n",
              (*server)->port(), (*server)->metrics_port(),
              (*server)->info().stereo_model().engine().c_str(),
              (*server)->models().default_model().c_str(),
              static_cast<long long>((*server)->info().memory_budget_bytes() >> 20));
  std::fflush(stdout);

  int signal_number = 0;
  while (sigwait(&signals, &signal_number) == 0 && signal_number == SIGHUP) {
    std::printf("depth_server: SIGHUP, reloading the models\n");
    std::fflush(stdout);
    (*server)->ReloadModels();
  }
  std::printf("depth_server: signal %d, draining\n", signal_number);
  std::fflush(stdout);
  (*server)->Shutdown(absl::Seconds(absl::GetFlag(FLAGS_drain_timeout_s)),
                      absl::Milliseconds(absl::GetFlag(FLAGS_lame_duck_ms)));
  std::printf("depth_server: stopped\n");
  return 0;
}
