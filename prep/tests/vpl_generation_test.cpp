// Tests of VPL generation (vpl_generation.h) and the VPL encodings (vpl.h).
#include "ooc/prep/lights/vpl_generation.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <glm/geometric.hpp>
#include <vector>

#include "ooc/format/error.h"
#include "ooc/prep/lights/owen_sobol.h"

namespace ooc::prep {
namespace {

constexpr double kPiD = 3.14159265358979323846;

layout::Material Diffuse(float albedo) {
  layout::Material m{};
  m.diffuse[0] = m.diffuse[1] = m.diffuse[2] = albedo;
  return m;
}

layout::Material Emissive(glm::vec3 ke, float albedo, bool double_sided = false) {
  layout::Material m = Diffuse(albedo);
  m.flags = layout::kMaterialEmissive | (double_sided ? layout::kMaterialDoubleSided : 0u);
  m.emission[0] = ke.x;
  m.emission[1] = ke.y;
  m.emission[2] = ke.z;
  return m;
}

// Two triangles (p0 p1 p2), (p0 p2 p3); front = cross(p1 - p0, p2 - p0).
void AddQuad(Scene& s, glm::vec3 p0, glm::vec3 p1, glm::vec3 p2, glm::vec3 p3, std::uint32_t material) {
  SceneTriangle a, b;
  a.p[0] = p0, a.p[1] = p1, a.p[2] = p2;
  b.p[0] = p0, b.p[1] = p2, b.p[2] = p3;
  a.material = b.material = material;
  s.triangles.push_back(a);
  s.triangles.push_back(b);
}

// The closed unit cube [0,1]³ with material 0.
void AddClosedCube(Scene& s) {
  const glm::vec3 c[8] = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0},
                          {0, 0, 1}, {1, 0, 1}, {1, 1, 1}, {0, 1, 1}};
  AddQuad(s, c[0], c[1], c[2], c[3], 0);  // z = 0
  AddQuad(s, c[4], c[7], c[6], c[5], 0);  // z = 1
  AddQuad(s, c[0], c[4], c[5], c[1], 0);  // y = 0
  AddQuad(s, c[3], c[2], c[6], c[7], 0);  // y = 1
  AddQuad(s, c[0], c[3], c[7], c[4], 0);  // x = 0
  AddQuad(s, c[1], c[5], c[6], c[2], 0);  // x = 1
}

// A closed white box of albedo rho with two one-sided emitters of different colours inside:
// A (0.08 m², facing -y, at y = 0.9) and B (0.04 m², facing +y, at y = 0.1).
Scene WhiteBox(float rho) {
  Scene s;
  s.materials = {Diffuse(rho), Emissive({4.0f, 2.0f, 1.0f}, rho), Emissive({0.4f, 0.8f, 2.0f}, rho)};
  s.material_names = {"wall", "light_a", "light_b"};
  AddClosedCube(s);
  AddQuad(s, {0.3f, 0.9f, 0.3f}, {0.5f, 0.9f, 0.3f}, {0.5f, 0.9f, 0.7f}, {0.3f, 0.9f, 0.7f}, 1);  // faces -y
  AddQuad(s, {0.6f, 0.1f, 0.4f}, {0.6f, 0.1f, 0.6f}, {0.8f, 0.1f, 0.6f}, {0.8f, 0.1f, 0.4f}, 2);  // faces +y
  return s;
}

std::vector<Vpl> Collect(const Scene& s, const VplGenerationParams& p, VplStats* stats = nullptr,
                         std::vector<std::uint32_t>* bounces = nullptr) {
  std::vector<Vpl> out;
  VplStats st = GenerateVpls(s, p, [&](const Vpl& v, std::uint32_t bounce) {
    out.push_back(v);
    if (bounces) bounces->push_back(bounce);
  });
  if (stats) *stats = st;
  return out;
}

bool SameBytes(const std::vector<Vpl>& a, const std::vector<Vpl>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(Vpl)) == 0;
}

