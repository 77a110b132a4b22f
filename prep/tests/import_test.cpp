// Scene import: the shared scenes' stated counts (../shared/scenes/*/case.json), every OBJ/PLY
// syntax the importers promise, cleaning counts, error classes and positions, and a glTF scene
// (data-URI .gltf and .glb) whose transforms, camera, materials and lights are checked by value.
#include <gtest/gtest.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <glm/geometric.hpp>
#include <string>
#include <vector>

#include "ooc/format/error.h"
#include "ooc/format/layout.h"
#include "ooc/prep/import/scene.h"

namespace ooc::prep {
namespace {

namespace fs = std::filesystem;

const fs::path kData = fs::path(OOC_SOURCE_DIR) / "prep" / "tests" / "data";

// A fresh directory per test (tests may run in parallel processes).
class ImportTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::temp_directory_path() /
           ("ooc_import_" + std::to_string(getpid()) + "_" + info->test_suite_name() + "_" + info->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  fs::path Write(const std::string& name, const std::string& bytes) const {
    const fs::path p = dir_ / name;
    std::ofstream(p, std::ios::binary).write(bytes.data(), std::streamsize(bytes.size()));
    return p;
  }

  fs::path dir_;
};

// Runs f, expects an ooc::Error of `code` whose message contains `needle`.
void ExpectError(const std::function<void()>& f, ExitCode code, const std::string& needle) {
  try {
    f();
    ADD_FAILURE() << "no error thrown; expected one containing \"" << needle << "\"";
  } catch (const Error& e) {
    EXPECT_EQ(int(e.code()), int(code)) << e.what();
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << "message: " << e.what();
  }
}

std::string CaptureWarnings(const std::function<void()>& f) {
  ::testing::internal::CaptureStderr();
  f();
  return ::testing::internal::GetCapturedStderr();
}

int CountOccurrences(const std::string& text, const std::string& needle) {
  int n = 0;
  for (std::size_t at = text.find(needle); at != std::string::npos; at = text.find(needle, at + 1)) ++n;
  return n;
}

glm::vec3 GeometricNormal(const SceneTriangle& t) {
  return glm::normalize(glm::cross(t.p[1] - t.p[0], t.p[2] - t.p[0]));
}

void ExpectVec3Near(const glm::vec3& a, const glm::vec3& b, float tol, const std::string& what) {
  EXPECT_NEAR(a.x, b.x, tol) << what;
  EXPECT_NEAR(a.y, b.y, tol) << what;
  EXPECT_NEAR(a.z, b.z, tol) << what;
}

glm::vec3 V(const float (&f)[3]) { return {f[0], f[1], f[2]}; }

fs::path SharedScenes() { return fs::path(OOC_SHARED_DIR) / "scenes"; }

#define SKIP_WITHOUT_SHARED()                                                       \
  do {                                                                              \
    if (!fs::is_directory(SharedScenes())) GTEST_SKIP() << "no " << SharedScenes(); \
  } while (0)

// ---------------------------------------------------------------------------------------------
// Shared scenes (counts and bounds from their case.json).

TEST(ImportShared, BunnyPlyAndObjAreTheSameMesh) {
  SKIP_WITHOUT_SHARED();
  const Scene ply = ImportScene(SharedScenes() / "bunny-raw" / "bunny.ply");
  const Scene obj = ImportScene(SharedScenes() / "bunny-raw" / "bunny.obj");
  for (const Scene* s : {&ply, &obj}) {
    EXPECT_EQ(s->triangles.size(), 69451u);
    EXPECT_EQ(s->stats.faces_read, 69451u);
    EXPECT_EQ(s->stats.dropped(), 0u);
    ASSERT_EQ(s->materials.size(), 1u);
    glm::vec3 lo(INFINITY), hi(-INFINITY);
    for (const SceneTriangle& t : s->triangles) {
      for (const glm::vec3& p : t.p) {
        lo = glm::min(lo, p);
        hi = glm::max(hi, p);
      }
      EXPECT_EQ(t.n[0], glm::vec3(0));  // no normals in either file
    }
    // case.json bounds have 5-6 significant digits.
    ExpectVec3Near(lo, {-0.09469f, 0.032987f, -0.061874f}, 2e-6f, "lower bound");
    ExpectVec3Near(hi, {0.061009f, 0.187321f, 0.0588f}, 2e-6f, "upper bound");
  }
  ASSERT_EQ(ply.triangles.size(), obj.triangles.size());
  float worst = 0;
  for (std::size_t i = 0; i < ply.triangles.size(); ++i)
    for (int k = 0; k < 3; ++k)
      worst = std::max(worst, glm::length(ply.triangles[i].p[k] - obj.triangles[i].p[k]));
  EXPECT_LT(worst, 2e-6f);  // identical faces; the OBJ has 6 decimals
}

void CheckCornell(const fs::path& obj, const glm::vec3& ke) {
  const Scene s = ImportScene(obj);
  EXPECT_EQ(s.triangles.size(), 36u);
  EXPECT_EQ(s.stats.dropped(), 0u);
  int emitters = 0;
  for (const SceneTriangle& t : s.triangles) {
    const layout::Material& m = s.materials.at(t.material);
    const bool emissive = (m.flags & layout::kMaterialEmissive) != 0;
    EXPECT_EQ(emissive, s.material_names[t.material] == "light");
    if (!emissive) continue;
    ++emitters;
    ExpectVec3Near(V(m.emission), ke, 1e-4f, "Ke");
    ExpectVec3Near(GeometricNormal(t), {0, -1, 0}, 1e-6f, "light faces -y");
  }
  EXPECT_EQ(emitters, 2);
  EXPECT_FALSE(s.camera.has_value());
}

TEST(ImportShared, CornellBox) {
  SKIP_WITHOUT_SHARED();
  CheckCornell(SharedScenes() / "cornell-box" / "scene.obj", {18.387f, 13.9873f, 6.75357f});
  const Scene s = ImportScene(SharedScenes() / "cornell-box" / "scene.obj");
  for (std::size_t i = 0; i < s.materials.size(); ++i) {
    if (s.material_names[i] == "red-wall")
      ExpectVec3Near(V(s.materials[i].diffuse), {0.570068f, 0.0430135f, 0.0443706f}, 1e-6f, "Kd");
    EXPECT_EQ(s.materials[i].flags & layout::kMaterialGlossy, 0u);
  }
}

TEST(ImportShared, CornellBoxMeasured) {
  SKIP_WITHOUT_SHARED();
  // Comments, blank lines of spaces, quads and negative indices; 18 quads -> 36 triangles.
  CheckCornell(SharedScenes() / "cornell-box-measured" / "scene.obj", {20, 20, 20});
  const Scene s = ImportScene(SharedScenes() / "cornell-box-measured" / "scene.obj");
  EXPECT_EQ(s.stats.faces_read, 18u);
  for (const SceneTriangle& t : s.triangles) {
    if (s.material_names[t.material] != "light") continue;
    for (const glm::vec3& p : t.p) {
      EXPECT_FLOAT_EQ(p.y, 548.0f);
      EXPECT_TRUE(p.x >= 213 && p.x <= 343 && p.z >= 227 && p.z <= 332);
    }
  }
}

// ---------------------------------------------------------------------------------------------
// Errors common to all formats.

TEST_F(ImportTest, MissingFileIsBadInput) {
  const fs::path p = dir_ / "nothing.obj";
  ExpectError([&] { ImportScene(p); }, ExitCode::kBadInput,
              p.string() + ": cannot open: No such file or directory");
  ExpectError([&] { ImportScene(dir_ / "nothing.ply"); }, ExitCode::kBadInput, "cannot open");
  ExpectError([&] { ImportScene(dir_ / "nothing.glb"); }, ExitCode::kBadInput, "cannot open");
}

// Random bytes and zeroed blocks were imported as an empty scene (exit 0). A file of valid but
// empty content still is one (docs/accuracy.md section B).
TEST_F(ImportTest, GarbageObjIsAParseErrorNotAnEmptyScene) {
  std::string random(200 * 1024, '\0');
  std::uint32_t x = 12345;
  for (char& c : random) c = char((x = x * 1664525u + 1013904223u) >> 24);
  ExpectError([&] { ImportScene(Write("random.obj", random)); }, ExitCode::kBadInput, "random.obj:");
  ExpectError([&] { ImportScene(Write("nuls.obj", std::string(100 * 1024, '\0'))); }, ExitCode::kBadInput,
              "nuls.obj:1: a NUL byte");
  ExpectError([&] { ImportScene(Write("words.obj", "hello world\nnot an obj\n")); }, ExitCode::kBadInput,
              "words.obj:1: no OBJ statement");
  EXPECT_EQ(ImportScene(Write("comments.obj", "# nothing here\n\n")).triangle_count(), 0u);
}

TEST_F(ImportTest, DirectoryIsBadInput) {
  fs::create_directories(dir_ / "looks.obj");
  ExpectError([&] { ImportScene(dir_ / "looks.obj"); }, ExitCode::kBadInput, "cannot open: Is a directory");
}

TEST_F(ImportTest, UnknownExtensionIsUnsupported) {
  const fs::path p = Write("scene.fbx", "whatever");
  ExpectError([&] { ImportScene(p); }, ExitCode::kUnsupported, "unknown scene format '.fbx'");
  ExpectError([&] { ImportScene(Write("noext", "v 0 0 0")); }, ExitCode::kUnsupported,
              "unknown scene format");
}

TEST_F(ImportTest, UpperCaseExtensionIsAccepted) {
  const Scene s = ImportScene(Write("TRI.OBJ", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"));
  EXPECT_EQ(s.triangles.size(), 1u);
}

// ---------------------------------------------------------------------------------------------
// OBJ

TEST_F(ImportTest, ObjIndexFormsWhitespaceAndNormals) {
  const std::string obj =
      "# comment\r\n"
      "   \r\n"
      "o thing\r\n"
      "g group\n"
      "v 0 0 0\n"
      "v\t1 0 0   \n"
      "v 1 1 0 1.0\n"  // w is ignored
      "v 0 1 0 # trailing comment\n"
      "vt 0 0\nvt 1 0\nvt 1 1\n"
      "vn 0 0 2\n"
      "vn 0 0 -1\n"
      "s off\n"
      "f 1 2 3\n"                    // a
      "f 1/1 3/2 4/3\n"              // a/b
      "f 1//1 2//1 3//1\n"           // a//c: normal normalised
      "f 1/1/2 2/2/2 3/3/2 4/1/2\n"  // a/b/c quad: 2 triangles
      "f -4 -3 -2 -1\n"              // negative: the same quad
      "f 1//1 2 3\n"                 // one corner without a normal: no normals
      "f 1 2 \\\n 3\n";              // a continued line
  const Scene s = ImportScene(Write("forms.obj", obj));
  EXPECT_EQ(s.stats.faces_read, 7u);
  ASSERT_EQ(s.triangles.size(), 9u);
  EXPECT_EQ(s.stats.dropped(), 0u);
  ExpectVec3Near(s.triangles[1].p[2], {0, 1, 0}, 0, "a/b");
  for (int k = 0; k < 3; ++k) ExpectVec3Near(s.triangles[2].n[k], {0, 0, 1}, 1e-7f, "a//c normal");
  for (int t = 3; t < 5; ++t)
    for (int k = 0; k < 3; ++k) ExpectVec3Near(s.triangles[t].n[k], {0, 0, -1}, 1e-7f, "a/b/c normal");
  for (int k = 0; k < 3; ++k) {
    EXPECT_EQ(s.triangles[5].p[k], s.triangles[3].p[k]) << "negative indices";
    EXPECT_EQ(s.triangles[6].p[k], s.triangles[4].p[k]) << "negative indices";
    EXPECT_EQ(s.triangles[0].n[k], glm::vec3(0)) << "no vn";
    EXPECT_EQ(s.triangles[7].n[k], glm::vec3(0)) << "mixed corners";
  }
  ExpectVec3Near(s.triangles[8].p[2], {1, 1, 0}, 0, "continued line");
  // Fan triangulation keeps the winding: (v0, v1, v2), (v0, v2, v3).
  ExpectVec3Near(s.triangles[4].p[1], {1, 1, 0}, 0, "fan");
  ExpectVec3Near(s.triangles[4].p[2], {0, 1, 0}, 0, "fan");
  ASSERT_EQ(s.materials.size(), 1u);
  EXPECT_EQ(s.material_names[0], "default");
  EXPECT_FLOAT_EQ(s.materials[0].diffuse[1], 0.8f);
  EXPECT_EQ(s.materials[0].flags, 0u);
}

TEST_F(ImportTest, ObjMaterials) {
  std::string warnings;
  Scene s;
  warnings = CaptureWarnings([&] { s = ImportScene(kData / "materials.obj"); });
  ASSERT_EQ(s.triangles.size(), 4u);
  ASSERT_EQ(s.materials.size(), 4u);
  const std::vector<std::string> names = {"matte", "lamp", "shiny", "default"};
  for (int i = 0; i < 4; ++i) EXPECT_EQ(s.material_names[s.triangles[i].material], names[i]);
  const layout::Material& matte = s.materials[s.triangles[0].material];
  ExpectVec3Near(V(matte.diffuse), {0.5f, 0.25f, 0.125f}, 0, "Kd");
  EXPECT_EQ(matte.flags, 0u);
  const layout::Material& lamp = s.materials[s.triangles[1].material];
  ExpectVec3Near(V(lamp.emission), {10, 5, 2.5f}, 0, "Ke");
  EXPECT_EQ(lamp.flags, layout::kMaterialEmissive);
  const layout::Material& shiny = s.materials[s.triangles[2].material];
  ExpectVec3Near(V(shiny.specular), {0.5f, 0.5f, 0.5f}, 0, "Ks grey");
  EXPECT_EQ(shiny.flags, layout::kMaterialGlossy);
  // Ns 98: Beckmann alpha = sqrt(2 / 100); roughness = sqrt(alpha).
  EXPECT_NEAR(shiny.roughness, std::pow(0.02, 0.25), 1e-6);
  const layout::Material& fallback = s.materials[s.triangles[3].material];
  EXPECT_FLOAT_EQ(fallback.diffuse[0], 0.8f);
  EXPECT_NE(warnings.find("materials.obj:13: material 'nowhere' is not defined"), std::string::npos)
      << warnings;
  EXPECT_NE(warnings.find("only map_Kd textures are supported; map_Ks"), std::string::npos) << warnings;
}

TEST_F(ImportTest, ObjMissingMtlWarnsAndUsesDefault) {
  Scene s;
  const std::string warnings = CaptureWarnings([&] { s = ImportScene(kData / "missing_mtl.obj"); });
  ASSERT_EQ(s.triangles.size(), 1u);
  EXPECT_FLOAT_EQ(s.materials.at(s.triangles[0].material).diffuse[2], 0.8f);
  EXPECT_NE(warnings.find("missing_mtl.obj:1: material library: "), std::string::npos) << warnings;
  EXPECT_NE(warnings.find("does_not_exist.mtl: cannot open: No such file or directory"), std::string::npos)
      << warnings;
}

TEST_F(ImportTest, ObjBadLineNamesFileAndLine) {
  ExpectError([] { ImportScene(kData / "bad_line.obj"); }, ExitCode::kBadInput,
              "bad_line.obj:4: bad number 'one' in v");
  ExpectError([&] { ImportScene(Write("f.obj", "v 0 0 0\n\nf 1 x 3\n")); }, ExitCode::kBadInput,
              "f.obj:3: bad face vertex 'x'");
  ExpectError([&] { ImportScene(Write("g.obj", "v 0 0\n")); }, ExitCode::kBadInput,
              "g.obj:1: v needs 3 numbers");
  ExpectError([&] { ImportScene(Write("h.obj", "v 0 0 0\nf 1/2/3/4\n")); }, ExitCode::kBadInput,
              "h.obj:2: bad face vertex");
  Write("bad.mtl", "newmtl a\nKd 1 2\n");
  ExpectError([&] { ImportScene(Write("i.obj", "mtllib bad.mtl\n")); }, ExitCode::kBadInput,
              "bad.mtl:2: Kd needs 1 or 3 numbers");
  Write("neg.mtl", "newmtl a\nKe -1 0 0\n");
  ExpectError([&] { ImportScene(Write("j.obj", "mtllib neg.mtl\n")); }, ExitCode::kBadInput,
              "neg.mtl:2: Ke must be finite");
}

TEST_F(ImportTest, ObjNonFiniteVertices) {
  const Scene s = ImportScene(kData / "nan_vertex.obj");
  EXPECT_EQ(s.triangles.size(), 1u);
  EXPECT_EQ(s.stats.dropped_nonfinite, 2u);
  EXPECT_EQ(s.stats.dropped(), 2u);
  // Overflowing literals become Inf and are dropped the same way, not errors.
  const Scene big = ImportScene(Write("big.obj", "v 0 0 0\nv 1e999 0 0\nv 0 1 0\nf 1 2 3\n"));
  EXPECT_EQ(big.stats.dropped_nonfinite, 1u);
}

TEST_F(ImportTest, ObjOutOfRangeIndices) {
  const Scene s = ImportScene(kData / "out_of_range.obj");
  EXPECT_EQ(s.stats.faces_read, 5u);
  EXPECT_EQ(s.triangles.size(), 2u);
  EXPECT_EQ(s.stats.dropped_out_of_range, 4u);
  EXPECT_EQ(s.stats.dropped(), 4u);
  // A vn index that names no normal drops the triangle too.
  const Scene n = ImportScene(Write("vn.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nf 1//1 2//1 3//2\n"));
  EXPECT_EQ(n.stats.dropped_out_of_range, 1u);
}

TEST_F(ImportTest, ObjDegenerateTriangles) {
  const Scene s = ImportScene(kData / "degenerate.obj");
  EXPECT_EQ(s.stats.faces_read, 5u);
  EXPECT_EQ(s.triangles.size(), 1u);
  EXPECT_EQ(s.stats.dropped_degenerate, 4u);  // repeated, collinear, float sliver, 2-corner face
  // A thin but honest triangle (height 1e-4 of its length) is kept.
  const Scene thin = ImportScene(Write("thin.obj", "v 0 0 0\nv 1 0 0\nv 0.5 0.0001 0\nf 1 2 3\n"));
  EXPECT_EQ(thin.triangles.size(), 1u);
}

TEST_F(ImportTest, OneWarningSummarisesAllDrops) {
  const fs::path p = Write("dirty.obj",
                           "v 0 0 0\nv 1 0 0\nv 0 1 0\nv nan 0 0\n"
                           "f 1 2 3\nf 1 2 4\nf 1 2 99\nf 1 1 2\n");
  Scene s;
  const std::string warnings = CaptureWarnings([&] { s = ImportScene(p); });
  EXPECT_EQ(s.triangles.size(), 1u);
  EXPECT_EQ(CountOccurrences(warnings, "warning:"), 1) << warnings;
  EXPECT_NE(
      warnings.find(p.string() + ": dropped 3 of 4 triangles (1 with NaN/Inf vertices, 1 with out-of-range "
                                 "indices, 1 degenerate)"),
      std::string::npos)
      << warnings;
  // A clean file says nothing.
  const std::string quiet =
      CaptureWarnings([&] { ImportScene(Write("clean.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")); });
  EXPECT_EQ(quiet, "");
}

// ---------------------------------------------------------------------------------------------
// PLY

TEST_F(ImportTest, PlyAsciiPropertiesInAnyOrder) {
  const Scene s = ImportScene(kData / "quad_ascii.ply");
  EXPECT_EQ(s.stats.faces_read, 2u);
  ASSERT_EQ(s.triangles.size(), 2u);
  EXPECT_EQ(s.stats.dropped_out_of_range, 1u);  // the second face names vertex 5
  ExpectVec3Near(s.triangles[0].p[0], {0, 0, 0}, 0, "v0");
  ExpectVec3Near(s.triangles[0].p[1], {1, 0, 0}, 0, "v1");
  ExpectVec3Near(s.triangles[0].p[2], {1, 1, 0}, 0, "v2");
  ExpectVec3Near(s.triangles[1].p[2], {0, 1, 0}, 0, "v3");
  for (const SceneTriangle& t : s.triangles)
    for (const glm::vec3& n : t.n) ExpectVec3Near(n, {0, 0, 1}, 1e-7f, "normalised normal");
}

// A binary PLY with double x, float y, double z, a short extra, uint counts and uint indices:
// a quad and a triangle.
std::string BinaryPly(bool big_endian, std::uint32_t face1_count = 3) {
  std::string s =
      std::string("ply\nformat ") + (big_endian ? "binary_big_endian" : "binary_little_endian") +
      " 1.0\nelement vertex 4\nproperty double x\nproperty float y\nproperty double z\n"
      "property short extra\nelement face 2\nproperty list uint uint vertex_indices\nend_header\n";
  const auto put = [&](const void* v, std::size_t n) {
    const auto* b = static_cast<const char*>(v);
    std::string bytes(b, n);
    if (big_endian) std::reverse(bytes.begin(), bytes.end());
    s += bytes;
  };
  const double xs[4] = {0, 1, 1, 0}, zs[4] = {0, 0, 0, 0};
  const float ys[4] = {0, 0, 1, 1};
  for (int i = 0; i < 4; ++i) {
    const std::int16_t extra = std::int16_t(-i);
    put(&xs[i], 8);
    put(&ys[i], 4);
    put(&zs[i], 8);
    put(&extra, 2);
  }
  const std::uint32_t quad[5] = {4, 0, 1, 2, 3}, tri[4] = {face1_count, 0, 2, 3};
  for (std::uint32_t v : quad) put(&v, 4);
  for (std::uint32_t v : tri) put(&v, 4);
  return s;
}

TEST_F(ImportTest, PlyBinaryBothEndians) {
  const Scene le = ImportScene(Write("le.ply", BinaryPly(false)));
  const Scene be = ImportScene(Write("be.ply", BinaryPly(true)));
  ASSERT_EQ(le.triangles.size(), 3u);
  ASSERT_EQ(be.triangles.size(), 3u);
  for (int t = 0; t < 3; ++t)
    for (int k = 0; k < 3; ++k) EXPECT_EQ(le.triangles[t].p[k], be.triangles[t].p[k]);
  ExpectVec3Near(le.triangles[1].p[2], {0, 1, 0}, 0, "quad fan");
  ExpectVec3Near(le.triangles[2].p[1], {1, 1, 0}, 0, "triangle");
}

TEST_F(ImportTest, PlyTruncatedBinary) {
  const std::string full = BinaryPly(false);
  const std::size_t body = full.find("end_header\n") + 11;
  // Cut inside the last face: the header's counts still fit, the body runs out.
  ExpectError([&] { ImportScene(Write("cut.ply", full.substr(0, full.size() - 4))); }, ExitCode::kBadInput,
              "cut.ply: face 1: ");
  ExpectError([&] { ImportScene(Write("cut2.ply", full.substr(0, body + 30))); }, ExitCode::kBadInput,
              "cut2.ply");
  // Every prefix fails cleanly.
  for (std::size_t n = 0; n < full.size(); ++n) {
    const fs::path p = Write("prefix" + std::to_string(n) + ".ply", full.substr(0, n));
    EXPECT_THROW(ImportScene(p), Error) << n;
  }
}

// A binary body's sizes add up to the file's exactly: a type declared wider than its data (double
// over float) and trailing bytes were imported without a word.
TEST_F(ImportTest, PlyBinarySizesMustMatchTheFile) {
  const std::string header =
      "ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
      "property float z\nend_header\n";
  const float xyz[9] = {0, 0, 0, 1, 0, 0, 0, 1, 0};
  const std::string body(reinterpret_cast<const char*>(xyz), sizeof xyz);
  EXPECT_NO_THROW(ImportScene(Write("exact.ply", header + body)));
  std::string doubles = header;
  doubles.replace(doubles.find("float x"), 5, "double");
  doubles.replace(doubles.find("float y"), 5, "double");
  doubles.replace(doubles.find("float z"), 5, "double");
  // (the header's per-element check says it: each element needs its count times its size)
  ExpectError(
      [&] { ImportScene(Write("doubles.ply", doubles + body)); }, ExitCode::kBadInput,
      "doubles.ply:3: element 'vertex' declares 3 entries of at least 24 bytes, but only 36 bytes are "
      "left in the file");
  const std::string trailing = header + body + std::string(1000, 'x');
  ExpectError([&] { ImportScene(Write("trailing.ply", trailing)); }, ExitCode::kBadInput,
              "trailing.ply: binary PLY: the header (" + std::to_string(header.size()) +
                  " bytes) and its elements need " + std::to_string(header.size() + 36) +
                  " bytes, but the file has " + std::to_string(trailing.size()));
  // With lists the total is known once read: trailing bytes after the faces.
  ExpectError([&] { ImportScene(Write("list_trailing.ply", BinaryPly(false) + std::string(1000, '\0'))); },
              ExitCode::kBadInput, "list_trailing.ply: binary PLY: the elements end at byte");
}

TEST_F(ImportTest, PlyLyingCountsAreCaughtBeforeAllocating) {
  ExpectError([] { ImportScene(kData / "lying_count.ply"); }, ExitCode::kBadInput,
              "lying_count.ply:3: element 'vertex' declares 1000000 entries");
  // A list length far beyond the file.
  ExpectError([&] { ImportScene(Write("list.ply", BinaryPly(false, 0xFFFFFFFFu))); }, ExitCode::kBadInput,
              "list.ply: face 1: list of 4294967295 entries runs past the end of the file");
  // A huge binary vertex count.
  std::string huge = BinaryPly(false);
  huge.replace(huge.find("vertex 4"), 8, "vertex 4000000000000");
  ExpectError([&] { ImportScene(Write("huge.ply", huge)); }, ExitCode::kBadInput,
              "huge.ply:3: element 'vertex'");
}

TEST_F(ImportTest, PlyHeaderAndBodyErrors) {
  ExpectError([&] { ImportScene(Write("a.ply", "plx\n")); }, ExitCode::kBadInput, "a.ply:1: not a PLY file");
  ExpectError(
      [&] {
        ImportScene(Write("b.ply", "ply\nformat ascii 1.0\nelement vertex 1\nproperty quad x\nend_header\n"));
      },
      ExitCode::kBadInput, "b.ply:4: unknown type 'quad'");
  ExpectError([&] { ImportScene(Write("c.ply", "ply\nformat ascii 1.0\nelement vertex 0\n")); },
              ExitCode::kBadInput, "c.ply:3: the header has no end_header");
  ExpectError(
      [&] {
        ImportScene(
            Write("d.ply", "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nend_header\n0\n"));
      },
      ExitCode::kBadInput, "d.ply:3: element 'vertex' needs properties x, y and z");
  ExpectError(
      [&] {
        ImportScene(Write("e.ply",
                          "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\n"
                          "property float z\nend_header\n0 0 0\n1 zero 0\n"));
      },
      ExitCode::kBadInput, "e.ply:9: vertex 1: bad number 'zero'");
  ExpectError(
      [&] {
        ImportScene(Write("f.ply",
                          "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
                          "property float z\nelement face 1\nproperty list uchar float vertex_indices\n"
                          "end_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n"));
      },
      ExitCode::kBadInput, "f.ply:8: vertex_indices must have an integer entry type");
  ExpectError([&] { ImportScene(Write("g.ply", "ply\nformat binary_middle_endian 1.0\nend_header\n")); },
              ExitCode::kBadInput, "g.ply:2: unknown format");
}

TEST_F(ImportTest, PlyFacesBeforeVertices) {
  const Scene s =
      ImportScene(Write("order.ply",
                        "ply\nformat ascii 1.0\nelement face 1\nproperty list uchar int vertex_indices\n"
                        "element vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
                        "end_header\n3 0 1 2\n0 0 0\n1 0 0\n0 1 0\n"));
  EXPECT_EQ(s.triangles.size(), 1u);
}

// ---------------------------------------------------------------------------------------------
// glTF

std::string Base64(const std::string& in) {
  static const char* kAlphabet = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  std::size_t i = 0;
  for (; i + 2 < in.size(); i += 3) {
    const std::uint32_t v = std::uint32_t(std::uint8_t(in[i])) << 16 |
                            std::uint32_t(std::uint8_t(in[i + 1])) << 8 | std::uint8_t(in[i + 2]);
    for (int k = 3; k >= 0; --k) out += kAlphabet[(v >> (6 * k)) & 63];
  }
  if (i < in.size()) {
    std::uint32_t v = std::uint32_t(std::uint8_t(in[i])) << 16;
    if (i + 1 < in.size()) v |= std::uint32_t(std::uint8_t(in[i + 1])) << 8;
    out += kAlphabet[(v >> 18) & 63];
    out += kAlphabet[(v >> 12) & 63];
    out += i + 1 < in.size() ? kAlphabet[(v >> 6) & 63] : '=';
    out += '=';
  }
  return out;
}

// The quad's buffer: 4 positions, 4 normals (+z), 6 uint16 indices = 108 bytes.
std::string QuadBuffer() {
  const float data[24] = {0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0, 0, 0, 1, 0, 0, 1, 0, 0, 1, 0, 0, 1};
  const std::uint16_t indices[6] = {0, 1, 2, 0, 2, 3};
  std::string b(reinterpret_cast<const char*>(data), sizeof data);
  b.append(reinterpret_cast<const char*>(indices), sizeof indices);
  return b;
}

// A quad under a translated + rotated parent (scaled child), a camera and a spot light under a
// rotated rig, a point light, a directional light given by a matrix, three materials, and a
// LINES primitive that is skipped. `buffer` is the buffers[0] JSON object.
std::string QuadGltf(const std::string& buffer, const std::string& required = "\"KHR_lights_punctual\"") {
  return R"({
  "asset": {"version": "2.0"},
  "extensionsUsed": ["KHR_lights_punctual", "KHR_materials_emissive_strength", "KHR_materials_specular"],
  "extensionsRequired": [)" +
         required + R"(],
  "scene": 0,
  "scenes": [{"nodes": [0, 2, 5, 6]}],
  "nodes": [
    {"name": "parent", "translation": [1, 2, 3], "rotation": [0.70710678118, 0, 0, 0.70710678118], "children": [1]},
    {"name": "quad", "scale": [2, 2, 2], "mesh": 0},
    {"name": "rig", "rotation": [0, 0.70710678118, 0, 0.70710678118], "children": [3, 4]},
    {"name": "cam", "translation": [0, 0, 10], "camera": 0},
    {"name": "spot", "translation": [0, 1, 0], "extensions": {"KHR_lights_punctual": {"light": 1}}},
    {"name": "bulb", "translation": [0, 5, 0], "extensions": {"KHR_lights_punctual": {"light": 0}}},
    {"name": "sun", "matrix": [1, 0, 0, 0,  0, 0, -1, 0,  0, 1, 0, 0,  0, 0, 0, 1],
     "extensions": {"KHR_lights_punctual": {"light": 2}}},
    {"name": "unused", "camera": 1}
  ],
  "cameras": [
    {"type": "perspective", "perspective": {"yfov": 0.5, "znear": 0.1}},
    {"type": "perspective", "perspective": {"yfov": 1.0, "znear": 0.1}}
  ],
  "extensions": {"KHR_lights_punctual": {"lights": [
    {"type": "point", "color": [1, 0.5, 0.25], "intensity": 10},
    {"type": "spot", "intensity": 3, "spot": {"innerConeAngle": 0.2, "outerConeAngle": 0.4}},
    {"type": "directional", "intensity": 2}
  ]}},
  "materials": [
    {"name": "glow", "doubleSided": true,
     "pbrMetallicRoughness": {"baseColorFactor": [0.5, 0.25, 1, 1], "metallicFactor": 0, "roughnessFactor": 0.3},
     "emissiveFactor": [1, 0.5, 0.25],
     "extensions": {"KHR_materials_emissive_strength": {"emissiveStrength": 4}}},
    {"name": "gold", "pbrMetallicRoughness": {"baseColorFactor": [1, 0.8, 0.4, 1], "metallicFactor": 1, "roughnessFactor": 0.5}},
    {"name": "chalk", "pbrMetallicRoughness": {"baseColorFactor": [0.9, 0.9, 0.9, 1], "metallicFactor": 0},
     "extensions": {"KHR_materials_specular": {"specularFactor": 0}}}
  ],
  "meshes": [{"primitives": [
    {"attributes": {"POSITION": 0, "NORMAL": 1}, "indices": 2, "material": 0},
    {"attributes": {"POSITION": 0, "NORMAL": 1}, "indices": 2, "material": 1, "mode": 4},
    {"attributes": {"POSITION": 0}, "indices": 2, "material": 2},
    {"attributes": {"POSITION": 0}, "indices": 2, "mode": 1}
  ]}],
  "buffers": [)" +
         buffer + R"(],
  "bufferViews": [
    {"buffer": 0, "byteOffset": 0, "byteLength": 48},
    {"buffer": 0, "byteOffset": 48, "byteLength": 48},
    {"buffer": 0, "byteOffset": 96, "byteLength": 12}
  ],
  "accessors": [
    {"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3", "min": [0, 0, 0], "max": [1, 1, 0]},
    {"bufferView": 1, "componentType": 5126, "count": 4, "type": "VEC3"},
    {"bufferView": 2, "componentType": 5123, "count": 6, "type": "SCALAR"}
  ]
})";
}

std::string DataUriBuffer() {
  return R"({"byteLength": 108, "uri": "data:application/octet-stream;base64,)" + Base64(QuadBuffer()) +
         R"("})";
}

