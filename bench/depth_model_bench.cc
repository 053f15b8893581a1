// Times the native networks on synthetic inputs and prints key=value lines:
//
//   depth_model_bench --stereo_weights=PATH --height=H --width=W --iters=N
//                     --repeats=R --threads=T [--batch=B] [--device=cpu|cuda]
//                     [--vfm_weights=PATH | --vfm_encoder=vits|vitb|vitl]
//                     [--vfm_input_size=S]
//                     [--parity_fixture=shared/.../pipeline_shared.safetensors]
//                     [--default_allocator=1] [--aten_avx512=0]
//                     [--precision=fp32|bf16|fp16]
//                     [--vol_downsample=V] [--right_view=1] [--stereo=0]
//                     [--stereo_profile=TRACE.json]
//   depth_model_bench --checkpoint_encoder=vits|vitb|vitl [--checkpoint_dir=DIR]
//
// Each *_ms value is the minimum over the repeats, after one warm-up run.
// *_peak_rss_mb is the process's VmHWM (/proc/self/status) over one stage's
// runs, reset before it (/proc/self/clear_refs), weights included;
// *_idle_rss_mb the resident size just before, *_peak_above_idle_mb their
// difference. --stereo=0 skips the stereo network (VFM figures alone).
// With a VFM, vfm_stage_*_ms give one forward's stages (summed over the ViT's
// blocks; the attention's two projections also alone; --vfm_stages=0 skips
// them), and with both networks pair_forward_ms is a whole frame (VFM on both
// views plus stereo). --stereo_profile writes one more stereo forward's ops
// and their times as a Chrome trace.
// --checkpoint_encoder writes a randomly initialised Depth Anything v2 of that
// size as a torch.save archive (model/checkpoint/zip_writer.h) to DIR (/tmp),
// then times reading it: checkpoint_crc_ms (CRC-32 of every entry, the
// integrity check alone), checkpoint_index_ms (the zip index with that
// check), checkpoint_load_ms (ReadTorchCheckpoint from the file: read, check,
// unpickle, tensors); the file is removed afterwards.
// Without --stereo_weights the network keeps its random initialisation, as
// Depth Anything v2 does with --vfm_encoder instead of --vfm_weights. With
// --parity_fixture (and the seeded weights it was made with) the same loaded
// networks are also checked against the reference's outputs, within the
// tolerances of the parity tests: *_parity_max_abs and parity_ok=0|1. That
// check runs in fp32; with another --precision the networks' outputs at that
// precision are also compared with the reference's fp32 ones, ungated:
// *_<precision>_drift_{max,mean}_abs.
#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iostream>
#include <limits>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include <torch/csrc/autograd/profiler_legacy.h>
#include <torch/cuda.h>
#include <torch/torch.h>

#include "model/checkpoint/checkpoint.h"
#include "model/checkpoint/crc32.h"
#include "model/checkpoint/pickle_writer.h"
#include "model/checkpoint/read_file.h"
#include "model/checkpoint/zip_archive.h"
#include "model/checkpoint/zip_writer.h"
#include "model/depth_anything_v2/depth_anything_v2.h"
#include "model/depth_anything_v2/mono_model.h"
#include "model/depth_anything_v2/preprocess.h"
#include "model/depth_anything_v2/row_products.h"
#include "model/precision.h"
#include "model/cpu_kernels.h"
#include "model/host_memory.h"
#include "model/stereoanywhere/stereo_anywhere.h"
#include "bench/bench_support.h"

namespace {

using depth::model::StereoAnywhereRun;

using depth::bench::Flags;

// Milliseconds of fn(), waiting for the device to finish.
double TimeMs(const torch::Device& device, const std::function<void()>& fn) {
  const auto start = std::chrono::steady_clock::now();
  fn();
  if (device.is_cuda()) torch::cuda::synchronize();
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() -
                                                   start)
      .count();
}

// Peak resident size of what runs between construction and Report: the
// kernel's high-water mark, reset to the current size first.
class PeakRss {
 public:
  PeakRss() {
    depth::bench::ResetPeakRss();
    idle_mb_ = depth::bench::ProcStatusMb("VmRSS");
  }
  void Report(const std::string& prefix) const {
    const double peak = depth::bench::ProcStatusMb("VmHWM");
    std::cout << prefix << "_idle_rss_mb=" << idle_mb_ << "\n"
              << prefix << "_peak_rss_mb=" << peak << "\n"
              << prefix << "_peak_above_idle_mb=" << peak - idle_mb_ << "\n";
  }