TEST(VplEncoding, KindsAndPackedDirections) {
  const float unit[3] = {0, 0, 1}, zero[3] = {0, 0, 0};
  EXPECT_EQ(VplKindOf(unit), VplKind::kCosine);
  EXPECT_EQ(VplKindOf(zero), VplKind::kIsotropic);
  float n[3];
  const float axis[3] = {0.f, -1.f, 0.f};
  EncodeSpotNormal(axis, std::cos(0.5f), std::cos(0.2f), n);
  EXPECT_EQ(VplKindOf(n), VplKind::kSpot);
  EncodeDirectionalNormal(axis, 3.0f, n);
  EXPECT_EQ(VplKindOf(n), VplKind::kDirectional);
  EXPECT_EQ(n[2], 3.0f);
  // Round trip of packed unit vectors within 0.1°.
  for (int i = 0; i < 2000; ++i) {
    const float t = 0.37f * i, z = 1.0f - 2.0f * (i + 0.5f) / 2000.0f, r = std::sqrt(1 - z * z);
    const float d[3] = {r * std::cos(t), r * std::sin(t), z};
    float e[3];
    const float code = PackUnitVector(d);
    ASSERT_EQ(code, std::floor(code));
    ASSERT_LT(code, 16777216.0f);
    UnpackUnitVector(code, e);
    EXPECT_GT(d[0] * e[0] + d[1] * e[1] + d[2] * e[2], std::cos(0.1 * kPiD / 180.0)) << i;
  }
}

TEST(VplEncoding, SpotSolidAngleMatchesNumericIntegral) {
  const float cases[][2] = {{0.5f, 0.0f}, {0.7853982f, 0.5f}, {1.2f, 1.2f}, {3.0f, 1.0f}, {0.05f, 0.0f}};
  for (const auto& c : cases) {
    const float co = std::cos(c[0]), ci = std::cos(c[1]);
    double sum = 0;
    const int steps = 200000;
    for (int i = 0; i < steps; ++i) {
      const double x = -1.0 + 2.0 * (i + 0.5) / steps;
      sum += SpotFalloff(float(x), co, ci);
    }
    const double numeric = 2.0 * kPiD * sum * 2.0 / steps;
    EXPECT_NEAR(SpotSolidAngle(co, ci), numeric, 1e-3 * numeric + 1e-6) << c[0] << " " << c[1];
  }
}

TEST(VplGeneration, DeterministicForASeedAndThreadCount) {
  const Scene s = WhiteBox(0.6f);
  VplGenerationParams p;
  p.vpl_count = 3000;
  p.bounces = 3;
  p.seed = 7;
  p.threads = 1;
  const std::vector<Vpl> a = Collect(s, p);
  p.threads = 3;
  const std::vector<Vpl> b = Collect(s, p);
  p.seed = 8;
  const std::vector<Vpl> c = Collect(s, p);
  ASSERT_GT(a.size(), 2000u);
  EXPECT_TRUE(SameBytes(a, b)) << "thread count changed the VPLs";
  EXPECT_FALSE(SameBytes(a, c)) << "a different seed gave the same VPLs";
}

// A wave of more than 2^15 paths a thread starts and scatters its paths on the threads in
// blocks (vpl_generation.cpp, StepPaths): the VPLs, and the order they come in, must be the
// serial loop's.
TEST(VplGeneration, ManyPathsOnThreadsGiveTheSerialVplsInOrder) {
  const Scene s = WhiteBox(0.6f);
  VplGenerationParams p;
  p.vpl_count = 300000;
  p.bounces = 2;
  p.seed = 5;
  p.threads = 1;
  const std::vector<Vpl> a = Collect(s, p);
  p.threads = 3;
  const std::vector<Vpl> b = Collect(s, p);
  ASSERT_GT(a.size(), 250000u);
  EXPECT_TRUE(SameBytes(a, b)) << "thread count changed the VPLs or their order";
}