void AppendU32(std::string* s, std::uint32_t v) {
  for (int k = 0; k < 4; ++k) *s += char((v >> (8 * k)) & 0xff);
}

// GLB container: 12-byte header, a JSON chunk padded with spaces, a BIN chunk padded with zeros.
std::string Glb(std::string json, std::string bin) {
  while (json.size() % 4) json += ' ';
  while (bin.size() % 4) bin += '\0';
  std::string out = "glTF";
  AppendU32(&out, 2);
  AppendU32(&out, std::uint32_t(12 + 8 + json.size() + 8 + bin.size()));
  AppendU32(&out, std::uint32_t(json.size()));
  AppendU32(&out, 0x4E4F534Au);
  out += json;
  AppendU32(&out, std::uint32_t(bin.size()));
  AppendU32(&out, 0x004E4942u);
  out += bin;
  return out;
}

void CheckQuadScene(const Scene& s) {
  EXPECT_EQ(s.stats.faces_read, 6u);
  ASSERT_EQ(s.triangles.size(), 6u);
  EXPECT_EQ(s.stats.dropped(), 0u);
  // world = T(1,2,3) · Rx(90°) · S(2): (x, y, z) -> (2x + 1, -2z + 2, 2y + 3).
  const glm::vec3 expected[6] = {{1, 2, 3}, {3, 2, 3}, {3, 2, 5}, {1, 2, 3}, {3, 2, 5}, {1, 2, 5}};
  for (int t = 0; t < 6; ++t) {
    for (int k = 0; k < 3; ++k)
      ExpectVec3Near(s.triangles[t].p[k], expected[(t % 2) * 3 + k], 1e-5f, "position");
    ExpectVec3Near(GeometricNormal(s.triangles[t]), {0, -1, 0}, 1e-5f, "winding");
  }
  for (int t = 0; t < 4; ++t)
    for (int k = 0; k < 3; ++k)
      ExpectVec3Near(s.triangles[t].n[k], {0, -1, 0}, 1e-5f, "normal (inverse transpose)");
  EXPECT_EQ(s.triangles[4].n[0], glm::vec3(0));

  ASSERT_TRUE(s.camera.has_value());  // node 3 under the rig (Ry 90°), not the unused node
  EXPECT_EQ(s.cameras.size(), 1u);    // the unused node is in no scene
  ExpectVec3Near(s.camera->eye, {10, 0, 0}, 1e-5f, "eye");
  ExpectVec3Near(s.camera->target, {9, 0, 0}, 1e-5f, "target");
  ExpectVec3Near(s.camera->up, {0, 1, 0}, 1e-5f, "up");
  EXPECT_NEAR(s.camera->fov_deg, 0.5 * 180 / 3.14159265358979, 1e-4);
  EXPECT_EQ(s.camera->fov_axis, FovAxis::kY);

  ASSERT_EQ(s.materials.size(), 3u);
  const layout::Material& glow = s.materials[s.triangles[0].material];
  EXPECT_EQ(s.material_names[s.triangles[0].material], "glow");
  ExpectVec3Near(V(glow.diffuse), {0.5f, 0.25f, 1}, 1e-6f, "glow diffuse");
  ExpectVec3Near(V(glow.specular), {0.04f, 0.04f, 0.04f}, 1e-6f, "glow specular");
  ExpectVec3Near(V(glow.emission), {4, 2, 1}, 1e-6f, "emissive × strength");
  EXPECT_FLOAT_EQ(glow.roughness, 0.3f);
  EXPECT_EQ(glow.flags, layout::kMaterialEmissive | layout::kMaterialGlossy | layout::kMaterialDoubleSided);
  const layout::Material& gold = s.materials[s.triangles[2].material];
  ExpectVec3Near(V(gold.diffuse), {0, 0, 0}, 0, "metal diffuse");
  ExpectVec3Near(V(gold.specular), {1, 0.8f, 0.4f}, 1e-6f, "metal specular");
  EXPECT_EQ(gold.flags, layout::kMaterialGlossy);
  const layout::Material& chalk = s.materials[s.triangles[4].material];
  ExpectVec3Near(V(chalk.diffuse), {0.9f, 0.9f, 0.9f}, 1e-6f, "chalk diffuse");
  ExpectVec3Near(V(chalk.specular), {0, 0, 0}, 0, "specularFactor 0");
  EXPECT_EQ(chalk.flags, 0u);
  EXPECT_FLOAT_EQ(chalk.roughness, 1.0f);

  ASSERT_EQ(s.lights.size(), 3u);  // traversal order: spot (rig), point (bulb), directional (sun)
  const PunctualLight& spot = s.lights[0];
  EXPECT_EQ(spot.kind, PunctualKind::kSpot);
  ExpectVec3Near(spot.position, {0, 1, 0}, 1e-5f, "spot position");
  ExpectVec3Near(spot.direction, {-1, 0, 0}, 1e-5f, "spot direction");
  ExpectVec3Near(spot.intensity, {3, 3, 3}, 1e-6f, "spot intensity");
  EXPECT_FLOAT_EQ(spot.inner_cone, 0.2f);
  EXPECT_FLOAT_EQ(spot.outer_cone, 0.4f);
  const PunctualLight& point = s.lights[1];
  EXPECT_EQ(point.kind, PunctualKind::kPoint);
  ExpectVec3Near(point.position, {0, 5, 0}, 1e-6f, "point position");
  ExpectVec3Near(point.intensity, {10, 5, 2.5f}, 1e-6f, "intensity × color");
  const PunctualLight& sun = s.lights[2];
  EXPECT_EQ(sun.kind, PunctualKind::kDirectional);
  ExpectVec3Near(sun.direction, {0, -1, 0}, 1e-6f, "sun direction from the matrix");
  ExpectVec3Near(sun.intensity, {2, 2, 2}, 1e-6f, "sun intensity");
}