 private:
  double idle_mb_;
};

// Smooth mono maps and noisy images: enough structure for every stage to run
// its full cost.
depth::model::StereoInputs SyntheticInputs(int batch, int height, int width,
                                           const torch::Device& device) {
  torch::manual_seed(0);
  const auto options = torch::TensorOptions().device(device);
  const torch::Tensor ramp =
      torch::linspace(0, 1, width, options).view({1, 1, 1, width}).expand(
          {batch, 1, height, width});
  return {torch::rand({batch, 3, height, width}, options),
          torch::rand({batch, 3, height, width}, options), ramp.contiguous(),
          ramp.flip({3}).contiguous()};
}

torch::Tensor AbsDiff(const torch::Tensor& actual, const torch::Tensor& expected) {
  return (actual.to(torch::kCPU, torch::kFloat) - expected.to(torch::kFloat)).abs();
}

// The reference run recorded in a pipeline fixture (REFERENCE.md section 6).
struct ParityFixture {
  depth::model::NamedTensors tensors;
  int iterations = 0;
  int mono_input_size = 0;

  const torch::Tensor& at(const std::string& name) const { return tensors.at(name); }
  torch::Tensor Rgb01(const std::string& name, const torch::Device& device) const {
    return (at(name).to(torch::kFloat) / 255).to(device);
  }
};

std::optional<ParityFixture> LoadParityFixture(const Flags& flags) {
  const std::string path = flags.String("parity_fixture", "");
  if (path.empty()) return std::nullopt;
  depth::model::SafetensorsContents contents = depth::model::ReadSafetensors(path);
  ParityFixture fixture;
  fixture.tensors = std::move(contents.tensors);
  fixture.iterations = std::stoi(contents.metadata.at("iters"));
  fixture.mono_input_size = std::stoi(contents.metadata.at("mono_input_size"));
  return fixture;
}

struct ParityFigure {
  std::string name;
  torch::Tensor actual, expected;
  double tolerance;  // as in the parity tests
};

// fp32: prints *_parity_<name>_max_abs and returns false when one is outside
// its tolerance. Other precisions: prints *_<precision>_drift_{max,mean}_abs.
bool ReportParity(const std::string& prefix, depth::model::Precision precision,
                  const std::vector<ParityFigure>& figures) {
  bool ok = true;
  for (const ParityFigure& f : figures) {
    const torch::Tensor diff = AbsDiff(f.actual, f.expected);
    const double max_abs = diff.max().item<double>();
    if (precision == depth::model::Precision::kFloat32) {
      std::cout << prefix << "_parity_" << f.name << "_max_abs=" << max_abs << "\n";
      ok = ok && max_abs <= f.tolerance;
    } else {
      const std::string key = prefix + "_" + depth::model::PrecisionName(precision) + "_drift_" + f.name;
      std::cout << key << "_max_abs=" << max_abs << "\n"
                << key << "_mean_abs=" << diff.mean().item<double>() << "\n";
    }
  }
  return ok;
}

bool CheckStereoParity(const depth::model::StereoAnywhere& model, const ParityFixture& fixture,
                       const torch::Device& device) {
  const depth::model::StereoInputs inputs{
      fixture.Rgb01("left_u8", device), fixture.Rgb01("right_u8", device),
      fixture.at("mono_left").to(device), fixture.at("mono_right").to(device)};
  const depth::model::StereoOutputs out = Infer(model, inputs, fixture.iterations);
  return ReportParity(
      "stereo", model->precision(),
      {{"disparity", out.disparity, fixture.at("disparity"), 2e-3},
       {"confidence", out.confidence, fixture.at("confidence"), 5e-5},
       {"scaled_mono_left", out.scaled_mono_left, fixture.at("scaled_mono_left"), 2e-3}});
}

bool CheckVfmParity(depth::model::MonoDepthModel& vfm, depth::model::Precision precision,
                    const ParityFixture& fixture, const torch::Device& device) {
  const torch::Tensor raw = vfm.PredictRaw(
      torch::cat({fixture.Rgb01("left_u8", device), fixture.Rgb01("right_u8", device)}));
  const auto [left, right] =
      depth::model::NormalizePairJointly(raw.slice(0, 0, 1), raw.slice(0, 1, 2));
  return ReportParity("vfm", precision,
                      {{"mono_left", left.unsqueeze(1), fixture.at("mono_left"), 1e-4},
                       {"mono_right", right.unsqueeze(1), fixture.at("mono_right"), 1e-4}});
}

