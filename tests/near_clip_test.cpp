// The camera's near clip plane end to end: a wall between the camera and a box, clipped away by
// a Mitsuba sensor's near_clip, by `ooc-prep build --near-clip` or by `ooc-prep view
// --near-clip`, renders the image of the scene without the wall; unclipped, it hides the box.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "ooc/format/archive.h"
#include "ooc/format/manifest.h"
#include "ooc/shade/output/image_metrics.h"
#include "ooc/shade/output/image_output.h"
#include "ooc/shade/render/render.h"
#include "test_commands.h"

namespace ooc {
namespace {

namespace fs = std::filesystem;

using ooc::testing::ReadFile;
using ooc::testing::RunCommand;

// A green box (its nearest point 3.3 from the eye along the view) lit by a downward-facing area
// light above and in front of it, seen from (0, 1, 4) through a 48 x 48 film; direct light only
// (max_depth 2), so the wall, which neither shadows the box nor lies between it and the light,
// changes the image only through what the camera sees. The wall is the plane z = 2, 6 x 6,
// covering the whole view, 1.9 to 2.3 from the eye along the view (the view looks 14° down).
std::string SceneXml(bool wall, const std::string& near_clip) {
  std::string xml =
      R"(<scene version="3.0.0">
  <integrator type="path"><integer name="max_depth" value="2"/></integrator>
  <sensor type="perspective">
    <float name="fov" value="40"/>)" +
      (near_clip.empty() ? "" : "\n    <float name=\"near_clip\" value=\"" + near_clip + "\"/>") +
      R"(
    <transform name="to_world"><lookat origin="0, 1, 4" target="0, 0, 0" up="0, 1, 0"/></transform>
    <film type="hdrfilm"><integer name="width" value="48"/><integer name="height" value="48"/>
      <rfilter type="box"/></film>
  </sensor>
  <shape type="cube">
    <transform name="to_world"><scale value="0.5"/><rotate y="1" angle="30"/></transform>
    <bsdf type="twosided"><bsdf type="diffuse"><rgb name="reflectance" value="0.2, 0.6, 0.3"/></bsdf></bsdf>
  </shape>
  <shape type="rectangle">
    <transform name="to_world"><scale value="0.5"/><rotate x="1" angle="90"/><translate y="1.5" z="1.5"/></transform>
    <emitter type="area"><rgb name="radiance" value="10"/></emitter>
  </shape>)";
  if (wall)
    xml += R"(
  <shape type="rectangle">
    <transform name="to_world"><scale value="3"/><translate z="2"/></transform>
    <bsdf type="twosided"><bsdf type="diffuse"><rgb name="reflectance" value="0.8"/></bsdf></bsdf>
  </shape>)";
  return xml + "\n</scene>\n";
}

class NearClipTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::temp_directory_path() / ("ooc_near_clip_" + std::to_string(::getpid()) + "_" + info->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  fs::path Write(const std::string& name, const std::string& text) const {
    std::ofstream(dir_ / name) << text;
    return dir_ / name;
  }
  // `ooc-prep ARGS`; returns the exit code, stderr in dir_/prep.err.
  int Prep(const std::string& args) const {
    return RunCommand(std::string(OOC_PREP_EXE) + " " + args + " > /dev/null 2> " +
                      (dir_ / "prep.err").string());
  }
  std::string PrepErrors() const { return ReadFile(dir_ / "prep.err"); }
  int Build(const fs::path& xml, const fs::path& archive, const std::string& flags = "") const {
    return Prep("build " + xml.string() + " -o " + archive.string() + " --vpls 2000 " + flags);
  }

  std::vector<float> Render(const fs::path& archive, const std::string& view) const {
    shade::RenderOptions o;
    o.archive = archive;
    o.view = view;
    o.output = dir_ / (archive.stem().string() + "." + view + ".exr");
    const nlohmann::json stats = shade::Render(o);
    ooc::testing::ExpectNoValidationErrors(stats, archive.string() + " " + view);
    return shade::ReadExr(o.output.string()).rgb;
  }

  fs::path dir_;
};

const nlohmann::json& ViewCamera(const nlohmann::json& manifest, const std::string& name) {
  for (const nlohmann::json& v : manifest["views"])
    if (v["name"] == name) return v["camera"];
  ADD_FAILURE() << "no view " << name;
  return manifest;
}

