// Textures end to end: the textured glTF of tests/data/textured-scene (a checkerboard floor, a
// second texture on a box, a clamped back wall, under an area light) against its Mitsuba 3
// reference; the `textures` effect and its override; missing and broken texture files from the
// shell (exit 2 naming the file); and an untextured scene rendering byte for byte as before.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>

#include "cornell_test_scenes.h"
#include "ooc/format/archive.h"
#include "ooc/format/error.h"
#include "ooc/format/inspect.h"
#include "ooc/format/view_chunk.h"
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

const fs::path kScene = fs::path(OOC_SOURCE_DIR) / "tests/data/textured-scene";

class TexturesTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ =
        fs::temp_directory_path() /
        ("ooc_textures_test_" + std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()) +
         "_" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  // The textured scene at the reference's 64x64, 4 stratified samples per pixel (the reference
  // is box filtered: one centre sample would alias the checker's edges), one bounce.
  prep::BuildOptions SceneOptions(const fs::path& input, std::uint64_t seed = 1) const {
    prep::BuildOptions o;
    o.input = input;
    o.output = dir_ / "t.ooc";
    o.width = o.height = 64;
    o.spp = 4;
    o.vpls = 4000;
    o.bounces = 1;
    o.seed = seed;
    return o;
  }
  nlohmann::json Render(const fs::path& archive, const std::string& name, const std::string& effects = "") {
    shade::RenderOptions o;
    o.archive = archive;
    o.output = dir_ / (name + ".exr");
    o.effects = effects;
    nlohmann::json stats = shade::Render(o);
    // The validation CTest entry runs the textured render with the layer on (tests/CMakeLists.txt).
    ooc::testing::ExpectNoValidationErrors(stats, name);
    return stats;
  }
  std::vector<float> Image(const std::string& name) const {
    return shade::ReadExr((dir_ / (name + ".exr")).string()).rgb;
  }

  fs::path dir_;
};

// The reference: bench/textured_scene.py, Mitsuba 3.9.1 llvm_ad_rgb path tracer, max_depth 3
// (= --bounces 1), 65,536 spp, box filter, 64x64 (tests/data/textured-scene/README.md).
// Metric: relMSE = mean(d² / (ref² + 0.01)) over all pixels and channels (docs/accuracy.md), and
// the mean relative bias. Measured at 64x64, spp 4, 4000 VPLs on seeds 1-4: relMSE 0.0037-0.0040,
// bias -0.4 .. +0.1 %; the floor of that relMSE is the 4 samples per pixel against the box filter
// at the checker's edges (at 128x128 with 20,000 VPLs it is 0.0012). Threshold 0.0055, 40 % above
// the worst seed. What it catches, measured the same way with the scene changed: the textures
// ignored (textures=off, the white factors alone) relMSE 2.4; the wall's clamp read as repeat
// 0.038; the box's KHR_texture_transform rotation the other way 0.027, its offset dropped 0.011.
constexpr double kRelMseThreshold = 0.0055;
constexpr double kMaxMeanBias = 0.02;

