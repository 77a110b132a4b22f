// Mitsuba 3 XML import (import_mitsuba.cpp, docs/mitsuba.md): transforms of each kind and in
// document order, $parameters and <default>, <include>, <ref> / id / <alias>, the sensor's fov
// axes, the integrator's depth, emitters, BSDFs, the shapes (obj / ply through their readers,
// the built-in ones), and the errors: malformed XML → kBadInput with file:line, what ooc cannot map
// → kUnsupported with file:line and the element. Expected values marked "Mitsuba" are what
// Mitsuba 3.9.1 (scalar_rgb) computes for the same XML.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <glm/geometric.hpp>
#include <map>
#include <set>
#include <string>
#include <vector>

#include "ooc/format/error.h"
#include "ooc/format/layout.h"
#include "ooc/prep/import/scene.h"

namespace ooc::prep {
namespace {

namespace fs = std::filesystem;

const fs::path kCornellXml = fs::path(OOC_SOURCE_DIR) / "tests/data/cornell-box/scene.xml";
const fs::path kCornellObj = fs::path(OOC_SOURCE_DIR) / "examples/cornell-box/scene.obj";

class MitsubaImportTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::temp_directory_path() / ("ooc_mitsuba_" + std::to_string(getpid()) + "_" + info->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  fs::path Write(const std::string& name, const std::string& text) const {
    const fs::path p = dir_ / name;
    fs::create_directories(p.parent_path());
    std::ofstream(p, std::ios::binary) << text;
    return p;
  }
  // A scene file holding `body`.
  fs::path Scene(const std::string& body, const std::string& name = "scene.xml") const {
    return Write(name, "<scene version=\"3.0.0\">\n" + body + "\n</scene>\n");
  }
  ooc::prep::Scene Import(const std::string& body, const ImportOptions& options = {}) const {
    return ImportScene(Scene(body), options);
  }

  fs::path dir_;
};

void ExpectError(const std::function<void()>& f, ExitCode code, const std::vector<std::string>& needles) {
  try {
    f();
    ADD_FAILURE() << "no error thrown; expected one containing \"" << needles.front() << "\"";
  } catch (const Error& e) {
    EXPECT_EQ(int(e.code()), int(code)) << e.what();
    for (const std::string& n : needles)
      EXPECT_NE(std::string(e.what()).find(n), std::string::npos)
          << "message: " << e.what() << "\nwanted: " << n;
  }
}

std::string CaptureStderr(const std::function<void()>& f) {
  ::testing::internal::CaptureStderr();
  f();
  return ::testing::internal::GetCapturedStderr();
}

void ExpectNear(const glm::vec3& a, const glm::vec3& b, float tol, const std::string& what) {
  EXPECT_NEAR(a.x, b.x, tol) << what;
  EXPECT_NEAR(a.y, b.y, tol) << what;
  EXPECT_NEAR(a.z, b.z, tol) << what;
}

glm::vec3 Normal(const SceneTriangle& t) {
  return glm::normalize(glm::cross(t.p[1] - t.p[0], t.p[2] - t.p[0]));
}
double Area(const SceneTriangle& t) {
  return 0.5 * double(glm::length(glm::cross(t.p[1] - t.p[0], t.p[2] - t.p[0])));
}

std::string Rectangle(const std::string& ops, const std::string& extra = "") {
  return "<shape type=\"rectangle\"><transform name=\"to_world\">" + ops + "</transform>" + extra +
         "</shape>";
}

// The horizontal opening angle a camera gives a width x height image (primary_visibility.cpp).
double XFov(const Camera& c, std::uint32_t width, std::uint32_t height) {
  const double t = std::tan(0.5 * double(c.fov_deg) * M_PI / 180.0), aspect = double(width) / height;
  const bool along_x = c.fov_axis == FovAxis::kX || (c.fov_axis == FovAxis::kSmaller && width <= height);
  return 2.0 * std::atan(along_x ? t : t * aspect) * 180.0 / M_PI;
}

// ---------------------------------------------------------------------------------------------
// Transforms

TEST_F(MitsubaImportTest, TransformsOfEachKindComposeInDocumentOrder) {
  struct Case {
    const char* name;
    const char* ops;
    glm::vec3 corners[4];  // to_world of (-1,-1,0), (1,-1,0), (1,1,0), (-1,1,0)
  };
  // Corners from Mitsuba's to_world for the same ops (the 3x3 matrix worked by hand).
  const Case cases[] = {
      {"translate then rotate",
       R"(<translate x="1" y="2" z="3"/><rotate y="1" angle="90"/>)",
       {{3, 1, 0}, {3, 1, -2}, {3, 3, -2}, {3, 3, 0}}},
      {"rotate then translate",
       R"(<rotate y="1" angle="90"/><translate x="1" y="2" z="3"/>)",
       {{1, 1, 4}, {1, 1, 2}, {1, 3, 2}, {1, 3, 4}}},
      {"uniform scale", R"(<scale value="2"/>)", {{-2, -2, 0}, {2, -2, 0}, {2, 2, 0}, {-2, 2, 0}}},
      {"scale, rotate about a value axis",
       R"(<scale x="2" y="3"/><rotate value="1 1 0" angle="30"/>)",
       {{-2.401924f, -3.267949f, -0.5f},
        {1.598076f, -2.732051f, -2.5f},
        {2.401924f, 3.267949f, 0.5f},
        {-1.598076f, 2.732051f, 2.5f}}},
      {"4x4 matrix (row major)",
       R"(<matrix value="0 -1 0 5  1 0 0 6  0 0 1 7  0 0 0 1"/>)",
       {{6, 5, 7}, {6, 7, 7}, {4, 7, 7}, {4, 5, 7}}},
      {"3x3 matrix",
       R"(<matrix value="2 0 0  0 0 -1  0 3 0"/>)",
       {{-2, 0, -3}, {2, 0, -3}, {2, 0, 3}, {-2, 0, 3}}},
      {"lookat",
       R"(<lookat origin="1, 2, 3" target="4, 2, 3" up="0, 0, 1"/>)",
       {{1, 1, 2}, {1, 3, 2}, {1, 3, 4}, {1, 1, 4}}},
      {"lookat without up",
       R"(<lookat origin="0 0 0" target="0 -1 0"/>)",
       {{-1, 0, 1}, {-1, 0, -1}, {1, 0, -1}, {1, 0, 1}}},
      {"four in a row",
       R"(<scale value="0.5"/><rotate x="1" angle="45"/><translate value="1 -2 0.5"/>)"
       R"(<matrix value="1 0 0 0 0 1 0 0 0 0 1 2 0 0 0 1"/>)",
       {{0.5f, -2.353553f, 2.146447f},
        {1.5f, -2.353553f, 2.146447f},
        {1.5f, -1.646447f, 2.853553f},
        {0.5f, -1.646447f, 2.853553f}}},
  };
  for (const Case& c : cases) {
    const ooc::prep::Scene s = Import(Rectangle(c.ops));
    ASSERT_EQ(s.triangle_count(), 2u) << c.name;
    // Triangles (a, b, c) and (a, c, d) of the corners, as the rectangle is cut.
    ExpectNear(s.triangles[0].p[0], c.corners[0], 1e-5f, c.name);
    ExpectNear(s.triangles[0].p[1], c.corners[1], 1e-5f, c.name);
    ExpectNear(s.triangles[0].p[2], c.corners[2], 1e-5f, c.name);
    ExpectNear(s.triangles[1].p[2], c.corners[3], 1e-5f, c.name);
  }
}

TEST_F(MitsubaImportTest, FrontSideFollowsMitsubasNormalUnderMirrorsAndFlips) {
  // Mitsuba's rectangle faces the inverse transpose of to_world applied to +z, whatever the
  // handedness; ooc's front side is the counter-clockwise one.
  const auto normal = [&](const std::string& ops, const std::string& extra = "") {
    return Normal(Import(Rectangle(ops, extra)).triangles[0]);
  };
  ExpectNear(normal(""), {0, 0, 1}, 1e-6f, "identity");
  ExpectNear(normal(R"(<scale z="-1"/>)"), {0, 0, -1}, 1e-6f, "mirror z");
  ExpectNear(normal(R"(<scale x="-1"/>)"), {0, 0, 1}, 1e-6f, "mirror x");
  ExpectNear(normal(R"(<rotate x="1" angle="90"/>)"), {0, -1, 0}, 1e-6f, "rotated down");
  ExpectNear(normal("", R"(<boolean name="flip_normals" value="true"/>)"), {0, 0, -1}, 1e-6f, "flip_normals");
  ExpectError([&] { Import(Rectangle(R"(<scale z="0"/>)")); }, ExitCode::kBadInput,
              {"scene.xml:2:", "singular"});
}

// ---------------------------------------------------------------------------------------------
// Parameters, includes, references

TEST_F(MitsubaImportTest, ParametersComeFromDefinesThenDefaultsLongestNameFirst) {
  const std::string body = R"(<default name="a" value="0.25"/>
<default name="ab" value="0.5"/>
<shape type="rectangle"><bsdf type="diffuse"><rgb name="reflectance" value="$a, $ab, $a"/></bsdf></shape>)";
  const ooc::prep::Scene s = Import(body);
  ASSERT_EQ(s.materials.size(), 1u);
  EXPECT_FLOAT_EQ(s.materials[0].diffuse[0], 0.25f);
  EXPECT_FLOAT_EQ(s.materials[0].diffuse[1], 0.5f);  // $ab, not $a followed by "b"
  // --define wins over the <default>.
  const ooc::prep::Scene d = Import(body, ImportOptions{{{"a", "0.125"}}});
  EXPECT_FLOAT_EQ(d.materials[0].diffuse[0], 0.125f);
  EXPECT_FLOAT_EQ(d.materials[0].diffuse[1], 0.5f);
  // A parameter is known only after its <default> (document order).
  ExpectError(
      [&] {
        Import(R"(<shape type="rectangle"><float name="x" value="$late"/></shape>
<default name="late" value="1"/>)");
      },
      ExitCode::kBadInput, {"scene.xml:2:", "undefined parameter", "$late"});
  ExpectError([&] { Import("<default name=\"\" value=\"1\"/>"); }, ExitCode::kBadInput,
              {"scene.xml:2:", "<default>"});
  // Defines are for XML scenes only.
  const fs::path obj = Write("a.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
  ExpectError(
      [&] {
        ImportScene(obj, ImportOptions{{{"a", "1"}}});
      },
      ExitCode::kBadArguments, {"--define a"});
}

TEST_F(MitsubaImportTest, IncludesShareParametersAndIdsAndResolveBesideTheFile) {
  // parts/walls.xml is a <scene> (its children join the includer's); parts/floor.xml is one shape.
  Write("parts/walls.xml", R"(<scene version="3.0.0">
  <shape type="rectangle"><ref id="paint"/></shape>
  <include filename="floor.xml"/>
</scene>)");
  Write("parts/floor.xml", R"(<shape type="rectangle">
  <transform name="to_world"><translate z="$z"/></transform><ref id="paint"/></shape>)");
  const ooc::prep::Scene s = Import(R"(<default name="z" value="-2"/>
<include filename="parts/walls.xml"/>
<bsdf type="diffuse" id="paint"><float name="reflectance" value="0.3"/></bsdf>)");
  ASSERT_EQ(s.triangle_count(), 4u);
  ASSERT_EQ(s.materials.size(), 1u);  // both shapes name the one BSDF, defined after them
  EXPECT_FLOAT_EQ(s.materials[0].diffuse[2], 0.3f);
  EXPECT_FLOAT_EQ(s.triangles[2].p[0].z, -2.0f);

  // A cycle, and a chain deeper than Mitsuba's 15.
  Write("loop_a.xml", "<scene version=\"3.0.0\">\n<include filename=\"loop_b.xml\"/>\n</scene>");
  Write("loop_b.xml", "<scene version=\"3.0.0\">\n\n<include filename=\"loop_a.xml\"/>\n</scene>");
  ExpectError([&] { ImportScene(dir_ / "loop_a.xml"); }, ExitCode::kBadInput,
              {"loop_b.xml:3: <include>", "include cycle"});
  for (int i = 0; i < 20; ++i)
    Write("chain" + std::to_string(i) + ".xml",
          "<scene version=\"3.0.0\"><include filename=\"chain" + std::to_string(i + 1) + ".xml\"/></scene>");
  Write("chain20.xml", "<scene version=\"3.0.0\"/>");
  ExpectError([&] { ImportScene(dir_ / "chain0.xml"); }, ExitCode::kBadInput,
              {"chain15.xml:1", "nested includes"});
  ExpectError([&] { Import("<include filename=\"absent.xml\"/>"); }, ExitCode::kBadInput,
              {"absent.xml", "cannot open"});
}

TEST_F(MitsubaImportTest, ReferencesNameObjectsByIdOrAlias) {
  const ooc::prep::Scene s =
      Import(R"(<bsdf type="diffuse" id="a"><float name="reflectance" value="0.7"/></bsdf>
<alias id="a" as="b"/>
<shape type="rectangle"><ref name="bsdf" id="b"/></shape>)");
  ASSERT_EQ(s.materials.size(), 1u);
  EXPECT_FLOAT_EQ(s.materials[0].diffuse[0], 0.7f);
  ExpectError([&] { Import("<shape type=\"rectangle\">\n<ref id=\"nothing\"/></shape>"); },
              ExitCode::kBadInput, {"scene.xml:3:", "nothing", "no object has this id"});
  ExpectError([&] { Import("<bsdf type=\"diffuse\" id=\"x\"/>\n<bsdf type=\"diffuse\" id=\"x\"/>"); },
              ExitCode::kBadInput, {"scene.xml:3:", "already used at", "scene.xml:2"});
  ExpectError(
      [&] {
        Import(
            "<bsdf type=\"twosided\" id=\"x\"><ref id=\"x\"/></bsdf>\n<shape type=\"cube\"><ref "
            "id=\"x\"/></shape>");
      },
      ExitCode::kBadInput, {"scene.xml:2:", "nested more than"});
}

TEST_F(MitsubaImportTest, OldVersionsAreUpgradedLikeMitsuba) {
  // Mitsuba 0.5 names: camelCase properties (and lookAt) become snake_case.
  const fs::path p = Write("old.xml", R"(<scene version="0.5.0">
  <integrator type="path"><integer name="maxDepth" value="4"/></integrator>
  <sensor type="perspective"><float name="fov" value="30"/><string name="fovAxis" value="y"/>
    <transform name="toWorld"><lookAt origin="0 0 5" target="0 0 0" up="0 1 0"/></transform></sensor>
  <shape type="rectangle"><bsdf type="diffuse"><rgb name="diffuseReflectance" value="0.2 0.3 0.4"/></bsdf></shape>
</scene>)");
  const ooc::prep::Scene s = ImportScene(p);
  EXPECT_EQ(s.bounces.value_or(99), 2u);
  ASSERT_TRUE(s.camera.has_value());
  EXPECT_EQ(s.camera->fov_axis, FovAxis::kY);
  ExpectNear(s.camera->eye, {0, 0, 5}, 1e-6f, "eye");
  EXPECT_FLOAT_EQ(s.materials[0].diffuse[1], 0.3f);
  ExpectError([&] { ImportScene(Write("nov.xml", "<scene>\n</scene>")); }, ExitCode::kBadInput,
              {"nov.xml:1:", "'version'"});
}

// ---------------------------------------------------------------------------------------------
// Sensor and integrator

TEST_F(MitsubaImportTest, SensorFovAxesGiveMitsubasHorizontalAngle) {
  struct Case {
    std::uint32_t w, h;
    const char* axis;  // "focal" = focal_length 35mm
    double x_fov;      // Mitsuba's x_fov
  };
  const Case cases[] = {
      {64, 32, "x", 40.0},           {64, 32, "y", 72.10477},      {64, 32, "diagonal", 36.06479},
      {64, 32, "smaller", 72.10477}, {64, 32, "larger", 40.0},     {64, 32, "focal", 57.87119},
      {32, 64, "x", 40.0},           {32, 64, "y", 20.62821},      {32, 64, "diagonal", 18.49019},
      {32, 64, "smaller", 40.0},     {32, 64, "larger", 20.62821}, {32, 64, "focal", 30.90376}};
  for (const Case& c : cases) {
    const std::string fov = std::string(c.axis) == "focal"
                                ? R"(<string name="focal_length" value="35mm"/>)"
                                : R"(<float name="fov" value="40"/><string name="fov_axis" value=")" +
                                      std::string(c.axis) + "\"/>";
    const ooc::prep::Scene s =
        Import("<sensor type=\"perspective\">" + fov +
               "<film type=\"hdrfilm\"><integer name=\"width\" value=\"" + std::to_string(c.w) +
               "\"/><integer name=\"height\" value=\"" + std::to_string(c.h) + "\"/></film></sensor>");
    ASSERT_TRUE(s.camera && s.resolution) << c.axis;
    EXPECT_EQ((*s.resolution)[0], c.w);
    EXPECT_EQ((*s.resolution)[1], c.h);
    EXPECT_NEAR(XFov(*s.camera, c.w, c.h), c.x_fov, 1e-3) << c.w << "x" << c.h << " " << c.axis;
  }
}

TEST_F(MitsubaImportTest, SensorFrameFilmAndClips) {
  const ooc::prep::Scene s = Import(R"(<sensor type="perspective">
  <float name="fov" value="45"/>
  <transform name="to_world"><lookat origin="1, 2, 3" target="1, 2, -7" up="0, 1, 0"/><scale value="3"/></transform>
</sensor>)");
  ASSERT_TRUE(s.camera.has_value());
  ExpectNear(s.camera->eye, {3, 6, 9}, 1e-5f, "eye (scaled with the frame)");
  ExpectNear(glm::normalize(s.camera->target - s.camera->eye), {0, 0, -1}, 1e-6f, "forward");
  ExpectNear(s.camera->up, {0, 1, 0}, 1e-6f, "up");
  EXPECT_EQ(s.resolution.value(), (std::array<std::uint32_t, 2>{768, 576}));  // hdrfilm's default
  // A mirrored frame, a crop window and a thin lens have no pinhole equivalent.
  ExpectError(
      [&] {
        Import(
            "<sensor type=\"perspective\">\n<transform name=\"to_world\"><scale "
            "x=\"-1\"/></transform></sensor>");
      },
      ExitCode::kUnsupported, {"scene.xml:2:", "<sensor type='perspective'>", "mirrors"});
  ExpectError(
      [&] {
        Import(
            "<sensor type=\"perspective\"><film type=\"hdrfilm\">\n<integer name=\"crop_width\" "
            "value=\"10\"/></film></sensor>");
      },
      ExitCode::kUnsupported, {"scene.xml:2:", "crop window"});
  ExpectError([&] { Import("<sensor type=\"thinlens\"/>"); }, ExitCode::kUnsupported,
              {"scene.xml:2:", "<sensor type='thinlens'>", "not supported"});
  ooc::prep::Scene clipped;
  const std::string warnings = CaptureStderr([&] {
    clipped = Import(
        R"(<sensor type="perspective"><float name="near_clip" value="0.5"/><film type="hdrfilm"><rfilter type="gaussian"/></film></sensor>)");
  });
  // The clip planes the sensor sets are the camera's (no warning); Mitsuba's default far_clip is
  // not applied.
  ASSERT_TRUE(clipped.camera);
  EXPECT_EQ(clipped.camera->near_clip, 0.5f);
  EXPECT_TRUE(std::isinf(clipped.camera->far_clip));
  EXPECT_EQ(warnings.find("near_clip"), std::string::npos) << warnings;
  EXPECT_NE(warnings.find("box filter"), std::string::npos) << warnings;
  const ooc::prep::Scene far =
      Import(R"(<sensor type="perspective"><float name="far_clip" value="20"/></sensor>)");
  ASSERT_TRUE(far.camera);
  EXPECT_EQ(far.camera->near_clip, 0.0f);
  EXPECT_EQ(far.camera->far_clip, 20.0f);
  // No clip planes in the scene: none in the camera (Mitsuba's defaults 0.01 and 10^4 are not
  // applied, so such a scene renders as its OBJ or glTF twin).
  const ooc::prep::Scene plain = Import(R"(<sensor type="perspective"/>)");
  ASSERT_TRUE(plain.camera);
  EXPECT_EQ(plain.camera->near_clip, 0.0f);
  EXPECT_TRUE(std::isinf(plain.camera->far_clip));
  ExpectError(
      [&] { Import("<sensor type=\"perspective\"><float name=\"near_clip\" value=\"0\"/></sensor>"); },
      ExitCode::kBadInput, {"near_clip"});
}

TEST_F(MitsubaImportTest, IntegratorMaxDepthIsBouncesPlusTwo) {
  const auto bounces = [&](const std::string& integrator) { return Import(integrator).bounces; };
  EXPECT_EQ(bounces(R"(<integrator type="path"><integer name="max_depth" value="2"/></integrator>)"), 0u);
  EXPECT_EQ(bounces(R"(<integrator type="path"><integer name="max_depth" value="3"/></integrator>)"), 1u);
  EXPECT_EQ(
      bounces(
          R"(<integrator type="volpath"><integer name="max_depth" value="7"/><integer name="rr_depth" value="3"/></integrator>)"),
      5u);
  EXPECT_EQ(bounces(R"(<integrator type="path"><integer name="max_depth" value="-1"/></integrator>)"), 24u);
  EXPECT_EQ(bounces(R"(<integrator type="path"/>)"), 24u);  // Mitsuba's default max_depth is -1
  EXPECT_EQ(bounces(""), 24u);                              // and its default integrator is path
  EXPECT_EQ(bounces(R"(<integrator type="direct"/>)"), 0u);
  ExpectError(
      [&] { Import("<integrator type=\"path\">\n<integer name=\"max_depth\" value=\"1\"/></integrator>"); },
      ExitCode::kUnsupported, {"scene.xml:2:", "max_depth 1"});
  ExpectError([&] { Import("<integrator type=\"aov\"/>"); }, ExitCode::kUnsupported,
              {"scene.xml:2:", "<integrator type='aov'>"});
  ExpectError(
      [&] { Import("<integrator type=\"path\"><float name=\"max_depth\" value=\"3\"/></integrator>"); },
      ExitCode::kBadInput, {"scene.xml:2:", "must be an <integer>"});
}

// ---------------------------------------------------------------------------------------------
// Emitters and BSDFs

TEST_F(MitsubaImportTest, EmittersBecomeEmissiveMaterialsAndPunctualLights) {
  const ooc::prep::Scene s = Import(R"(
<emitter type="point"><point name="position" x="1" y="2" z="3"/><rgb name="intensity" value="10, 20, 30"/></emitter>
<emitter type="point"><transform name="to_world"><translate x="-1"/></transform></emitter>
<emitter type="spot"><transform name="to_world"><lookat origin="0, 5, 0" target="0, 0, 0" up="1, 0, 0"/></transform>
  <float name="intensity" value="7"/><float name="cutoff_angle" value="30"/><float name="beam_width" value="20"/></emitter>
<emitter type="directional"><vector name="direction" x="0" y="-2" z="0"/><spectrum name="irradiance" value="3"/></emitter>
<shape type="rectangle"><transform name="to_world"><rotate x="1" angle="90"/></transform>
  <emitter type="area"><rgb name="radiance" value="4, 5, 6"/></emitter></shape>)");
  ASSERT_EQ(s.lights.size(), 4u);
  EXPECT_EQ(s.lights[0].kind, PunctualKind::kPoint);
  ExpectNear(s.lights[0].position, {1, 2, 3}, 0, "point position");
  ExpectNear(s.lights[0].intensity, {10, 20, 30}, 0, "point intensity");
  ExpectNear(s.lights[1].position, {-1, 0, 0}, 0, "point from to_world");
  ExpectNear(s.lights[1].intensity, {1, 1, 1}, 0, "Mitsuba's default intensity");
  EXPECT_EQ(s.lights[2].kind, PunctualKind::kSpot);
  ExpectNear(s.lights[2].position, {0, 5, 0}, 1e-6f, "spot position");
  ExpectNear(s.lights[2].direction, {0, -1, 0}, 1e-6f, "spot direction (+z of to_world)");
  EXPECT_NEAR(s.lights[2].outer_cone, 30 * M_PI / 180, 1e-6);
  EXPECT_NEAR(s.lights[2].inner_cone, 20 * M_PI / 180, 1e-6);
  EXPECT_EQ(s.lights[3].kind, PunctualKind::kDirectional);
  ExpectNear(s.lights[3].direction, {0, -1, 0}, 1e-6f, "directional");
  ExpectNear(s.lights[3].intensity, {3, 3, 3}, 0, "irradiance");
  ASSERT_EQ(s.materials.size(), 1u);
  EXPECT_TRUE(s.materials[0].flags & layout::kMaterialEmissive);
  EXPECT_FALSE(s.materials[0].flags & layout::kMaterialDoubleSided);  // Mitsuba's area lights are one-sided
  ExpectNear({s.materials[0].emission[0], s.materials[0].emission[1], s.materials[0].emission[2]}, {4, 5, 6},
             0, "radiance");
  EXPECT_FLOAT_EQ(s.materials[0].diffuse[0], 0.5f);  // Mitsuba's default BSDF
  ExpectNear(Normal(s.triangles[0]), {0, -1, 0}, 1e-6f, "the emitting side");
  ExpectError([&] { Import("<emitter type=\"constant\"/>"); }, ExitCode::kUnsupported,
              {"scene.xml:2:", "<emitter type='constant'>", "environment"});
  ExpectError([&] { Import("<emitter type=\"area\"/>"); }, ExitCode::kBadInput,
              {"scene.xml:2:", "inside the <shape>"});
  ExpectError(
      [&] { Import("<emitter type=\"point\">\n<texture type=\"bitmap\" name=\"intensity\"/></emitter>"); },
      ExitCode::kUnsupported, {"scene.xml:3:", "bitmap textures are diffuse reflectances only"});
}

TEST_F(MitsubaImportTest, DiffuseReflectanceFromRgbFloatAndSpectra) {
  const auto diffuse = [&](const std::string& reflectance, bool twosided = false) {
    const std::string bsdf = "<bsdf type=\"diffuse\">" + reflectance + "</bsdf>";
    const ooc::prep::Scene s =
        Import("<shape type=\"rectangle\">" +
               (twosided ? "<bsdf type=\"twosided\">" + bsdf + "</bsdf>" : bsdf) + "</shape>");
    return glm::vec3(s.materials.at(0).diffuse[0], s.materials.at(0).diffuse[1],
                     s.materials.at(0).diffuse[2]);
  };
  ExpectNear(diffuse(R"(<rgb name="reflectance" value="0.1 0.2 0.3"/>)"), {0.1f, 0.2f, 0.3f}, 0, "rgb");
  ExpectNear(diffuse(R"(<rgb name="reflectance" value="0.4"/>)"), {0.4f, 0.4f, 0.4f}, 0, "grey rgb");
  ExpectNear(diffuse(R"(<float name="reflectance" value="0.6"/>)"), {0.6f, 0.6f, 0.6f}, 0, "float");
  ExpectNear(diffuse(R"(<spectrum name="reflectance" value="0.3"/>)"), {0.3f, 0.3f, 0.3f}, 0,
             "constant spectrum");
  ExpectNear(diffuse(""), {0.5f, 0.5f, 0.5f}, 0, "Mitsuba's default");
  ExpectNear(diffuse(R"(<rgb name="reflectance" value="0.1 0.2 0.3"/>)", true), {0.1f, 0.2f, 0.3f}, 0,
             "twosided");
  // Wavelength:value pairs, against Mitsuba's RGB (docs/mitsuba.md: within 0.01).
  ExpectNear(diffuse(R"(<spectrum name="reflectance" value="400:0.1, 500:0.5, 600:0.8, 700:0.9"/>)"),
             {0.878015f, 0.635779f, 0.270342f}, 0.01f, "spectrum 1");
  ExpectNear(diffuse(R"(<spectrum name="reflectance" value="450:0.2 550:0.6 650:0.3"/>)"),
             {0.357984f, 0.556919f, 0.108107f}, 0.01f, "spectrum 2");
  ExpectNear(diffuse(R"(<spectrum name="reflectance" value="400:0.5, 700:0.5"/>)"),
             {0.497671f, 0.499878f, 0.497455f}, 0.005f, "spectrum 3");
  Write("refl.spd", "# a reflectance\n400 0.1\n500 0.5\n600 0.8\n700 0.9\n");
  ExpectNear(diffuse(R"(<spectrum name="reflectance" filename="refl.spd"/>)"),
             {0.878015f, 0.635779f, 0.270342f}, 0.01f, "spectrum file");
  // An emitter's spectrum is radiance: no illuminant, not clamped to 1.
  const ooc::prep::Scene e = Import(R"(<shape type="rectangle"><emitter type="area">
    <spectrum name="radiance" value="400:0.1, 500:0.5, 600:0.8, 700:0.9"/></emitter></shape>)");
  ExpectNear({e.materials[0].emission[0], e.materials[0].emission[1], e.materials[0].emission[2]},
             {1.03331f, 0.606869f, 0.234725f}, 0.005f, "emitter spectrum");
  ExpectError([&] { diffuse("<spectrum name=\"reflectance\" value=\"500:0.1, 400:0.2\"/>"); },
              ExitCode::kBadInput, {"scene.xml:2:", "wavelengths must increase"});
  ExpectError([&] { diffuse("<rgb name=\"reflectance\" value=\"-0.1 0 0\"/>"); }, ExitCode::kBadInput,
              {"must not be negative"});
}

TEST_F(MitsubaImportTest, GlossyBsdfsMapToTheGlossyModelWithAWarning) {
  std::string warnings;
  ooc::prep::Scene s;
  warnings = CaptureStderr([&] {
    s = Import(R"(<shape type="rectangle"><bsdf type="roughplastic" id="rp">
  <rgb name="diffuse_reflectance" value="0.2 0.4 0.6"/><float name="alpha" value="0.25"/></bsdf></shape>
<shape type="cube"><bsdf type="roughconductor"><string name="material" value="Au"/><float name="alpha" value="0.04"/></bsdf></shape>
<shape type="disk"><bsdf type="conductor"/></shape>
<shape type="sphere"><bsdf type="plastic"><string name="int_ior" value="bk7"/></bsdf></shape>)");
  });
  ASSERT_EQ(s.materials.size(), 4u);
  const layout::Material& plastic = s.materials[0];
  EXPECT_TRUE(plastic.flags & layout::kMaterialGlossy);
  EXPECT_FLOAT_EQ(plastic.diffuse[2], 0.6f);
  EXPECT_NEAR(plastic.specular[0], 0.038673, 1e-5);  // F0 of 1.49 / 1.000277 (Mitsuba's defaults)
  EXPECT_NEAR(plastic.roughness, 0.5, 1e-6);         // alpha = roughness²
  const layout::Material& gold = s.materials[1];
  EXPECT_EQ(gold.diffuse[0], 0.0f);
  EXPECT_NEAR(gold.specular[0], 0.9667, 1e-3);  // Mitsuba's Au, Fresnel at normal incidence
  EXPECT_NEAR(gold.specular[1], 0.8020, 1e-3);
  EXPECT_NEAR(gold.specular[2], 0.3241, 1e-3);
  EXPECT_NEAR(gold.roughness, 0.2, 1e-6);
  EXPECT_FLOAT_EQ(s.materials[2].specular[1], 1.0f);            // material "none": a perfect mirror
  EXPECT_NEAR(s.materials[2].roughness, std::sqrt(0.1), 1e-6);  // smooth: the rough default alpha
  const double f0_bk7 = std::pow((1.5046 / 1.000277 - 1) / (1.5046 / 1.000277 + 1), 2);
  EXPECT_NEAR(s.materials[3].specular[0], f0_bk7, 1e-5);
  EXPECT_NE(warnings.find("scene.xml:2: <bsdf type='roughplastic' id='rp'> approximated"), std::string::npos)
      << warnings;
  EXPECT_NE(warnings.find("<bsdf type='conductor'> approximated"), std::string::npos) << warnings;
  EXPECT_NE(warnings.find("delta"), std::string::npos) << warnings;

  ExpectError([&] { Import("<shape type=\"cube\">\n<bsdf type=\"dielectric\"/></shape>"); },
              ExitCode::kUnsupported, {"scene.xml:3:", "<bsdf type='dielectric'>", "not supported"});
  ExpectError(
      [&] {
        Import(
            "<shape type=\"cube\"><bsdf type=\"roughconductor\">\n<string name=\"material\" "
            "value=\"Unobtainium\"/></bsdf></shape>");
      },
      ExitCode::kUnsupported, {"Unobtainium"});
  ExpectError(
      [&] {
        Import(
            "<shape type=\"cube\"><bsdf type=\"roughconductor\"><string name=\"distribution\" "
            "value=\"phong\"/></bsdf></shape>");
      },
      ExitCode::kBadInput, {"phong"});
}

// A bitmap reflectance maps to a texture binding (tests/textures_test.cpp renders one); on a
// built-in shape, which has no texture coordinates, it is refused before its file is read.
TEST_F(MitsubaImportTest, BitmapTexturesOnBuiltInShapesAreRefused) {
  ExpectError(
      [&] {
        Import(R"(<shape type="rectangle"><bsdf type="diffuse">
  <texture type="bitmap" name="reflectance"><string name="filename" value="wood.png"/></texture>
</bsdf></shape>)");
      },
      ExitCode::kUnsupported,
      {"scene.xml:2:", "<shape type='rectangle'> with a bitmap texture: not supported"});
  ExpectError(
      [&] {
        Import(R"(<shape type="rectangle"><bsdf type="diffuse">
<texture type="checkerboard" name="reflectance"/></bsdf></shape>)");
      },
      ExitCode::kUnsupported, {"scene.xml:3:", "checkerboard"});
}

// ---------------------------------------------------------------------------------------------
// Shapes

TEST_F(MitsubaImportTest, ObjAndPlyShapesGoThroughTheirReadersPlacedAndOverridden) {
  // The OBJ names a material library that does not exist: with the shape's BSDF it is never read.
  Write("meshes/tri.obj",
        "mtllib missing.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nusemtl x\nf 1//1 2//1 3//1\n");
  Write("meshes/quad.ply",
        "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n"
        "element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 "
        "1 2 3\n");
  ooc::prep::Scene s;
  const std::string warnings = CaptureStderr([&] {
    s = Import(R"(<shape type="obj"><string name="filename" value="meshes/tri.obj"/>
  <transform name="to_world"><scale value="2"/><translate x="10"/></transform>
  <bsdf type="diffuse"><float name="reflectance" value="0.2"/></bsdf></shape>
<shape type="ply"><string name="filename" value="meshes/quad.ply"/><boolean name="flip_normals" value="true"/></shape>)");
  });
  EXPECT_EQ(warnings.find("missing.mtl"), std::string::npos) << warnings;
  ASSERT_EQ(s.triangle_count(), 3u);
  ASSERT_EQ(s.materials.size(), 2u);
  EXPECT_EQ(s.triangles[0].material, 0u);
  EXPECT_FLOAT_EQ(s.materials[0].diffuse[0], 0.2f);
  ExpectNear(s.triangles[0].p[1], {12, 0, 0}, 0, "scaled then translated");
  ExpectNear(s.triangles[0].n[0], {0, 0, 1}, 1e-6f, "the file's normal");
  EXPECT_EQ(s.triangles[1].material, 1u);
  ExpectNear(Normal(s.triangles[1]), {0, 0, -1}, 1e-6f, "flip_normals");
  EXPECT_EQ(s.stats.faces_read, 2u);  // the normal pass counts nothing
  // A reader's error names the shape that referenced the file and the file's own line.
  Write("meshes/bad.obj", "v 0 0 0\nv 1 0 x\n");
  ExpectError(
      [&] { Import("<shape type=\"obj\">\n<string name=\"filename\" value=\"meshes/bad.obj\"/></shape>"); },
      ExitCode::kBadInput, {"scene.xml:2: <shape type='obj'>", "bad.obj:2:"});
  ExpectError([&] { Import("<shape type=\"obj\"/>"); }, ExitCode::kBadInput, {"scene.xml:2:", "filename"});
}

// PLY meshes and built-in shapes are made on worker threads (import_mitsuba.cpp, ShapeQueue) and
// appended in document order: the scene must be the serial import's, triangle for triangle,
// with the same counts, whether every mesh is read ahead, none is (parallel_bytes 0) or only the
// built-in shapes are (a limit below every mesh's estimate); and of two bad meshes the first in
// the document names the error.
TEST_F(MitsubaImportTest, ShapesReadOnWorkerThreadsGiveTheSerialScene) {
  std::string body;
  for (int m = 0; m < 6; ++m) {
    // A bumpy grid without normals (Mitsuba's vertex normals: the normal pass), one degenerate
    // face, and a face naming no vertex.
    const int n = 12 + m;
    std::string ply = "ply\nformat ascii 1.0\nelement vertex " + std::to_string(n * n) +
                      "\nproperty float x\nproperty float y\nproperty float z\nelement face " +
                      std::to_string(2 * (n - 1) * (n - 1) + 2) +
                      "\nproperty list uchar int vertex_indices\nend_header\n";
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < n; ++i)
        ply += std::to_string(i) + " " + std::to_string(j) + " " + std::to_string(0.3 * std::sin(i + m * j)) +
               "\n";
    for (int j = 0; j + 1 < n; ++j)
      for (int i = 0; i + 1 < n; ++i) {
        const int v = j * n + i;
        ply +=
            "3 " + std::to_string(v) + " " + std::to_string(v + 1) + " " + std::to_string(v + n + 1) + "\n";
        ply +=
            "3 " + std::to_string(v) + " " + std::to_string(v + n + 1) + " " + std::to_string(v + n) + "\n";
      }
    ply += "3 0 0 1\n3 0 1 " + std::to_string(n * n + 5) + "\n";
    Write("meshes/grid" + std::to_string(m) + ".ply", ply);
    body += "<shape type=\"ply\"><string name=\"filename\" value=\"meshes/grid" + std::to_string(m) +
            ".ply\"/><transform name=\"to_world\"><rotate y=\"1\" angle=\"" + std::to_string(17 * m) +
            "\"/><translate x=\"" + std::to_string(3 * m) + "\"/></transform>" +
            (m % 2 ? "<boolean name=\"flip_normals\" value=\"true\"/>" : "") + "</shape>\n";
    body += "<shape type=\"cube\"><transform name=\"to_world\"><translate y=\"" + std::to_string(m) +
            "\"/></transform></shape>\n";
  }
  body +=
      R"(<shape type="rectangle"><emitter type="area"><rgb name="radiance" value="5"/></emitter></shape>)";
  const ooc::prep::Scene ahead = Import(body);
  const ooc::prep::Scene serial = Import(body, ImportOptions{{}, 0});
  const ooc::prep::Scene shapes_only = Import(body, ImportOptions{{}, 1});
  for (const ooc::prep::Scene* s : {&ahead, &shapes_only}) {
    ASSERT_EQ(s->triangles.size(), serial.triangles.size());
    EXPECT_EQ(std::memcmp(s->triangles.data(), serial.triangles.data(),
                          serial.triangles.size() * sizeof(ooc::prep::SceneTriangle)),
              0);
    EXPECT_EQ(s->stats.faces_read, serial.stats.faces_read);
    EXPECT_EQ(s->stats.dropped_degenerate, serial.stats.dropped_degenerate);
    EXPECT_EQ(s->stats.dropped_out_of_range, serial.stats.dropped_out_of_range);
    EXPECT_EQ(s->materials.size(), serial.materials.size());
  }
  EXPECT_GT(serial.triangles.size(), 6u * 2 * 11 * 11);
  EXPECT_EQ(serial.stats.dropped_degenerate, 6u);
  EXPECT_EQ(serial.stats.dropped_out_of_range, 6u);

