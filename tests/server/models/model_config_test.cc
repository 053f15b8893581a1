#include "server/models/model_config.h"

#include <gtest/gtest.h>

namespace depth::server {
namespace {

TEST(ModelConfigTest, ParsesEveryField) {
  absl::StatusOr<depth::v1::ModelConfig> config = ParseModelConfig(
      R"pb(engine: "stereoanywhere"
           stereo_weights: "sa.pth"
           vfm_weights: "/abs/vits.pth"
           vfm_encoder: "vits"
           precision: "bf16"
           default_iterations: 8
           vol_downsample: 0)pb",
      "m/model.pbtxt");
  ASSERT_TRUE(config.ok()) << config.status();
  EXPECT_EQ(config->engine(), "stereoanywhere");
  EXPECT_EQ(config->default_iterations(), 8u);
  EXPECT_TRUE(config->has_vol_downsample());
  EXPECT_EQ(config->vol_downsample(), 0u);
  EXPECT_EQ(NamedFiles(*config), (std::vector<std::string>{"sa.pth", "/abs/vits.pth"}));
}

TEST(ModelConfigTest, AnUnknownFieldNamesFileLineAndColumn) {
  absl::StatusOr<depth::v1::ModelConfig> config =
      ParseModelConfig("engine: \"sgbm\"\n  max_disparty: 64\n", "fast/model.pbtxt");
  ASSERT_FALSE(config.ok());
  EXPECT_EQ(config.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(config.status().message().find("fast/model.pbtxt:2:15:"), std::string::npos)
      << config.status();
  EXPECT_NE(config.status().message().find("max_disparty"), std::string::npos) << config.status();
}

TEST(ModelConfigTest, ASyntaxErrorNamesItsPosition) {
  absl::StatusOr<depth::v1::ModelConfig> config =
      ParseModelConfig("engine: \"sgbm\"\nmax_disparity: -3\n", "x.pbtxt");
  ASSERT_FALSE(config.ok());
  EXPECT_NE(config.status().message().find("x.pbtxt:2:"), std::string::npos) << config.status();
}

TEST(ModelConfigTest, BadValuesNameTheirField) {
  const struct {
    const char* text;
    const char* field;
  } cases[] = {
      {"", "engine: required"},
      {"engine: \"raft\"", "engine: 'raft'"},
      {"engine: \"stereoanywhere\"", "stereo_weights: required"},
      {"engine: \"sgbm\" stereo_weights: \"a.pth\"", "stereo_weights: engine sgbm"},
      {"engine: \"stereoanywhere\" stereo_weights: \"a\" max_disparity: 64", "max_disparity"},
      {"engine: \"sgbm\" vfm_weights: \"v.pth\" vfm_encoder: \"vitg\"", "vfm_encoder: 'vitg'"},
      {"engine: \"sgbm\" vfm_encoder: \"vits\"", "vfm_encoder: set without vfm_weights"},
      {"engine: \"sgbm\" precision: \"int8\"", "precision: 'int8'"},
  };
  for (const auto& c : cases) {
    absl::StatusOr<depth::v1::ModelConfig> config = ParseModelConfig(c.text, "m.pbtxt");
    ASSERT_FALSE(config.ok()) << c.text;
    EXPECT_NE(config.status().message().find(c.field), std::string::npos)
        << c.text << " -> " << config.status();
  }
}

TEST(ModelConfigTest, RelativePathsResolveAgainstTheModelFolder) {
  depth::v1::ModelConfig config;
  config.set_stereo_weights("weights/../sa.pth");
  config.set_vfm_weights("/models/shared/vits.pth");
  const depth::v1::ModelConfig resolved = ResolvePaths(config, "/repo/sa");
  EXPECT_EQ(resolved.stereo_weights(), "/repo/sa/sa.pth");
  EXPECT_EQ(resolved.vfm_weights(), "/models/shared/vits.pth");
}

TEST(ModelConfigTest, TorchScriptVfmsEndInPt) {
  EXPECT_TRUE(IsTorchScriptVfm("/m/tiny_vfm.torchscript.pt"));
  EXPECT_FALSE(IsTorchScriptVfm("/m/depth_anything_v2_vits.pth"));
  EXPECT_FALSE(IsTorchScriptVfm("/m/vits.safetensors"));
}

}  // namespace
}  // namespace depth::server