TEST_F(TexturesTest, TexturedGltfMatchesMitsubaReference) {
  const shade::ExrImage ref = shade::ReadExr((kScene / "reference.exr").string());
  ASSERT_EQ(ref.width, 64);
  const prep::BuildOptions o = SceneOptions(kScene / "scene.gltf");
  const nlohmann::json summary = prep::Build(o);
  EXPECT_EQ(summary["textures"]["images"], 2);    // checker.png (floor and wall) and stripes.jpg
  EXPECT_EQ(summary["textures"]["bindings"], 3);  // floor, box, wall
  EXPECT_EQ(summary["textures"]["decoded_bytes"], 2 * 64 * 64 * 3);
  const nlohmann::json stats = Render(o.output, "t");
  EXPECT_TRUE(stats["effects"]["textures"]["simulated"].get<bool>()) << stats["effects"]["textures"];
  const shade::ImageMetrics m = shade::CompareImages(Image("t"), ref.rgb);
  std::printf("textured scene: relmse %.5f, mean_rel_bias %+.4f\n", m.relmse, m.mean_rel_bias);
  EXPECT_EQ(m.nonfinite, 0u);
  EXPECT_LT(m.relmse, kRelMseThreshold);
  EXPECT_LT(std::abs(m.mean_rel_bias), kMaxMeanBias);

  // The archive carries the textures and the view its samples' texture colours.
  const ArchiveReader r = ArchiveReader::Open(o.output);
  EXPECT_EQ(r.FindAll(ChunkKind::kTexture).size(), 2u);
  EXPECT_TRUE(r.Find(ChunkKind::kMaterialTextures, 0).has_value());
  EXPECT_EQ(r.header().required_features & kFeatureViewTextureColor, kFeatureViewTextureColor);
  const ViewChunk view = DecodeViewChunk(r.ReadChunk(ChunkKind::kView, 0), "view");
  EXPECT_EQ(view.texture_color.size(), view.samples.size());
  const nlohmann::json info = InspectArchive(o.output);
  EXPECT_EQ(info["textures"]["images"], 2);
  EXPECT_EQ(info["views"][0]["sample_arrays"], nlohmann::json::array({"texture_color"}));

  // Forced off, the kernels shade with the factors alone (white here): far from the reference.
  ::testing::internal::CaptureStderr();
  const nlohmann::json off = Render(o.output, "off", "textures=off");
  const std::string warnings = ::testing::internal::GetCapturedStderr();
  EXPECT_NE(warnings.find("forcing it off changes the image"), std::string::npos) << warnings;
  EXPECT_FALSE(off["effects"]["textures"]["simulated"].get<bool>());
  const shade::ImageMetrics moff = shade::CompareImages(Image("off"), ref.rgb);
  std::printf("textures=off: relmse %.5f, mean_rel_bias %+.4f\n", moff.relmse, moff.mean_rel_bias);
  EXPECT_GT(moff.relmse, 10 * kRelMseThreshold);
}

// The same scene as Mitsuba 3 XML: scene.xml is the file the reference was rendered from
// (bitmap reflectances on PLY meshes, their wrap modes, filters and to_uv matrices). It imports
// to the glTF's triangles, materials, bindings and lights in the same order, so the same VPLs
// and the same image: measured identical (relMSE 0). The bound 1e-6 is far below what any
// difference in a texture binding gives (a wrong wrap mode or transform: 1e-2, above).
TEST_F(TexturesTest, MitsubaXmlBitmapsRenderTheGltfImage) {
  prep::BuildOptions g = SceneOptions(kScene / "scene.gltf");
  prep::Build(g);
  Render(g.output, "gltf");
  prep::BuildOptions x = SceneOptions(kScene / "scene.xml");
  x.output = dir_ / "x.ooc";
  const nlohmann::json summary = prep::Build(x);
  EXPECT_EQ(summary["textures"]["images"], 2);  // checker.png twice (repeat, clamp), stripes.jpg
  EXPECT_EQ(summary["textures"]["bindings"], 3);
  const nlohmann::json stats = Render(x.output, "xml");
  EXPECT_TRUE(stats["effects"]["textures"]["simulated"].get<bool>()) << stats["effects"]["textures"];
  const shade::ImageMetrics m = shade::CompareImages(Image("xml"), Image("gltf"));
  EXPECT_EQ(m.nonfinite, 0u);
  EXPECT_LT(m.relmse, 1e-6);
}