  Write("meshes/bad1.ply", "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nend_header\nq\n");
  Write("meshes/bad2.ply", "not a ply\n");
  ExpectError(
      [&] {
        Import(R"(<shape type="ply"><string name="filename" value="meshes/grid0.ply"/></shape>
<shape type="ply"><string name="filename" value="meshes/bad1.ply"/></shape>
<shape type="ply"><string name="filename" value="meshes/bad2.ply"/></shape>)");
      },
      ExitCode::kBadInput, {"scene.xml:3:", "bad1.ply"});
  // A later object's error (found while the bad mesh is read) is not the one reported either.
  ExpectError(
      [&] {
        Import(R"(<shape type="ply"><string name="filename" value="meshes/bad1.ply"/></shape>
<shape type="teapot"/>)");
      },
      ExitCode::kBadInput, {"scene.xml:2:", "bad1.ply"});
}

TEST_F(MitsubaImportTest, MeshesWithoutNormalsShadeWithMitsubasVertexNormals) {
  // A square pyramid without normals: Mitsuba averages the faces' normals at each vertex,
  // weighted by the face's angle there; face_normals keeps the facets.
  Write("pyramid.obj",
        "v -1 0 -1\nv 1 0 -1\nv 1 0 1\nv -1 0 1\nv 0 1 0\nf 1 5 2\nf 2 5 3\nf 3 5 4\nf 4 5 1\n");
  const ooc::prep::Scene smooth =
      Import(R"(<shape type="obj"><string name="filename" value="pyramid.obj"/></shape>)");
  ASSERT_EQ(smooth.triangle_count(), 4u);
  // The apex (corner 1 of every face): the four side normals average to +y.
  for (int f = 0; f < 4; ++f) ExpectNear(smooth.triangles[f].n[1], {0, 1, 0}, 1e-6f, "apex normal");
  // Base corner (-1, 0, -1) is shared by faces 1 and 4 with equal angles: their normals' mean.
  const glm::vec3 expected = glm::normalize(Normal(smooth.triangles[0]) + Normal(smooth.triangles[3]));
  ExpectNear(smooth.triangles[0].n[0], expected, 1e-5f, "base normal");
  const ooc::prep::Scene faceted = Import(
      R"(<shape type="obj"><string name="filename" value="pyramid.obj"/><boolean name="face_normals" value="true"/></shape>)");
  for (int f = 0; f < 4; ++f) ExpectNear(faceted.triangles[f].n[0], {0, 0, 0}, 0, "face normals");
}

