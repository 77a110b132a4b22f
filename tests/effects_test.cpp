// Simulate only the effects a scene calls for. A diffuse-only scene takes the diffuse-only
// kernels and gives the same image as the forced full (glossy) kernels; a glossy scene takes
// the glossy kernels; forcing occlusion off skips the shadow rays.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <string>

#include "cornell_test_scenes.h"
#include "ooc/format/error.h"
#include "ooc/prep/build/build.h"
#include "ooc/shade/output/image_metrics.h"
#include "ooc/shade/output/image_output.h"
#include "ooc/shade/render/render.h"

namespace ooc {
namespace {

namespace fs = std::filesystem;

class EffectsTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ =
        fs::temp_directory_path() /
        ("ooc_effects_test_" + std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()) +
         "_" + std::to_string(::getpid()));
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  fs::path Prep(const fs::path& input, const std::string& name) {
    const prep::BuildOptions o = ooc::testing::CornellOptions(input, dir_ / (name + ".ooc"), 48, 1500, 1);
    prep::Build(o);
    return o.output;
  }
  nlohmann::json Render(const fs::path& archive, const std::string& name, const std::string& effects) {
    shade::RenderOptions o;
    o.archive = archive;
    o.output = dir_ / (name + ".exr");
    o.effects = effects;
    return shade::Render(o);
  }
  fs::path dir_;
};

TEST_F(EffectsTest, DiffuseSceneTakesDiffuseKernelsAndMatchesTheFullPipeline) {
  const fs::path archive = Prep(fs::path(OOC_SOURCE_DIR) / "examples/cornell-box/scene.obj", "diffuse");
  const nlohmann::json plain = Render(archive, "plain", "");
  const nlohmann::json full = Render(archive, "full", "glossy=on");
  EXPECT_EQ(plain["kernels"]["variant"], "diffuse");
  EXPECT_FALSE(plain["effects"]["glossy"]["simulated"].get<bool>());
  EXPECT_EQ(full["kernels"]["variant"], "glossy");
  EXPECT_TRUE(full["effects"]["glossy"]["simulated"].get<bool>());
  const auto a = shade::ReadExr((dir_ / "plain.exr").string());
  const auto b = shade::ReadExr((dir_ / "full.exr").string());
  // With every specular colour black the glossy lobe adds exactly zero, so the images agree to
  // float summation order (the kernels do the same arithmetic in the same order).
  const shade::ImageMetrics m = shade::CompareImages(a.rgb, b.rgb);
  EXPECT_LE(m.max_abs, 1e-6);
  for (const char* name : {"direct", "indirect", "glossy", "visible_emitters", "textures", "occlusion"}) {
    ASSERT_TRUE(plain["effects"].contains(name)) << name;
    EXPECT_TRUE(plain["effects"][name]["simulated"].is_boolean()) << name;
    EXPECT_FALSE(plain["effects"][name]["why"].get<std::string>().empty()) << name;
  }
}

TEST_F(EffectsTest, GlossySceneTakesGlossyKernels) {
  // The Cornell box with a glossy lobe on the white walls.
  const fs::path archive = Prep(ooc::testing::WriteGlossyCornellBox(dir_), "glossy");
  const nlohmann::json s = Render(archive, "glossy", "");
  EXPECT_EQ(s["kernels"]["variant"], "glossy");
  EXPECT_TRUE(s["effects"]["glossy"]["simulated"].get<bool>());
  const nlohmann::json d = Render(archive, "forced_diffuse", "glossy=off");
  EXPECT_EQ(d["kernels"]["variant"], "diffuse");
  const auto a = shade::ReadExr((dir_ / "glossy.exr").string());
  const auto b = shade::ReadExr((dir_ / "forced_diffuse.exr").string());
  // The lobe adds light: dropping it must make the image darker on average.
  EXPECT_LT(shade::CompareImages(b.rgb, a.rgb).mean_rel_bias, -0.01);
}

TEST_F(EffectsTest, OcclusionOffSkipsShadowRaysAndRejectsPrepEffects) {
  const fs::path archive = Prep(fs::path(OOC_SOURCE_DIR) / "examples/cornell-box/scene.obj", "occ");
  const nlohmann::json on = Render(archive, "on", "");
  const nlohmann::json off = Render(archive, "off", "occlusion=off");
  EXPECT_FALSE(off["effects"]["occlusion"]["simulated"].get<bool>());
  EXPECT_LT(off["io"]["bytes_uploaded"].get<double>(), on["io"]["bytes_uploaded"].get<double>());
  try {
    Render(archive, "bad", "indirect=off");
    FAIL() << "indirect is decided in prep";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ExitCode::kBadArguments);
    EXPECT_NE(std::string(e.what()).find("ooc-prep"), std::string::npos);
  }
}

}  // namespace
}  // namespace ooc