// Bitmaps ooc cannot map are refused by name (exit 3): on a built-in shape (no texture
// coordinates), in a glossy BSDF (textures modulate the diffuse colour only), with a wrap mode
// Mitsuba has that ooc does not; a missing bitmap file is exit 2 naming the XML line and file.
TEST_F(TexturesTest, MitsubaBitmapsOocCannotMapAreRefused) {
  fs::copy_file(kScene / "checker.png", dir_ / "checker.png");
  fs::copy_file(kScene / "floor.ply", dir_ / "floor.ply");
  const auto run = [&](const std::string& shape) {
    std::ofstream(dir_ / "s.xml", std::ios::trunc)
        << "<scene version=\"3.0.0\">\n"
        << "  <emitter type=\"point\"><point name=\"position\" x=\"0\" y=\"2\" z=\"0\"/></emitter>\n"
        << shape << "\n</scene>\n";
    return RunCommand(std::string(OOC_PREP_EXE) + " build " + (dir_ / "s.xml").string() + " -o " +
                      (dir_ / "x.ooc").string() + " --resolution 8x8 --vpls 10 2> " +
                      (dir_ / "err").string());
  };
  const std::string bitmap =
      "<texture type=\"bitmap\" name=\"reflectance\"><string name=\"filename\" "
      "value=\"checker.png\"/></texture>";
  EXPECT_EQ(run("<shape type=\"rectangle\"><bsdf type=\"diffuse\">" + bitmap + "</bsdf></shape>"), 3);
  std::string err = ReadFile(dir_ / "err");
  EXPECT_NE(err.find("s.xml:3: <shape type='rectangle'> with a bitmap texture: not supported"),
            std::string::npos)
      << err;
  std::string glossy = bitmap;
  glossy.replace(glossy.find("reflectance"), 11, "diffuse_reflectance");
  EXPECT_EQ(run("<shape type=\"ply\"><string name=\"filename\" value=\"floor.ply\"/><bsdf type=\"plastic\">" +
                glossy + "</bsdf></shape>"),
            3);
  err = ReadFile(dir_ / "err");
  EXPECT_NE(err.find("bitmap textures are diffuse reflectances only"), std::string::npos) << err;
  std::string wrap = bitmap;
  wrap.insert(wrap.find("</texture>"), "<string name=\"wrap_mode\" value=\"zero\"/>");
  EXPECT_EQ(run("<shape type=\"ply\"><string name=\"filename\" value=\"floor.ply\"/><bsdf type=\"diffuse\">" +
                wrap + "</bsdf></shape>"),
            3);
  err = ReadFile(dir_ / "err");
  EXPECT_NE(err.find("wrap_mode 'zero': not supported"), std::string::npos) << err;
  fs::remove(dir_ / "checker.png");
  EXPECT_EQ(run("<shape type=\"ply\"><string name=\"filename\" value=\"floor.ply\"/><bsdf type=\"diffuse\">" +
                bitmap + "</bsdf></shape>"),
            2);
  err = ReadFile(dir_ / "err");
  EXPECT_NE(err.find("s.xml:3: <texture type='bitmap'>: " + (dir_ / "checker.png").string()),
            std::string::npos)
      << err;
  EXPECT_FALSE(fs::exists(dir_ / "x.ooc"));
}

// An untextured scene's view has no texture colours, the effect is off with its reason, and
// forcing it on is refused.
TEST_F(TexturesTest, UntexturedSceneLeavesTheEffectOff) {
  prep::BuildOptions o =
      ooc::testing::CornellOptions(ooc::testing::CornellBoxScene(), dir_ / "c.ooc", 16, 300, 0);
  const nlohmann::json summary = prep::Build(o);
  EXPECT_FALSE(summary["effects"]["textures"]["simulated"].get<bool>());
  EXPECT_EQ(summary["effects"]["textures"]["why"], "no material has a base colour texture");
  const ArchiveReader r = ArchiveReader::Open(o.output);
  EXPECT_TRUE(r.FindAll(ChunkKind::kTexture).empty());
  EXPECT_EQ(r.header().required_features & kFeatureViewTextureColor, 0u);
  EXPECT_TRUE(DecodeViewChunk(r.ReadChunk(ChunkKind::kView, 0), "view").texture_color.empty());
  try {
    Render(o.output, "on", "textures=on");
    ADD_FAILURE() << "textures=on was accepted on a view without texture colours";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ExitCode::kBadArguments);
    EXPECT_NE(std::string(e.what()).find("stores no texture colours"), std::string::npos) << e.what();
  }
}