TEST_F(ImportTest, GltfDataUri) {
  Scene s;
  const std::string warnings =
      CaptureWarnings([&] { s = ImportScene(Write("quad.gltf", QuadGltf(DataUriBuffer()))); });
  CheckQuadScene(s);
  EXPECT_NE(warnings.find("quad.gltf: skipped 1 primitive(s) that are not triangles"), std::string::npos)
      << warnings;
}

TEST_F(ImportTest, GltfExternalBuffer) {
  Write("quad.bin", QuadBuffer());
  CheckQuadScene(ImportScene(Write("quad.gltf", QuadGltf(R"({"byteLength": 108, "uri": "quad.bin"})"))));
  fs::remove(dir_ / "quad.bin");
  ExpectError([&] { ImportScene(dir_ / "quad.gltf"); }, ExitCode::kBadInput, "quad.gltf: ");
}

TEST_F(ImportTest, GltfBinary) {
  const std::string glb = Glb(QuadGltf(R"({"byteLength": 108})"), QuadBuffer());
  CheckQuadScene(ImportScene(Write("quad.glb", glb)));
  // Every truncated prefix and a lying chunk length fail cleanly.
  for (std::size_t n = 0; n < glb.size(); n += (n < 64 ? 1 : 7)) {
    const fs::path p = Write("cut" + std::to_string(n) + ".glb", glb.substr(0, n));
    EXPECT_THROW(ImportScene(p), Error) << n;
  }
  std::string lying = glb;
  const std::size_t bin_header = 12 + 8 + (lying.size() - 12 - 8 - 8 - 108);
  lying[bin_header] = char(112);  // BIN chunk claims 112 bytes, 108 are there
  ExpectError([&] { ImportScene(Write("lying.glb", lying)); }, ExitCode::kBadInput, "lying.glb: GLB chunk 1");
  ExpectError([&] { ImportScene(Write("plain.glb", "{}")); }, ExitCode::kBadInput, "no 'glTF' magic");
  // A buffer longer than the BIN chunk is tinygltf's refusal, naming the chunk's real size (the
  // buffers that stay on disk are stubbed only when every BIN-chunk buffer fits).
  ExpectError(
      [&] {
        ImportScene(
            Write("long.glb", Glb(QuadGltf(R"({"byteLength": 108}, {"byteLength": 112})"), QuadBuffer())));
      },
      ExitCode::kBadInput, "binary size = 108");
  // No BIN chunk for a buffer without uri (an external buffer beside it changes nothing).
  Write("quad.bin", QuadBuffer());
  std::string json = QuadGltf(R"({"byteLength": 108}, {"byteLength": 108, "uri": "quad.bin"})");
  while (json.size() % 4) json += ' ';
  std::string no_bin = "glTF";
  AppendU32(&no_bin, 2);
  AppendU32(&no_bin, std::uint32_t(12 + 8 + json.size()));
  AppendU32(&no_bin, std::uint32_t(json.size()));
  AppendU32(&no_bin, 0x4E4F534Au);
  no_bin += json;
  ExpectError([&] { ImportScene(Write("nobin.glb", no_bin)); }, ExitCode::kBadInput, "empty BIN chunk");
}

