// Numerically hard cases, end to end (prep + shade on lavapipe). Each test asserts finite output
// and a bound against an exact or double-precision computation made here from the archive's own
// surface samples and VPLs.
//
// Scenes are written as text into a temporary directory: OBJ + MTL for area-lit scenes, a small
// glTF (+ .bin) where exact VPLs are needed (a KHR_lights_punctual point light is exactly one
// isotropic VPL of power 4π·I at its position, vpl_generation.h). Resolutions are tiny (9² to
// 33²) so the whole file runs in well under a minute on 2 cores.
//
// The geometry-term bound (shade/src/render/render.cpp kMinDistanceFraction, lights.glsl
// LeafUnitContribution): d² is clamped from below to d_min² with d_min = 0.01 × the diagonal of
// the view's sample positions (stats "clamping"."min_distance"). A VPL of power E adds at most
//   f_max · E · emit_max · cos_x / d_min²  ≤  (kd/π) · E · emit_max / d_min²
// to a sample, emit_max = 1/π for a cosine emitter and 1/(4π) for an isotropic one. So the pixel
// bound of a set of point lights is Σ (kd/π) · I_i / d_min² (spp = 1).
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <glm/geometric.hpp>
#include <glm/vec3.hpp>
#include <limits>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "ooc/format/archive.h"
#include "ooc/format/chunks.h"
#include "ooc/format/error.h"
#include "ooc/format/manifest.h"
#include "ooc/format/view_chunk.h"
#include "ooc/prep/build/build.h"
#include "ooc/prep/lights/vpl.h"
#include "ooc/shade/output/image_metrics.h"
#include "ooc/shade/output/image_output.h"
#include "ooc/shade/render/min_distance.h"
#include "ooc/shade/render/render.h"

