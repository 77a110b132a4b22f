// Mitsuba 3 XML scenes end to end (docs/mitsuba.md): `ooc-prep build` of
// tests/data/cornell-box/scene.xml — Mitsuba's mi.cornell_box() as scene XML — renders the image
// of examples/cornell-box/scene.obj (that scene exported to OBJ) and matches Mitsuba's
// path-traced reference of ../shared; the program's exit codes and messages for XML it cannot
// read (2) or map (3).
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "cornell_test_scenes.h"
#include "ooc/format/archive.h"
#include "ooc/format/manifest.h"
#include "ooc/prep/build/build.h"
#include "ooc/shade/output/image_metrics.h"
#include "ooc/shade/output/image_output.h"
#include "ooc/shade/render/render.h"
#include "test_commands.h"

namespace ooc {
namespace {

namespace fs = std::filesystem;

using ooc::testing::ReadFile;
using ooc::testing::RunCommand;

const fs::path kCornellXml = fs::path(OOC_SOURCE_DIR) / "tests/data/cornell-box/scene.xml";
const fs::path kSharedCornell = fs::path(OOC_SHARED_DIR) / "scenes/cornell-box";

class MitsubaSceneTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ =
        fs::temp_directory_path() / ("ooc_mitsuba_scene_" + std::to_string(::getpid()) + "_" + info->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  // `ooc-prep build ARGS`; returns the exit code, stderr in dir_/prep.err.
  int Prep(const std::string& args) const {
    return RunCommand(std::string(OOC_PREP_EXE) + " build " + args + " 2> " + (dir_ / "prep.err").string());
  }
  std::string PrepErrors() const { return ReadFile(dir_ / "prep.err"); }

  std::vector<float> Render(const fs::path& archive, const std::string& name) const {
    shade::RenderOptions o;
    o.archive = archive;
    o.output = dir_ / (name + ".exr");
    const nlohmann::json stats = shade::Render(o);
    EXPECT_EQ(stats.value("validation_errors", ~std::uint64_t{0}), 0u) << name;
    return shade::ReadExr(o.output.string()).rgb;
  }

  fs::path dir_;
};

// The XML scene against its OBJ export at the same settings (64x64, 4 jittered samples per pixel,
// 4,000 VPLs, one bounce, seed 1). The two imports make the same triangles up to float rounding
// (the walls' diagonals differ) and the same emitter triangles in the same order, so prep draws
// the same VPLs and jitter: measured relMSE 2.2e-6, 1.8e-6, 2.1e-6 and mean bias +0.013 %,
// -0.016 %, +0.034 % over seeds 1-3. Asserted: relMSE below 2e-5 and |bias| below 0.1 %; a
// different seed alone gives 0.12 (the jitter at the emitter's edges), a wrong wall colour far more.
// (At one centre sample per pixel the OBJ's images show black pixels where the centre ray
// passes through the OBJ's 1e-7 cracks between walls; the XML's walls meet exactly.)
TEST_F(MitsubaSceneTest, XmlCornellBoxRendersTheObjCornellBoxImage) {
  const fs::path xml_archive = dir_ / "xml.ooc";
  // (-D before INPUT: each -D takes one value.)
  ASSERT_EQ(
      Prep("-D res=64 " + kCornellXml.string() + " -o " + xml_archive.string() + " --vpls 4000 --spp 4"), 0)
      << PrepErrors();
  // The film's size is the view's and max_depth 3 is --bounces 1.
  const nlohmann::json manifest = ReadManifest(ArchiveReader::Open(xml_archive));
  EXPECT_EQ(manifest["views"][0]["resolution"], nlohmann::json::array({64, 64}));
  EXPECT_EQ(manifest["scene"]["bounces"].get<int>(), 1);

  prep::BuildOptions obj =
      ooc::testing::CornellOptions(ooc::testing::CornellBoxScene(), dir_ / "obj.ooc", 64, 4000, 1);
  obj.spp = 4;
  prep::Build(obj);

  const std::vector<float> a = Render(xml_archive, "xml"), b = Render(obj.output, "obj");
  ASSERT_EQ(a.size(), b.size());
  const shade::ImageMetrics m = shade::CompareImages(a, b);
  EXPECT_EQ(m.nonfinite, 0u);
  EXPECT_LT(m.relmse, 2e-5) << "mean_rel_bias " << m.mean_rel_bias;
  EXPECT_LT(std::abs(m.mean_rel_bias), 1e-3);
}

// The XML scene as it stands (max_depth 3 → one bounce) at 128x128 with --spp 16 --adaptive-spp and
// 2,000 VPLs against Mitsuba's max_depth-3 reference reduced 2x2 (exact for its box filter), over
// prep seeds 1-3. One seed's error is heavy-tailed (a VPL that lands near a contact lights a
// blotch), so one seed cannot hold a tight threshold: over seeds 1-16 it ranged 0.47e-3 to
// 1.34e-3 (mean 0.78e-3, standard deviation 0.22e-3). Before 2026-12-25 (random VPLs, the whole
// cut's estimate in the criterion, d_min 0.01 at every VPL count) it was 0.71e-3 to 1.55e-3,
// mean 1.15e-3. Asserted: the mean relMSE of seeds 1-3 below 1.1e-3 (measured 0.64e-3; about 2.5
// standard deviations of a three-seed mean above the sixteen seeds' mean) and every seed's
// |bias| below 2 %.
TEST_F(MitsubaSceneTest, XmlCornellBoxMatchesMitsubasReference) {
  if (!fs::exists(kSharedCornell / "ref_md3.exr")) GTEST_SKIP() << kSharedCornell << " is absent";
  const shade::ExrImage full = shade::ReadExr((kSharedCornell / "ref_md3.exr").string());
  ASSERT_EQ(full.width, 256);
  std::vector<float> ref(128 * 128 * 3, 0.0f);
  for (int y = 0; y < 256; ++y)
    for (int x = 0; x < 256; ++x)
      for (int c = 0; c < 3; ++c)
        ref[3 * ((y / 2) * 128 + x / 2) + c] += 0.25f * full.rgb[3 * (y * 256 + x) + c];
  double mean_relmse = 0;
  for (int seed = 1; seed <= 3; ++seed) {
    const fs::path archive = dir_ / ("xml" + std::to_string(seed) + ".ooc");
    ASSERT_EQ(Prep(kCornellXml.string() + " -o " + archive.string() +
                   " -D res=128 --vpls 2000 --spp 16 --adaptive-spp --seed " + std::to_string(seed)),
              0)
        << PrepErrors();
    const shade::ImageMetrics m = shade::CompareImages(Render(archive, "xml" + std::to_string(seed)), ref);
    std::printf("XML Cornell box, seed %d, vs ref_md3: relmse %.4g, mean_rel_bias %+.4f\n", seed, m.relmse,
                m.mean_rel_bias);
    EXPECT_EQ(m.nonfinite, 0u);
    EXPECT_LT(std::abs(m.mean_rel_bias), 0.02);
    mean_relmse += m.relmse / 3.0;
  }
  EXPECT_LT(mean_relmse, 1.1e-3);
}

TEST_F(MitsubaSceneTest, PrepExitCodesNameTheFileLineAndElement) {
  const auto write = [&](const std::string& name, const std::string& text) {
    std::ofstream(dir_ / name) << text;
    return (dir_ / name).string();
  };
  const std::string out = " -o " + (dir_ / "x.ooc").string();
  // An element ooc cannot map: 3.
  const std::string cylinder =
      write("cylinder.xml", "<scene version=\"3.0.0\">\n\n  <shape type=\"cylinder\"/>\n</scene>\n");
  EXPECT_EQ(Prep(cylinder + out), 3);
  EXPECT_NE(PrepErrors().find("cylinder.xml:3: <shape type='cylinder'>: not supported"), std::string::npos)
      << PrepErrors();
  const std::string bitmap =
      write("bitmap.xml", R"(<scene version="3.0.0"><shape type="cube"><bsdf type="diffuse">
  <texture type="bitmap" name="reflectance"><string name="filename" value="t.png"/></texture></bsdf></shape></scene>)");
  EXPECT_EQ(Prep(bitmap + out), 3);
  EXPECT_NE(PrepErrors().find("bitmap.xml:1: <shape type='cube'> with a bitmap texture: not supported"),
            std::string::npos)
      << PrepErrors();
  // Malformed XML and a bad number: 2.
  const std::string broken =
      write("broken.xml", "<scene version=\"3.0.0\">\n<shape type=\"cube\">\n</scene>\n");
  EXPECT_EQ(Prep(broken + out), 2);
  EXPECT_NE(PrepErrors().find("broken.xml:3: malformed XML"), std::string::npos) << PrepErrors();
  const std::string number = write("number.xml",
                                   "<scene version=\"3.0.0\">\n<integrator type=\"path\">\n"
                                   "<integer name=\"max_depth\" value=\"three\"/></integrator></scene>");
  EXPECT_EQ(Prep(number + out), 2);
  EXPECT_NE(PrepErrors().find("number.xml:3: <integer>: bad integer 'three'"), std::string::npos)
      << PrepErrors();
  // A --define that is not NAME=VALUE: 1. Nothing was written by any of these.
  EXPECT_EQ(Prep(kCornellXml.string() + out + " -D =3"), 1);
  EXPECT_NE(PrepErrors().find("--define"), std::string::npos) << PrepErrors();
  EXPECT_FALSE(fs::exists(dir_ / "x.ooc"));
}

// --resolution and --bounces win over the film and the integrator.
TEST_F(MitsubaSceneTest, FlagsWinOverTheScenesFilmAndDepth) {
  const fs::path archive = dir_ / "x.ooc";
  ASSERT_EQ(
      Prep(kCornellXml.string() + " -o " + archive.string() + " --resolution 24x16 --bounces 0 --vpls 200"),
      0)
      << PrepErrors();
  const nlohmann::json manifest = ReadManifest(ArchiveReader::Open(archive));
  EXPECT_EQ(manifest["views"][0]["resolution"], nlohmann::json::array({24, 16}));
  EXPECT_EQ(manifest["scene"]["bounces"].get<int>(), 0);
}

}  // namespace
}  // namespace ooc