// Closed box of albedo rho: every path hits a surface at every bounce, and a bounce-b VPL
// carries exactly rho^b × the path's start flux X (everything has albedo rho). X is
// Φ_i · W / (w_i · N) for the emitter i chosen with probability p_i = w_i / W, so the bounce-b
// total T_b = rho^b / N Σ_paths X has E[T_b] = rho^b Φ and, per channel,
// σ(T_b) = rho^b · sqrt(Var_i(Φ_i · W / w_i) / N). We allow 5σ plus 1e-3 relative for paths
// lost through seams (Embree's robust mode should lose none).
TEST(VplGeneration, ClosedWhiteBoxConservesEnergy) {
  const float rho = 0.5f;
  const Scene s = WhiteBox(rho);
  VplGenerationParams p;
  p.vpl_count = 20000;
  p.bounces = 3;
  p.seed = 3;
  VplStats st;
  const std::vector<Vpl> vpls = Collect(s, p, &st);
  ASSERT_EQ(st.vpls_per_bounce.size(), 4u);
  EXPECT_NEAR(double(vpls.size()), 20000.0, 200.0);
  EXPECT_EQ(st.vpls, vpls.size());

  const glm::vec3 ke[2] = {{4.0f, 2.0f, 1.0f}, {0.4f, 0.8f, 2.0f}};
  const double area[2] = {0.08, 0.04};
  double phi[2][3], w[2];
  for (int i = 0; i < 2; ++i) {
    for (int c = 0; c < 3; ++c) phi[i][c] = kPiD * area[i] * ke[i][c];
    w[i] = 0.2126 * phi[i][0] + 0.7152 * phi[i][1] + 0.0722 * phi[i][2];
  }
  const double wt = w[0] + w[1];
  for (int c = 0; c < 3; ++c)
    EXPECT_NEAR(st.emitted_power[c], phi[0][c] + phi[1][c], 1e-4 * st.emitted_power[c]);

  for (std::uint32_t b = 0; b <= 3; ++b) {
    EXPECT_GE(st.vpls_per_bounce[b], st.paths - st.paths / 1000) << "bounce " << b << " lost paths";
    const double rb = std::pow(double(rho), double(b));
    for (int c = 0; c < 3; ++c) {
      const double expected = rb * (phi[0][c] + phi[1][c]);
      double mean = 0, second = 0;
      for (int i = 0; i < 2; ++i) {
        const double x = phi[i][c] * wt / w[i], pi = w[i] / wt;
        mean += pi * x;
        second += pi * x * x;
      }
      const double sigma = rb * std::sqrt((second - mean * mean) / double(st.paths));
      EXPECT_NEAR(st.power_per_bounce[b][c], expected, 5.0 * sigma + 1e-3 * expected)
          << "bounce " << b << " channel " << c << " sigma " << sigma;
    }
  }
  // Per path, bounce b is exactly rho^b × direct: the ratio is tight, whatever the noise.
  for (std::uint32_t b = 1; b <= 3; ++b)
    for (int c = 0; c < 3; ++c)
      EXPECT_NEAR(st.power_per_bounce[b][c] / st.power_per_bounce[0][c], std::pow(rho, float(b)),
                  2e-3 * std::pow(rho, float(b)));
}