// Peak RSS of importing `path` in a child process (from wait4) above what the child inherited;
// fails the test unless the child imported `triangles` triangles.
std::uint64_t ChildImportPeakAbove(const fs::path& path, std::size_t triangles) {
  std::ifstream statm("/proc/self/statm");
  std::uint64_t pages = 0, resident = 0;
  EXPECT_TRUE(statm >> pages >> resident);
  const std::uint64_t inherited = resident * std::uint64_t(sysconf(_SC_PAGESIZE));
  const pid_t child = fork();
  EXPECT_GE(child, 0);
  if (child == 0) {
    int code = 0;
    try {
      code = ImportScene(path).triangles.size() == triangles ? 0 : 2;
    } catch (...) {
      code = 3;
    }
    _exit(code);
  }
  int status = 0;
  struct rusage usage {};
  EXPECT_EQ(wait4(child, &status, 0, &usage), child);
  EXPECT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 0) << path << ": 2: not " << triangles << " triangles, 3: the import threw";
  const std::uint64_t peak = std::uint64_t(usage.ru_maxrss) * 1024;
  return peak > inherited ? peak - inherited : 0;
}

// A GLB's BIN chunk and a .gltf's external buffer stay on disk: their accessors are read from the
// file as the primitives are imported, so the import holds neither the file nor (tinygltf) a copy
// of the buffer. The quad's buffer here is followed by 64 MiB that no accessor reads; the peak
// RSS of a child that imports it must stay well under that (loading it whole took 130 MiB).
TEST_F(ImportTest, GltfBuffersStayOnDisk) {
  constexpr std::size_t kUnread = std::size_t(64) << 20;
  std::string bin = QuadBuffer();
  bin.append(kUnread, '\0');
  const std::string length = std::to_string(bin.size());
  const fs::path glb = Write("big.glb", Glb(QuadGltf(R"({"byteLength": )" + length + "}"), bin));
  Write("big.bin", bin);
  const fs::path gltf = Write("big.gltf", QuadGltf(R"({"byteLength": )" + length + R"(, "uri": "big.bin"})"));
  bin = std::string();
  EXPECT_LT(ChildImportPeakAbove(glb, 6), kUnread / 2);
  EXPECT_LT(ChildImportPeakAbove(gltf, 6), kUnread / 2);
}