// The clipped renders against the render of the scene without the wall, all with the same seed,
// VPLs and jitter. Metric: relMSE (image_metrics.h) over the whole image. The clipped images see
// the same box points (the rays start on the near plane, so their hits differ from the eye's in
// the last bits only) under the same emitter VPLs: measured relMSE 2.0e-15 (largest pixel
// difference 3e-7) for all three; asserted below 1e-6. The unclipped wall, dimly lit (the light is
// nearly edge-on to it), hides the box: relMSE 0.069 against the wall-less image, asserted above
// 0.01 — what the clip removes.
TEST_F(NearClipTest, AClippedWallRendersLikeTheSceneWithoutIt) {
  const fs::path reference = dir_ / "nowall.ooc", mitsuba = dir_ / "mitsuba.ooc", flag = dir_ / "flag.ooc",
                 wall = dir_ / "wall.ooc";
  ASSERT_EQ(Build(Write("nowall.xml", SceneXml(false, "")), reference), 0) << PrepErrors();
  // The sensor's near_clip (2.5: beyond the wall, short of the box).
  ASSERT_EQ(Build(Write("mitsuba.xml", SceneXml(true, "2.5")), mitsuba), 0) << PrepErrors();
  EXPECT_EQ(PrepErrors().find("not clipped"), std::string::npos) << PrepErrors();  // applied, no warning
  // The flag on a scene whose sensor sets none.
  const fs::path wall_xml = Write("wall.xml", SceneXml(true, ""));
  ASSERT_EQ(Build(wall_xml, flag, "--near-clip 2.5"), 0) << PrepErrors();
  // A view added to the unclipped archive.
  ASSERT_EQ(Build(wall_xml, wall), 0) << PrepErrors();
  ASSERT_EQ(Prep("view " + wall.string() + " --view clipped --near-clip 2.5"), 0) << PrepErrors();

  // The manifests record the clip: the view's camera, which `ooc-prep view` defaults to.
  const nlohmann::json wall_manifest = ReadManifest(ArchiveReader::Open(wall));
  EXPECT_FALSE(ViewCamera(wall_manifest, "main").contains("near_clip"));
  EXPECT_EQ(ViewCamera(wall_manifest, "clipped")["near_clip"], 2.5);
  EXPECT_EQ(ViewCamera(ReadManifest(ArchiveReader::Open(mitsuba)), "main")["near_clip"], 2.5);
  EXPECT_EQ(ViewCamera(ReadManifest(ArchiveReader::Open(flag)), "main")["near_clip"], 2.5);

  const std::vector<float> ref = Render(reference, "main");
  double sum = 0;
  for (float v : ref) sum += v;
  ASSERT_GT(sum / double(ref.size()), 0.01) << "the box is lit";
  const struct {
    fs::path archive;
    std::string view;
  } clipped[] = {{mitsuba, "main"}, {flag, "main"}, {wall, "clipped"}};
  for (const auto& c : clipped) {
    const shade::ImageMetrics m = shade::CompareImages(Render(c.archive, c.view), ref);
    std::printf("%s %s vs no wall: relmse %.3g, max_abs %.3g\n", c.archive.filename().c_str(), c.view.c_str(),
                m.relmse, m.max_abs);
    EXPECT_EQ(m.nonfinite, 0u);
    EXPECT_LT(m.relmse, 1e-6) << c.archive << " " << c.view;
  }
  const shade::ImageMetrics unclipped = shade::CompareImages(Render(wall, "main"), ref);
  std::printf("unclipped wall vs no wall: relmse %.3g\n", unclipped.relmse);
  EXPECT_GT(unclipped.relmse, 0.01);
}

// Bad clip distances: exit 1 for a flag, 2 for the scene file's, naming them.
TEST_F(NearClipTest, BadClipDistancesAreRefused) {
  const fs::path xml = Write("wall.xml", SceneXml(true, ""));
  const fs::path out = dir_ / "x.ooc";
  EXPECT_EQ(Build(xml, out, "--near-clip -1"), 1);
  EXPECT_NE(PrepErrors().find("--near-clip: '-1' is not a finite distance >= 0"), std::string::npos)
      << PrepErrors();
  EXPECT_EQ(Build(xml, out, "--near-clip 3 --far-clip 2"), 1);
  EXPECT_NE(PrepErrors().find("--far-clip"), std::string::npos) << PrepErrors();
  EXPECT_EQ(Build(Write("bad.xml", SceneXml(true, "0")), out), 2);
  EXPECT_NE(PrepErrors().find("near_clip"), std::string::npos) << PrepErrors();
  EXPECT_FALSE(fs::exists(out));
}

}  // namespace
}  // namespace ooc
