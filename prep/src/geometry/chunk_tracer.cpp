// Closest hits against the two-level geometry, chunk by chunk (chunk_tracer.h). Factored out of
// primary visibility so the VPL tracer's wavefronts use the same, bit-identical intersection.
#include "ooc/prep/geometry/chunk_tracer.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <future>
#include <glm/geometric.hpp>
#include <thread>

#include "ooc/format/error.h"
#include "ooc/prep/geometry/hlbvh.h"

namespace ooc::prep {
namespace {

// Slab test of a ray against a box, returning the entry distance; the interval is widened by a
// few ulps so a ray grazing a box face is never lost to rounding. A ray parallel to a slab
// (inv = ±inf) outside it gets an infinite bound there, which the widening must keep (inf - inf
// would be NaN, and a NaN bound culls nothing); one exactly on a face plane gives NaN (0 · inf)
// and is kept, as a closed slab should.
// The three slabs are computed without branches and tested once: std::max and std::min keep
// their first argument against a NaN, so t0 only grows and t1 only shrinks from slab to slab,
// and the one test at the end says what a test after each slab would (a ray outside one slab
// stays outside); the same floats as testing slab by slab, in fewer instructions.
inline bool HitBox(const glm::vec3& o, const glm::vec3& inv, const float lo[3], const float hi[3], float tmax,
                   float* tnear) {
  float t0 = 0.0f, t1 = tmax;
  for (int k = 0; k < 3; ++k) {
    const float x = (lo[k] - o[k]) * inv[k], y = (hi[k] - o[k]) * inv[k];
    float a = x > y ? y : x, b = x > y ? x : y;  // the swap when a > b (none for a NaN)
    a = std::isinf(a) ? a : a - std::abs(a) * 1e-6f;
    b = std::isinf(b) ? b : b + std::abs(b) * 1e-6f;
    t0 = std::max(t0, a);
    t1 = std::min(t1, b);
  }
  *tnear = t0;
  return t0 <= t1;  // also false for NaN from 0 * inf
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
                           std::span<std::uint8_t> updated, std::span<const std::uint32_t> subset) {
  OOC_CHECK(hits.size() == dirs.size() && (origins.size() == 1 || origins.size() == dirs.size()));
  OOC_CHECK(updated.empty() || updated.size() == dirs.size());
  const std::size_t n = subset.empty() ? dirs.size() : subset.size();
  if (chunk.nodes.empty() || n == 0) return false;
  if (threads == 0) threads = std::max(1u, std::min(std::thread::hardware_concurrency(), 8u));
  threads = unsigned(std::min<std::size_t>(threads, std::max<std::size_t>(1, n / 256)));
  const bool shared_origin = origins.size() == 1;
  std::atomic<bool> entered{false};
  // The top level: a ray enters the chunk's SBVH only if it hits the chunk's box nearer than
  // its closest hit so far. (A front-to-back order, nearer slot first and subtrees beyond the
  // closest hit skipped, was slower on the bunny-box's primary rays: 0.52 against 0.35 s.)
  auto work = [&](unsigned part) {
    const std::size_t i0 = n * part / threads, i1 = n * (part + 1) / threads;
    std::uint32_t stack[128];
    float stack_t[128];  // the entry distance of each stacked node's box
    for (std::size_t j = i0; j < i1; ++j) {
      const std::size_t r = subset.empty() ? j : subset[j];
      OOC_CHECK(r < dirs.size());
      const glm::vec3& o = shared_origin ? origins[0] : origins[r];
      const glm::vec3& d = dirs[r];
      const glm::vec3 inv = Inverse(d);
      ClosestHit& h = hits[r];
      float tn;
      if (!HitBox(o, inv, chunk.bounds.lo, chunk.bounds.hi, h.t, &tn)) continue;
      entered.store(true, std::memory_order_relaxed);
      bool closer = false;
      auto intersect = [&](std::uint32_t first, std::uint32_t count) {
        for (std::uint32_t i = 0; i < count; ++i) {
          const layout::Triangle& tri = chunk.triangles[chunk.refs[first + i]];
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
      };
      // Front to back: of a node's two slots the nearer entry first, leaves intersected at once
      // and inner nodes stacked nearer on top, and a stacked node whose box is entered beyond
      // the closest hit found since is skipped. The entry distance is at most the true one (the
      // widened slabs), so no box holding a hit at or before the closest one is skipped, and the
      // hit is the same as in any order.
      std::uint32_t sp = 0;
      stack[sp] = 0, stack_t[sp] = tn, ++sp;
      while (sp > 0) {
        --sp;
        if (stack_t[sp] > h.t) continue;
        const layout::BvhNode& node = chunk.nodes[stack[sp]];
        const float* lo[2] = {node.lo0, node.lo1};
        const float* hi[2] = {node.hi0, node.hi1};
        float t_slot[2];
        bool in[2];
        for (int k = 0; k < 2; ++k)
          in[k] = !(node.child[k] == layout::kInvalidIndex && node.count[k] == 0) &&
                  HitBox(o, inv, lo[k], hi[k], h.t, &t_slot[k]);
        const int first = in[0] && in[1] && t_slot[1] < t_slot[0] ? 1 : 0;
        int inner[2], inner_count = 0;
        for (int q = 0; q < 2; ++q) {
          const int k = q == 0 ? first : 1 - first;
          if (!in[k]) continue;
          if (node.count[k] == 0) {
            inner[inner_count++] = k;
          } else if (t_slot[k] <= h.t) {
            intersect(node.child[k], node.count[k]);
          }
        }
        for (int q = inner_count - 1; q >= 0; --q) {  // the farther first, so the nearer is popped first
          OOC_CHECK(sp < 128);                        // SBVH depth is capped at 48 (sbvh.cpp)
          stack[sp] = node.child[inner[q]], stack_t[sp] = t_slot[inner[q]], ++sp;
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

namespace {

// A ray as one pass of the tree reads it: copied next to its inverse direction and its closest
// distance so far, so a node's rays lie together in memory and a box test reads one line.
struct PassRay {
  glm::vec3 origin;
  float t;  // hits[r].t, refreshed after each chunk that traced the ray
  glm::vec3 inv;
  std::uint32_t r;  // the ray's index in the caller's arrays
};
static_assert(sizeof(PassRay) + sizeof(std::uint32_t) == kTraceBytesPerRay);

// One pass: rays_[begin, end) of a node are the rays that entered its box. A child's rays are
// partitioned to the front of its parent's range, the others kept behind them for the second
// child (the child's visit reorders only its own front part), so the pass holds one copy of the
// rays however deep the tree.
class ChunkTreePass {
 public:
  ChunkTreePass(const GeometryChunkSource& geometry, std::span<const glm::vec3> origins,
                std::span<const glm::vec3> dirs, std::span<ClosestHit> hits, unsigned threads)
      : geometry_(geometry),
        origins_(origins),
        dirs_(dirs),
        hits_(hits),
        threads_(threads),
        rays_(dirs.size()),
        subset_(dirs.size()) {
    const bool shared_origin = origins.size() == 1;
    for (std::size_t r = 0; r < rays_.size(); ++r)
      rays_[r] =
          PassRay{shared_origin ? origins[0] : origins[r], hits[r].t, Inverse(dirs[r]), std::uint32_t(r)};
    // The tree: the top-level HLBVH over the chunks' boxes (hlbvh.h), whose slot boxes are the
    // exact unions (float min and max) of the boxes below them. HitBox is monotone in a box's
    // faces and in tmax, so a ray that misses a slot's box with its closest hit at some time
    // misses every box below it with any closer hit: the tree only removes rays that the
    // chunk's own box test would skip. Empty boxes, which no ray enters, are left out.
    std::vector<Bounds3> boxes;
    for (std::size_t c = 0; c < geometry.chunk_count(); ++c) {
      const Bounds3 box = geometry.ChunkBounds(c);
      if (box.empty()) continue;
      chunk_of_.push_back(std::uint32_t(c));
      boxes.push_back(box);
    }
    if (!boxes.empty()) tree_ = ConstructHighLevelHlbvh(boxes);
    // The leaves in the order a pass visits them, each with the one after it: the chunk
    // loaded ahead while a chunk is traced.
    next_leaf_.assign(chunk_of_.size(), kNoLeaf);
    if (!tree_.empty()) {
      std::uint32_t last = kNoLeaf;
      LinkLeaves(0, last);
    }
  }

  std::size_t Run() {
    if (!tree_.empty() && !rays_.empty()) Visit(0, 0, rays_.size());
    if (ahead_.valid()) ahead_.get(), ++loaded_ahead_for_nothing_;  // no ray of the pass reached it
    return loaded_ + loaded_ahead_for_nothing_;
  }

 private:
  // rays_[begin, end) entered node n's box (all rays at the root).
  void Visit(std::uint32_t n, std::size_t begin, std::size_t end) {
    const layout::BvhNode& node = tree_[n];
    const float* lo[2] = {node.lo0, node.lo1};
    const float* hi[2] = {node.hi0, node.hi1};
    for (int s = 0; s < 2; ++s) {
      if (node.count[s] == 0 && node.child[s] == layout::kInvalidIndex) continue;  // an empty slot
      const std::size_t entered = Partition(lo[s], hi[s], begin, end);
      if (entered == 0) continue;
      if (node.count[s] == 0)
        Visit(node.child[s], begin, begin + entered);
      else
        TraceChunk(node.child[s], begin, begin + entered);
    }
  }

  void LinkLeaves(std::uint32_t n, std::uint32_t& last) {
    const layout::BvhNode& node = tree_[n];
    for (int s = 0; s < 2; ++s) {
      if (node.count[s] == 0 && node.child[s] == layout::kInvalidIndex) continue;
      if (node.count[s] == 0) {
        LinkLeaves(node.child[s], last);
        continue;
      }
      if (last != kNoLeaf) next_leaf_[last] = node.child[s];
      last = node.child[s];
    }
  }

  // Leaf l's chunk: the one loaded ahead when it is that one, else loaded now. In a pass of at
  // least kLoadAheadRays rays the next leaf's chunk then starts loading on another thread while
  // this one is traced (Load is called from one thread at a time: a load ahead is waited for
  // before the next starts). Nearly every chunk is reached by some ray of so large a pass, so a
  // load ahead is rarely for nothing; a smaller pass loads only the chunks its rays reach.
  GeometryChunk LoadLeaf(std::uint32_t l) {
    GeometryChunk chunk;
    bool have = false;
    if (ahead_.valid()) {
      GeometryChunk loaded = ahead_.get();  // rethrows the load's error
      if (ahead_leaf_ == l)
        chunk = std::move(loaded), have = true;
      else
        ++loaded_ahead_for_nothing_;
    }
    if (!have) chunk = geometry_.Load(chunk_of_[l]);
    const std::uint32_t next = next_leaf_[l];
    if (next != kNoLeaf && rays_.size() >= kLoadAheadRays) {
      ahead_leaf_ = next;
      ahead_ = std::async(std::launch::async, [this, c = chunk_of_[next]] { return geometry_.Load(c); });
    }
    return chunk;
  }

  void TraceChunk(std::uint32_t l, std::size_t begin, std::size_t end) {
    const GeometryChunk chunk = LoadLeaf(l);
    const std::size_t count = end - begin;
    for (std::size_t i = 0; i < count; ++i) subset_[i] = rays_[begin + i].r;
    TraceChunkClosestHits(chunk, origins_, dirs_, hits_, threads_, {},
                          std::span<const std::uint32_t>(subset_).first(count));
    for (std::size_t i = begin; i < end; ++i) rays_[i].t = hits_[rays_[i].r].t;
    ++loaded_;
  }

  // Moves the rays of rays_[begin, end) that enter `box` before their closest hit to the front
  // and returns how many there are. Large ranges are split over the threads, each partitioning
  // its part in place; the parts' entering runs are then rotated together.
  std::size_t Partition(const float lo[3], const float hi[3], std::size_t begin, std::size_t end) {
    const std::size_t n = end - begin;
    const unsigned parts = n >= kParallelRays ? std::max(1u, threads_) : 1u;
    std::vector<std::size_t> entered(parts);
    auto part = [&](unsigned p) {
      const auto first = rays_.begin() + std::ptrdiff_t(begin + n * p / parts);
      const auto last = rays_.begin() + std::ptrdiff_t(begin + n * (p + 1) / parts);
      const auto mid = std::partition(first, last, [&](const PassRay& ray) {
        float tn;
        return HitBox(ray.origin, ray.inv, lo, hi, ray.t, &tn);
      });
      entered[p] = std::size_t(mid - first);
    };
    if (parts == 1) {
      part(0);
      return entered[0];
    }
    std::vector<std::thread> pool;
    for (unsigned p = 1; p < parts; ++p) pool.emplace_back(part, p);
    part(0);
    for (auto& th : pool) th.join();
    std::size_t front = begin + entered[0];
    for (unsigned p = 1; p < parts; ++p) {
      const std::size_t b = begin + n * p / parts;
      std::rotate(rays_.begin() + std::ptrdiff_t(front), rays_.begin() + std::ptrdiff_t(b),
                  rays_.begin() + std::ptrdiff_t(b + entered[p]));
      front += entered[p];
    }
    return front - begin;
  }

  static constexpr std::size_t kParallelRays = 1u << 16;
  static constexpr std::uint32_t kNoLeaf = 0xffffffffu;
  static constexpr std::size_t kLoadAheadRays = std::size_t(1) << 18;

  const GeometryChunkSource& geometry_;
  std::vector<layout::BvhNode> tree_;    // node 0 is the root; a leaf slot names an index of chunk_of_
  std::vector<std::uint32_t> chunk_of_;  // the source's chunk of each non-empty box
  std::span<const glm::vec3> origins_, dirs_;
  std::span<ClosestHit> hits_;
  unsigned threads_;
  std::vector<PassRay> rays_;
  std::vector<std::uint32_t> subset_;     // a leaf's ray indices, as TraceChunkClosestHits takes them
  std::vector<std::uint32_t> next_leaf_;  // per leaf, the leaf a pass visits after it
  std::future<GeometryChunk> ahead_;      // the chunk of leaf ahead_leaf_, loading
  std::uint32_t ahead_leaf_ = kNoLeaf;
  std::size_t loaded_ = 0;                    // chunks traced
  std::size_t loaded_ahead_for_nothing_ = 0;  // chunks loaded ahead that no ray reached
};

}  // namespace

std::size_t TraceClosestHits(const GeometryChunkSource& geometry, std::span<const glm::vec3> origins,
                             std::span<const glm::vec3> dirs, std::span<ClosestHit> hits, unsigned threads) {
  OOC_CHECK(hits.size() == dirs.size() && (origins.size() == 1 || origins.size() == dirs.size()));
  std::fill(hits.begin(), hits.end(), ClosestHit{});
  if (threads == 0) threads = std::max(1u, std::min(std::thread::hardware_concurrency(), 8u));
  return ChunkTreePass(geometry, origins, dirs, hits, threads).Run();
}

}  // namespace ooc::prep