TEST_F(ImportTest, GltfUnsupportedRequiredExtension) {
  ExpectError(
      [&] { ImportScene(Write("draco.gltf", QuadGltf(DataUriBuffer(), R"("KHR_draco_mesh_compression")"))); },
      ExitCode::kUnsupported, "extensionsRequired: KHR_draco_mesh_compression is not supported");
}

TEST_F(ImportTest, GltfMalformed) {
  ExpectError([&] { ImportScene(Write("a.gltf", "{ not json")); }, ExitCode::kBadInput, "a.gltf: ");
  // An accessor that claims more elements than its buffer view holds.
  std::string big = QuadGltf(DataUriBuffer());
  big.replace(big.find("\"count\": 4, \"type\": \"VEC3\", \"min\""), 10, "\"count\": 5");
  ExpectError([&] { ImportScene(Write("b.gltf", big)); }, ExitCode::kBadInput,
              "b.gltf: accessor 0: 5 elements run past");
  // An index that names no vertex is dropped, not trusted.
  std::string buffer = QuadBuffer();
  buffer[96] = char(9);
  const Scene s = ImportScene(
      Write("c.gltf", QuadGltf(R"({"byteLength": 108, "uri": "data:application/octet-stream;base64,)" +
                               Base64(buffer) + R"("})")));
  EXPECT_EQ(s.stats.dropped_out_of_range, 3u);  // triangle (0, 1, 2) of the three triangle primitives
  // An accessor without a bufferView (zeros with an unbounded count).
  std::string nobv = QuadGltf(DataUriBuffer());
  nobv.replace(nobv.find("{\"bufferView\": 0, "), 17, "{");
  ExpectError([&] { ImportScene(Write("e.gltf", nobv)); }, ExitCode::kUnsupported,
              "e.gltf: accessor 0: no bufferView");
  // A node cycle.
  std::string cycle = QuadGltf(DataUriBuffer());
  cycle.replace(cycle.find("\"mesh\": 0}"), 10, "\"mesh\": 0, \"children\": [0]}");
  ExpectError([&] { ImportScene(Write("d.gltf", cycle)); }, ExitCode::kBadInput,
              "d.gltf: node 0: is reached twice");
}