// The sink's bounce numbers (carried to the light-tree leaves for the direct / indirect AOVs):
// they count as the stats do, and the bounce-0 VPLs are exactly those on the two emitters.
TEST(VplGeneration, SinkReceivesEachVplsBounce) {
  const Scene s = WhiteBox(0.5f);
  VplGenerationParams p;
  p.vpl_count = 3000;
  p.bounces = 2;
  VplStats st;
  std::vector<std::uint32_t> bounces;
  const std::vector<Vpl> vpls = Collect(s, p, &st, &bounces);
  ASSERT_EQ(bounces.size(), vpls.size());
  std::vector<std::uint64_t> count(3, 0);
  for (std::size_t i = 0; i < vpls.size(); ++i) {
    ASSERT_LE(bounces[i], 2u);
    ++count[bounces[i]];
    // Emitters: y = 0.9 (x, z in [0.3, 0.5] x [0.3, 0.7]) and y = 0.1 ([0.6, 0.8] x [0.4, 0.6]).
    const float* q = vpls[i].position;
    const bool on_a = std::fabs(q[1] - 0.9f) < 1e-5f && q[0] >= 0.3f - 1e-5f && q[0] <= 0.5f + 1e-5f &&
                      q[2] >= 0.3f - 1e-5f && q[2] <= 0.7f + 1e-5f;
    const bool on_b = std::fabs(q[1] - 0.1f) < 1e-5f && q[0] >= 0.6f - 1e-5f && q[0] <= 0.8f + 1e-5f &&
                      q[2] >= 0.4f - 1e-5f && q[2] <= 0.6f + 1e-5f;
    if (bounces[i] == 0) {
      EXPECT_TRUE(on_a || on_b) << "direct VPL " << i << " is not on an emitter";
    }
  }
  EXPECT_EQ(count, st.vpls_per_bounce);
  EXPECT_GT(count[1], 0u);
  EXPECT_GT(count[2], 0u);
}

TEST(VplGeneration, ZeroBouncesGiveOnlyDirectVplsOnEmitters) {
  const Scene s = WhiteBox(0.5f);
  VplGenerationParams p;
  p.vpl_count = 2000;
  p.bounces = 0;
  VplStats st;
  const std::vector<Vpl> vpls = Collect(s, p, &st);
  ASSERT_EQ(st.vpls_per_bounce.size(), 1u);
  EXPECT_EQ(st.vpls_per_bounce[0], vpls.size());
  EXPECT_EQ(st.paths, vpls.size());  // one direct VPL per path, nothing else
  EXPECT_NEAR(double(vpls.size()), 2000.0, 1.0);
  // Each direct VPL carries exactly Φ_i / (p_i N) = Ke_i π A_i · W / (w_i N) of its emitter.
  const glm::vec3 ke[2] = {{4.0f, 2.0f, 1.0f}, {0.4f, 0.8f, 2.0f}};
  const double area[2] = {0.08, 0.04};
  double w[2];
  for (int i = 0; i < 2; ++i)
    w[i] = kPiD * area[i] * (0.2126 * ke[i].x + 0.7152 * ke[i].y + 0.0722 * ke[i].z);
  for (const Vpl& v : vpls) {
    const int i = v.position[1] > 0.5f ? 0 : 1;
    for (int c = 0; c < 3; ++c) {
      const double expected = kPiD * area[i] * ke[i][c] * (w[0] + w[1]) / (w[i] * double(st.paths));
      ASSERT_NEAR(v.energy[c], expected, 1e-5 * expected);
    }
  }
  for (const Vpl& v : vpls) {
    const bool on_a = std::fabs(v.position[1] - 0.9f) < 1e-6f && std::fabs(v.normal[1] + 1.0f) < 1e-6f &&
                      v.position[0] >= 0.3f - 1e-6f && v.position[0] <= 0.5f + 1e-6f;
    const bool on_b = std::fabs(v.position[1] - 0.1f) < 1e-6f && std::fabs(v.normal[1] - 1.0f) < 1e-6f &&
                      v.position[0] >= 0.6f - 1e-6f && v.position[0] <= 0.8f + 1e-6f;
    ASSERT_TRUE(on_a || on_b) << v.position[0] << " " << v.position[1] << " " << v.position[2];
  }
}