namespace ooc {
namespace {

namespace fs = std::filesystem;
using glm::dvec3;
using glm::vec3;

constexpr double kPiD = 3.14159265358979323846;

// ---------------------------------------------------------------------------------------------
// Scene writers.

struct Mesh {
  std::vector<vec3> positions;
  std::vector<std::uint32_t> indices;  // triangles, counter-clockwise = front
  int material = 0;
};

struct GltfMaterial {
  vec3 base{0.5f};
  vec3 emissive{0.0f};
};

struct PointLight {
  vec3 position{0.0f};
  float intensity = 1;  // W/sr, white (a directional light: lux)
  // glTF's light type: "point", or "spot" / "directional" shining straight down (-y).
  std::string type = "point";
  float inner_cone = 0.2f, outer_cone = 0.5f;  // spot: radians
};

// A quad p0 p1 p2 p3 (counter-clockwise seen from the front) as two triangles.
void AddQuad(Mesh& m, vec3 p0, vec3 p1, vec3 p2, vec3 p3) {
  const auto b = std::uint32_t(m.positions.size());
  m.positions.insert(m.positions.end(), {p0, p1, p2, p3});
  m.indices.insert(m.indices.end(), {b, b + 1, b + 2, b, b + 2, b + 3});
}

// A horizontal quad at height y over [-h, h]², facing +y (up) or -y.
Mesh Floor(float y, float h, bool up, int material) {
  Mesh m;
  m.material = material;
  if (up)
    AddQuad(m, {-h, y, -h}, {-h, y, h}, {h, y, h}, {h, y, -h});
  else
    AddQuad(m, {-h, y, -h}, {h, y, -h}, {h, y, h}, {-h, y, h});
  return m;
}

// A closed cube [c - r, c + r]³ with each face an n × n grid of quads (2 triangles each, the
// diagonal from the grid's (i, j) to (i + 1, j + 1) corner), outward-facing, every edge shared.
// Vertices are shared between faces (one index per distinct position), so the mesh is
// watertight by construction. `skip_bottom` leaves out the -y face (the leak control).
Mesh TessellatedCube(vec3 c, float r, int n, bool skip_bottom, int material) {
  Mesh m;
  m.material = material;
  std::vector<std::pair<glm::ivec3, std::uint32_t>> seen;
  auto vertex = [&](glm::ivec3 g) {
    for (const auto& [k, v] : seen)
      if (k == g) return v;
    const vec3 p = c + r * (vec3(g) * (2.0f / float(n)) - 1.0f);
    m.positions.push_back(p);
    seen.push_back({g, std::uint32_t(m.positions.size() - 1)});
    return seen.back().second;
  };
  // Each face: axis a fixed at 0 or n, the two others (u, v) spanning it; orientation chosen so
  // (u × v) points outward.
  for (int axis = 0; axis < 3; ++axis)
    for (int side = 0; side < 2; ++side) {
      if (skip_bottom && axis == 1 && side == 0) continue;
      int u = (axis + 1) % 3, v = (axis + 2) % 3;
      if (side == 0) std::swap(u, v);
      for (int i = 0; i < n; ++i)
        for (int j = 0; j < n; ++j) {
          auto at = [&](int di, int dj) {
            glm::ivec3 g(0);
            g[axis] = side * n;
            g[u] = i + di;
            g[v] = j + dj;
            return vertex(g);
          };
          const std::uint32_t a = at(0, 0), b = at(1, 0), cc = at(1, 1), d = at(0, 1);
          m.indices.insert(m.indices.end(), {a, b, cc, a, cc, d});
        }
    }
  return m;
}

void WriteGltf(const fs::path& path, const std::vector<Mesh>& meshes,
               const std::vector<GltfMaterial>& materials, const std::vector<PointLight>& lights) {
  nlohmann::json j;
  j["asset"] = {{"version", "2.0"}};
  j["extensionsUsed"] = {"KHR_lights_punctual", "KHR_materials_specular"};
  std::vector<char> bin;
  auto append = [&](const void* data, std::size_t bytes) {
    const std::size_t at = bin.size();
    bin.resize(at + bytes);
    std::memcpy(bin.data() + at, data, bytes);
    while (bin.size() % 4) bin.push_back(0);
    return at;
  };
  nlohmann::json views = nlohmann::json::array(), accessors = nlohmann::json::array(),
                 gmeshes = nlohmann::json::array(), nodes = nlohmann::json::array(),
                 roots = nlohmann::json::array();
  for (const Mesh& m : meshes) {
    vec3 lo(std::numeric_limits<float>::max()), hi(-std::numeric_limits<float>::max());
    for (const vec3& p : m.positions) {
      lo = glm::min(lo, p);
      hi = glm::max(hi, p);
    }
    const std::size_t pos_at = append(m.positions.data(), m.positions.size() * sizeof(vec3));
    views.push_back(
        {{"buffer", 0}, {"byteOffset", pos_at}, {"byteLength", m.positions.size() * sizeof(vec3)}});
    accessors.push_back({{"bufferView", views.size() - 1},
                         {"componentType", 5126},
                         {"count", m.positions.size()},
                         {"type", "VEC3"},
                         {"min", {lo.x, lo.y, lo.z}},
                         {"max", {hi.x, hi.y, hi.z}}});
    const std::size_t idx_at = append(m.indices.data(), m.indices.size() * 4);
    views.push_back({{"buffer", 0}, {"byteOffset", idx_at}, {"byteLength", m.indices.size() * 4}});
    accessors.push_back({{"bufferView", views.size() - 1},
                         {"componentType", 5125},
                         {"count", m.indices.size()},
                         {"type", "SCALAR"}});
    gmeshes.push_back({{"primitives",
                        {{{"attributes", {{"POSITION", accessors.size() - 2}}},
                          {"indices", accessors.size() - 1},
                          {"material", m.material}}}}});
    nodes.push_back({{"mesh", gmeshes.size() - 1}});
    roots.push_back(nodes.size() - 1);
  }
  nlohmann::json gl = nlohmann::json::array();
  for (const PointLight& l : lights) {
    nlohmann::json light = {{"type", l.type}, {"color", {1, 1, 1}}, {"intensity", l.intensity}};
    if (l.type == "spot")
      light["spot"] = {{"innerConeAngle", l.inner_cone}, {"outerConeAngle", l.outer_cone}};
    gl.push_back(light);
    nlohmann::json node = {{"translation", {l.position.x, l.position.y, l.position.z}},
                           {"extensions", {{"KHR_lights_punctual", {{"light", gl.size() - 1}}}}}};
    // glTF lights shine along the node's -z: -90 degrees about x turns it to -y.
    if (l.type != "point") node["rotation"] = {-std::sqrt(0.5), 0, 0, std::sqrt(0.5)};
    nodes.push_back(node);
    roots.push_back(nodes.size() - 1);
  }
  nlohmann::json mats = nlohmann::json::array();
  for (const GltfMaterial& m : materials)
    mats.push_back({{"pbrMetallicRoughness",
                     {{"baseColorFactor", {m.base.x, m.base.y, m.base.z, 1}}, {"metallicFactor", 0}}},
                    {"emissiveFactor", {m.emissive.x, m.emissive.y, m.emissive.z}},
                    // specularFactor 0 (KHR_materials_specular): a purely diffuse dielectric.
                    {"extensions", {{"KHR_materials_specular", {{"specularFactor", 0}}}}}});
  j["materials"] = mats;
  if (!gl.empty()) j["extensions"] = {{"KHR_lights_punctual", {{"lights", gl}}}};
  const fs::path bin_path = fs::path(path).replace_extension(".bin");
  std::ofstream(bin_path, std::ios::binary).write(bin.data(), std::streamsize(bin.size()));
  j["buffers"] = {{{"uri", bin_path.filename().string()}, {"byteLength", bin.size()}}};
  j["bufferViews"] = views;
  j["accessors"] = accessors;
  j["meshes"] = gmeshes;
  j["nodes"] = nodes;
  j["scenes"] = {{{"nodes", roots}}};
  j["scene"] = 0;
  std::ofstream(path) << j.dump();
}

// The Cornell box of examples/ with every vertex mapped by `f` (an affine map), written to
// dir/name.obj with the example's MTL; `extra` is appended verbatim (faces refer to the OBJ's
// 1-based vertex numbers; the example's last vertex is number `kCornellVertices`).
void WriteCornell(const fs::path& dir, const std::string& name, const std::function<dvec3(dvec3)>& f,
                  const std::string& extra = "") {
  const fs::path src = fs::path(OOC_SOURCE_DIR) / "examples/cornell-box";
  std::ifstream in(src / "scene.obj");
  std::ofstream out(dir / (name + ".obj"));
  out.precision(17);
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind("mtllib", 0) == 0) {
      out << "mtllib scene.mtl\n";
    } else if (line.rfind("v ", 0) == 0) {
      std::istringstream s(line.substr(2));
      dvec3 p;
      s >> p.x >> p.y >> p.z;
      const dvec3 q = f(p);
      out << "v " << q.x << " " << q.y << " " << q.z << "\n";
    } else {
      out << line << "\n";
    }
  }
  out << extra;
  if (!fs::exists(dir / "scene.mtl")) fs::copy_file(src / "scene.mtl", dir / "scene.mtl");
}

// ---------------------------------------------------------------------------------------------
// Reading an archive back, and the double-precision references.

struct ArchiveContent {
  nlohmann::json manifest;
  std::vector<layout::SurfaceSample> samples;
  std::vector<layout::Material> materials;
  std::uint32_t width = 0, height = 0;
  std::vector<prep::Vpl> vpls;  // every VPL of the light chunks
};

ArchiveContent ReadBack(const fs::path& archive_path, bool vpls) {
  const ArchiveReader archive = ArchiveReader::Open(archive_path);
  ArchiveContent c;
  c.manifest = ReadManifest(archive);
  const auto v = archive.Find(ChunkKind::kView, 0);
  OOC_CHECK(v.has_value());
  ViewChunk view = DecodeViewChunk(archive.ReadChunk(*v), archive.Where(*v));
  c.samples = view.samples;
  c.width = view.width;
  c.height = view.height;
  const auto m = archive.Find(ChunkKind::kMaterials, 0);
  c.materials = DecodeMaterials(archive.ReadChunk(*m), archive.Where(*m));
  if (vpls)
    for (std::size_t e : archive.FindAll(ChunkKind::kLights)) {
      const LightTree t = DecodeLightTree(archive.ReadChunk(e), archive.Where(e));
      for (std::size_t i = 0; i < t.leaf_count(); ++i) {
        prep::Vpl vpl{};
        for (int k = 0; k < 3; ++k) {
          vpl.position[k] = t.leaf_position[3 * i + k];
          vpl.normal[k] = t.leaf_normal[3 * i + k];
          vpl.energy[k] = t.leaf_energy[3 * i + k];
        }
        c.vpls.push_back(vpl);
      }
    }
  return c;
}

