// Primary visibility traced chunk by chunk through the SBVHs gives the same closest hits as a
// brute-force test against every triangle of the scene.
#include "ooc/prep/view/primary_visibility.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <glm/geometric.hpp>
#include <limits>
#include <random>

#include "ooc/prep/geometry/embree_device.h"
#include "ooc/prep/geometry/sbvh.h"

namespace ooc::prep {
namespace {

TEST(PrimaryVisibility, ChunkedSbvhTraceMatchesBruteForce) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> pos(-1.0f, 1.0f), size(0.05f, 0.4f);
  Scene scene;
  scene.materials.push_back(layout::Material{{0.5f, 0.5f, 0.5f}, 1.0f, {0, 0, 0}, 0, {0, 0, 0}, 0});
  for (int i = 0; i < 600; ++i) {
    SceneTriangle t;
    const glm::vec3 c(pos(rng), pos(rng), pos(rng));
    for (auto& p : t.p) p = c + glm::vec3(pos(rng), pos(rng), pos(rng)) * size(rng);
    scene.triangles.push_back(t);
  }
  Camera cam;
  cam.eye = {0.3f, 0.2f, 4.0f};
  cam.target = {0, 0, 0};
  cam.fov_deg = 40;
  PrimaryVisibility chunked(cam, 40, 30, {});
  EmbreeDevice device;
  // Three chunks of 200 triangles, each with its own SBVH, traced in turn.
  for (int c = 0; c < 3; ++c) {
    std::vector<layout::Triangle> tris;
    for (int i = 200 * c; i < 200 * (c + 1); ++i) {
      layout::Triangle t{};
      for (int k = 0; k < 3; ++k) {
        t.v0[k] = scene.triangles[i].p[0][k];
        t.v1[k] = scene.triangles[i].p[1][k];
        t.v2[k] = scene.triangles[i].p[2][k];
      }
      t.prim_id = std::uint32_t(i);
      tris.push_back(t);
    }
    chunked.TraceChunk(ConstructSbvh(device.get(), tris), ShadingChunk{});
  }
  PrimaryStats st;
  const auto samples = chunked.Samples(scene.materials, TextureStore{}, &st);
  EXPECT_EQ(st.rays, 40u * 30u);
  EXPECT_EQ(st.chunks_traced, 3u);
  ASSERT_GT(samples.size(), 200u);