// The first 2^m points of an Owen-scrambled Sobol pair form a (0,m,2)-net: exactly one point in
// every elementary interval of area 2^-m, for every shape of interval, whatever the seed.
TEST(OwenSobol, PrefixesAreNets) {
  for (std::uint32_t seed : {0u, 1u, 0x9e3779b9u, 0xdeadbeefu}) {
    const int m = 10, n = 1 << m;
    for (int a = 0; a <= m; ++a) {  // intervals of 2^-a by 2^-(m-a)
      std::vector<int> count(n, 0);
      for (int i = 0; i < n; ++i) {
        const OwenSobolPoint p = OwenSobol2D(std::uint32_t(i), seed);
        ASSERT_GE(p.u, 0.0);
        ASSERT_LT(p.u, 1.0);
        ASSERT_GE(p.v, 0.0);
        ASSERT_LT(p.v, 1.0);
        const int x = int(p.u * double(1 << a)), y = int(p.v * double(1 << (m - a)));
        ++count[(x << (m - a)) | y];
      }
      for (int c : count) ASSERT_EQ(c, 1) << "seed " << seed << ", intervals 2^-" << a << " x 2^-" << (m - a);
    }
  }
  // Different seeds scramble differently (pairs of one path are independent).
  int same = 0;
  for (std::uint32_t i = 0; i < 64; ++i) same += OwenSobol2D(i, 1).u == OwenSobol2D(i, 2).u;
  EXPECT_LT(same, 4);
}

// The direct VPLs of N paths on one emitter are stratified over it: counted in an 8 x 8 grid
// over a square emitter (two triangles), 1024 VPLs deviate from 16 per cell far less than
// independent uniform points do (chi-square about 63, the cells' degrees of freedom; below 20 with
// probability about 1e-7).
TEST(VplGeneration, DirectVplsOnAnEmitterAreStratified) {
  Scene s;
  s.materials = {Diffuse(0.5f), Emissive({1.0f, 1.0f, 1.0f}, 0.5f)};
  s.material_names = {"floor", "light"};
  AddQuad(s, {0, 0, 0}, {0, 0, 1}, {1, 0, 1}, {1, 0, 0}, 0);  // floor, faces +y
  AddQuad(s, {0, 1, 0}, {1, 1, 0}, {1, 1, 1}, {0, 1, 1}, 1);  // emitter, faces -y
  for (std::uint64_t seed : {1u, 2u, 3u}) {
    VplGenerationParams p;
    p.vpl_count = 1024;
    p.bounces = 0;
    p.seed = seed;
    const std::vector<Vpl> vpls = Collect(s, p);
    ASSERT_EQ(vpls.size(), 1024u);
    std::vector<int> count(64, 0);
    for (const Vpl& v : vpls) {
      ASSERT_NEAR(v.position[1], 1.0f, 1e-6f);
      const int x = std::min(7, int(v.position[0] * 8.0f)), z = std::min(7, int(v.position[2] * 8.0f));
      ++count[x * 8 + z];
    }
    double chi2 = 0;
    for (int c : count) chi2 += (c - 16.0) * (c - 16.0) / 16.0;
    EXPECT_LT(chi2, 20.0) << "seed " << seed;
  }
}

// An emitter at y = 0.5 facing +y between a floor (y = 0) and a ceiling (y = 1): a one-sided
// emitter lights only the ceiling; a double-sided one both, with twice the power.
TEST(VplGeneration, OneSidedEmitterHasNoBackSide) {
  for (const bool two_sided : {false, true}) {
    Scene s;
    s.materials = {Diffuse(0.8f), Emissive({1.0f, 1.0f, 1.0f}, 0.5f, two_sided)};
    AddQuad(s, {-5, 0, -5}, {5, 0, -5}, {5, 0, 5}, {-5, 0, 5}, 0);  // floor
    AddQuad(s, {-5, 1, -5}, {-5, 1, 5}, {5, 1, 5}, {5, 1, -5}, 0);  // ceiling
    AddQuad(s, {-0.1f, 0.5f, -0.1f}, {-0.1f, 0.5f, 0.1f}, {0.1f, 0.5f, 0.1f}, {0.1f, 0.5f, -0.1f}, 1);
    ASSERT_GT(
        glm::cross(s.triangles[4].p[1] - s.triangles[4].p[0], s.triangles[4].p[2] - s.triangles[4].p[0]).y,
        0);
    VplGenerationParams p;
    p.vpl_count = 4000;
    p.bounces = 1;
    VplStats st;
    const std::vector<Vpl> vpls = Collect(s, p, &st);
    const double phi = kPiD * 0.04 * (two_sided ? 2.0 : 1.0);
    EXPECT_NEAR(st.emitted_power[0], phi, 1e-5);
    std::size_t floor_hits = 0, ceiling_hits = 0, direct_down = 0;
    for (const Vpl& v : vpls) {
      if (std::fabs(v.position[1] - 0.5f) < 1e-6f) {  // direct, on the emitter
        ASSERT_LE(std::fabs(v.position[0]), 0.1f + 1e-6f);
        ASSERT_NEAR(std::fabs(v.normal[1]), 1.0f, 1e-6f);
        if (v.normal[1] < 0) ++direct_down;
      } else if (std::fabs(v.position[1] - 1.0f) < 1e-6f) {
        ASSERT_NEAR(v.normal[1], -1.0f, 1e-6f);  // flipped toward the arriving light
        ++ceiling_hits;
      } else {
        ASSERT_NEAR(v.position[1], 0.0f, 1e-6f);
        ASSERT_NEAR(v.normal[1], 1.0f, 1e-6f);
        ++floor_hits;
      }
    }
    EXPECT_GT(ceiling_hits, two_sided ? 700u : 1500u);
    if (two_sided) {
      EXPECT_GT(floor_hits, 700u);
      EXPECT_GT(direct_down, 700u);
    } else {
      EXPECT_EQ(floor_hits, 0u) << "light left the back of a one-sided emitter";
      EXPECT_EQ(direct_down, 0u);
    }
  }
}