depth::model::StereoAnywhere LoadStereo(const Flags& flags, const torch::Device& device,
                                        depth::model::Precision precision) {
  const std::string weights = flags.String("stereo_weights", "");
  if (!weights.empty()) return depth::model::LoadStereoAnywhere(weights, device, {}, precision);
  depth::model::StereoAnywhere model;
  model->to(device);
  model->eval();
  model->set_precision(precision);
  return model;
}

// Returns the best forward (prepare + iterations + finish) in ms.
double BenchStereo(const depth::model::StereoAnywhere& model, const Flags& flags,
                   const torch::Device& device) {
  const int height = flags.Int("height", 256), width = flags.Int("width", 512);
  const int iters = flags.Int("iters", 32), repeats = flags.Int("repeats", 3);
  const int batch = flags.Int("batch", 1);
  const depth::model::StereoInputs inputs =
      SyntheticInputs(batch, height, width, device);
  depth::model::PrepareOptions options;
  options.vol_downsample = flags.Int("vol_downsample", 0);
  options.right_view = flags.Int("right_view", 0) != 0;

  const PeakRss peak_rss;
  double best_total = std::numeric_limits<double>::infinity();
  double best_prepare = best_total, best_iterate = best_total, best_finish = best_total;
  for (int repeat = 0; repeat <= repeats; ++repeat) {
    std::optional<StereoAnywhereRun> run;
    const double prepare = TimeMs(device, [&] { run.emplace(model, inputs, options); });
    const double iterate = TimeMs(device, [&] { run->Iterate(iters); });
    const double finish = TimeMs(device, [&] { run->Finish(); });
    if (repeat == 0) continue;  // warm-up
    best_total = std::min(best_total, prepare + iterate + finish);
    best_prepare = std::min(best_prepare, prepare);
    best_iterate = std::min(best_iterate, iterate);
    best_finish = std::min(best_finish, finish);
  }
  std::cout << "stereo_height=" << height << "\nstereo_width=" << width
            << "\nstereo_batch=" << batch << "\nstereo_iters=" << iters
            << "\nstereo_prepare_ms=" << best_prepare
            << "\nstereo_iterate_ms=" << best_iterate
            << "\nstereo_per_iteration_ms=" << best_iterate / std::max(iters, 1)
            << "\nstereo_finish_ms=" << best_finish
            << "\nstereo_forward_ms=" << best_total
            << "\nstereo_vol_downsample=" << options.vol_downsample
            << "\nstereo_right_view=" << options.right_view << "\n";
  peak_rss.Report("stereo");
  // One more forward under LibTorch's profiler: every op's time, as a Chrome
  // trace (chrome://tracing) to find where a precision spends it.
  if (const std::string trace = flags.String("stereo_profile", ""); !trace.empty()) {
    {
      torch::autograd::profiler::RecordProfile profile(trace);
      StereoAnywhereRun run(model, inputs, options);
      run.Iterate(iters);
      run.Finish();
    }
    std::cout << "stereo_profile=" << trace << "\n";
  }
  return best_total;
}

// Milliseconds of each stage of one forward of the pair, summed over the
// ViT's blocks. The network's parts run one at a time as
// DepthAnythingV2Impl::forward and the VFM's PredictRaw compose them.
struct VfmStages {
  double preprocess = 0, patch_embed = 0, attention = 0, qkv_proj = 0, mlp = 0,
         head = 0, resize = 0;
  int64_t tokens = 0;  // per image, class token included
  torch::Tensor raw;  // the result, to compare with PredictRaw's

  void KeepMin(const VfmStages& other) {
    for (auto [mine, theirs] :
         {std::pair{&preprocess, other.preprocess}, {&patch_embed, other.patch_embed},
          {&attention, other.attention}, {&qkv_proj, other.qkv_proj}, {&mlp, other.mlp},
          {&head, other.head}, {&resize, other.resize}}) {
      *mine = std::min(*mine, theirs);
    }
  }
};

