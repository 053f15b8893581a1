// Stereo Anywhere against the reference fixtures (seeded weights, one Aloe
// crop), stage by stage, plus the properties of the staged API.
#include "model/stereoanywhere/stereo_anywhere.h"

#include <iostream>
#include <sstream>
#include <string>

#include <ATen/autocast_mode.h>
#include <gtest/gtest.h>
#include <torch/torch.h>

#include "model/checkpoint/checkpoint.h"
#include "tests/support/fixtures.h"
#include "tests/support/float_noise.h"

namespace depth::model {
namespace {

using testing::FloatNoise;
using torch::indexing::Slice;

struct Fixture {
  StereoAnywhere model{nullptr};
  NamedTensors expected;
  std::vector<int64_t> pad;  // left, right, top, bottom
};

// Loaded once: the checkpoint and the reference tensors.
const Fixture& LoadFixture(const std::string& weights, const std::string& pipeline) {
  static const Fixture fixture = [&] {
    Fixture f;
    f.model = LoadStereoAnywhere(weights, torch::kCPU);
    SafetensorsContents contents = ReadSafetensors(pipeline);
    f.expected = std::move(contents.tensors);
    // "[left, right, top, bottom]".
    std::string pad = contents.metadata.at("pad");
    for (char& c : pad) {
      if (c == '[' || c == ']' || c == ',') c = ' ';
    }
    std::istringstream stream(pad);
    for (int64_t value; stream >> value;) f.pad.push_back(value);
    return f;
  }();
  return fixture;
}

double MaxAbsDiff(const torch::Tensor& actual, const torch::Tensor& expected) {
  return (actual.to(torch::kFloat) - expected.to(torch::kFloat)).abs().max().item<double>();
}

void ExpectClose(const torch::Tensor& actual, const torch::Tensor& expected,
                 double tolerance, const std::string& name) {
  ASSERT_TRUE(actual.defined()) << name;
  ASSERT_EQ(actual.sizes(), expected.sizes()) << name;
  const double diff = MaxAbsDiff(actual, expected);
  EXPECT_LE(diff, tolerance) << name << ": max abs diff " << diff;
  std::cout << "[ parity   ] " << name << " max abs diff " << diff << "\n";
}

// Within float noise of `expected` (tests/support/float_noise.h).
void ExpectNoiseEqual(const torch::Tensor& actual, const torch::Tensor& expected,
                      const std::string& name) {
  ASSERT_EQ(actual.sizes(), expected.sizes()) << name;
  EXPECT_LE(MaxAbsDiff(actual, expected), FloatNoise(expected.abs().max().item<double>()))
      << name;
}

// Runs of the same pairs in different batches (alone, beside their mirrors,
// beside another pair, or in two separate runs of a doubled batch) take
// different BLAS and oneDNN blockings, and the recurrent iterations carry the
// rounding on: up to 1.4e-5 px and 5.2e-5 in stereo confidence (softlrc
// samples the other view at x - d, where edges amplify) were measured on
// AVX-512 machines. The bounds are a tenth of section 8's tolerances for the
// disparity and half of them for the confidence.
constexpr double kBatchNoisePx = 2e-4;
constexpr double kBatchNoiseConfidence = 5e-4;

class StereoAnywhereParityTest : public ::testing::Test {
 protected:
  void SetUp() override {
    DEPTH_REQUIRE_FIXTURE(weights, "stereoanywhere_seeded.pth");
    DEPTH_REQUIRE_FIXTURE(pipeline, "pipeline_shared.safetensors");
    at::set_num_threads(2);
    fixture_ = &LoadFixture(weights, pipeline);
  }

  const torch::Tensor& Expected(const std::string& name) const {
    return fixture_->expected.at(name);
  }
  StereoInputs PaddedInputs() const {
    return {Expected("padded_left"), Expected("padded_right"),
            Expected("padded_mono_left"), Expected("padded_mono_right")};
  }
  StereoInputs UnpaddedInputs() const {
    return {Expected("left_u8").to(torch::kFloat) / 255,
            Expected("right_u8").to(torch::kFloat) / 255, Expected("mono_left"),
            Expected("mono_right")};
  }
  torch::Tensor CropFixturePadding(const torch::Tensor& x) const {
    const auto& pad = fixture_->pad;
    return x.index({Slice(), Slice(), Slice(pad[2], x.size(2) - pad[3]),
                    Slice(pad[0], x.size(3) - pad[1])});
  }
  int Iterations() const { return 8; }