  // Brute force in double precision: the closest triangle along each pixel's centre ray.
  std::size_t k = 0, agree = 0, expected_hits = 0;
  for (std::uint32_t py = 0; py < 30; ++py)
    for (std::uint32_t px = 0; px < 40; ++px) {
      const glm::dvec3 d = glm::normalize(glm::dvec3(CameraRayDirection(cam, 40, 30, px + 0.5f, py + 0.5f)));
      const glm::dvec3 o(cam.eye);
      double best = 1e300;
      int best_i = -1;
      for (int i = 0; i < int(scene.triangles.size()); ++i) {
        const glm::dvec3 p0(scene.triangles[i].p[0]), e1 = glm::dvec3(scene.triangles[i].p[1]) - p0,
                                                      e2 = glm::dvec3(scene.triangles[i].p[2]) - p0;
        const glm::dvec3 pv = glm::cross(d, e2);
        const double det = glm::dot(e1, pv);
        if (det == 0) continue;
        const glm::dvec3 tv = o - p0;
        const double u = glm::dot(tv, pv) / det, v = glm::dot(d, glm::cross(tv, e1)) / det;
        const double t = glm::dot(e2, glm::cross(tv, e1)) / det;
        if (u >= 0 && v >= 0 && u + v <= 1 && t > 0 && t < best) {
          best = t;
          best_i = i;
        }
      }
      if (best_i < 0) continue;
      ++expected_hits;
      if (k < samples.size() && samples[k].pixel == py * 40 + px) {
        const auto& s = samples[k++];
        const glm::dvec3 hit = o + best * d;
        const double err = glm::length(glm::dvec3(s.position[0], s.position[1], s.position[2]) - hit);
        if (err < 1e-4) ++agree;
      }
    }
  EXPECT_EQ(samples.size(), expected_hits);
  EXPECT_EQ(agree, expected_hits);
}

// A square in front of a backdrop, its edges 0.3 pixel into their pixels, seen by a 32 × 32 view.
// Every pixel the square's outline crosses (the 60 of a 16 × 16 ring) keeps its 16 stratified
// samples, every other pixel one centre sample of weight 1, and the square's box-filtered
// coverage is its projected area, which one centre sample per pixel misses by 17 pixels.
class AdaptiveSpp : public testing::TestWithParam<std::uint32_t> {};

TEST_P(AdaptiveSpp, RefinesExactlyThePixelsTheOutlineCrosses) {
  const std::uint32_t square_material = GetParam();  // 0: the backdrop's, found by depth alone
  constexpr std::uint32_t kRes = 32;
  constexpr float kHalfWidthPixels = 7.3f, kDepth = 3.5f;
  Camera cam;
  cam.eye = {0, 0, 4};
  cam.target = {0, 0, 0};
  cam.fov_deg = 40;
  const float t = std::tan(0.5f * 40.0f * 3.14159265f / 180.0f);
  const float s = kHalfWidthPixels / (0.5f * kRes) * kDepth * t;  // world half-size at z = 0.5
  Scene scene;
  for (int m = 0; m < 2; ++m)
    scene.materials.push_back(layout::Material{{0.5f, 0.5f, 0.5f}, 1.0f, {0, 0, 0}, 0, {0, 0, 0}, 0});
  auto quad = [&](float h, float z, std::uint32_t material) {
    const glm::vec3 a(-h, -h, z), b(h, -h, z), c(h, h, z), d(-h, h, z);
    scene.triangles.push_back({{a, b, c}, material, {}});
    scene.triangles.push_back({{a, c, d}, material, {}});
  };
  quad(10.0f, 0.0f, 0);
  quad(s, 0.5f, square_material);
  std::vector<layout::Triangle> tris;
  for (std::uint32_t i = 0; i < scene.triangles.size(); ++i) {
    layout::Triangle tri{};
    for (int k = 0; k < 3; ++k) {
      tri.v0[k] = scene.triangles[i].p[0][k];
      tri.v1[k] = scene.triangles[i].p[1][k];
      tri.v2[k] = scene.triangles[i].p[2][k];
    }
    tri.prim_id = i;
    tris.push_back(tri);
  }
  EmbreeDevice device;
  const GeometryChunk chunk = ConstructSbvh(device.get(), tris);
  auto coverage = [&](const PixelSampling& sampling, PrimaryStats& st, std::vector<int>& per_pixel) {
    PrimaryVisibility pv(cam, kRes, kRes, sampling);
    pv.TraceChunk(chunk, ShadingChunk{});
    if (pv.AddRefinementRays(TextureStore{}) > 0) pv.TraceChunk(chunk, ShadingChunk{});
    const auto samples = pv.Samples(scene.materials, TextureStore{}, &st);
    std::vector<double> weight(kRes * kRes, 0.0);
    per_pixel.assign(kRes * kRes, 0);
    double area = 0;
    for (const auto& smp : samples) {
      weight[smp.pixel] += smp.weight;
      ++per_pixel[smp.pixel];
      if (smp.position[2] > 0.25f) area += smp.weight;
    }
    for (std::uint32_t p = 0; p < kRes * kRes; ++p) EXPECT_NEAR(weight[p], 1.0, 1e-6) << "pixel " << p;
    return area;
  };
  PrimaryStats centre_stats, adaptive_stats;
  std::vector<int> centre_count, adaptive_count;
  const double exact = 4.0 * kHalfWidthPixels * kHalfWidthPixels;  // 213.16 pixels
  const double centre = coverage({1, false, 1}, centre_stats, centre_count);
  PixelSampling one_pass{16, true, 1};
  one_pass.refine_from_centres = false;
  const double adaptive = coverage(one_pass, adaptive_stats, adaptive_count);
  EXPECT_EQ(centre, 196.0);  // the 14 × 14 pixel centres inside
  EXPECT_NEAR(adaptive, exact, 1.5);
  EXPECT_EQ(adaptive_stats.rays, 17u * kRes * kRes);
  EXPECT_EQ(adaptive_stats.refined_pixels, 60u);
  for (std::uint32_t y = 0; y < kRes; ++y)
    for (std::uint32_t x = 0; x < kRes; ++x) {
      const bool ring = x >= 8 && x <= 23 && y >= 8 && y <= 23 && (x == 8 || x == 23 || y == 8 || y == 23);
      EXPECT_EQ(adaptive_count[y * kRes + x], ring ? 16 : 1) << x << "," << y;
    }
  // Two passes (the default): the centre hits pick the candidates, and the outline lies between
  // the centres of the ring and those of the ring inside it (0.3 pixel in: 8.5 | 8.7 | 9.5), so
  // both rings' jittered rays are traced after the centres, 16² - 12² = 112 pixels; their own
  // rays then refine the same 60 pixels as one pass, with the same samples.
  PrimaryStats two_stats;
  std::vector<int> two_count;
  EXPECT_EQ(coverage({16, true, 1}, two_stats, two_count), adaptive);
  EXPECT_EQ(two_stats.refine_candidates, 112u);
  EXPECT_EQ(two_stats.refined_pixels, 60u);
  EXPECT_EQ(two_stats.rays, kRes * kRes + 16u * 112);
  EXPECT_EQ(two_count, adaptive_count);
}

INSTANTIATE_TEST_SUITE_P(ByMaterialOrDepth, AdaptiveSpp, testing::Values(1u, 0u));

// An emitting square in front of a backdrop, its edges 0.06 pixel into their pixels: a sliver
// that the 16 stratified samples of --spp 16 get all or nothing of (each of the 4 strata along
// the edge sees it with probability 0.24). With the coverage rays of AddEmitterCoverageRays,
// every pixel's emitter weight (what the shade multiplies the emitted radiance by) is the
// square's exact coverage of the pixel to 1/32 (measured: at most 0.009), and the weights of
// every pixel still sum to 1; without them the sliver pixels are off by up to 0.128 and the
// errors' sum over the outline is 1.86 pixels (0.10 with them). Adaptive and not.
class EmitterCoverage : public testing::TestWithParam<bool> {};

TEST_P(EmitterCoverage, WeightsTheEmitterEdgesByTheirCoverage) {
  const bool adaptive = GetParam();
  constexpr std::uint32_t kRes = 24;
  constexpr float kHalfWidthPixels = 5.06f, kDepth = 3.5f;
  Camera cam;
  cam.eye = {0, 0, 4};
  cam.target = {0, 0, 0};
  cam.fov_deg = 40;
  const float t = std::tan(0.5f * 40.0f * 3.14159265f / 180.0f);
  const float s = kHalfWidthPixels / (0.5f * kRes) * kDepth * t;  // world half-size at z = 0.5
  Scene scene;
  scene.materials.push_back(layout::Material{{0.5f, 0.5f, 0.5f}, 1.0f, {0, 0, 0}, 0, {0, 0, 0}, 0});
  scene.materials.push_back(
      layout::Material{{0.5f, 0.5f, 0.5f}, 1.0f, {0, 0, 0}, layout::kMaterialEmissive, {10, 10, 10}, 0});
  auto quad = [&](float h, float z, std::uint32_t material) {
    const glm::vec3 a(-h, -h, z), b(h, -h, z), c(h, h, z), d(-h, h, z);
    scene.triangles.push_back({{a, b, c}, material, {}});  // facing the eye (+z)
    scene.triangles.push_back({{a, c, d}, material, {}});
  };
  quad(10.0f, 0.0f, 0);
  quad(s, 0.5f, 1);
  std::vector<layout::Triangle> tris;
  for (std::uint32_t i = 0; i < scene.triangles.size(); ++i) {
    layout::Triangle tri{};
    for (int k = 0; k < 3; ++k) {
      tri.v0[k] = scene.triangles[i].p[0][k];
      tri.v1[k] = scene.triangles[i].p[1][k];
      tri.v2[k] = scene.triangles[i].p[2][k];
    }
    tri.prim_id = i;
    tri.material = scene.triangles[i].material;
    tris.push_back(tri);
  }
  EmbreeDevice device;
  const GeometryChunk chunk = ConstructSbvh(device.get(), tris);
  // The square's exact coverage of pixel (x, y): it spans [12 - 5.06, 12 + 5.06]² in pixels.
  auto exact = [&](std::uint32_t x, std::uint32_t y) {
    auto overlap = [&](float lo) {
      return std::max(0.0f,
                      std::min(lo + 1.0f, 12.0f + kHalfWidthPixels) - std::max(lo, 12.0f - kHalfWidthPixels));
    };
    return double(overlap(float(x))) * double(overlap(float(y)));
  };
  auto worst = [&](bool coverage, PrimaryStats& st, double& outline_error) {
    PrimaryVisibility pv(cam, kRes, kRes, {16, adaptive, 3});
    pv.TraceChunk(chunk, ShadingChunk{});
    EXPECT_EQ(pv.AddRefinementRays(TextureStore{}) > 0, adaptive);
    if (adaptive) pv.TraceChunk(chunk, ShadingChunk{});
    if (coverage) {
      EXPECT_GT(pv.AddEmitterCoverageRays(scene.materials), 0u);
      pv.TraceChunk(chunk, ShadingChunk{});
    }
    const auto samples = pv.Samples(scene.materials, TextureStore{}, &st);
    std::vector<double> weight(kRes * kRes, 0.0), emitter(kRes * kRes, 0.0);
    std::vector<std::uint32_t> count(kRes * kRes, 0);
    for (const auto& smp : samples) {
      EXPECT_LE(++count[smp.pixel], 16u) << "pixel " << smp.pixel;  // at most spp samples
      weight[smp.pixel] += smp.weight;
      if ((smp.material & layout::kSampleMaterialMask) == 1) emitter[smp.pixel] += smp.weight;
    }
    double max_error = 0;
    outline_error = 0;
    for (std::uint32_t y = 0; y < kRes; ++y)
      for (std::uint32_t x = 0; x < kRes; ++x) {
        EXPECT_NEAR(weight[y * kRes + x], 1.0, 1e-6) << x << "," << y;
        const double e = std::abs(emitter[y * kRes + x] - exact(x, y));
        max_error = std::max(max_error, e);
        outline_error += e;
      }
    return max_error;
  };
  PrimaryStats plain_stats, coverage_stats;
  double plain_outline = 0, coverage_outline = 0;
  const double plain = worst(false, plain_stats, plain_outline);
  const double with_coverage = worst(true, coverage_stats, coverage_outline);
  std::printf(
      "emitter weight error: max %.3f -> %.3f, over the outline %.2f -> %.2f pixels; %llu coverage "
      "pixels, %llu samples added\n",
      plain, with_coverage, plain_outline, coverage_outline,
      static_cast<unsigned long long>(coverage_stats.coverage_pixels),
      static_cast<unsigned long long>(coverage_stats.coverage_samples));
  EXPECT_GT(plain, 0.1);
  EXPECT_GT(plain_outline, 1.0);
  EXPECT_LT(with_coverage, 1.0 / 32);
  EXPECT_LT(coverage_outline, 0.2 * plain_outline);
  // The outline's ring of pixels and the ones either side of it (3 x 3 neighbourhoods).
  EXPECT_GE(coverage_stats.coverage_pixels, 4u * 11);
  EXPECT_LE(coverage_stats.coverage_pixels, 4u * 3 * 13);
  EXPECT_EQ(plain_stats.coverage_pixels, 0u);
}

INSTANTIATE_TEST_SUITE_P(AdaptiveOrNot, EmitterCoverage, testing::Bool());

// The clip planes are planes, distances along the viewing direction: a wall perpendicular to it
// at distance 2 (z = 2, the eye at z = 4, a 60° view whose corner rays are 39° off axis) is
// seen whole with a near plane 1 % short of it and not at all 1 % beyond it, which a clip
// sphere of radius near (a t_min along each unit ray) would miss in the corners, where the wall
// is 2.57 away. Behind it, the backdrop at z = -1 is then seen exactly where the scene without
// the wall sees it; a far plane short of the backdrop leaves nothing.
TEST(PrimaryVisibility, NearAndFarClipPlanesCutAlongTheViewingDirection) {
  constexpr std::uint32_t kRes = 24;
  Scene scene;
  scene.materials.push_back(layout::Material{{0.5f, 0.5f, 0.5f}, 1.0f, {0, 0, 0}, 0, {0, 0, 0}, 0});
  scene.materials.push_back(layout::Material{{0.9f, 0.1f, 0.1f}, 1.0f, {0, 0, 0}, 0, {0, 0, 0}, 0});
  auto quad = [](float z, float half, std::uint32_t material, std::uint32_t first_prim) {
    const glm::vec3 c[4] = {{-half, -half, z}, {half, -half, z}, {half, half, z}, {-half, half, z}};
    std::vector<layout::Triangle> tris;
    for (int k = 0; k < 2; ++k) {
      const glm::vec3 p[3] = {c[0], c[1 + k], c[2 + k]};
      layout::Triangle t{};
      for (int i = 0; i < 3; ++i) {
        t.v0[i] = p[0][i];
        t.v1[i] = p[1][i];
        t.v2[i] = p[2][i];
      }
      t.prim_id = first_prim + std::uint32_t(k);
      t.material = material;
      tris.push_back(t);
    }
    return tris;
  };
  EmbreeDevice device;
  const GeometryChunk backdrop = ConstructSbvh(device.get(), quad(-1.0f, 10.0f, 0, 0));
  const GeometryChunk wall = ConstructSbvh(device.get(), quad(2.0f, 5.0f, 1, 2));
  Camera cam;
  cam.eye = {0, 0, 4};
  cam.target = {0, 0, 0};
  cam.fov_deg = 60;
  auto trace = [&](float near, float far, bool with_wall) {
    Camera c = cam;
    c.near_clip = near;
    c.far_clip = far;
    PrimaryVisibility v(c, kRes, kRes, {});
    v.TraceChunk(backdrop, ShadingChunk{});
    if (with_wall) v.TraceChunk(wall, ShadingChunk{});
    return v.Samples(scene.materials, TextureStore{}, nullptr);
  };
  auto count_material = [](const std::vector<layout::SurfaceSample>& samples, std::uint32_t m) {
    return std::count_if(samples.begin(), samples.end(), [&](const layout::SurfaceSample& s) {
      return (s.material & layout::kSampleMaterialMask) == m;
    });
  };
  const float inf = std::numeric_limits<float>::infinity();
  const auto reference = trace(0, inf, false);  // the backdrop alone, from the eye
  ASSERT_EQ(reference.size(), kRes * kRes);
  EXPECT_EQ(count_material(trace(0, inf, true), 1), kRes * kRes);      // unclipped: the wall
  EXPECT_EQ(count_material(trace(1.98f, inf, true), 1), kRes * kRes);  // 1 % short of it
  const auto clipped = trace(2.02f, inf, true);                        // 1 % beyond it
  ASSERT_EQ(clipped.size(), kRes * kRes);
  EXPECT_EQ(count_material(clipped, 1), 0);
  for (std::size_t i = 0; i < clipped.size(); ++i) {
    EXPECT_EQ(clipped[i].pixel, reference[i].pixel);
    for (int k = 0; k < 3; ++k) {
      EXPECT_NEAR(clipped[i].position[k], reference[i].position[k], 1e-5f) << i;
      EXPECT_EQ(clipped[i].normal[k], reference[i].normal[k]) << i;
      EXPECT_NEAR(clipped[i].wo[k], reference[i].wo[k], 1e-6f) << i;
    }
  }
  // Far planes: 1 % short of the backdrop (distance 5) nothing, 1 % beyond it all of it.
  EXPECT_TRUE(trace(2.02f, 4.95f, true).empty());
  EXPECT_EQ(count_material(trace(2.02f, 5.05f, true), 0), kRes * kRes);
  EXPECT_EQ(count_material(trace(0, 4.95f, true), 1), kRes * kRes);  // the wall is nearer
}

}  // namespace
}  // namespace ooc::prep
