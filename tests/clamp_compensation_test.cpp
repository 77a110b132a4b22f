// --clamp-compensation (shade/src/render/clamp_compensation.h): the energy the geometry-term
// bound removes, given back after the render, spread over nearby pixels of the same surface.
// What must hold: the image gains exactly the luminance the stats say it gave back, never more
// than the bound removed, only where a sample's light was clamped (near corners and contacts) and
// never negative; auto leaves one-bounce archives' images unchanged (byte for byte) and does not
// run in a shard; the --aovs layers still sum to the beauty image. Cornell box
// (examples/cornell-box) at 48x48 on lavapipe, 8 bounces and 2,000 VPLs (the bound then removes
// 0.41 % of the light: d_min is 2.3 % of the view's extent at this VPL count).
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <string>
#include <vector>

#include "cornell_test_scenes.h"
#include "ooc/prep/build/build.h"
#include "ooc/shade/output/image_output.h"
#include "ooc/shade/render/render.h"

namespace ooc {
namespace {

namespace fs = std::filesystem;

constexpr std::uint32_t kSize = 48;
constexpr std::size_t kPixels = std::size_t(kSize) * kSize;

double Luminance(const std::vector<float>& rgb, std::size_t p) {
  return 0.2126 * rgb[3 * p] + 0.7152 * rgb[3 * p + 1] + 0.0722 * rgb[3 * p + 2];
}

class ClampCompensationTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new fs::path(fs::temp_directory_path() / ("ooc_clamp_comp_test_" + std::to_string(::getpid())));
    fs::remove_all(*dir_);
    fs::create_directories(*dir_);
  }
  static void TearDownTestSuite() {
    std::error_code ec;
    fs::remove_all(*dir_, ec);
    delete dir_;
  }
  static fs::path Prep(const std::string& name, std::uint32_t bounces) {
    const fs::path out = *dir_ / name / (name + ".ooc");
    if (fs::exists(out)) return out;
    fs::create_directories(out.parent_path());
    prep::Build(ooc::testing::CornellOptions(ooc::testing::CornellBoxScene(), out, kSize, 2000, bounces));
    return out;
  }
  static nlohmann::json Render(const fs::path& archive, const std::string& name,
                               shade::ClampCompensation mode, bool aovs = false) {
    shade::RenderOptions o;
    o.archive = archive;
    o.output = *dir_ / (name + ".exr");
    o.clamp_compensation = mode;
    o.aovs = aovs;
    return shade::Render(o);
  }
  static std::vector<float> Rgb(const std::string& name) {
    return shade::ReadExr((*dir_ / (name + ".exr")).string()).rgb;
  }
  static fs::path* dir_;
};
fs::path* ClampCompensationTest::dir_ = nullptr;

TEST_F(ClampCompensationTest, GivesBackWhatTheBoundRemovedAtFullGi) {
  const fs::path archive = Prep("gi", 8);
  const nlohmann::json off = Render(archive, "gi_off", shade::ClampCompensation::kOff);
  const nlohmann::json on = Render(archive, "gi_auto", shade::ClampCompensation::kAuto);
  const nlohmann::json& c = on["clamping"];
  EXPECT_FALSE(off["clamping"]["compensated"].get<bool>());
  EXPECT_EQ(off["clamping"]["compensated_luminance"].get<double>(), 0.0);
  ASSERT_TRUE(c["compensated"].get<bool>()) << c["compensation_why"];
  const double removed = c["removed_luminance"].get<double>(),
               given = c["compensated_luminance"].get<double>();
  EXPECT_GT(c["removed_fraction"].get<double>(), 0.003);  // full GI in the box: 0.41 % here
  EXPECT_GT(given, 0.0);
  EXPECT_LE(given, removed * (1 + 1e-6));
  // The per-sample cap (4x the sample's kept light) trims only the far tail of the spikes.
  EXPECT_GT(given, 0.5 * removed);
  // The host budget counts its per-pixel arrays where it can run (28 B per pixel), not elsewhere.
  EXPECT_EQ(on["host"]["fixed"]["clamp_compensation"].get<std::uint64_t>(), 28 * kPixels);
  EXPECT_EQ(off["host"]["fixed"].count("clamp_compensation"), 0u);
  // The samples and their shading are the same: the images differ by the compensation alone.
  EXPECT_EQ(off["clamping"]["removed_luminance"].get<double>(), removed);
  const std::vector<float> a = Rgb("gi_off"), b = Rgb("gi_auto");
  ASSERT_EQ(a.size(), 3 * kPixels);
  ASSERT_EQ(b.size(), a.size());
  double added = 0;
  std::size_t changed = 0;
  for (std::size_t p = 0; p < kPixels; ++p) {
    for (int k = 0; k < 3; ++k) ASSERT_GE(b[3 * p + k], a[3 * p + k]) << "pixel " << p << " lost light";
    const double d = Luminance(b, p) - Luminance(a, p);
    added += d;
    changed += d > 0;
  }
  // The spread conserves energy: the image gains what the stats report (float sums: 1e-3).
  EXPECT_NEAR(added, given, 1e-3 * given);
  // Local: near the corners and contacts, not over the whole image.
  EXPECT_GT(changed, 0u);
  EXPECT_LT(changed, kPixels * 3 / 4);
}