TEST_F(MitsubaImportTest, DiskAndSphereKeepTheExactAreaAndFaceOut) {
  const ooc::prep::Scene s =
      Import(R"(<shape type="disk"><transform name="to_world"><scale value="2"/></transform></shape>
<shape type="sphere"><point name="center" x="1" y="2" z="3"/><float name="radius" value="0.5"/></shape>
<shape type="cube"/>)");
  double disk = 0, sphere = 0, cube = 0;
  std::uint64_t disk_n = 0, sphere_n = 0;
  for (const SceneTriangle& t : s.triangles) {
    const glm::vec3 c = (t.p[0] + t.p[1] + t.p[2]) / 3.0f;
    if (std::abs(c.z) < 1e-6f && glm::length(c) < 2.1f && t.n[0] == glm::vec3(0) && disk_n < 128) {
      disk += Area(t);
      ++disk_n;
      ExpectNear(Normal(t), {0, 0, 1}, 1e-5f, "disk faces +z");
    } else if (glm::length(c - glm::vec3(1, 2, 3)) < 0.6f) {
      sphere += Area(t);
      ++sphere_n;
      EXPECT_GT(glm::dot(Normal(t), c - glm::vec3(1, 2, 3)), 0.0f) << "sphere faces out";
      EXPECT_NEAR(glm::length(t.n[0]), 1.0f, 1e-5f);
    } else {
      cube += Area(t);
      EXPECT_GT(glm::dot(Normal(t), c), 0.0f) << "cube faces out";
    }
  }
  EXPECT_EQ(disk_n, 128u);
  EXPECT_EQ(sphere_n, 3968u);
  EXPECT_NEAR(disk, M_PI * 4, 1e-4 * M_PI * 4);
  EXPECT_NEAR(sphere, 4 * M_PI * 0.25, 1e-4 * M_PI);
  EXPECT_NEAR(cube, 24.0, 1e-5);
}