TEST(VplGeneration, PointLightVplCarriesFourPiIntensity) {
  const float rho = 0.7f;
  Scene s;
  s.materials = {Diffuse(rho)};
  AddClosedCube(s);
  PunctualLight l;
  l.kind = PunctualKind::kPoint;
  l.position = {0.4f, 0.6f, 0.5f};
  l.intensity = {2.0f, 1.0f, 0.5f};
  s.lights.push_back(l);
  VplGenerationParams p;
  p.vpl_count = 5000;
  p.bounces = 1;
  VplStats st;
  const std::vector<Vpl> vpls = Collect(s, p, &st);
  ASSERT_EQ(st.vpls_per_bounce[0], 1u);
  double direct[3] = {0, 0, 0};
  std::size_t isotropic = 0;
  for (const Vpl& v : vpls)
    if (VplKindOf(v.normal) == VplKind::kIsotropic) {
      ++isotropic;
      for (int c = 0; c < 3; ++c) direct[c] += v.energy[c];
      EXPECT_EQ(v.position[0], 0.4f);
    }
  EXPECT_EQ(isotropic, 1u);
  for (int c = 0; c < 3; ++c) {
    const double four_pi_i = 4.0 * kPiD * l.intensity[c];
    EXPECT_NEAR(direct[c], four_pi_i, 1e-6 * four_pi_i);
    // One emitter, closed box: every path carries 4πI / N exactly, so bounce 1 is ρ · 4πI.
    EXPECT_NEAR(st.power_per_bounce[1][c], rho * four_pi_i, 1e-3 * four_pi_i);
  }
  // Bounces 0: the light alone.
  p.bounces = 0;
  const std::vector<Vpl> only = Collect(s, p, &st);
  ASSERT_EQ(only.size(), 1u);
  EXPECT_EQ(st.paths, 0u);
}