VfmStages TimeVfmStages(depth::model::DepthAnythingV2& net, const torch::Tensor& rgb01,
                        int input_size, depth::model::Precision precision,
                        const torch::Device& device) {
  namespace F = torch::nn::functional;
  c10::InferenceMode inference;
  const depth::model::AutocastScope autocast(precision, device);
  VfmStages ms;
  torch::Tensor input;
  ms.preprocess = TimeMs(device, [&] {
    input = depth::model::PrepareVfmInput(
        rgb01, depth::model::LowerBoundResizeShape({rgb01.size(2), rgb01.size(3)},
                                                   {input_size, input_size}),
        depth::model::MonoConvention::kStereoAnywhere);
  });
  depth::model::DinoVisionTransformerImpl& vit = *net->pretrained;
  const int64_t grid_h = input.size(2) / vit.kPatchSize, grid_w = input.size(3) / vit.kPatchSize;
  ms.tokens = 1 + grid_h * grid_w;
  torch::Tensor x;
  ms.patch_embed = TimeMs(device, [&] {
    x = vit.patch_embed->forward(input);
    x = torch::cat({vit.cls_token.expand({x.size(0), -1, -1}), x}, 1) +
        vit.InterpolatePosEncoding(grid_h, grid_w);
  });
  const std::vector<int64_t>& layers = net->config().intermediate_layers;
  std::vector<torch::Tensor> features;
  for (int64_t i = 0; i <= layers.back(); ++i) {
    depth::model::BlockImpl& block = vit.blocks->at<depth::model::BlockImpl>(i);
    ms.attention += TimeMs(device, [&] {
      x = block.AttentionResidual(x);
    });
    // The attention's two projections alone, on inputs of their shapes.
    const torch::Tensor normed = block.norm1->forward(x);
    ms.qkv_proj += TimeMs(device, [&] {
      depth::model::LinearOnRows(normed, block.attn->qkv->weight, block.attn->qkv->bias);
      depth::model::LinearOnRows(normed, block.attn->proj->weight, block.attn->proj->bias);
    });
    ms.mlp += TimeMs(device, [&] {
      x = block.MlpResidual(x);
    });
    if (std::find(layers.begin(), layers.end(), i) != layers.end()) {
      features.push_back(vit.norm->forward(x).slice(1, 1));
    }
  }
  torch::Tensor depth;
  ms.head = TimeMs(device, [&] {
    depth = net->depth_head->forward(features, grid_h, grid_w, /*output_align_corners=*/false)
                .relu_()
                .squeeze(1);
  });
  ms.resize = TimeMs(device, [&] {
    ms.raw = F::interpolate(depth.to(torch::kFloat).unsqueeze(1),
                            F::InterpolateFuncOptions()
                                .size(std::vector<int64_t>{rgb01.size(2), rgb01.size(3)})
                                .mode(torch::kBilinear)
                                .align_corners(false))
                 .squeeze(1);
  });
  return ms;
}