TEST_F(MitsubaImportTest, CornellBoxXmlIsTheObjCornellBox) {
  // tests/data/cornell-box/scene.xml is mi.cornell_box(); examples/cornell-box/scene.obj is that
  // scene exported. Per material: the same area and the same corners (the walls' diagonals differ).
  const ooc::prep::Scene xml = ImportScene(kCornellXml);
  const ooc::prep::Scene obj = ImportScene(kCornellObj);
  EXPECT_EQ(xml.triangle_count(), obj.triangle_count());
  const auto by_material = [](const ooc::prep::Scene& s) {
    std::map<std::vector<float>, std::pair<double, std::set<std::vector<long>>>> out;
    for (const SceneTriangle& t : s.triangles) {
      const layout::Material& m = s.materials[t.material];
      auto& [area, corners] =
          out[{m.diffuse[0], m.diffuse[1], m.diffuse[2], m.emission[0], m.emission[1], m.emission[2]}];
      area += Area(t);
      for (const glm::vec3& p : t.p)  // at 1e-5: Mitsuba's rotations leave 1e-7 in the OBJ
        corners.insert({std::lround(p.x * 1e5), std::lround(p.y * 1e5), std::lround(p.z * 1e5)});
    }
    return out;
  };
  const auto a = by_material(xml), b = by_material(obj);
  ASSERT_EQ(a.size(), 4u);
  ASSERT_EQ(b.size(), 4u);
  for (const auto& [key, value] : a) {
    ASSERT_TRUE(b.count(key)) << "material " << key[0] << " " << key[1] << " " << key[2];
    EXPECT_NEAR(value.first, b.at(key).first, 1e-5);
    EXPECT_EQ(value.second, b.at(key).second);
  }
  ASSERT_TRUE(xml.camera && xml.resolution && xml.bounces);
  ExpectNear(xml.camera->eye, {0, 0, 3.9f}, 1e-6f, "eye");
  EXPECT_EQ(xml.camera->fov_axis, FovAxis::kSmaller);
  EXPECT_FLOAT_EQ(xml.camera->fov_deg, 39.3077f);
  EXPECT_EQ(*xml.bounces, 1u);
  // Its glossy variant (bench/mitsuba_xml_compare.py): the boxes' BSDFs are parameters.
  const ooc::prep::Scene glossy =
      ImportScene(kCornellXml, ImportOptions{{{"small_box", "gold"}, {"large_box", "blue-plastic"}}});
  std::set<std::string> glossy_names;
  for (std::size_t m = 0; m < glossy.materials.size(); ++m)
    if (glossy.materials[m].flags & layout::kMaterialGlossy) glossy_names.insert(glossy.material_names[m]);
  EXPECT_EQ(glossy_names, (std::set<std::string>{"gold", "blue-plastic"}));
  // Streamed, the same triangles in the same order.
  const fs::path file = dir_ / "triangles.bin";
  const ooc::prep::Scene streamed = ImportSceneStreamed(kCornellXml, file);
  ASSERT_EQ(streamed.triangle_count(), xml.triangle_count());
  for (std::uint64_t i = 0; i < xml.triangle_count(); ++i) {
    const SceneTriangle t = streamed.triangle(i);
    EXPECT_EQ(std::memcmp(&xml.triangles[i], &t, sizeof(SceneTriangle)), 0) << i;
  }
}