// What `vpls` add to each pixel with visibility 1, in double: vpl.h's formulas (all four
// kinds; the spot's falloff and solid angle in vpl.h's float helpers) for a Lambertian receiver, d² clamped
// from below to min_d² as the renderer does. Channel 0 only (the test scenes are grey). `removed` gets the
// luminance the clamp took away (the renderer's stats "clamping"."removed_luminance").
std::vector<double> ReferencePixels(const ArchiveContent& c, const std::vector<prep::Vpl>& vpls, double min_d,
                                    double* removed = nullptr) {
  std::vector<double> px(std::size_t(c.width) * c.height, 0.0);
  double rem = 0;
  for (const auto& s : c.samples) {
    const dvec3 p(s.position[0], s.position[1], s.position[2]), n(s.normal[0], s.normal[1], s.normal[2]);
    const double kd = c.materials[s.material & layout::kSampleMaterialMask].diffuse[0];
    double sum = 0;
    for (const auto& v : vpls) {
      const dvec3 y(v.position[0], v.position[1], v.position[2]), ny(v.normal[0], v.normal[1], v.normal[2]);
      if (ny.x <= -2) {  // directional: normal = {-3, dir code, disc area}; no 1/d², no clamp
        float dir[3];
        prep::UnpackUnitVector(v.normal[1], dir);
        const dvec3 to(-dir[0], -dir[1], -dir[2]);
        const double cos_x = glm::dot(n, to);
        if (cos_x > 0 && glm::dot(y - p, to) > 0) sum += kd / kPiD * v.energy[0] / ny.z * cos_x;
        continue;
      }
      const dvec3 d = y - p;
      const double d2 = glm::dot(d, d);
      if (!(d2 > 0)) continue;
      const dvec3 wi = d / std::sqrt(d2);
      const double cos_x = glm::dot(n, wi);
      if (cos_x <= 0) continue;
      double emit = glm::dot(ny, ny) < 0.25 ? 1.0 / (4 * kPiD) : std::max(0.0, -glm::dot(ny, wi)) / kPiD;
      if (ny.x >= 2) {  // spot: normal = {3 + cos_outer, cos_inner, axis code}
        float axis[3];
        prep::UnpackUnitVector(v.normal[2], axis);
        const float cos_outer = v.normal[0] - 3.0f;
        emit = prep::SpotFalloff(float(-glm::dot(dvec3(axis[0], axis[1], axis[2]), wi)), cos_outer,
                                 v.normal[1]) /
               prep::SpotSolidAngle(cos_outer, v.normal[1]);
      }
      const double base = kd / kPiD * v.energy[0] * emit * cos_x;
      sum += base / std::max(d2, min_d * min_d);
      if (d2 < min_d * min_d) rem += base * (1 / d2 - 1 / (min_d * min_d)) * s.weight;
    }
    px[s.pixel] += sum * s.weight;
  }
  if (removed) *removed = rem;
  return px;
}

prep::Vpl PointVpl(const PointLight& l) {
  const float e = float(4 * kPiD * l.intensity);
  return prep::Vpl{{l.position.x, l.position.y, l.position.z}, {0, 0, 0}, {e, e, e}};
}

void ExpectAllFiniteAndNonNegative(const std::vector<float>& rgb, const std::string& what) {
  std::size_t bad = 0, negative = 0;
  for (float x : rgb) {
    bad += !std::isfinite(x);
    negative += x < 0;
  }
  EXPECT_EQ(bad, 0u) << what << ": non-finite values";
  EXPECT_EQ(negative, 0u) << what << ": negative radiance";
}

// ---------------------------------------------------------------------------------------------