// The shell's view of bad textures: a missing or corrupt file is exit 2 and the message names
// it; nothing that looks like an archive is left behind.
TEST_F(TexturesTest, MissingOrBrokenTextureFileIsExitTwoNamingIt) {
  for (const char* file : {"scene.gltf", "checker.png", "stripes.jpg"})
    fs::copy_file(kScene / file, dir_ / file);
  const std::string prep = std::string(OOC_PREP_EXE) + " build " + (dir_ / "scene.gltf").string() + " -o " +
                           (dir_ / "x.ooc").string() + " --resolution 8x8 --vpls 100 2> " +
                           (dir_ / "err").string();
  fs::remove(dir_ / "stripes.jpg");
  EXPECT_EQ(RunCommand(prep), 2);
  std::string err = ReadFile(dir_ / "err");
  EXPECT_NE(err.find("image 1: " + (dir_ / "stripes.jpg").string() + ": cannot open"), std::string::npos)
      << err;
  EXPECT_FALSE(fs::exists(dir_ / "x.ooc"));
  // A PNG cut in the middle of its image data.
  fs::copy_file(kScene / "stripes.jpg", dir_ / "stripes.jpg");
  const std::string png = ReadFile(kScene / "checker.png");
  std::ofstream(dir_ / "checker.png", std::ios::binary | std::ios::trunc).write(png.data(), 60);
  EXPECT_EQ(RunCommand(prep), 2);
  err = ReadFile(dir_ / "err");
  EXPECT_NE(err.find((dir_ / "checker.png").string() + " ("), std::string::npos) << err;
  EXPECT_NE(err.find("cannot decode the PNG image"), std::string::npos) << err;
  EXPECT_FALSE(fs::exists(dir_ / "x.ooc"));
  // The OBJ side: a map_Kd that is not there names the MTL line and the file.
  std::ofstream(dir_ / "q.mtl") << "newmtl t\nmap_Kd gone.jpg\n";
  std::ofstream(dir_ / "q.obj") << "mtllib q.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl t\nf 1 2 3\n";
  EXPECT_EQ(RunCommand(std::string(OOC_PREP_EXE) + " build " + (dir_ / "q.obj").string() + " -o " +
                       (dir_ / "x.ooc").string() + " --vpls 10 2> " + (dir_ / "err").string()),
            2);
  err = ReadFile(dir_ / "err");
  EXPECT_NE(err.find("q.mtl:2: map_Kd: " + (dir_ / "gone.jpg").string() + ": cannot open"), std::string::npos)
      << err;
}

// An untextured scene renders exactly as before: the same archive chunks and, from them, the
// same pixels. tests/data/untextured-cornell-32x32.exr is examples/cornell-box prepped
// (`--resolution 32x32 --vpls 2000 --bounces 1 --full-light-blocks`) and rendered (defaults) on
// lavapipe, first by the build before textures (which the textured build matched byte for byte),
// written again when the VPLs became quasi-Monte Carlo points (owen_sobol.h), the cut criterion
// compared a node's bound with the rest of the cut, the geometry-term bound came to depend on
// the VPL count (min_distance.h), INTEGRATE's cluster estimate became stratified over the
// cluster's two children and the cluster bound came to bound the receiver's cosine (all
// 2026-12-25): each changes the pixels by design. Kernels specialized the
// same way do the same float arithmetic, so any other change is a real one. Another device (a GPU) rounds
// differently: the comparison is then skipped.
TEST_F(TexturesTest, UntexturedSceneRendersByteForByteAsBefore) {
  prep::BuildOptions o;
  o.input = fs::path(OOC_SOURCE_DIR) / "examples/cornell-box/scene.obj";
  o.output = dir_ / "cb.ooc";
  o.width = o.height = 32;
  o.vpls = 2000;
  o.bounces = 1;
  o.full_light_blocks = true;  // the light blocks as that build wrote them (format 1.5 rounds them)
  prep::Build(o);
  const nlohmann::json stats = Render(o.output, "cb");
  const std::string device = stats["device_name"].get<std::string>();
  if (device.find("llvmpipe") == std::string::npos)
    GTEST_SKIP() << "the golden image is lavapipe's; this device is " << device;
  const shade::ExrImage golden =
      shade::ReadExr((fs::path(OOC_SOURCE_DIR) / "tests/data/untextured-cornell-32x32.exr").string());
  const std::vector<float> image = Image("cb");
  ASSERT_EQ(image.size(), golden.rgb.size());
  std::size_t differ = 0;
  for (std::size_t i = 0; i < image.size(); ++i) differ += std::memcmp(&image[i], &golden.rgb[i], 4) != 0;
  EXPECT_EQ(differ, 0u) << "of " << image.size() << " values; max_abs "
                        << shade::CompareImages(image, golden.rgb).max_abs;
  // The compact light blocks (the default) move the pixels by their rounding only: relMSE below
  // 1e-5 (measured 1e-7 to 4e-6 on the bunny scenes, docs/bench-render.md).
  o.full_light_blocks = false;
  o.output = dir_ / "compact.ooc";
  prep::Build(o);
  Render(o.output, "compact");
  const shade::ImageMetrics m = shade::CompareImages(Image("compact"), golden.rgb);
  EXPECT_LT(m.relmse, 1e-5) << shade::ToJson(m).dump();
  EXPECT_EQ(m.nonfinite, 0u);
}

}  // namespace
}  // namespace ooc
