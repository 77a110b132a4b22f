// Closest hits against the two-level geometry, chunk by chunk (chunk_tracer.h). Factored out of
// primary visibility so the VPL tracer's wavefronts use the same, bit-identical intersection.
#include "ooc/prep/geometry/chunk_tracer.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <glm/geometric.hpp>
#include <thread>

#include "ooc/format/error.h"

namespace ooc::prep {
namespace {

// Slab test of a ray against a box, returning the entry distance; the interval is widened by a
// few ulps so a ray grazing a box face is never lost to rounding.
bool HitBox(const glm::vec3& o, const glm::vec3& inv, const float lo[3], const float hi[3], float tmax,
            float* tnear) {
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

// Möller–Trumbore in double precision (both faces): t, and barycentrics of v1 and v2. The
// inclusive edge tests in double make shared edges watertight in practice (closed rooms do not
// leak light paths).
bool HitTriangle(const glm::vec3& o, const glm::vec3& d, const layout::Triangle& tri, float tmax,
                 float* t_out, float* u_out, float* v_out) {
  const glm::dvec3 p0(tri.v0[0], tri.v0[1], tri.v0[2]), p1(tri.v1[0], tri.v1[1], tri.v1[2]),
      p2(tri.v2[0], tri.v2[1], tri.v2[2]);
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
  if (!(t > 0.0) || !(t <= tmax)) return false;  // t == tmax: the caller's tie rule decides
  *t_out = float(t);
  *u_out = float(u);
  *v_out = float(v);
  return true;
}

glm::vec3 Inverse(const glm::vec3& d) { return glm::vec3(1.0f / d.x, 1.0f / d.y, 1.0f / d.z); }

}  // namespace

bool AnyRayEntersBox(const Bounds3& box, std::span<const glm::vec3> origins, std::span<const glm::vec3> dirs,
                     std::span<const ClosestHit> hits) {
  if (box.empty()) return false;
  const bool shared_origin = origins.size() == 1;
  for (std::size_t r = 0; r < dirs.size(); ++r) {
    float tn;
    if (HitBox(shared_origin ? origins[0] : origins[r], Inverse(dirs[r]), box.lo, box.hi, hits[r].t, &tn))
      return true;
  }
  return false;
}

bool TraceChunkClosestHits(const GeometryChunk& chunk, std::span<const glm::vec3> origins,
                           std::span<const glm::vec3> dirs, std::span<ClosestHit> hits, unsigned threads,
                           std::span<std::uint8_t> updated) {
  OOC_CHECK(hits.size() == dirs.size() && (origins.size() == 1 || origins.size() == dirs.size()));
  OOC_CHECK(updated.empty() || updated.size() == dirs.size());
  if (chunk.nodes.empty() || dirs.empty()) return false;
  if (threads == 0) threads = std::max(1u, std::min(std::thread::hardware_concurrency(), 8u));
  threads = unsigned(std::min<std::size_t>(threads, std::max<std::size_t>(1, dirs.size() / 256)));
  const bool shared_origin = origins.size() == 1;
  std::atomic<bool> entered{false};
  // The top level: a ray enters the chunk's SBVH only if it hits the chunk's box nearer than
  // its closest hit so far. (A front-to-back order, nearer slot first and subtrees beyond the
  // closest hit skipped, was slower on the bunny-box's primary rays: 0.52 against 0.35 s.)
  auto work = [&](unsigned part) {
    const std::size_t r0 = dirs.size() * part / threads, r1 = dirs.size() * (part + 1) / threads;
    std::uint32_t stack[128];
    for (std::size_t r = r0; r < r1; ++r) {
      const glm::vec3& o = shared_origin ? origins[0] : origins[r];
      const glm::vec3& d = dirs[r];
      const glm::vec3 inv = Inverse(d);
      ClosestHit& h = hits[r];
      float tn;
      if (!HitBox(o, inv, chunk.bounds.lo, chunk.bounds.hi, h.t, &tn)) continue;
      entered.store(true, std::memory_order_relaxed);
      bool closer = false;
      std::uint32_t sp = 0;
      stack[sp++] = 0;
      while (sp > 0) {
        const layout::BvhNode& node = chunk.nodes[stack[--sp]];
        const float* lo[2] = {node.lo0, node.lo1};
        const float* hi[2] = {node.hi0, node.hi1};
        for (int k = 0; k < 2; ++k) {
          if (node.child[k] == layout::kInvalidIndex && node.count[k] == 0) continue;
          if (!HitBox(o, inv, lo[k], hi[k], h.t, &tn)) continue;
          if (node.count[k] == 0) {
            OOC_CHECK(sp < 128);  // SBVH depth is capped at 48 (sbvh.cpp)
            stack[sp++] = node.child[k];
            continue;
          }
          for (std::uint32_t i = 0; i < node.count[k]; ++i) {
            const layout::Triangle& tri = chunk.triangles[chunk.refs[node.child[k] + i]];
            float t, u, v;
            // Equal distances go to the lower prim id (HitTriangle accepts t == h.t), so the
            // hit does not depend on the order of the triangles, leaves or chunks.
            if (HitTriangle(o, d, tri, h.t, &t, &u, &v) &&
                (t < h.t || (t == h.t && h.hit() && tri.prim_id < h.prim))) {
              h.t = t;
              h.prim = tri.prim_id;
              h.u = u;
              h.v = v;
              closer = true;
            }
          }
        }
      }
      if (closer && !updated.empty()) updated[r] = 1;
    }
  };
  std::vector<std::thread> pool;
  for (unsigned t = 1; t < threads; ++t) pool.emplace_back(work, t);
  work(0);
  for (auto& th : pool) th.join();
  return entered;
}

std::size_t TraceClosestHits(const GeometryChunkSource& geometry, std::span<const glm::vec3> origins,
                             std::span<const glm::vec3> dirs, std::span<ClosestHit> hits, unsigned threads) {
  std::fill(hits.begin(), hits.end(), ClosestHit{});
  std::size_t loaded = 0;
  for (std::size_t c = 0; c < geometry.chunk_count(); ++c) {
    if (!AnyRayEntersBox(geometry.ChunkBounds(c), origins, dirs, hits)) continue;
    const GeometryChunk chunk = geometry.Load(c);
    TraceChunkClosestHits(chunk, origins, dirs, hits, threads);
    ++loaded;
  }
  return loaded;
}

}  // namespace ooc::prep
