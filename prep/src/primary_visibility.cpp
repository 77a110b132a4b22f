#include "ooc/prep/primary_visibility.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <thread>

#include <glm/geometric.hpp>

#include "ooc/format/error.h"

namespace ooc::prep {
namespace {

// A counter-based hash (PCG-style output mix): the jitter of a sample depends only on
// (seed, pixel, index), never on thread scheduling.
float Hash01(std::uint64_t seed, std::uint64_t a, std::uint64_t b) {
  std::uint64_t x = seed * 0x9E3779B97F4A7C15ull ^ (a + 0x632BE59BD9B4E019ull) * 0xBF58476D1CE4E5B9ull ^ b * 0x94D049BB133111EBull;
  x ^= x >> 31;
  x *= 0xD6E8FEB86659FD93ull;
  x ^= x >> 32;
  return float(x >> 40) * (1.0f / 16777216.0f);
}

// Slab test of a ray against a box, returning the entry distance; the interval is widened by a
// few ulps so a ray grazing a box face is never lost to rounding.
bool HitBox(const glm::vec3& o, const glm::vec3& inv, const float lo[3], const float hi[3], float tmax, float* tnear) {
  float t0 = 0.0f, t1 = tmax;
  for (int k = 0; k < 3; ++k) {
    float a = (lo[k] - o[k]) * inv[k], b = (hi[k] - o[k]) * inv[k];
    if (a > b) std::swap(a, b);
    a -= std::abs(a) * 1e-6f;
    b += std::abs(b) * 1e-6f;
    t0 = std::max(t0, a);
    t1 = std::min(t1, b);
    if (!(t0 <= t1)) return false;  // also false for NaN from 0 * inf
  }
  *tnear = t0;
  return true;
}

// Möller–Trumbore in double precision (both faces): t, and barycentrics of v1 and v2.
bool HitTriangle(const glm::vec3& o, const glm::vec3& d, const layout::Triangle& tri, float tmax, float* t_out, float* u_out,
                 float* v_out) {
  const glm::dvec3 p0(tri.v0[0], tri.v0[1], tri.v0[2]), p1(tri.v1[0], tri.v1[1], tri.v1[2]), p2(tri.v2[0], tri.v2[1], tri.v2[2]);
  const glm::dvec3 od(o), dd(d);
  const glm::dvec3 e1 = p1 - p0, e2 = p2 - p0;
  const glm::dvec3 pv = glm::cross(dd, e2);
  const double det = glm::dot(e1, pv);
  if (det == 0.0) return false;
  const double inv = 1.0 / det;
  const glm::dvec3 tv = od - p0;
  const double u = glm::dot(tv, pv) * inv;
  if (u < 0.0 || u > 1.0) return false;
  const glm::dvec3 qv = glm::cross(tv, e1);
  const double v = glm::dot(dd, qv) * inv;
  if (v < 0.0 || u + v > 1.0) return false;
  const double t = glm::dot(e2, qv) * inv;
  if (!(t > 0.0) || !(t < tmax)) return false;
  *t_out = float(t);
  *u_out = float(u);
  *v_out = float(v);
  return true;
}

}  // namespace

glm::vec3 CameraRayDirection(const Camera& c, std::uint32_t width, std::uint32_t height, float x, float y) {
  const glm::vec3 forward = glm::normalize(c.target - c.eye);
  const glm::vec3 right = glm::normalize(glm::cross(forward, c.up));
  const glm::vec3 up = glm::cross(right, forward);
  const float t = std::tan(0.5f * c.fov_deg * 3.14159265358979f / 180.0f);
  const float aspect = float(width) / float(height);
  const bool along_x = c.fov_axis == FovAxis::kX || (c.fov_axis == FovAxis::kSmaller && width <= height);
  const float half_w = along_x ? t : t * aspect;
  const float half_h = along_x ? t / aspect : t;
  const float sx = (2.0f * x / float(width) - 1.0f) * half_w;
  const float sy = (1.0f - 2.0f * y / float(height)) * half_h;
  return forward + sx * right + sy * up;
}

PrimaryVisibility::PrimaryVisibility(const Camera& camera, std::uint32_t width, std::uint32_t height, std::uint32_t spp,
                                     std::uint64_t seed)
    : eye_(camera.eye), spp_(spp) {
  // Stratify spp over a g × g grid (g = ceil(sqrt(spp))), one jittered sample per stratum.
  const std::uint32_t grid = std::uint32_t(std::ceil(std::sqrt(double(spp))));
  const std::size_t n = std::size_t(width) * height * spp;
  dirs_.reserve(n);
  pixels_.reserve(n);
  for (std::uint32_t py = 0; py < height; ++py)
    for (std::uint32_t px = 0; px < width; ++px) {
      const std::uint32_t pixel = py * width + px;
      for (std::uint32_t s = 0; s < spp; ++s) {
        float u = 0.5f, v = 0.5f;
        if (spp > 1) {
          u = (float(s % grid) + Hash01(seed, pixel, 2 * s)) / float(grid);
          v = (float(s / grid % grid) + Hash01(seed, pixel, 2 * s + 1)) / float(grid);
        }
        dirs_.push_back(glm::normalize(CameraRayDirection(camera, width, height, float(px) + u, float(py) + v)));
        pixels_.push_back(pixel);
      }
    }
  hits_.resize(n);
}

void PrimaryVisibility::TraceChunk(const GeometryChunk& chunk) {
  if (chunk.nodes.empty()) return;
  const unsigned threads = std::max(1u, std::min(std::thread::hardware_concurrency(), 8u));
  std::atomic<bool> entered{false};
  // The top level: a ray enters the chunk's SBVH only if it hits the chunk's box nearer than
  // its closest hit so far.
  auto work = [&](unsigned part) {
    const std::size_t r0 = dirs_.size() * part / threads, r1 = dirs_.size() * (part + 1) / threads;
    std::uint32_t stack[128];
    for (std::size_t r = r0; r < r1; ++r) {
      const glm::vec3& d = dirs_[r];
      const glm::vec3 inv(1.0f / d.x, 1.0f / d.y, 1.0f / d.z);
      Hit& h = hits_[r];
      float tn;
      if (!HitBox(eye_, inv, chunk.bounds.lo, chunk.bounds.hi, h.t, &tn)) continue;
      entered.store(true, std::memory_order_relaxed);
      std::uint32_t sp = 0;
      stack[sp++] = 0;
      while (sp > 0) {
        const layout::BvhNode& node = chunk.nodes[stack[--sp]];
        const float* lo[2] = {node.lo0, node.lo1};
        const float* hi[2] = {node.hi0, node.hi1};
        for (int k = 0; k < 2; ++k) {
          if (node.child[k] == layout::kInvalidIndex && node.count[k] == 0) continue;
          if (!HitBox(eye_, inv, lo[k], hi[k], h.t, &tn)) continue;
          if (node.count[k] == 0) {
            OOC_CHECK(sp < 128);  // SBVH depth is capped at 48 (sbvh.cpp)
            stack[sp++] = node.child[k];
            continue;
          }
          for (std::uint32_t i = 0; i < node.count[k]; ++i) {
            const layout::Triangle& tri = chunk.triangles[chunk.refs[node.child[k] + i]];
            float t, u, v;
            if (HitTriangle(eye_, d, tri, h.t, &t, &u, &v) && (t < h.t || (t == h.t && tri.prim_id < h.prim))) {
              h.t = t;
              h.prim = tri.prim_id;
              h.u = u;
              h.v = v;
            }
          }
        }
      }
    }
  };
  std::vector<std::thread> pool;
  for (unsigned t = 1; t < threads; ++t) pool.emplace_back(work, t);
  work(0);
  for (auto& th : pool) th.join();
  if (entered) ++chunks_traced_;
}

std::vector<layout::SurfaceSample> PrimaryVisibility::Samples(const Scene& scene, PrimaryStats* stats) const {
  std::vector<layout::SurfaceSample> samples;
  PrimaryStats st;
  st.rays = dirs_.size();
  st.chunks_traced = chunks_traced_;
  for (std::size_t r = 0; r < dirs_.size(); ++r) {
    const Hit& h = hits_[r];
    if (h.prim == layout::kInvalidIndex) continue;
    const SceneTriangle& tri = scene.triangles[h.prim];
    const float b1 = h.u, b2 = h.v, b0 = 1.0f - b1 - b2;
    // Interpolating the vertices keeps the point on the triangle's plane, which the shader's
    // ray offsets rely on (eye + t·d drifts off it at large t).
    const glm::vec3 p = b0 * tri.p[0] + b1 * tri.p[1] + b2 * tri.p[2];
    glm::vec3 ng = glm::normalize(glm::cross(tri.p[1] - tri.p[0], tri.p[2] - tri.p[0]));
    glm::vec3 ns = b0 * tri.n[0] + b1 * tri.n[1] + b2 * tri.n[2];
    const float ns_len = glm::length(ns);
    ns = ns_len > 1e-12f ? ns / ns_len : ng;
    const glm::vec3 wo = -dirs_[r];
    std::uint32_t material = tri.material & layout::kSampleMaterialMask;
    if (glm::dot(ng, wo) < 0.0f) {
      ng = -ng;
      material |= layout::kSampleBackFace;
    }
    if (glm::dot(ns, ng) < 0.0f) ns = -ns;
    layout::SurfaceSample smp{};
    for (int k = 0; k < 3; ++k) {
      smp.position[k] = p[k];
      smp.normal[k] = ns[k];
      smp.wo[k] = wo[k];
    }
    smp.material = material;
    smp.pixel = pixels_[r];
    smp.weight = 1.0f / float(spp_);
    samples.push_back(smp);
    ++st.hits;
    const auto& m = scene.materials[tri.material];
    if ((m.flags & layout::kMaterialEmissive) && (!(material & layout::kSampleBackFace) || (m.flags & layout::kMaterialDoubleSided)))
      ++st.emitter_hits;
  }
  if (stats) *stats = st;
  return samples;
}

}  // namespace ooc::prep