// A spot in the closed box: the direct VPL carries I · SpotSolidAngle; bounce 1 carries ρ times
// that in expectation. Per path X = I · falloff · 2π(1 - cos_outer) / N ∈ [0, I 2π(1-co) / N],
// so σ(T_1) <= ρ I 2π(1 - co) / sqrt(N); we allow 5 of those.
TEST(VplGeneration, SpotAndDirectionalPowers) {
  const float rho = 0.5f;
  Scene s;
  s.materials = {Diffuse(rho)};
  AddClosedCube(s);
  PunctualLight spot;
  spot.kind = PunctualKind::kSpot;
  spot.position = {0.5f, 0.8f, 0.5f};
  spot.direction = {0, -1, 0};
  spot.intensity = {3.0f, 3.0f, 3.0f};
  spot.inner_cone = 0.25f;
  spot.outer_cone = 0.5f;  // reaches the floor only: 0.8 tan 0.5 < 0.5
  s.lights.push_back(spot);
  VplGenerationParams p;
  p.vpl_count = 8000;
  p.bounces = 1;
  VplStats st;
  std::vector<Vpl> vpls = Collect(s, p, &st);
  const float co = std::cos(0.5f), ci = std::cos(0.25f);
  const double power = 3.0 * SpotSolidAngle(co, ci);
  ASSERT_EQ(VplKindOf(vpls[0].normal), VplKind::kSpot);
  EXPECT_NEAR(vpls[0].energy[0], power, 1e-5 * power);
  EXPECT_NEAR(vpls[0].normal[0] - 3.0f, co, 1e-6);
  EXPECT_NEAR(vpls[0].normal[1], ci, 1e-6);
  const double sigma = rho * 3.0 * 2.0 * kPiD * (1.0 - co) / std::sqrt(double(st.paths));
  EXPECT_NEAR(st.power_per_bounce[1][0], rho * power, 5 * sigma);
  // Spot VPLs land inside the cone on the floor.
  for (std::size_t i = 1; i < vpls.size(); ++i) {
    ASSERT_NEAR(vpls[i].position[1], 0.0f, 1e-6f);
    const glm::vec3 d =
        glm::normalize(glm::vec3(vpls[i].position[0], 0, vpls[i].position[2]) - spot.position);
    ASSERT_GE(-d.y, co - 1e-4f);
  }

  // A directional light from above onto the box from outside: the disc of radius r (the
  // bounding sphere, r = √3/2) carries E·πr²; the box's top face (1 m²) intercepts a fraction
  // q = 1 / (πr²) of the paths, so bounce 1 is E·ρ·1 m² with σ = E ρ πr² sqrt(q(1-q)/N).
  Scene d;
  d.materials = {Diffuse(rho)};
  AddClosedCube(d);
  PunctualLight sun;
  sun.kind = PunctualKind::kDirectional;
  sun.direction = {0, -1, 0};
  sun.intensity = {2.0f, 2.0f, 2.0f};
  d.lights.push_back(sun);
  vpls = Collect(d, p, &st);
  const double r = std::sqrt(3.0) / 2, disc = kPiD * r * r;
  ASSERT_EQ(VplKindOf(vpls[0].normal), VplKind::kDirectional);
  EXPECT_NEAR(vpls[0].energy[0], 2.0 * disc, 1e-5 * disc);
  EXPECT_NEAR(vpls[0].normal[2], disc, 1e-5 * disc);
  EXPECT_GT(vpls[0].position[1], 0.5f + r);  // the disc is outside the scene
  const double q = 1.0 / disc;
  const double sd = 2.0 * rho * disc * std::sqrt(q * (1 - q) / double(st.paths));
  EXPECT_NEAR(st.power_per_bounce[1][0], 2.0 * rho, 5 * sd);
  for (std::size_t i = 1; i < vpls.size(); ++i) {
    ASSERT_NEAR(vpls[i].position[1], 1.0f, 1e-6f);
    ASSERT_NEAR(vpls[i].normal[1], 1.0f, 1e-6f);
  }
}

TEST(VplGeneration, SceneWithoutEmittersOrCountGivesNothing) {
  Scene s;
  s.materials = {Diffuse(0.5f)};
  AddClosedCube(s);
  VplGenerationParams p;
  VplStats st;
  EXPECT_TRUE(Collect(s, p, &st).empty());
  EXPECT_EQ(st.paths, 0u);
  const Scene box = WhiteBox(0.5f);
  p.vpl_count = 0;
  EXPECT_TRUE(Collect(box, p, &st).empty());
  Scene bad = WhiteBox(0.5f);
  bad.triangles[0].material = 99;
  p.vpl_count = 10;
  EXPECT_THROW(Collect(bad, p), Error);
}

}  // namespace
}  // namespace ooc::prep