TEST_F(ClampCompensationTest, AutoLeavesOneBounceImagesUnchanged) {
  const fs::path archive = Prep("b1", 1);
  Render(archive, "b1_off", shade::ClampCompensation::kOff);
  const nlohmann::json autos = Render(archive, "b1_auto", shade::ClampCompensation::kAuto);
  EXPECT_FALSE(autos["clamping"]["compensated"].get<bool>());
  EXPECT_NE(autos["clamping"]["compensation_why"].get<std::string>().find("1 bounce"), std::string::npos)
      << autos["clamping"]["compensation_why"];
  EXPECT_EQ(Rgb("b1_off"), Rgb("b1_auto"));
  EXPECT_EQ(autos["host"]["fixed"].count("clamp_compensation"), 0u);
  // on forces it at one bounce too: the image gains light, none lost.
  const nlohmann::json on = Render(archive, "b1_on", shade::ClampCompensation::kOn);
  ASSERT_TRUE(on["clamping"]["compensated"].get<bool>());
  EXPECT_GT(on["clamping"]["compensated_luminance"].get<double>(), 0.0);
}

TEST_F(ClampCompensationTest, AovLayersStillSumToTheBeautyImage) {
  const fs::path archive = Prep("gi", 8);
  const nlohmann::json s = Render(archive, "gi_aovs", shade::ClampCompensation::kOn, /*aovs=*/true);
  ASSERT_TRUE(s["clamping"]["compensated"].get<bool>());
  const std::string path = (*dir_ / "gi_aovs.exr").string();
  const std::vector<float> rgb = shade::ReadExr(path).rgb;
  std::vector<float> layer[3][3];
  const char* names[3] = {"direct", "indirect", "emission"};
  for (int l = 0; l < 3; ++l)
    for (int c = 0; c < 3; ++c)
      layer[l][c] = shade::ReadExrChannel(path, std::string(names[l]) + "." + "RGB"[c]);
  for (std::size_t p = 0; p < kPixels; ++p)
    for (int c = 0; c < 3; ++c) {
      const float sum = layer[0][c][p] + layer[1][c][p] + layer[2][c][p], beauty = rgb[3 * p + c];
      ASSERT_NEAR(sum, beauty, 1e-4f * std::fabs(beauty) + 1e-7f) << "pixel " << p << " channel " << c;
    }
}

TEST_F(ClampCompensationTest, AutoIsOffInAShard) {
  const fs::path archive = Prep("gi", 8);
  shade::RenderOptions o;
  o.archive = archive;
  o.output = *dir_ / "gi_shard.exr";
  o.shard = shade::ShardSpec{1, 2};
  const nlohmann::json s = shade::Render(o);
  EXPECT_FALSE(s["clamping"]["compensated"].get<bool>());
  EXPECT_NE(s["clamping"]["compensation_why"].get<std::string>().find("shard"), std::string::npos);
}

}  // namespace
}  // namespace ooc