// Returns the VFM's best forward of the pair in ms.
double BenchVfm(const Flags& flags, const torch::Device& device,
                depth::model::Precision precision) {
  const int height = flags.Int("height", 256), width = flags.Int("width", 512);
  const int repeats = flags.Int("repeats", 3);
  const int input_size = flags.Int("vfm_input_size", 518);
  const std::string weights = flags.String("vfm_weights", "");
  depth::model::DepthAnythingV2 net =
      weights.empty() ? depth::model::DepthAnythingV2(
                            depth::model::DepthAnythingV2ConfigFor(flags.String("vfm_encoder", "")))
                      : depth::model::LoadDepthAnythingV2Network(weights);
  const auto vfm = depth::model::WrapDepthAnythingV2(net, input_size, device, precision);
  // Both views of one pair, as the pipeline runs them.
  const torch::Tensor images =
      torch::rand({2, 3, height, width}, torch::TensorOptions().device(device));
  const PeakRss peak_rss;
  double best = std::numeric_limits<double>::infinity();
  torch::Tensor raw;
  for (int repeat = 0; repeat <= repeats; ++repeat) {
    const double ms = TimeMs(device, [&] { raw = vfm->PredictRaw(images); });
    if (repeat > 0) best = std::min(best, ms);
  }
  std::cout << "vfm_encoder=" << vfm->Encoder() << "\nvfm_input_size=" << input_size
            << "\nvfm_forward_ms=" << best << "\n";
  peak_rss.Report("vfm");
  if (flags.Int("vfm_stages", 1) == 0) return best;
  constexpr double kInf = std::numeric_limits<double>::infinity();
  VfmStages stages{kInf, kInf, kInf, kInf, kInf, kInf, kInf};
  VfmStages last;
  for (int repeat = 0; repeat < std::max(repeats, 1); ++repeat) {
    last = TimeVfmStages(net, images, input_size, precision, device);
    stages.KeepMin(last);
  }
  // Per image and block: the MLP's two products are 16 N D^2 FLOPs, the
  // attention's products of q, k and v 4 N^2 D (N tokens, width D).
  const double n = static_cast<double>(last.tokens);
  const double d = static_cast<double>(net->config().backbone.embed_dim);
  const double images_blocks = 2.0 * (net->config().intermediate_layers.back() + 1);
  const double mlp_gflop = images_blocks * 16 * n * d * d / 1e9;
  const double attention_core_gflop = images_blocks * 4 * n * n * d / 1e9;
  std::cout << "vfm_stage_preprocess_ms=" << stages.preprocess
            << "\nvfm_stage_patch_embed_ms=" << stages.patch_embed
            << "\nvfm_stage_attention_ms=" << stages.attention
            << "\nvfm_stage_attention_qkv_proj_ms=" << stages.qkv_proj
            << "\nvfm_stage_mlp_ms=" << stages.mlp << "\nvfm_stage_head_ms=" << stages.head
            << "\nvfm_stage_resize_ms=" << stages.resize
            << "\nvfm_tokens_per_image=" << last.tokens
            << "\nvfm_mlp_gflop_per_s=" << mlp_gflop / stages.mlp * 1e3
            << "\nvfm_attention_core_gflop_per_s="
            << attention_core_gflop / (stages.attention - stages.qkv_proj) * 1e3
            << "\nvfm_stages_vs_forward_max_abs="
            << (last.raw - raw).abs().max().item<double>() << "\n";
  return best;
}

// Writes a random Depth Anything v2 of `encoder` size with torch.save's
// format and times reading it back (see the file comment).
void BenchCheckpoint(const Flags& flags) {
  const std::string encoder = flags.String("checkpoint_encoder", "");
  const int repeats = flags.Int("repeats", 3);
  const std::filesystem::path path =
      std::filesystem::path(flags.String("checkpoint_dir", "/tmp")) /
      ("depth_model_bench_dav2_" + encoder + ".pth");
  {
    // torch.save's layout (model/checkpoint/zip_writer.h, pickle_writer.h):
    // one stored record per tensor, the pickle naming them.
    namespace pickle = depth::model::pickle;
    std::vector<depth::model::ZipWriterEntry> records;
    std::vector<std::pair<std::string, std::string>> items;
    {
      depth::model::DepthAnythingV2 net(depth::model::DepthAnythingV2ConfigFor(encoder));
      const auto add = [&](const std::string& name, const torch::Tensor& tensor) {
        const torch::Tensor values = tensor.contiguous();
        pickle::TensorSpec spec;
        spec.storage_key = std::to_string(records.size());
        spec.storage_numel = values.numel();
        spec.size = values.sizes().vec();
        spec.stride = values.strides().vec();
        items.emplace_back(name, pickle::Tensor(spec));
        records.push_back({"archive/data/" + spec.storage_key,
                           std::string(static_cast<const char*>(values.data_ptr()),
                                       values.numel() * values.element_size())});
      };
      for (const auto& item : net->named_parameters()) add(item.key(), item.value());
      for (const auto& item : net->named_buffers()) add(item.key(), item.value());
    }
    records.insert(records.begin(), {"archive/data.pkl", pickle::Program(pickle::Dict(items))});
    records.push_back({"archive/byteorder", "little"});
    const std::string archive = depth::model::WriteZip(records);
    records.clear();
    std::ofstream(path, std::ios::binary).write(archive.data(),
                                                static_cast<std::streamsize>(archive.size()));
  }
  const std::string bytes = depth::model::ReadFileBytes(path.string());
  double best_crc = std::numeric_limits<double>::infinity();
  double best_index = best_crc, best_load = best_crc;
  size_t entries = 0, tensors = 0;
  const torch::Device cpu(torch::kCPU);
  for (int repeat = 0; repeat <= repeats; ++repeat) {
    std::vector<std::string_view> contents;
    const double index = TimeMs(cpu, [&] {
      const depth::model::ZipArchive archive(bytes);
      for (const std::string& name : archive.Names()) contents.push_back(*archive.Find(name));
    });
    const double crc = TimeMs(cpu, [&] {
      for (const std::string_view entry : contents) depth::model::Crc32(entry);
    });
    const double load = TimeMs(cpu, [&] {
      tensors = depth::model::ReadTorchCheckpoint(path.string()).size();
    });
    entries = contents.size();
    if (repeat == 0) continue;  // warm-up: the file enters the page cache
    best_crc = std::min(best_crc, crc);
    best_index = std::min(best_index, index);
    best_load = std::min(best_load, load);
  }
  std::filesystem::remove(path);
  std::cout << "checkpoint_encoder=" << encoder << "\ncheckpoint_bytes=" << bytes.size()
            << "\ncheckpoint_entries=" << entries << "\ncheckpoint_tensors=" << tensors
            << "\ncheckpoint_crc_ms=" << best_crc
            << "\ncheckpoint_crc_mb_per_s=" << bytes.size() / 1e3 / best_crc
            << "\ncheckpoint_index_ms=" << best_index
            << "\ncheckpoint_load_ms=" << best_load << "\n";
}

}  // namespace