class HardCasesTest : public ::testing::Test {
 public:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::temp_directory_path() /
           (std::string("ooc_hard_cases_") + info->name() + "_" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override {
    if (!HasFailure()) fs::remove_all(dir_);
  }

  static prep::BuildOptions Options(vec3 eye, vec3 target, vec3 up, float fov, std::uint32_t res) {
    prep::BuildOptions o;
    o.camera.eye = eye;
    o.camera.target = target;
    o.camera.up = up;
    o.camera.fov_deg = fov;
    o.width = o.height = res;
    o.vpls = 1000;
    o.bounces = 0;
    return o;
  }
  fs::path Prep(prep::BuildOptions o, const fs::path& input, const std::string& name) {
    o.input = input;
    o.output = dir_ / (name + ".ooc");
    prep::Build(o);
    return o.output;
  }
  struct Rendered {
    nlohmann::json stats;
    std::vector<float> rgb;
    int width = 0, height = 0;
  };
  Rendered Render(const fs::path& archive, const std::string& name, bool exact, float error = 0.01f,
                  const std::string& effects = "", float min_distance = 0) {
    shade::RenderOptions o;
    o.archive = archive;
    o.output = dir_ / (name + ".exr");
    o.exact = exact;
    o.error = error;
    o.effects = effects;
    o.min_distance = min_distance;
    Rendered r;
    r.stats = shade::Render(o);
    auto img = shade::ReadExr(o.output.string());
    r.rgb = std::move(img.rgb);
    r.width = img.width;
    r.height = img.height;
    ExpectAllFiniteAndNonNegative(r.rgb, name);
    return r;
  }
  fs::path dir_;
};

// A camera 8 above a 10 × 10 floor looking straight down: every pixel sees the floor.
prep::BuildOptions FloorCamera(std::uint32_t res) {
  return HardCasesTest::Options({0, 8, 0}, {0, 0, 0}, {0, 0, -1}, 60.0f, res);
}

// ---------------------------------------------------------------------------------------------
// 1/d² singularity: a point light 1e-4 above a sample of the floor (d_min is ~0.5 here), one
// at grazing incidence and one exactly in the floor plane.
TEST_F(HardCasesTest, VplOnAReceiverAndAtGrazingAnglesStaysBounded) {
  const std::vector<GltfMaterial> mats = {{vec3(0.5f), vec3(0)}};
  const std::vector<Mesh> floor = {Floor(0, 5, true, 0)};
  const prep::BuildOptions o = FloorCamera(32);
  // The samples do not depend on the lights: find one near the centre, then put the light on it.
  WriteGltf(dir_ / "probe.gltf", floor, mats, {{vec3(0, 3, 0), 1.0f}});
  const ArchiveContent probe = ReadBack(Prep(o, dir_ / "probe.gltf", "probe"), false);
  ASSERT_EQ(probe.samples.size(), 32u * 32u);
  const auto& s0 = probe.samples[(16 * 32 + 16)];  // not necessarily pixel 16,16: any sample
  const vec3 p0(s0.position[0], s0.position[1], s0.position[2]);
  const std::vector<PointLight> lights = {
      {p0 + vec3(0, 1e-4f, 0), 1.0f},     // on the receiver
      {vec3(-4.9f, 1e-3f, 0.3f), 50.0f},  // grazing: cos_x ~ 1e-3 / distance
      {vec3(0.2f, 0.0f, 4.9f), 50.0f},    // in the receiver's plane: cos_x = 0
  };
  WriteGltf(dir_ / "near.gltf", floor, mats, lights);
  const fs::path archive = Prep(o, dir_ / "near.gltf", "near");
  const ArchiveContent c = ReadBack(archive, true);
  ASSERT_EQ(c.vpls.size(), 3u);

  const Rendered exact = Render(archive, "exact", true);
  const Rendered cut = Render(archive, "cut", false);
  const double min_d = exact.stats["clamping"]["min_distance"].get<double>();
  // d_min = the fraction for 3 VPLs (min_distance.h: the cap, 0.04) × the diagonal of the
  // samples' box (the visible part of the floor, ~9.2 wide).
  const double fraction = shade::MinDistanceFraction(c.vpls.size());
  EXPECT_FLOAT_EQ(fraction, 0.04f);
  ASSERT_NEAR(exact.stats["clamping"]["min_distance_fraction"].get<double>(), fraction, 1e-7);
  ASSERT_GT(min_d, 10 * fraction);
  ASSERT_LT(min_d, 15 * fraction);
  double bound = 0;
  for (const auto& l : lights) bound += 0.5 / kPiD * l.intensity / (min_d * min_d);
  std::vector<prep::Vpl> vpls;
  for (const auto& l : lights) vpls.push_back(PointVpl(l));
  double removed_ref = 0;
  const std::vector<double> ref = ReferencePixels(c, vpls, min_d, &removed_ref);
  float max_px = 0;
  for (std::size_t p = 0; p < ref.size(); ++p) {
    for (const Rendered* r : {&exact, &cut}) {
      const float v = r->rgb[3 * p];
      max_px = std::max(max_px, v);
      ASSERT_LE(v, bound * (1 + 1e-4)) << "pixel " << p << " above the geometry-term bound";
    }
    EXPECT_NEAR(exact.rgb[3 * p], ref[p], 1e-3 * ref[p] + 1e-7) << "pixel " << p;
  }
  // The pixel under the light reaches the bound of that light (clamped, not 1/d² = 1e8 larger).
  const double one = 0.5 / kPiD * 1.0 / (min_d * min_d);
  EXPECT_GT(exact.rgb[3 * s0.pixel], 0.99 * one);
  EXPECT_LE(exact.rgb[3 * s0.pixel], 1.01 * one + bound - one);
  // The energy the clamp removed is reported, and agrees with the double computation (it is
  // huge: 1/h² = 1e8 against 1/d_min² ≈ 4).
  const double removed = exact.stats["clamping"]["removed_luminance"].get<double>();
  EXPECT_GT(removed, 0);
  EXPECT_NEAR(removed, removed_ref, 2e-2 * removed_ref);
  EXPECT_GT(exact.stats["clamping"]["removed_fraction"].get<double>(), 0.5);
  EXPECT_GT(cut.stats["clamping"]["removed_luminance"].get<double>(), 0);
  EXPECT_GT(max_px, 0);
  // --min-distance sets the fraction instead (0.01: the fixed one of the renders before 2026-12-25),
  // and the pixel under the light then reaches that bound.
  const Rendered fixed = Render(archive, "fixed", true, 0.01f, "", 0.01f);
  const double fixed_d = fixed.stats["clamping"]["min_distance"].get<double>();
  EXPECT_NEAR(fixed.stats["clamping"]["min_distance_fraction"].get<double>(), 0.01, 1e-7);
  EXPECT_NEAR(fixed_d, min_d * 0.01 / fraction, 1e-5 * min_d);
  EXPECT_GT(fixed.rgb[3 * s0.pixel], 0.99 * 0.5 / kPiD / (fixed_d * fixed_d));
}

// The default bound's fraction: 0.01 at 30,000 VPLs, shrinking as N^(-1/4), at most 0.04.
TEST(MinDistanceFraction, ShrinksAsTheFourthRootOfTheVplCount) {
  EXPECT_FLOAT_EQ(shade::MinDistanceFraction(30000), 0.01f);
  EXPECT_FLOAT_EQ(shade::MinDistanceFraction(480000), 0.005f);  // 16x the VPLs, half the bound
  EXPECT_NEAR(shade::MinDistanceFraction(1000), 0.0234, 1e-4);
  EXPECT_FLOAT_EQ(shade::MinDistanceFraction(1), 0.04f);  // the cap
  EXPECT_FLOAT_EQ(shade::MinDistanceFraction(0), 0.01f);  // unknown count
  for (std::uint64_t n = 1; n < 100000000; n *= 3)
    EXPECT_GE(shade::MinDistanceFraction(n), shade::MinDistanceFraction(3 * n)) << n;
}

// Back-facing emitters and back-facing receivers contribute exactly zero, never less.
TEST_F(HardCasesTest, BackFacingVplsAndReceiversGiveZero) {
  // Floor (kd 0.5) at y = 0 and a 2 × 2 emitter (kd 0, radiance 4) at y = 1.
  const std::vector<GltfMaterial> mats = {{vec3(0.5f), vec3(0)}, {vec3(0), vec3(4)}};
  auto scene = [&](const std::string& name, bool emitter_down) {
    WriteGltf(dir_ / (name + ".gltf"), {Floor(0, 5, true, 0), Floor(1, 1, !emitter_down, 1)}, mats, {});
    return dir_ / (name + ".gltf");
  };
  prep::BuildOptions above = FloorCamera(24);
  above.bounces = 1;
  above.vpls = 2000;
  prep::BuildOptions below = Options({0, -8, 0}, {0, 0, 0}, {0, 0, -1}, 60.0f, 24);
  below.bounces = 1;
  below.vpls = 2000;

  // (a) The emitter faces up, away from the floor: the floor gets nothing; pixels that see the
  // emitter show exactly its radiance (its kd is 0 and nothing lights it).
  const Rendered up = Render(Prep(above, scene("up", false), "up"), "up", true);
  std::size_t emitter_px = 0;
  for (std::size_t p = 0; p < up.rgb.size() / 3; ++p) {
    const float v = up.rgb[3 * p];
    if (v != 0.0f) {
      ++emitter_px;
      EXPECT_NEAR(v, 4.0f, 1e-5f) << "pixel " << p;
    }
  }
  EXPECT_GT(emitter_px, 4u);
  EXPECT_LT(emitter_px, up.rgb.size() / 3 / 4);

  // (b) The emitter faces down at the floor, but the camera sees the floor's underside: the
  // receivers face away from every VPL, so no shadow ray is even traced.
  const fs::path down_below = Prep(below, scene("down", true), "down_below");
  for (bool exact : {true, false}) {
    const Rendered r = Render(down_below, exact ? "below_exact" : "below_cut", exact);
    EXPECT_EQ(*std::max_element(r.rgb.begin(), r.rgb.end()), 0.0f);
    EXPECT_EQ(r.stats["rays"]["shadow"].get<std::uint64_t>(), 0u);
  }

  // (c) Control: seen from above the same floor is lit, so the zeros above are not vacuous.
  const Rendered lit = Render(Prep(above, scene("down", true), "down_above"), "down_above", false);
  double mean = 0;
  for (float v : lit.rgb) mean += v / lit.rgb.size();
  EXPECT_GT(mean, 0.01);
}

// Zero-area, collinear, coincident-vertex and NaN/Inf triangles are dropped and counted; the
// image is the same as without them. An exact duplicate of a face is valid geometry (not
// degenerate): it is kept, and changes nothing either.
TEST_F(HardCasesTest, DegenerateTrianglesAreDroppedCountedAndChangeNothing) {
  auto identity = [](dvec3 p) { return p; };
  // New vertices are referred to with OBJ's negative indices (-1 = the last one written).
  const std::string bad =
      "usemtl white\n"
      "v 0.1 -0.5 0.1\nv 0.1 -0.5 0.1\nv 0.3 -0.5 0.3\nv 0.5 -0.5 0.5\n"  // two coincident, then collinear
      "v nan 0 0\nv 0 inf 0\nv 0.2 0.3 -0.4\n"
      "f -7 -7 -5\n"   // repeated vertex index
      "f -7 -6 -4\n"   // coincident distinct vertices
      "f -7 -5 -4\n"   // collinear
      "f -3 -1 -7\n"   // NaN vertex
      "f -2 -1 -5\n"   // Inf vertex
      "f -6 -4 -7\n";  // collinear again, other order
  // An exact copy of the example's first white face.
  std::string duplicate;
  {
    std::ifstream in(fs::path(OOC_SOURCE_DIR) / "examples/cornell-box/scene.obj");
    bool white = false;
    for (std::string line; std::getline(in, line) && duplicate.empty();) {
      if (line.rfind("usemtl", 0) == 0) white = line == "usemtl white";
      if (white && line.rfind("f ", 0) == 0) duplicate = "usemtl white\n" + line + "\n";
    }
  }
  ASSERT_FALSE(duplicate.empty());
  WriteCornell(dir_, "clean", identity);
  WriteCornell(dir_, "dirty", identity, bad);
  WriteCornell(dir_, "dup", identity, bad + duplicate);
  prep::BuildOptions o = Options({0, 0, 3.9f}, {0, 0, 2.9f}, {0, 1, 0}, 39.3077f, 32);
  o.vpls = 1500;
  o.bounces = 1;
  const fs::path clean = Prep(o, dir_ / "clean.obj", "clean");
  const fs::path dirty = Prep(o, dir_ / "dirty.obj", "dirty");
  const fs::path dup = Prep(o, dir_ / "dup.obj", "dup");
  const auto mc = ReadBack(clean, false).manifest, md = ReadBack(dirty, false).manifest,
             mdup = ReadBack(dup, false).manifest;
  EXPECT_EQ(mc["scene"]["dropped_triangles"].get<int>(), 0);
  EXPECT_EQ(md["scene"]["dropped_triangles"].get<int>(), 6);
  EXPECT_EQ(md["scene"]["triangles"], mc["scene"]["triangles"]);
  EXPECT_EQ(mdup["scene"]["dropped_triangles"].get<int>(), 6);
  EXPECT_EQ(mdup["scene"]["triangles"].get<int>(), mc["scene"]["triangles"].get<int>() + 1);
  for (bool exact : {false, true}) {
    const Rendered a = Render(clean, exact ? "clean_x" : "clean", exact);
    const Rendered b = Render(dirty, exact ? "dirty_x" : "dirty", exact);
    const Rendered d = Render(dup, exact ? "dup_x" : "dup", exact);
    // Dropped triangles never reach the archive: the same archive content, the same image.
    EXPECT_EQ(shade::CompareImages(b.rgb, a.rgb).max_abs, 0.0) << "exact " << exact;
    // The duplicate changes the geometry chunks but not what any ray hits.
    const auto m = shade::CompareImages(d.rgb, a.rgb);
    EXPECT_LE(m.max_abs, 1e-5) << "exact " << exact;
  }
}

// The same scene scaled by 1e-4 and 1e4, and a 1000-unit version translated by 1e6 (float32
// ulp at 1e6 is 0.0625, i.e. 6e-5 of the box: a 2-unit box there would be legitimately ruined),
// give the same image (radiance does not depend on the scale).
TEST_F(HardCasesTest, ScaledAndTranslatedScenesGiveTheSameImage) {
  struct Variant {
    const char* name;
    double scale;
    dvec3 shift;
  };
  const Variant variants[] = {{"unit", 1, dvec3(0)},
                              {"small", 1e-4, dvec3(0)},
                              {"large", 1e4, dvec3(0)},
                              {"box1000", 500, dvec3(0)},
                              {"far", 500, dvec3(1e6, -1e6, 1e6)}};
  std::vector<Rendered> cut, exact;
  for (const Variant& v : variants) {
    WriteCornell(dir_, v.name, [&](dvec3 p) { return p * v.scale + v.shift; });
    auto at = [&](dvec3 p) { return vec3(p * v.scale + v.shift); };
    prep::BuildOptions o = Options(at({0, 0, 3.9}), at({0, 0, 2.9}), {0, 1, 0}, 39.3077f, 32);
    o.vpls = 1500;
    o.bounces = 1;
    const fs::path a = Prep(o, dir_ / (std::string(v.name) + ".obj"), v.name);
    exact.push_back(Render(a, std::string(v.name) + "_x", true));
    cut.push_back(Render(a, v.name, false));
  }
  // Tolerances. Scaling by 1e-4 or 1e4 (and by 500) leaves the image identical up to float
  // rounding with --exact (measured relmse < 1e-12); the lightcut picks slightly different cuts
  // (relmse ~1e-6). Translated by 1e6 the positions are rounded to 0.0625: the example's walls
  // (at 0.9999999 and 1, seams 5e-5 wide at scale 500) close up, so ~27 of the 1024 pixels on
  // the room's corner seams change; the rest agree.
  for (std::size_t i = 1; i < std::size(variants); ++i) {
    const bool far = std::string(variants[i].name) == "far";
    const std::size_t base = far ? 3 : 0;
    for (const auto* set : {&exact, &cut}) {
      const bool is_exact = set == &exact;
      const auto& a = (*set)[i].rgb;
      const auto& b = (*set)[base].rgb;
      const auto m = shade::CompareImages(a, b);
      std::size_t differ = 0;
      for (std::size_t p = 0; p < a.size(); p += 3) differ += std::fabs(a[p] - b[p]) > 1e-2f;
      std::printf("scale variant %s (%s): relmse %.3g bias %+.3g max_abs %.3g, %zu pixels differ by > 0.01\n",
                  variants[i].name, is_exact ? "exact" : "cut", m.relmse, m.mean_rel_bias, m.max_abs, differ);
      const std::string what = std::string(variants[i].name) + (is_exact ? " exact" : " cut");
      if (far) {
        EXPECT_LE(m.relmse, 4e-3) << what;
        EXPECT_LE(std::fabs(m.mean_rel_bias), 5e-3) << what;
        EXPECT_LE(differ, a.size() / 3 / 30) << what;
      } else {
        EXPECT_LE(m.relmse, is_exact ? 1e-8 : 1e-4) << what;
        EXPECT_LE(std::fabs(m.mean_rel_bias), is_exact ? 1e-5 : 1e-3) << what;
      }
    }
  }
}

// Rays from the floor to a point light inside a closed, finely tessellated cube pass through
// (within float rounding of) the cube's shared vertices and edges: 33 × 33 pixels at a spacing
// equal to half the grid step put the crossing of every shadow ray under the cube on a grid
// vertex, an edge midpoint or a diagonal. A watertight test lets no light out.
TEST_F(HardCasesTest, PointLightInsideAClosedMeshLightsNothingOutside) {
  const std::vector<GltfMaterial> mats = {{vec3(0.8f), vec3(0)}};
  const PointLight light{vec3(0, 2, 0), 10.0f};
  // Pixel footprint on the floor = 0.25 = the cube's grid step (n = 8 over 2) seen at half
  // the distance: 33 pixels over 8.25 units from 12 above -> fov = 2 atan(4.125 / 12).
  const float fov = float(2 * std::atan(4.125 / 12) * 180 / kPiD);
  prep::BuildOptions o = Options({0, 12, 0}, {0, 0, 0}, {0, 0, -1}, fov, 33);
  WriteGltf(dir_ / "closed.gltf", {Floor(0, 20, true, 0), TessellatedCube(vec3(0, 2, 0), 1, 8, false, 0)},
            mats, {light});
  WriteGltf(dir_ / "open.gltf", {Floor(0, 20, true, 0), TessellatedCube(vec3(0, 2, 0), 1, 8, true, 0)}, mats,
            {light});
  const fs::path closed = Prep(o, dir_ / "closed.gltf", "closed");
  for (bool exact : {true, false}) {
    const Rendered r = Render(closed, exact ? "closed_x" : "closed", exact);
    std::size_t lit = 0;
    for (std::size_t p = 0; p < r.rgb.size() / 3; ++p) lit += r.rgb[3 * p] != 0.0f;
    EXPECT_EQ(lit, 0u) << "pixels lit through a closed mesh (exact " << exact << ")";
    EXPECT_GT(r.stats["rays"]["shadow"].get<std::uint64_t>(), 200u);  // the floor's rays were traced
  }
  // The camera inside the cube, the light outside: the inside is black too.
  WriteGltf(dir_ / "outside.gltf", {Floor(0, 20, true, 0), TessellatedCube(vec3(0, 2, 0), 1, 8, false, 0)},
            mats, {{vec3(3, 5, 1), 10.0f}});
  const Rendered inside = Render(Prep(Options({0.1f, 2.2f, 0.05f}, {0.5f, 1.5f, 0.3f}, {0, 1, 0}, 90.0f, 17),
                                      dir_ / "outside.gltf", "inside"),
                                 "inside", true);
  EXPECT_EQ(*std::max_element(inside.rgb.begin(), inside.rgb.end()), 0.0f);
  // Control: without the bottom face the floor under the cube is lit exactly as the double
  // computation says (visibility 1 there), so the zeros above are not vacuous.
  const fs::path open = Prep(o, dir_ / "open.gltf", "open");
  const Rendered r = Render(open, "open", true);
  const ArchiveContent c = ReadBack(open, false);
  const std::vector<double> ref =
      ReferencePixels(c, {PointVpl(light)}, r.stats["clamping"]["min_distance"].get<double>());
  std::size_t checked = 0;
  for (const auto& s : c.samples) {
    if (s.normal[1] < 0.5f || std::fabs(s.position[0]) > 1.9f || std::fabs(s.position[2]) > 1.9f) continue;
    if (std::fabs(s.position[1]) > 1e-3f) continue;  // floor samples under the opening only
    ++checked;
    EXPECT_NEAR(r.rgb[3 * s.pixel], ref[s.pixel], 1e-4 * ref[s.pixel]) << "pixel " << s.pixel;
  }
  EXPECT_GT(checked, 50u);
}

// Spot and directional lights through shading (--exact, a floor alone): each pixel matches the
// double computation of vpl.h's formulas. The kernels are compiled without those emitters' code
// for light blocks that hold none (lights.glsl's kOrientedEmitters), so this checks the host
// picks the full kernels where a block has them; the point light beside them lands in the same
// blocks, and the cut render (the lightcuts over the same VPLs) stays close to the exact one.
TEST_F(HardCasesTest, SpotAndDirectionalLightsShadeLikeDouble) {
  const std::vector<GltfMaterial> mats = {{vec3(0.5f), vec3(0)}};
  PointLight spot{vec3(-1, 3, 0), 20.0f, "spot"}, sun{vec3(0, 4, 0), 0.5f, "directional"};
  WriteGltf(dir_ / "oriented.gltf", {Floor(0, 5, true, 0)}, mats, {spot, sun, {vec3(2, 1, 1), 1.0f}});
  const fs::path archive = Prep(FloorCamera(32), dir_ / "oriented.gltf", "oriented");
  const ArchiveContent c = ReadBack(archive, true);
  std::size_t spots = 0, directionals = 0;
  for (const prep::Vpl& v : c.vpls) {
    spots += prep::VplKindOf(v.normal) == prep::VplKind::kSpot;
    directionals += prep::VplKindOf(v.normal) == prep::VplKind::kDirectional;
  }
  ASSERT_GE(spots, 1u);
  ASSERT_GE(directionals, 1u);
  const Rendered exact = Render(archive, "oriented_x", true);
  const std::vector<double> ref =
      ReferencePixels(c, c.vpls, exact.stats["clamping"]["min_distance"].get<double>());
  double lit = 0;
  for (std::size_t p = 0; p < ref.size(); ++p) {
    EXPECT_NEAR(exact.rgb[3 * p], ref[p], 1e-3 * ref[p] + 1e-7) << "pixel " << p;
    lit += ref[p];
  }
  EXPECT_GT(lit, 0.0);
  const Rendered cut = Render(archive, "oriented", false);
  const auto m = shade::CompareImages(cut.rgb, exact.rgb);
  EXPECT_LE(m.lum_mape, 0.02) << "mean relative luminance error of the lightcuts";
}

// A cluster's estimate is its two children's, each shaded at its own representative
// (integrate_kernel.glsl, ClusterEstimate): two pairs of point lights, each pair one above the
// other, over a floor with nothing between, one light part (--initial-light-depth 0) and an
// --error so coarse that every cut ends at the root's two children, the pairs. Each pair's
// estimate is then its two lights' exact sum, so the image is --exact's on every pixel; Walter's
// estimate (the pair's power at one of its lights) is off there by the two heights' difference.
TEST_F(HardCasesTest, ClustersOfTwoLightsShadeAsTheirSum) {
  const std::vector<GltfMaterial> mats = {{vec3(0.5f), vec3(0)}};
  WriteGltf(dir_ / "pairs.gltf", {Floor(0, 5, true, 0)}, mats,
            {{vec3(-3, 2, 0), 1.0f}, {vec3(-3, 4, 0), 1.0f}, {vec3(3, 2, 0), 1.0f}, {vec3(3, 4, 0), 1.0f}});
  prep::BuildOptions o = FloorCamera(16);
  o.initial_light_depth = 0;
  const fs::path archive = Prep(o, dir_ / "pairs.gltf", "pairs");
  const Rendered exact = Render(archive, "pairs_x", true);
  const Rendered cut = Render(archive, "pairs", false, 1e6f);
  EXPECT_DOUBLE_EQ(cut.stats["lightcuts"]["mean_cut_size"].get<double>(), 2.0) << "the cuts end at the pairs";
  ASSERT_EQ(cut.rgb.size(), exact.rgb.size());
  for (std::size_t i = 0; i < exact.rgb.size(); ++i)
    EXPECT_NEAR(cut.rgb[i], exact.rgb[i], 1e-4 * exact.rgb[i] + 1e-9) << "value " << i;
}

// Energies from 1e-8 to 1e8 in one scene, through shading (--exact, no occluders): each pixel
// matches the double-precision sum to 1e-4, and the lightcut image stays within its error.
TEST_F(HardCasesTest, VplEnergiesSpanningSixteenDecadesSumLikeDouble) {
  const std::vector<GltfMaterial> mats = {{vec3(0.5f), vec3(0)}};
  std::vector<PointLight> lights;
  for (int k = -8; k <= 8; ++k)
    lights.push_back(
        {vec3(0.5f * k * std::cos(float(k)), 1.0f + 0.1f * (k + 8), 0.5f * k * std::sin(float(k))),
         std::pow(10.0f, float(k))});
  WriteGltf(dir_ / "span.gltf", {Floor(0, 5, true, 0)}, mats, lights);
  const fs::path archive = Prep(FloorCamera(16), dir_ / "span.gltf", "span");
  const ArchiveContent c = ReadBack(archive, true);
  ASSERT_EQ(c.vpls.size(), lights.size());
  double total = 0, expected = 0;
  for (const auto& v : c.vpls) total += v.energy[0];
  for (const auto& l : lights) expected += 4 * kPiD * double(l.intensity);
  EXPECT_NEAR(total, expected, 1e-6 * expected);
  const Rendered exact = Render(archive, "exact", true, 0.01f, "occlusion=off");
  const Rendered cut = Render(archive, "cut", false, 0.01f, "occlusion=off");
  std::vector<prep::Vpl> vpls;
  for (const auto& l : lights) vpls.push_back(PointVpl(l));
  const std::vector<double> ref =
      ReferencePixels(c, vpls, exact.stats["clamping"]["min_distance"].get<double>());
  for (std::size_t p = 0; p < ref.size(); ++p) {
    EXPECT_NEAR(exact.rgb[3 * p], ref[p], 1e-4 * ref[p]) << "pixel " << p;
    EXPECT_NEAR(cut.rgb[3 * p], ref[p], 0.02 * ref[p]) << "pixel " << p;
  }
}

// Many tiny VPLs (an emitter of radiance 1e-6 split into 3·10^4 VPLs of ~1e-10 W each), through
// shading with --exact and no occluders: every pixel matches the double sum over the archive's
// own VPLs to 1e-4 relative. (10^6 VPLs are checked at the light-tree level in
// prep/tests/hard_cases_prep_test.cpp; through --exact they would take 15,625 passes of the
// 64-entry cut buffer per submatrix, minutes on lavapipe.)
TEST_F(HardCasesTest, ManyTinyVplsSumLikeDouble) {
  const std::vector<GltfMaterial> mats = {{vec3(0.5f), vec3(0)}, {vec3(0), vec3(1e-6f)}};
  WriteGltf(dir_ / "tiny.gltf", {Floor(0, 5, true, 0), Floor(3, 0.5f, false, 1)}, mats, {});
  prep::BuildOptions o = FloorCamera(8);
  o.vpls = 30000;
  const fs::path archive = Prep(o, dir_ / "tiny.gltf", "tiny");
  const ArchiveContent c = ReadBack(archive, true);
  ASSERT_GE(c.vpls.size(), 27000u);
  double total = 0;
  for (const auto& v : c.vpls) total += v.energy[0];
  // The VPLs carry the emitter's power, π · area · radiance, in expectation (here exactly: every
  // direct VPL has power / N).
  EXPECT_NEAR(total, kPiD * 1.0 * 1e-6, 1e-4 * kPiD * 1e-6);
  const Rendered exact = Render(archive, "exact", true, 0.01f, "occlusion=off");
  const std::vector<double> ref =
      ReferencePixels(c, c.vpls, exact.stats["clamping"]["min_distance"].get<double>());
  std::size_t lit = 0;
  for (std::size_t p = 0; p < ref.size(); ++p) {
    lit += ref[p] > 0;  // pixels that see the emitter's unlit back are 0 in both
    EXPECT_NEAR(exact.rgb[3 * p], ref[p], 1e-4 * ref[p]) << "pixel " << p;
  }
  EXPECT_GT(lit, ref.size() / 2);
}

// Hundreds of point lights at two coincident positions: zero-size clusters in the light tree.
// Cut selection terminates, and since every cluster of coincident isotropic lights is exactly
// represented by its representative, the lightcut image equals the exact one.
TEST_F(HardCasesTest, CoincidentVplsAndZeroSizeClustersTerminateAndAreExact) {
  const std::vector<GltfMaterial> mats = {{vec3(0.5f), vec3(0)}};
  std::vector<PointLight> lights;
  for (int i = 0; i < 300; ++i) lights.push_back({vec3(0.5f, 2, -0.5f), 0.01f * float(1 + i % 7)});
  for (int i = 0; i < 100; ++i) lights.push_back({vec3(-1, 1.5f, 1), 1e-3f * float(1 + i % 3)});
  WriteGltf(dir_ / "same.gltf", {Floor(0, 5, true, 0)}, mats, lights);
  const fs::path archive = Prep(FloorCamera(16), dir_ / "same.gltf", "same");
  const Rendered exact = Render(archive, "exact", true);
  for (float error : {0.01f, 0.002f}) {
    const auto t0 = std::chrono::steady_clock::now();
    const Rendered cut = Render(archive, "cut", false, error);
    EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 30.0);
    const double mean_cut = cut.stats["lightcuts"]["mean_cut_size"].get<double>();
    EXPECT_GE(mean_cut, 1.0);
    EXPECT_LE(mean_cut, 64.0);
    const auto m = shade::CompareImages(cut.rgb, exact.rgb);
    EXPECT_LE(m.relmse, 1e-8) << "error " << error;
    EXPECT_LE(std::fabs(m.mean_rel_bias), 1e-4) << "error " << error;
  }
}