  const Fixture* fixture_ = nullptr;
};

TEST_F(StereoAnywhereParityTest, CheckpointKeysMapOneToOne) {
  DEPTH_REQUIRE_FIXTURE(weights, "stereoanywhere_seeded.pth");
  const NamedTensors tensors = ReadCheckpoint(weights);
  EXPECT_EQ(tensors.size(), 390u);
  StereoAnywhere model;
  // Throws on any missing, unexpected or mis-shaped key.
  LoadStateDict(*model, tensors);
  size_t entries = 0;
  for (const auto& item : model->named_parameters()) (void)item, ++entries;
  for (const auto& item : model->named_buffers()) (void)item, ++entries;
  EXPECT_EQ(entries, 390u);
}

TEST_F(StereoAnywhereParityTest, IntermediatesMatchReferenceStageByStage) {
  PrepareOptions options;
  options.keep_intermediates = true;
  StereoAnywhereRun run(fixture_->model, PaddedInputs(), options);
  const StereoIntermediates& got = run.intermediates();
  // Encoders.
  ExpectClose(got.fnet_left, Expected("fnet_left"), 1e-4, "fnet_left");
  ExpectClose(got.fnet_right, Expected("fnet_right"), 1e-4, "fnet_right");
  ExpectClose(got.context.hidden[0], Expected("cnet_net0"), 1e-4, "cnet_net0");
  ExpectClose(got.context.context[0], Expected("cnet_inp0"), 1e-4, "cnet_inp0");
  ExpectClose(got.context.hidden[2], Expected("cnet_net2"), 1e-4, "cnet_net2");
  // Mono guidance.
  ExpectClose(got.mono_left_low, Expected("mono_left_low"), 1e-6, "mono_left_low");
  ExpectClose(got.mono_right_low, Expected("mono_right_low"), 1e-6, "mono_right_low");
  ExpectClose(got.normals_left_low, Expected("normals_left_low"), 1e-6, "normals_left_low");
  ExpectClose(got.normals_right_low, Expected("normals_right_low"), 1e-6, "normals_right_low");
  ExpectClose(got.hourglass_mono_out, Expected("hourglass_mono_out"), 1e-4,
              "hourglass_mono_out");
  ExpectClose(got.mono_volume_disp, Expected("mono_volume_disp"), 1e-4, "mono_volume_disp");
  ExpectClose(got.mono_volume_conf, Expected("mono_volume_conf"), 1e-4, "mono_volume_conf");
  ExpectClose(got.coarse_disp_left_low, Expected("coarse_disp_left_low"), 1e-3,
              "coarse_disp_left_low");
  ExpectClose(got.coarse_disp_right_low, Expected("coarse_disp_right_low"), 1e-3,
              "coarse_disp_right_low");
  ExpectClose(got.entropy_conf_left_low, Expected("entropy_conf_left_low"), 1e-5,
              "entropy_conf_left_low");
  ExpectClose(got.entropy_conf_right_low, Expected("entropy_conf_right_low"), 1e-5,
              "entropy_conf_right_low");
  ExpectClose(got.softlrc_left_low, Expected("softlrc_left_low"), 1e-4, "softlrc_left_low");
  ExpectClose(got.softlrc_right_low, Expected("softlrc_right_low"), 1e-4,
              "softlrc_right_low");
  ExpectClose(got.conf_left_low, Expected("conf_left_low"), 5e-5, "conf_left_low");
  ExpectClose(got.conf_right_low, Expected("conf_right_low"), 5e-5, "conf_right_low");
  ExpectClose(got.mirror_conf_low, Expected("mirror_conf_low"), 1e-4, "mirror_conf_low");
  ExpectClose(got.truncate_volume, Expected("truncate_volume"), 1e-5, "truncate_volume");

  run.Iterate(Iterations());
  const StereoOutputs out = run.Finish();
  ExpectClose(out.scale, Expected("scale"), 1e-4, "scale");
  ExpectClose(out.shift, Expected("shift"), 1e-3, "shift");
  ExpectClose(CropFixturePadding(out.disparity), Expected("disparity"), 2e-3, "disparity");
  ExpectClose(CropFixturePadding(out.confidence), Expected("confidence"), 5e-5,
              "confidence");
  ExpectClose(CropFixturePadding(out.scaled_mono_left), Expected("scaled_mono_left"), 2e-3,
              "scaled_mono_left");
  ExpectClose(CropFixturePadding(out.scaled_mono_right), Expected("scaled_mono_right"),
              2e-3, "scaled_mono_right");
  EXPECT_EQ(out.iterations, Iterations());
}

TEST_F(StereoAnywhereParityTest, UnpaddedImagesArePaddedAndCroppedLikeTheReference) {
  const StereoInputs inputs = UnpaddedInputs();
  // The fixture's padded images are exactly the replicate-padded inputs.
  StereoAnywhereRun run(fixture_->model, inputs, {torch::Tensor(), true});
  ExpectClose(run.intermediates().padded_left, Expected("padded_left"), 0, "padded_left");
  ExpectClose(run.intermediates().padded_mono_right, Expected("padded_mono_right"), 0,
              "padded_mono_right");
  run.Iterate(Iterations());
  const StereoOutputs out = run.Finish();
  ExpectClose(out.disparity, Expected("disparity"), 2e-3, "disparity");
  ExpectClose(out.confidence, Expected("confidence"), 5e-5, "confidence");
  ExpectClose(out.scaled_mono_left, Expected("scaled_mono_left"), 2e-3, "scaled_mono_left");
  ExpectClose(out.scaled_mono_right, Expected("scaled_mono_right"), 2e-3,
              "scaled_mono_right");
}

// bf16 autocast (--precision=bf16): float outputs near the fp32 reference, and
// the calling thread's autocast state as it was. Measured at 8 iterations:
// disparity 0.053 px at most, 0.013 px on average.
TEST_F(StereoAnywhereParityTest, BFloat16StaysCloseToTheReference) {
  DEPTH_REQUIRE_FIXTURE(weights, "stereoanywhere_seeded.pth");
  const StereoAnywhere bf16 =
      LoadStereoAnywhere(weights, torch::kCPU, {}, Precision::kBFloat16);
  const StereoOutputs out = Infer(bf16, UnpaddedInputs(), Iterations());
  EXPECT_FALSE(at::autocast::is_cpu_enabled());
  ASSERT_EQ(out.disparity.scalar_type(), torch::kFloat);
  ASSERT_EQ(out.confidence.scalar_type(), torch::kFloat);
  const torch::Tensor error = (out.disparity - Expected("disparity")).abs();
  std::cout << "[ bf16     ] disparity max abs diff " << error.max().item<double>()
            << ", mean " << error.mean().item<double>() << "\n";
  EXPECT_LE(error.max().item<double>(), 0.25);
  EXPECT_LE(error.mean().item<double>(), 0.05);
  // Not the fp32 result: the convolutions did run in bf16.
  EXPECT_GT(error.max().item<double>(), 1e-3);
  ExpectClose(out.confidence, Expected("confidence"), 1e-4, "bf16 confidence");
  ExpectClose(out.scaled_mono_left, Expected("scaled_mono_left"), 1e-2, "bf16 scaled_mono_left");
}

TEST(StereoAnywhereTest, Fp16IsRefusedOffCudaBeforeTheFileIsRead) {
  EXPECT_THROW(LoadStereoAnywhere("absent.pth", torch::kCPU, {}, Precision::kFloat16),
               PrecisionError);
}

TEST_F(StereoAnywhereParityTest, StagedRunEqualsOneShotInference) {
  const StereoInputs inputs = UnpaddedInputs();
  const StereoOutputs one_shot = Infer(fixture_->model, inputs, 5);
  StereoAnywhereRun run(fixture_->model, inputs);
  run.Iterate(2);
  run.Iterate(0);
  const StereoOutputs early = run.Finish();  // finishing does not end the run
  EXPECT_EQ(early.iterations, 2);
  run.Iterate(3);
  const StereoOutputs staged = run.Finish();
  EXPECT_EQ(staged.iterations, 5);
  ExpectNoiseEqual(staged.disparity, one_shot.disparity, "disparity");
  ExpectNoiseEqual(staged.confidence, one_shot.confidence, "confidence");
  ExpectNoiseEqual(staged.scaled_mono_left, one_shot.scaled_mono_left, "scaled_mono_left");
  EXPECT_GT(MaxAbsDiff(early.disparity, one_shot.disparity),
            100 * FloatNoise(one_shot.disparity.abs().max().item<double>()));
}

TEST_F(StereoAnywhereParityTest, WarmStartFromTheScaledMonoInitIsIdentical) {
  const StereoInputs inputs = UnpaddedInputs();
  StereoAnywhereRun cold(fixture_->model, inputs);
  PrepareOptions options;
  options.initial_disparity_low = cold.disparity_low();
  StereoAnywhereRun warm(fixture_->model, inputs, options);
  cold.Iterate(2);
  warm.Iterate(2);
  ExpectNoiseEqual(warm.Finish().disparity, cold.Finish().disparity, "disparity");

  // A different start changes the result.
  options.initial_disparity_low = cold.disparity_low() + 3;
  StereoAnywhereRun shifted(fixture_->model, inputs, options);
  shifted.Iterate(2);
  const torch::Tensor cold_disparity = cold.Finish().disparity;
  EXPECT_GT(MaxAbsDiff(shifted.Finish().disparity, cold_disparity),
            100 * FloatNoise(cold_disparity.abs().max().item<double>()));
}

TEST_F(StereoAnywhereParityTest, BatchOfPairsMatchesEachPairAlone) {
  // Two different pairs (odd sizes: 70 x 90 crops) alone and as one batch.
  const StereoInputs full = UnpaddedInputs();
  const auto crop = [&full](int64_t y, int64_t x) {
    const auto c = [&](const torch::Tensor& t) {
      return t.index({Slice(), Slice(), Slice(y, y + 70), Slice(x, x + 90)}).contiguous();
    };
    return StereoInputs{c(full.left), c(full.right), c(full.mono_left), c(full.mono_right)};
  };
  const StereoInputs a = crop(0, 0), b = crop(30, 60);
  const StereoInputs both{torch::cat({a.left, b.left}), torch::cat({a.right, b.right}),
                          torch::cat({a.mono_left, b.mono_left}),
                          torch::cat({a.mono_right, b.mono_right})};
  constexpr int kIterations = 4;
  const StereoOutputs alone_a = Infer(fixture_->model, a, kIterations);
  const StereoOutputs alone_b = Infer(fixture_->model, b, kIterations);
  const StereoOutputs batched = Infer(fixture_->model, both, kIterations);
  ASSERT_EQ(batched.disparity.size(0), 2);
  for (const auto& [index, alone] : {std::pair<int, const StereoOutputs*>{0, &alone_a},
                                     std::pair<int, const StereoOutputs*>{1, &alone_b}}) {
    const auto pick = [index = index](const torch::Tensor& t) { return t.narrow(0, index, 1); };
    const std::string name = "pair " + std::to_string(index);
    ExpectClose(pick(batched.disparity), alone->disparity, kBatchNoisePx, name + " disparity");
    ExpectClose(pick(batched.confidence), alone->confidence, 1e-5, name + " confidence");
    ExpectClose(pick(batched.scaled_mono_left), alone->scaled_mono_left, 1e-5,
                name + " scaled_mono_left");
    ExpectClose(pick(batched.scale), alone->scale, 1e-5, name + " scale");
    ExpectClose(pick(batched.shift), alone->shift, 1e-5, name + " shift");
  }
  EXPECT_GT(MaxAbsDiff(alone_a.scale, alone_b.scale), 1e-4) << "pairs should differ";
}

// A fixture file's tensors (H x W maps become 1 x 1 x H x W).
NamedTensors ReadFixtureMaps(const std::string& path) {
  NamedTensors tensors = ReadSafetensors(path).tensors;
  for (auto& [name, tensor] : tensors) {
    if (tensor.dim() == 2) tensor = tensor.unsqueeze(0).unsqueeze(0);
  }
  return tensors;
}

// Section 7 of REFERENCE.md: a gray pair takes the 1-channel path.
TEST_F(StereoAnywhereParityTest, GrayPairTakesTheReferenceOneChannelPath) {
  DEPTH_REQUIRE_FIXTURE(gray, "gray_shared.safetensors");
  const NamedTensors expected = ReadFixtureMaps(gray);
  const StereoInputs inputs{expected.at("left_gray_u8").to(torch::kFloat) / 255,
                            expected.at("right_gray_u8").to(torch::kFloat) / 255,
                            expected.at("mono_left"), expected.at("mono_right")};
  const StereoOutputs out = Infer(fixture_->model, inputs, Iterations());
  ExpectClose(out.disparity, expected.at("disparity"), 2e-3, "gray disparity");
  ExpectClose(out.confidence, expected.at("confidence"), 5e-5, "gray confidence");
  ExpectClose(out.scaled_mono_left, expected.at("scaled_mono_left"), 2e-3,
              "gray scaled_mono_left");
  ExpectClose(out.scaled_mono_right, expected.at("scaled_mono_right"), 2e-3,
              "gray scaled_mono_right");
  // Gray replicated to RGB without the joint normalisation is another result.
  const StereoOutputs as_rgb =
      Infer(fixture_->model,
            {inputs.left.repeat({1, 3, 1, 1}), inputs.right.repeat({1, 3, 1, 1}),
             inputs.mono_left, inputs.mono_right},
            Iterations());
  EXPECT_GT(MaxAbsDiff(as_rgb.disparity, expected.at("disparity")), 2e-2);
}

// Section 8: the mirrored pair in the same batch and the soft left-right
// check of the final disparities.
TEST_F(StereoAnywhereParityTest, RightViewAndStereoConfidenceMatchTheReference) {
  DEPTH_REQUIRE_FIXTURE(lr, "lr_shared.safetensors");
  const NamedTensors expected = ReadFixtureMaps(lr);
  PrepareOptions options;
  options.right_view = true;
  StereoAnywhereRun run(fixture_->model, UnpaddedInputs(), options);
  run.Iterate(Iterations());
  const StereoOutputs out = run.Finish();
  ExpectClose(out.disparity, Expected("disparity"), 2e-3, "disparity");
  ExpectClose(out.confidence, Expected("confidence"), 5e-5, "confidence");
  ExpectClose(out.scaled_mono_left, Expected("scaled_mono_left"), 2e-3, "scaled_mono_left");
  ExpectClose(out.disparity_right, expected.at("disparity_right"), 2e-3, "disparity_right");
  ExpectClose(out.stereo_confidence, expected.at("stereo_confidence"), 1e-3,
              "stereo_confidence");
  ExpectClose(out.stereo_confidence_right, expected.at("stereo_confidence_right"), 1e-3,
              "stereo_confidence_right");
  EXPECT_EQ(out.scale.sizes(), (std::vector<int64_t>{1}));
  EXPECT_EQ(run.disparity_low().size(0), 1);
}

TEST_F(StereoAnywhereParityTest, RightViewStagedAndWarmStartedRunsShareTheIterations) {
  const StereoInputs inputs = UnpaddedInputs();
  PrepareOptions options;
  options.right_view = true;
  StereoAnywhereRun cold(fixture_->model, inputs, options);
  // The direct view's warm start leaves the mirrored pairs' initialisation.
  options.initial_disparity_low = cold.disparity_low();
  StereoAnywhereRun warm(fixture_->model, inputs, options);
  cold.Iterate(1);
  const StereoOutputs early = cold.Finish();
  cold.Iterate(2);
  warm.Iterate(3);
  const StereoOutputs cold_out = cold.Finish(), warm_out = warm.Finish();
  EXPECT_EQ(cold_out.iterations, 3);
  ExpectClose(warm_out.disparity, cold_out.disparity, kBatchNoisePx, "disparity");
  ExpectClose(warm_out.disparity_right, cold_out.disparity_right, kBatchNoisePx,
              "disparity_right");
  ExpectClose(warm_out.stereo_confidence, cold_out.stereo_confidence, kBatchNoiseConfidence,
              "stereo_confidence");
  const StereoOutputs alone = Infer(fixture_->model, inputs, 3);
  ExpectClose(cold_out.disparity, alone.disparity, kBatchNoisePx, "direct view beside its mirror");
  // Two iterations fewer is a real change, far beyond both bounds.
  EXPECT_GT(MaxAbsDiff(early.disparity_right, cold_out.disparity_right), 10 * kBatchNoisePx);
  EXPECT_GT(MaxAbsDiff(early.stereo_confidence, cold_out.stereo_confidence),
            10 * kBatchNoiseConfidence);
}

// Section 10: the mono volume aggregated at half the 1/4 resolution.
TEST_F(StereoAnywhereParityTest, VolDownsampleOneMatchesTheReference) {
  DEPTH_REQUIRE_FIXTURE(voldown, "voldown1_shared.safetensors");
  const NamedTensors expected = ReadFixtureMaps(voldown);
  PrepareOptions options;
  options.vol_downsample = 1;
  StereoAnywhereRun run(fixture_->model, UnpaddedInputs(), options);
  run.Iterate(Iterations());
  const StereoOutputs out = run.Finish();
  ExpectClose(out.disparity, expected.at("disparity"), 2e-3, "voldown1 disparity");
  ExpectClose(out.confidence, expected.at("confidence"), 5e-5, "voldown1 confidence");
  ExpectClose(out.scaled_mono_left, expected.at("scaled_mono_left"), 2e-3,
              "voldown1 scaled_mono_left");
  ExpectClose(out.scaled_mono_right, expected.at("scaled_mono_right"), 2e-3,
              "voldown1 scaled_mono_right");
  EXPECT_GT(MaxAbsDiff(out.disparity, Expected("disparity")), 2e-2) << "v = 1 is not v = 0";
}

TEST(StereoAnywhereTest, RejectsVolDownsampleTheSizeCannotTake) {
  StereoAnywhere model;
  model->eval();
  const torch::Tensor image = torch::rand({1, 3, 40, 70});  // padded 64 x 96
  const torch::Tensor mono = torch::rand({1, 1, 40, 70});
  PrepareOptions options;
  options.vol_downsample = 1;
  EXPECT_NO_THROW(StereoAnywhereRun(model, {image, image, mono, mono}, options));
  options.vol_downsample = 2;  // needs 128 x 128
  try {
    StereoAnywhereRun run(model, {image, image, mono, mono}, options);
    ADD_FAILURE() << "vol_downsample 2 accepted on a 64 x 96 padded pair";
  } catch (const StereoAnywhereError& error) {
    EXPECT_NE(std::string(error.what()).find("vol_downsample"), std::string::npos)
        << error.what();
  }
  options.vol_downsample = -1;
  EXPECT_THROW(StereoAnywhereRun(model, {image, image, mono, mono}, options),
               StereoAnywhereError);
}

TEST(StereoAnywhereTest, RejectsAGrayImageBesideAColourOne) {
  StereoAnywhere model;
  model->eval();
  const torch::Tensor colour = torch::rand({1, 3, 40, 50});
  const torch::Tensor mono = torch::rand({1, 1, 40, 50});
  EXPECT_THROW(StereoAnywhereRun(model, {colour.narrow(1, 0, 1), colour, mono, mono}),
               StereoAnywhereError);
  EXPECT_THROW(StereoAnywhereRun(model, {colour, colour.narrow(1, 0, 1), mono, mono}),
               StereoAnywhereError);
}

TEST(StereoAnywhereTest, RejectsInconsistentInputs) {
  StereoAnywhere model;
  model->eval();
  const torch::Tensor image = torch::rand({1, 3, 40, 50});
  const torch::Tensor mono = torch::rand({1, 1, 40, 50});
  EXPECT_THROW(StereoAnywhereRun(model, {image, image.narrow(3, 0, 49), mono, mono}),
               StereoAnywhereError);
  EXPECT_THROW(StereoAnywhereRun(model, {image, image, mono.repeat({1, 3, 1, 1}), mono}),
               StereoAnywhereError);
  EXPECT_THROW(StereoAnywhereRun(model, {image.narrow(1, 0, 2), image.narrow(1, 0, 2), mono, mono}),
               StereoAnywhereError);
  PrepareOptions options;
  options.initial_disparity_low = torch::zeros({1, 1, 10, 10});  // low res is 16 x 16
  EXPECT_THROW(StereoAnywhereRun(model, {image, image, mono, mono}, options),
               StereoAnywhereError);
  StereoAnywhereRun run(model, {image, image, mono, mono});
  EXPECT_THROW(run.Iterate(-1), StereoAnywhereError);
}

TEST(StereoAnywhereTest, OutputsHaveTheInputSize) {
  StereoAnywhere model;
  model->eval();
  const StereoInputs inputs{torch::rand({2, 3, 37, 45}), torch::rand({2, 3, 37, 45}),
                            torch::rand({2, 1, 37, 45}), torch::rand({2, 1, 37, 45})};
  const StereoOutputs out = Infer(model, inputs, 1);
  for (const torch::Tensor& map : {out.disparity, out.confidence, out.scaled_mono_left,
                                   out.scaled_mono_right}) {
    EXPECT_EQ(map.sizes(), (std::vector<int64_t>{2, 1, 37, 45}));
    EXPECT_TRUE(torch::isfinite(map).all().item<bool>());
  }
  EXPECT_EQ(out.scale.sizes(), (std::vector<int64_t>{2}));
  EXPECT_EQ(out.iterations, 1);
}

}  // namespace
}  // namespace depth::model