int main(int argc, char** argv) {
  try {
    const Flags flags(argc, argv);
    // As depth_server runs; --default_allocator=1 measures glibc's defaults,
    // --aten_avx512=0 LibTorch's default choice of CPU kernels.
    const bool tuned_allocator =
        flags.Int("default_allocator", 0) == 0 && depth::model::KeepFreedTensorMemory();
    const char* kernels = flags.Int("aten_avx512", 1) != 0 ? depth::model::PreferAvx512Kernels()
                                                           : std::getenv("ATEN_CPU_CAPABILITY");
    std::cout << "tuned_allocator=" << tuned_allocator
              << "\naten_cpu_capability=" << (kernels && *kernels ? kernels : "default") << "\n";
    const int threads = flags.Int("threads", 2);
    at::set_num_threads(threads);
    const torch::Device device(flags.String("device", "cpu"));
    const depth::model::Precision precision =
        depth::model::ParsePrecision(flags.String("precision", "fp32"));
    std::cout << "threads=" << threads << "\ndevice=" << device
              << "\nprecision=" << depth::model::PrecisionName(precision) << "\n";
    torch::NoGradGuard no_grad;
    if (!flags.String("checkpoint_encoder", "").empty()) {
      BenchCheckpoint(flags);
      return 0;
    }
    depth::model::StereoAnywhere stereo{nullptr};
    double stereo_ms = 0;
    if (flags.Int("stereo", 1) != 0) {
      stereo = LoadStereo(flags, device, precision);
      stereo_ms = BenchStereo(stereo, flags, device);
    }
    const std::string vfm_weights = flags.String("vfm_weights", "");
    if (!vfm_weights.empty() || !flags.String("vfm_encoder", "").empty()) {
      const double vfm_ms = BenchVfm(flags, device, precision);
      // A whole frame: both views through the VFM, then the stereo network.
      if (!stereo.is_empty()) std::cout << "pair_forward_ms=" << vfm_ms + stereo_ms << "\n";
    }
    const std::optional<ParityFixture> fixture = LoadParityFixture(flags);
    if (fixture && stereo.is_empty()) {
      throw std::invalid_argument("--parity_fixture checks the stereo network: not with --stereo=0");
    }
    if (fixture) {
      // The benchmarked precision (its drift), then the gated fp32 check.
      std::vector<depth::model::Precision> checked{precision};
      if (precision != depth::model::Precision::kFloat32) {
        checked.push_back(depth::model::Precision::kFloat32);
      }
      bool ok = true;
      for (const depth::model::Precision p : checked) {
        stereo->set_precision(p);
        ok = CheckStereoParity(stereo, *fixture, device) && ok;
        if (vfm_weights.empty()) continue;
        const auto vfm = depth::model::LoadDepthAnythingV2(vfm_weights, fixture->mono_input_size,
                                                           device, p);
        ok = CheckVfmParity(*vfm, p, *fixture, device) && ok;
      }
      std::cout << "parity_ok=" << ok << "\n";
      if (!ok) return 1;
    }
  } catch (const std::exception& e) {
    std::cerr << "depth_model_bench: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