// An empty scene, a scene of only degenerate triangles, and a camera that sees nothing: prep
// succeeds and render writes a black, finite image of the requested size (documented in
// docs/accuracy.md). A scene without emitters renders black as well.
TEST_F(HardCasesTest, EmptySceneAndCameraThatSeesNothingGiveABlackImage) {
  std::ofstream(dir_ / "empty.obj") << "# nothing\n";
  std::ofstream(dir_ / "junk.obj") << "v 0 0 0\nv 1 0 0\nv 2 0 0\nv nan 1 1\nf 1 2 3\nf 1 2 4\n";
  WriteCornell(dir_, "cornell", [](dvec3 p) { return p; });
  const prep::BuildOptions front = Options({0, 0, 3.9f}, {0, 0, 2.9f}, {0, 1, 0}, 39.3077f, 16);
  const prep::BuildOptions away = Options({0, 0, 3.9f}, {0, 0, 4.9f}, {0, 1, 0}, 39.3077f, 16);
  const std::pair<fs::path, prep::BuildOptions> cases[] = {
      {dir_ / "empty.obj", front}, {dir_ / "junk.obj", front}, {dir_ / "cornell.obj", away}};
  int k = 0;
  for (const auto& [input, o] : cases) {
    const std::string name = "case" + std::to_string(k++);
    const fs::path archive = Prep(o, input, name);
    for (bool exact : {false, true}) {
      const Rendered r = Render(archive, name + (exact ? "_x" : ""), exact);
      EXPECT_EQ(r.width, 16) << input;
      EXPECT_EQ(r.height, 16) << input;
      EXPECT_EQ(*std::max_element(r.rgb.begin(), r.rgb.end()), 0.0f) << input;
    }
  }
  // Without emitters: a lit-looking scene with no light is black, not an error.
  const std::vector<GltfMaterial> mats = {{vec3(0.5f), vec3(0)}};
  WriteGltf(dir_ / "dark.gltf", {Floor(0, 5, true, 0)}, mats, {});
  const Rendered dark = Render(Prep(FloorCamera(8), dir_ / "dark.gltf", "dark"), "dark", false);
  EXPECT_EQ(*std::max_element(dark.rgb.begin(), dark.rgb.end()), 0.0f);
}

}  // namespace
}  // namespace ooc