TEST_F(ImportTest, GltfHostileStructure) {
  // A chain of 50000 nodes (each the child of the one before) is walked without recursion.
  std::string chain = R"({"asset": {"version": "2.0"}, "scenes": [{"nodes": [0]}], "nodes": [)";
  constexpr int kChain = 50000;
  for (int i = 0; i < kChain; ++i) {
    if (i) chain += ",";
    chain += i + 1 < kChain ? R"({"translation": [1, 0, 0], "children": [)" + std::to_string(i + 1) + "]}"
                            : R"({"translation": [1, 0, 0], "camera": 0})";
  }
  chain += R"(], "cameras": [{"type": "perspective", "perspective": {"yfov": 1, "znear": 0.1}}]})";
  Scene s;
  CaptureWarnings([&] { s = ImportScene(Write("chain.gltf", chain)); });
  ASSERT_TRUE(s.camera.has_value());
  EXPECT_FLOAT_EQ(s.camera->eye.x, float(kChain));
  // JSON nested deeper than tinygltf can convert safely is refused up front.
  std::string deep = R"({"asset": {"version": "2.0"}, "extras": )" + std::string(100000, '[') +
                     std::string(100000, ']') + "}";
  ExpectError([&] { ImportScene(Write("deep.gltf", deep)); }, ExitCode::kBadInput,
              "deep.gltf: JSON: nested deeper than");
}