// ---------------------------------------------------------------------------------------------
// Errors

TEST_F(MitsubaImportTest, MalformedXmlIsBadInputWithFileAndLine) {
  ExpectError(
      [&] { ImportScene(Write("m.xml", "<scene version=\"3.0.0\">\n<shape type=\"cube\">\n</scene>")); },
      ExitCode::kBadInput, {"m.xml:3:", "malformed XML"});
  ExpectError([&] { Import("<shape type=\"cube\">\n<float name=\"x\"/></shape>"); }, ExitCode::kBadInput,
              {"scene.xml:3:", "<float> needs the attribute 'value'"});
  ExpectError([&] { Import("<sensor type=\"perspective\">\n<float name=\"fov\" value=\"4O\"/></sensor>"); },
              ExitCode::kBadInput, {"scene.xml:3:", "bad number '4O'"});
  ExpectError([&] { Import("<shape type=\"cube\" colour=\"red\"/>"); }, ExitCode::kBadInput,
              {"scene.xml:2:", "unexpected attribute 'colour'"});
  ExpectError([&] { Import("\n<shape type=\"cube\"><wobble/></shape>"); }, ExitCode::kBadInput,
              {"scene.xml:3:", "unexpected element <wobble>"});
  ExpectError(
      [&] {
        Import("<shape type=\"cube\"><transform name=\"to_world\"><rotate angle=\"3\"/></transform></shape>");
      },
      ExitCode::kBadInput, {"scene.xml:2:", "non-zero axis"});
  ExpectError([&] { Import("<shape type=\"cube\"><float name=\"r\" value=\"inf\"/></shape>"); },
              ExitCode::kBadInput, {"bad number 'inf'"});
  ExpectError([&] { ImportScene(Write("e.xml", "")); }, ExitCode::kBadInput, {"e.xml"});
  ExpectError([&] { ImportScene(Write("s.xml", "<shape version=\"3.0.0\" type=\"cube\"/>")); },
              ExitCode::kUnsupported, {"s.xml:1:", "<scene>"});
}