// Textures other than the base colour are not read: one warning for all, the factors are used.
TEST_F(ImportTest, GltfOtherTexturesWarnOnce) {
  std::string g = QuadGltf(DataUriBuffer());
  const std::string tex = R"("normalTexture": {"index": 0}, "pbrMetallicRoughness": {"baseColorFactor")";
  for (std::size_t at = g.find("\"pbrMetallicRoughness\": {\"baseColorFactor\""); at != std::string::npos;
       at = g.find("\"pbrMetallicRoughness\": {\"baseColorFactor\"", at + tex.size()))
    g.replace(at, 42, tex);
  g.insert(g.rfind('}'),
           R"(, "textures": [{"source": 0}], "images": [{"uri": "data:image/png;base64,AAAA"}])");
  Scene s;
  const std::string warnings = CaptureWarnings([&] { s = ImportScene(Write("tex.gltf", g)); });
  EXPECT_EQ(CountOccurrences(warnings, "only base colour textures are supported"), 1) << warnings;
  EXPECT_NE(warnings.find("3 material(s) reference other textures"), std::string::npos) << warnings;
  EXPECT_FLOAT_EQ(s.materials.at(s.triangles[0].material).diffuse[1], 0.25f);  // factors still used
  EXPECT_TRUE(s.textures.empty());  // the normal map's image is never decoded
}

// An emissive texture is not simulated: a warning of its own names the material and says it
// emits its factor uniformly (never a silent change of what the lights emit).
TEST_F(ImportTest, EmissiveTexturesWarnByMaterial) {
  std::string g = QuadGltf(DataUriBuffer());
  const std::string factor = R"("emissiveFactor": [1, 0.5, 0.25],)";
  const std::size_t at = g.find(factor);
  ASSERT_NE(at, std::string::npos);
  g.insert(at + factor.size(), R"( "emissiveTexture": {"index": 0},)");
  g.insert(g.rfind('}'),
           R"(, "textures": [{"source": 0}], "images": [{"uri": "data:image/png;base64,AAAA"}])");
  Scene s;
  const std::string warnings = CaptureWarnings([&] { s = ImportScene(Write("glow.gltf", g)); });
  EXPECT_NE(warnings.find("emissiveTexture is not supported: material 'glow' emits the emissiveFactor "
                          "uniformly"),
            std::string::npos)
      << warnings;
  EXPECT_EQ(warnings.find("only base colour textures"), std::string::npos) << warnings;
  EXPECT_FLOAT_EQ(s.materials.at(s.triangles[0].material).emission[0], 4.0f);  // the factor, uniform
  EXPECT_TRUE(s.textures.empty());

  Write("lamp.mtl", "newmtl lamp\nKe 5 5 5\nmap_Ke glow.png\n");
  const std::string obj_warnings = CaptureWarnings([&] {
    s = ImportScene(Write("lamp.obj", "mtllib lamp.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl lamp\nf 1 2 3\n"));
  });
  EXPECT_NE(obj_warnings.find("lamp.mtl:3: map_Ke (an emissive texture) is not supported: material 'lamp' "
                              "emits its Ke uniformly"),
            std::string::npos)
      << obj_warnings;
  EXPECT_FLOAT_EQ(s.materials.at(s.triangles[0].material).emission[0], 5.0f);
}

// ---------------------------------------------------------------------------------------------
// Streamed import: ImportSceneStreamed writes the triangles to a file and must give
// exactly ImportScene's scene, bit for bit, through the accessors downstream code uses.

// Imports `p` both ways and compares everything; returns the streamed scene's triangle count.
std::uint64_t ExpectStreamedMatches(const fs::path& p) {
  const Scene memory = ImportScene(p);
  const fs::path file = p.parent_path() / (p.filename().string() + ".triangles");
  std::uint64_t count = 0;
  {
    const Scene streamed = ImportSceneStreamed(p, file);
    EXPECT_TRUE(streamed.streamed()) << p;
    EXPECT_TRUE(streamed.triangles.empty()) << p << ": the triangles must not be held in memory";
    EXPECT_TRUE(fs::is_regular_file(file)) << p;
    EXPECT_EQ(fs::file_size(file), memory.triangles.size() * sizeof(SceneTriangle)) << p;
    count = streamed.triangle_count();
    EXPECT_EQ(count, memory.triangles.size()) << p;
    EXPECT_EQ(streamed.stats.triangles, memory.stats.triangles) << p;
    EXPECT_EQ(streamed.stats.faces_read, memory.stats.faces_read) << p;
    EXPECT_EQ(streamed.stats.dropped_nonfinite, memory.stats.dropped_nonfinite) << p;
    EXPECT_EQ(streamed.stats.dropped_out_of_range, memory.stats.dropped_out_of_range) << p;
    EXPECT_EQ(streamed.stats.dropped_degenerate, memory.stats.dropped_degenerate) << p;
    EXPECT_EQ(streamed.material_names, memory.material_names) << p;
    EXPECT_EQ(streamed.materials.size(), memory.materials.size()) << p;
    EXPECT_EQ(0, std::memcmp(
                     streamed.materials.data(), memory.materials.data(),
                     std::min(streamed.materials.size(), memory.materials.size()) * sizeof(layout::Material)))
        << p;
    EXPECT_EQ(streamed.lights.size(), memory.lights.size()) << p;
    EXPECT_EQ(streamed.camera.has_value(), memory.camera.has_value()) << p;
    // Sequential and random access give the in-memory triangles' bytes.
    std::uint64_t seen = 0;
    streamed.ForEachTriangle([&](std::uint64_t i, const SceneTriangle& t) {
      ASSERT_EQ(i, seen++);
      ASSERT_LT(i, memory.triangles.size());
      EXPECT_EQ(0, std::memcmp(&t, &memory.triangles[i], sizeof t)) << p << " triangle " << i;
    });
    EXPECT_EQ(seen, count) << p;
    for (std::uint64_t i = 0; i < count; i += 1 + count / 97) {
      const SceneTriangle t = streamed.triangle(i);
      EXPECT_EQ(0, std::memcmp(&t, &memory.triangles[i], sizeof t)) << p << " triangle " << i;
    }
    EXPECT_TRUE(streamed.TriangleBounds() == memory.TriangleBounds()) << p;
    EXPECT_EQ(streamed.MaterialTriangleCounts(), memory.MaterialTriangleCounts()) << p;
    const std::vector<IndexedTriangle> se = streamed.EmissiveTriangles(), me = memory.EmissiveTriangles();
    EXPECT_EQ(se.size(), me.size()) << p;
    for (std::size_t i = 0; i < std::min(se.size(), me.size()); ++i) {
      EXPECT_EQ(se[i].index, me[i].index) << p;
      EXPECT_EQ(0, std::memcmp(&se[i].triangle, &me[i].triangle, sizeof(SceneTriangle))) << p;
    }
  }
  EXPECT_FALSE(fs::exists(file)) << "the triangle file outlives its scene";
  return count;
}

// ReadTriangles gives what triangle() gives, for runs and for indices further apart than the
// reads it coalesces (64 triangles), from the file and from memory.
TEST_F(ImportTest, ReadTrianglesMatchesTriangleByTriangle) {
  std::string obj;
  for (int i = 0; i < 300; ++i)
    obj +=
        "v " + std::to_string(i) + " 0 0\nv " + std::to_string(i) + " 1 0\nv " + std::to_string(i) + " 0 1\n";
  for (int i = 0; i < 300; ++i)
    obj += "f " + std::to_string(3 * i + 1) + " " + std::to_string(3 * i + 2) + " " +
           std::to_string(3 * i + 3) + "\n";
  const fs::path p = Write("row.obj", obj);
  const Scene memory = ImportScene(p);
  const Scene streamed = ImportSceneStreamed(p, dir_ / "row.triangles");
  ASSERT_EQ(streamed.triangle_count(), 300u);
  const std::vector<std::uint64_t> indices = {0, 1, 5, 69, 70, 200, 201, 265, 299};
  for (const Scene* s : {&memory, &streamed}) {
    std::vector<SceneTriangle> out(indices.size());
    s->ReadTriangles(indices, out);
    for (std::size_t k = 0; k < indices.size(); ++k) {
      const SceneTriangle want = memory.triangles[indices[k]];
      EXPECT_EQ(0, std::memcmp(&out[k], &want, sizeof want)) << indices[k];
    }
  }
}

TEST_F(ImportTest, StreamedImportMatchesInMemoryImport) {
  CaptureWarnings([&] {
    for (const char* name : {"materials.obj", "missing_mtl.obj", "nan_vertex.obj", "out_of_range.obj",
                             "degenerate.obj", "quad_ascii.ply"}) {
      fs::copy_file(kData / name, dir_ / name);
      if (std::string(name) == "materials.obj")
        fs::copy_file(kData / "materials.mtl", dir_ / "materials.mtl");
      EXPECT_GT(ExpectStreamedMatches(dir_ / name), 0u) << name;
    }
    // Every index form, relative indices, normals, continued lines.
    EXPECT_EQ(
        ExpectStreamedMatches(Write("forms.obj",
                                    "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvn 0 0 2\nvn 0 0 -1\n"
                                    "f 1 2 3\nf 1//1 2//1 3//1\nf 1/1/2 2/2/2 3/3/2 4/1/2\nf -4 -3 -2 -1\n"
                                    "f 1//1 2 3\nf 1 2 \\\n 3\n")),
        8u);
    // Faces that name vertices defined after them (pass 1 of the OBJ import reads all vertices
    // first), materials numbered by first usemtl although faces use them in another order, an
    // undefined material, faces before any usemtl (the default material), an emitter.
    Write("order.mtl", "newmtl lamp\nKe 4 4 4\nnewmtl wall\nKd 0.5 0.5 0.5\n");
    EXPECT_EQ(
        ExpectStreamedMatches(Write("order.obj",
                                    "mtllib order.mtl\nf 1 2 3\nusemtl wall\nusemtl lamp\nusemtl ghost\n"
                                    "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 4\nusemtl wall\nf 1 3 4\n"
                                    "usemtl ghost\nf 2 3 4\nusemtl lamp\nf 4 3 2 1\nf 1 2 9\n")),
        6u);
    // PLY faces before the vertex element wait for the vertices.
    EXPECT_EQ(
        ExpectStreamedMatches(Write("late.ply",
                                    "ply\nformat ascii 1.0\nelement face 2\nproperty list uchar int "
                                    "vertex_indices\nelement vertex 4\nproperty float x\nproperty float y\n"
                                    "property float z\nend_header\n3 0 1 2\n4 0 1 2 3\n"
                                    "0 0 0\n1 0 0\n1 1 0\n0 1 0\n")),
        3u);
    // glTF: transforms, instancing and lights of the quad scene.
    EXPECT_GT(ExpectStreamedMatches(Write("quad.glb", Glb(QuadGltf(R"({"byteLength": 108})"), QuadBuffer()))),
              0u);
  });
  // The material order really differs from the order faces use them in.
  const Scene order = ImportScene(dir_ / "order.obj");
  ASSERT_EQ(order.material_names, (std::vector<std::string>{"wall", "lamp", "default"}));
  EXPECT_EQ(order.EmissiveTriangles().size(), 2u);
}

TEST_F(ImportTest, StreamedImportOfSharedScenesMatchesInMemory) {
  SKIP_WITHOUT_SHARED();
  EXPECT_EQ(ExpectStreamedMatches(SharedScenes() / "bunny-raw" / "bunny.ply"), 69451u);
  EXPECT_EQ(ExpectStreamedMatches(SharedScenes() / "cornell-box" / "scene.obj"), 36u);
}

TEST_F(ImportTest, StreamedImportErrorsAreTheInMemoryOnes) {
  const auto code_of = [](const std::function<void()>& f) {
    try {
      f();
    } catch (const Error& e) {
      return int(e.code());
    }
    return 0;
  };
  for (const char* name : {"bad_line.obj", "lying_count.ply"}) {
    const int memory = code_of([&] { ImportScene(kData / name); });
    EXPECT_NE(memory, 0) << name;
    EXPECT_EQ(code_of([&] { ImportSceneStreamed(kData / name, dir_ / "t.bin"); }), memory) << name;
    EXPECT_FALSE(fs::exists(dir_ / "t.bin")) << name << ": the triangle file outlives a failed import";
  }
  ExpectError([&] { ImportSceneStreamed(Write("f.obj", "v 0 0 0\n\nf 1 x 3\n"), dir_ / "t.bin"); },
              ExitCode::kBadInput, "f.obj:3: bad face vertex 'x'");
  ExpectError(
      [&] {
        ImportSceneStreamed(Write("a.obj", "v 0 0 0\nv 0 1 0\nv 1 0 0\nf 1 2 3\n"), dir_ / "no" / "t.bin");
      },
      ExitCode::kWriteFailure, "cannot create the triangle file");
}

TEST_F(ImportTest, SceneTriangleFileRoundTripsAcrossItsBuffer) {
  // More triangles than one 1 MiB write/read buffer holds (13,797).
  constexpr std::uint64_t kCount = 30000;
  const fs::path path = dir_ / "tri.bin";
  std::vector<SceneTriangle> expected;
  {
    SceneTriangleFile file(path);
    for (std::uint64_t i = 0; i < kCount; ++i) {
      SceneTriangle t;
      const float f = float(i);
      t.p[0] = {f, -f, 0.5f * f};
      t.p[1] = {f + 1, 2, 3};
      t.p[2] = {-1, f, 7};
      t.n[1] = {0, 0, 1};
      t.material = std::uint32_t(i % 3);
      file.Append(t, i % 1000 == 7);
      expected.push_back(t);
    }
    file.FinishWriting();
    EXPECT_EQ(file.size(), kCount);
    EXPECT_EQ(fs::file_size(path), kCount * sizeof(SceneTriangle));
    EXPECT_EQ(file.material_triangles(), (std::vector<std::uint64_t>{10000, 10000, 10000}));
    ASSERT_EQ(file.emissive().size(), 30u);
    EXPECT_EQ(file.emissive()[29].index, 29007u);
    EXPECT_EQ(0, std::memcmp(&file.emissive()[29].triangle, &expected[29007], sizeof(SceneTriangle)));
    EXPECT_EQ(file.bounds().lo[0], -1.0f);
    EXPECT_EQ(file.bounds().hi[0], float(kCount));
    EXPECT_EQ(file.bounds().lo[1], -float(kCount - 1));
    for (std::uint64_t i : {0ull, 1ull, 13796ull, 13797ull, 13798ull, 29999ull}) {
      const SceneTriangle t = file.Read(i);
      EXPECT_EQ(0, std::memcmp(&t, &expected[i], sizeof t)) << i;
    }
    std::uint64_t n = 0;
    file.Scan([&](std::uint64_t i, const SceneTriangle& t) {
      ASSERT_EQ(i, n++);
      ASSERT_EQ(0, std::memcmp(&t, &expected[i], sizeof t)) << i;
    });
    EXPECT_EQ(n, kCount);
    // A file cut under the reader is bad input naming the file and the offset, not garbage.
    fs::resize_file(path, 100 * sizeof(SceneTriangle) + 10);
    ExpectError([&] { file.Read(100); }, ExitCode::kBadInput,
                "tri.bin: cannot read triangle 100 back at byte offset 10000");
    ExpectError([&] { file.Scan([](std::uint64_t, const SceneTriangle&) {}); }, ExitCode::kBadInput,
                "tri.bin: cannot read triangles 0..");
  }
  EXPECT_FALSE(fs::exists(path));
}

}  // namespace
}  // namespace ooc::prep