TEST_F(MitsubaImportTest, WhatOocCannotMapIsUnsupportedWithFileLineAndElement) {
  ExpectError([&] { Import("\n<shape type=\"cylinder\"/>"); }, ExitCode::kUnsupported,
              {"scene.xml:3:", "<shape type='cylinder'>", "not supported"});
  ExpectError(
      [&] { Import("<shape type=\"cube\">\n  <medium type=\"homogeneous\" name=\"interior\"/></shape>"); },
      ExitCode::kUnsupported, {"scene.xml:3:", "<medium type='homogeneous'>", "interior"});
  ExpectError(
      [&] {
        Import(
            "<shape type=\"cube\"><bsdf type=\"diffuse\">\n<float name=\"sheen\" "
            "value=\"1\"/></bsdf></shape>");
      },
      ExitCode::kUnsupported, {"scene.xml:3:", "<float name='sheen'>", "<bsdf type='diffuse'>"});
  ExpectError([&] { Import("<shape type=\"cube\"><emitter type=\"point\"/></shape>"); },
              ExitCode::kUnsupported, {"scene.xml:2:", "<emitter type='point'> inside a shape"});
  ExpectError([&] { Import("<shape type=\"shapegroup\"/>"); }, ExitCode::kUnsupported,
              {"<shape type='shapegroup'>"});
}

}  // namespace
}  // namespace ooc::prep
