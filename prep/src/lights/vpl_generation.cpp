// VPL generation by light tracing from the emitters: the VPLs that OUTOFCORESORTVPL (line 11 of
// Algorithm 1 of the paper) sorts. The light paths are traced as wavefronts against the geometry
// chunks one at a time (chunk_tracer.h), so no acceleration structure over the whole scene is
// built and prep's memory stays bounded by its budgets, not by the scene.
// The conventions (energy, kinds, path count) are in vpl_generation.h and vpl.h.
#include "ooc/prep/lights/vpl_generation.h"

#include <embree3/rtcore.h>

#include <algorithm>
#include <cmath>
#include <exception>
#include <glm/common.hpp>
#include <glm/geometric.hpp>
#include <limits>
#include <string>
#include <thread>

#include "ooc/format/error.h"
#include "ooc/format/log.h"
#include "ooc/prep/geometry/embree_device.h"
#include "ooc/prep/geometry/geometry_chunks.h"
#include "ooc/prep/geometry/sbvh.h"
#include "ooc/prep/lights/owen_sobol.h"

namespace ooc::prep {
namespace {

constexpr double kPiD = 3.14159265358979323846;
constexpr std::uint64_t kPilotPaths = 4096;
constexpr std::uint64_t kBatchPaths = 2048;

std::uint64_t SplitMix64(std::uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

// The numbers of one light path: pair k is its k-th decision (the emitter and the point on it,
// the direction leaving it, then one direction per bounce), an Owen-scrambled Sobol point
// (owen_sobol.h) of the path's index with a seed per (stream, pair), so path i's numbers depend
// only on (seed, i) and the N paths' decisions of each kind are stratified.
class PathSampler {
 public:
  PathSampler() = default;
  PathSampler(std::uint64_t seed, std::uint64_t index)
      : stream_(SplitMix64(seed ^ SplitMix64(index >> 32))), index_(std::uint32_t(index)) {}
  OwenSobolPoint Next() { return OwenSobol2D(index_, std::uint32_t(SplitMix64(stream_ + pair_++))); }

 private:
  std::uint64_t stream_ = 0;  // paths past 2^32 get a fresh scramble per 2^32 of them
  std::uint32_t index_ = 0, pair_ = 0;
};

// A coordinate as a float in [0, 1): rounding to float must not reach 1.
float Unit(double x) { return std::min(float(x), 0x1.fffffep-1f); }

// An orthonormal basis around unit n (Duff et al. 2017).
void Basis(const glm::vec3& n, glm::vec3& t, glm::vec3& b) {
  const float sign = std::copysign(1.0f, n.z);
  const float a = -1.0f / (sign + n.z);
  const float bb = n.x * n.y * a;
  t = glm::vec3(1.0f + sign * n.x * n.x * a, sign * bb, -sign * n.x);
  b = glm::vec3(bb, sign + n.y * n.y * a, -n.y);
}

glm::vec3 SampleCosine(const glm::vec3& n, float u1, float u2) {
  glm::vec3 t, b;
  Basis(n, t, b);
  const float r = std::sqrt(u1), phi = 2.0f * kPi * u2;
  const float z = std::sqrt(std::max(0.0f, 1.0f - u1));
  return glm::normalize(t * (r * std::cos(phi)) + b * (r * std::sin(phi)) + n * z);
}

// A direction with cos θ to `axis` uniform in [cos_max, 1] (the whole sphere for -1).
glm::vec3 SampleCone(const glm::vec3& axis, float cos_max, float u1, float u2) {
  glm::vec3 t, b;
  Basis(axis, t, b);
  const float c = 1.0f - u1 * (1.0f - cos_max);
  const float s = std::sqrt(std::max(0.0f, 1.0f - c * c)), phi = 2.0f * kPi * u2;
  return glm::normalize(t * (s * std::cos(phi)) + b * (s * std::sin(phi)) + axis * c);
}

glm::vec3 ClampNonNegative(const float v[3]) {
  // NaN fails every comparison and becomes 0 too.
  auto f = [](float x) { return x > 0 && std::isfinite(x) ? x : 0.0f; };
  return glm::vec3(f(v[0]), f(v[1]), f(v[2]));
}
double LuminanceOf(const glm::vec3& c) { return 0.2126 * c.x + 0.7152 * c.y + 0.0722 * c.z; }

// Barycentric interpolation can land an ulp outside the triangle; clamping to its box keeps
// every VPL inside the scene bounds the Morton codes quantise in.
glm::vec3 PointOn(const SceneTriangle& t, float b0, float b1, float b2) {
  const glm::vec3 p = t.p[0] * b0 + t.p[1] * b1 + t.p[2] * b2;
  return glm::clamp(p, glm::min(t.p[0], glm::min(t.p[1], t.p[2])),
                    glm::max(t.p[0], glm::max(t.p[1], t.p[2])));
}

Vpl MakeVpl(const glm::vec3& p, const glm::vec3& n, const glm::vec3& e) {
  return Vpl{{p.x, p.y, p.z}, {n.x, n.y, n.z}, {e.x, e.y, e.z}};
}

enum class EmitterType { kTriangle, kPoint, kSpot, kDirectional };

struct Emitter {
  EmitterType type;
  std::uint32_t index;  // triangle or light index
  glm::vec3 power;      // RGB W
  double weight;        // luminance of power
  // Punctual parameters.
  glm::vec3 position{0}, axis{0};
  glm::vec3 intensity{0};  // spot: W/sr
  float cos_outer = -1, cos_inner = 1;
  SceneTriangle triangle{};  // kTriangle: a copy, so paths start without reading the scene's triangles
  DirectionalDisc disc;
  glm::vec3 disc_t{0}, disc_b{0};
};

// One light path in flight between wavefront passes: its numbers and its flux. Its ray
// (origin, direction) lives in the wave's arrays the chunk tracer reads.
struct PathState {
  PathSampler sampler;
  glm::vec3 beta{0};
};

// Host bytes a path in flight takes in a wave: PathState, origin, direction, closest hit, the
// chunk tracer's ray lists, plus slack for the compaction copies.
constexpr std::uint64_t kWaveBytesPerPath =
    sizeof(PathState) + 2 * sizeof(glm::vec3) + sizeof(ClosestHit) + kTraceBytesPerRay + 16;

// Everything a wave needs; read-only while paths are traced.
struct Tracer {
  const Scene* scene;
  const GeometryChunkSource* geometry = nullptr;
  unsigned threads = 0;
  std::vector<Emitter> emitters;
  std::vector<double> cdf;  // over `selectable` emitters: inclusive prefix sums of weights
  std::vector<std::uint32_t> selectable;
  double total_weight = 0;
  std::uint32_t bounces = 0;
  float extent = 1;
  std::uint64_t passes = 0;         // wavefront passes over the geometry
  std::uint64_t chunks_loaded = 0;  // chunk reads over all passes

  float Epsilon(const glm::vec3& p) const {
    const float m = std::max({std::fabs(p.x), std::fabs(p.y), std::fabs(p.z)});
    return 1e-5f * extent + 1e-6f * m;
  }

  // The start of path `index` of stream `seed`: picks the emitter, deposits the direct-light VPL
  // of a triangle emitter (energy × scale), and returns false when the path ends there; else
  // sets its first ray.
  template <typename Deposit>
  bool StartPath(std::uint64_t seed, std::uint64_t index, double scale, PathState& path, glm::vec3& org,
                 glm::vec3& dir, const Deposit& deposit) const {
    path.sampler = PathSampler(seed, index);
    // Pair 0 picks the emitter with u and places the point with u rescaled within the emitter's
    // share of the CDF, and v: the stratification of (u, v) carries over to every emitter.
    const OwenSobolPoint start = path.sampler.Next();
    const double pick = start.u * total_weight;
    std::size_t s = std::size_t(std::upper_bound(cdf.begin(), cdf.end(), pick) - cdf.begin());
    if (s >= cdf.size()) s = cdf.size() - 1;
    const double cdf_lo = s == 0 ? 0.0 : cdf[s - 1];
    double u = std::clamp((pick - cdf_lo) / (cdf[s] - cdf_lo), 0.0, 1.0);
    const Emitter& e = emitters[selectable[s]];
    // Flux carried by the path: power / (selection probability) / N_paths.
    const double inv_p = total_weight / e.weight;
    glm::vec3 beta = e.power * float(inv_p * scale);
    org = glm::vec3(0.0f);
    dir = glm::vec3(0.0f, 0.0f, 1.0f);
    switch (e.type) {
      case EmitterType::kTriangle: {
        const SceneTriangle& tri = e.triangle;
        glm::vec3 n = glm::normalize(glm::cross(tri.p[1] - tri.p[0], tri.p[2] - tri.p[0]));
        const bool two_sided = (scene->materials[tri.material].flags & layout::kMaterialDoubleSided) != 0;
        if (two_sided) {  // the side: the lower or upper half of u, rescaled
          if (u < 0.5) n = -n;
          u = u < 0.5 ? 2.0 * u : 2.0 * u - 1.0;
        }
        const float su = std::sqrt(Unit(u)), u2 = Unit(start.v);
        const float b1 = u2 * su, b2 = 1.0f - su;  // uniform barycentrics (Osada et al.)
        const glm::vec3 p = PointOn(tri, 1.0f - b1 - b2, b1, b2);
        deposit(MakeVpl(p, n, beta), 0u);
        if (bounces == 0) return false;
        const OwenSobolPoint d = path.sampler.Next();
        dir = SampleCosine(n, Unit(d.u), Unit(d.v));
        org = p + n * Epsilon(p);
        break;
      }
      case EmitterType::kPoint: {
        org = e.position;
        const OwenSobolPoint d = path.sampler.Next();
        dir = SampleCone(glm::vec3(0, 0, 1), -1.0f, Unit(d.u), Unit(d.v));
        break;
      }
      case EmitterType::kSpot: {
        org = e.position;
        const OwenSobolPoint d = path.sampler.Next();
        dir = SampleCone(e.axis, e.cos_outer, Unit(d.u), Unit(d.v));
        const float falloff = SpotFalloff(glm::dot(dir, e.axis), e.cos_outer, e.cos_inner);
        // Flux = I · falloff / pdf, pdf = 1 / (2π (1 - cos_outer)); e.power = I · Ω_eff.
        beta = e.intensity * float(falloff * 2.0 * kPiD * (1.0 - double(e.cos_outer)) * inv_p * scale);
        break;
      }
      case EmitterType::kDirectional: {
        const OwenSobolPoint d = path.sampler.Next();
        const float r = e.disc.radius * std::sqrt(Unit(d.u)), phi = 2.0f * kPi * Unit(d.v);
        org = e.disc.centre + e.disc_t * (r * std::cos(phi)) + e.disc_b * (r * std::sin(phi));
        dir = e.axis;
        break;
      }
    }
    path.beta = beta;
    return beta.x > 0 || beta.y > 0 || beta.z > 0;
  }

  // Bounce b of a path whose ray found `hit`: deposits the bounce-b VPL and returns false when the
  // path ends here; else sets its next ray.
  template <typename Deposit>
  bool Scatter(std::uint32_t b, const ClosestHit& hit, PathState& path, glm::vec3& org, glm::vec3& dir,
               const Deposit& deposit) const {
    if (!hit.hit()) return false;
    OOC_CHECK(hit.prim < scene->triangle_count());
    // A copy: a streamed scene reads the hit triangle from its file (scene.h).
    const SceneTriangle tri = scene->triangle(hit.prim);
    const float u = hit.u, v = hit.v, w = 1.0f - u - v;
    const glm::vec3 p = PointOn(tri, w, u, v);
    glm::vec3 ng = glm::cross(tri.p[1] - tri.p[0], tri.p[2] - tri.p[0]);
    const float ng_len = glm::length(ng);
    if (!(ng_len > 0)) return false;  // degenerate triangle: no defined surface
    ng /= ng_len;
    if (glm::dot(ng, dir) > 0) ng = -ng;  // two-sided: face the arriving path
    glm::vec3 ns = tri.n[0] * w + tri.n[1] * u + tri.n[2] * v;
    const float ns_len = glm::length(ns);
    ns = ns_len > 1e-6f ? ns / ns_len : ng;
    if (glm::dot(ns, ng) < 0) ns = -ns;
    // The diffuse colour times the base colour texture at the hit (texture_store.h).
    const glm::vec3 textured =
        scene->textures.AlbedoAt(scene->materials[tri.material], tri.material, InterpolateUv(tri.uv, u, v));
    const glm::vec3 albedo = glm::clamp(textured, glm::vec3(0.0f), glm::vec3(1.0f));
    path.beta *= albedo;  // the power y re-emits (albedo folded into the VPL, see vpl.h)
    if (!(path.beta.x > 0 || path.beta.y > 0 || path.beta.z > 0)) return false;
    deposit(MakeVpl(p, ns, path.beta), b);
    if (b == bounces) return false;
    const OwenSobolPoint d = path.sampler.Next();
    dir = SampleCosine(ns, Unit(d.u), Unit(d.v));
    if (glm::dot(dir, ng) <= 0) return false;  // below the geometric surface
    org = p + ng * Epsilon(p);
    return true;
  }

  // step(i, paths[i], orgs[i], dirs[i], deposit) for i in [0, n), on the threads in blocks; the
  // paths for which it returns true are moved to the front in index order (their count is
  // returned), and the VPLs it deposits go to `deposit` in index order, so the result is that
  // of the serial loop whatever the threads. A block's VPLs wait in per-thread lists (at most
  // kBlockPaths paths a thread, a few VPLs each).
  template <typename Step, typename Deposit>
  std::size_t StepPaths(std::size_t n, std::vector<PathState>& paths, std::vector<glm::vec3>& orgs,
                        std::vector<glm::vec3>& dirs, const Step& step, const Deposit& deposit) const {
    constexpr std::size_t kBlockPaths = 1 << 15;
    const unsigned parts = unsigned(std::clamp<std::size_t>(n / kBlockPaths, 1, std::max(1u, threads)));
    struct Part {
      std::vector<std::pair<Vpl, std::uint32_t>> vpls;
      std::exception_ptr error;
    };
    std::vector<Part> part(parts);
    std::vector<std::uint8_t> keep(std::min(n, parts * kBlockPaths));
    std::size_t kept = 0;
    for (std::size_t first = 0; first < n; first += parts * kBlockPaths) {
      const std::size_t count = std::min(n - first, parts * kBlockPaths);
      auto work = [&](unsigned t) {
        Part& mine = part[t];
        mine.vpls.clear();
        auto local = [&](const Vpl& v, std::uint32_t bounce) { mine.vpls.emplace_back(v, bounce); };
        try {
          for (std::size_t k = count * t / parts; k < count * (t + 1) / parts; ++k) {
            const std::size_t i = first + k;
            keep[k] = step(i, paths[i], orgs[i], dirs[i], local) ? 1 : 0;
          }
        } catch (...) {
          mine.error = std::current_exception();
        }
      };
      std::vector<std::thread> pool;
      for (unsigned t = 1; t < parts; ++t) pool.emplace_back(work, t);
      work(0);
      for (std::thread& th : pool) th.join();
      for (Part& p : part) {
        if (p.error) std::rethrow_exception(p.error);
        for (const auto& [v, bounce] : p.vpls) deposit(v, bounce);
      }
      // kept <= first + k: the moves only overwrite paths already stepped.
      for (std::size_t k = 0; k < count; ++k) {
        if (!keep[k]) continue;
        const std::size_t i = first + k;
        if (kept != i) paths[kept] = paths[i], orgs[kept] = orgs[i], dirs[kept] = dirs[i];
        ++kept;
      }
    }
    return kept;
  }

  // One wave: paths [begin, end) of stream `seed`, traced as wavefronts. All paths of bounce b
  // form one batch of rays, traced against the geometry chunk by chunk (one pass per bounce),
  // then scattered (on the threads, StepPaths). VPLs go to deposit(vpl, bounce) bounce by
  // bounce, each bounce in path order: deterministic for the seed and independent of the
  // thread count.
  template <typename Deposit>
  void TraceWave(std::uint64_t seed, std::uint64_t begin, std::uint64_t end, double scale,
                 const Deposit& deposit) {
    const std::size_t n = std::size_t(end - begin);
    std::vector<PathState> paths(n);
    std::vector<glm::vec3> orgs(n), dirs(n);
    std::size_t live = StepPaths(
        n, paths, orgs, dirs,
        [&](std::size_t i, PathState& path, glm::vec3& org, glm::vec3& dir, const auto& out) {
          return StartPath(seed, begin + i, scale, path, org, dir, out);
        },
        deposit);
    std::vector<ClosestHit> hits;
    for (std::uint32_t b = 1; b <= bounces && live > 0; ++b) {
      paths.resize(live), orgs.resize(live), dirs.resize(live);
      hits.resize(live);
      chunks_loaded += TraceClosestHits(*geometry, orgs, dirs, hits, threads);
      ++passes;
      live = StepPaths(
          live, paths, orgs, dirs,
          [&](std::size_t r, PathState& path, glm::vec3& org, glm::vec3& dir, const auto& out) {
            return Scatter(b, hits[r], path, org, dir, out);
          },
          deposit);
    }
  }
};

// The chunks GenerateVpls traces against when it is given only the scene: the triangles in
// index order, in chunks of kInMemoryChunkTriangles, each with its SBVH.
constexpr std::size_t kInMemoryChunkTriangles = 65536;
InMemoryGeometryChunks ChunksOf(const Scene& scene) {
  std::vector<GeometryChunk> chunks;
  const std::size_t count = std::size_t(scene.triangle_count());
  if (count == 0) return InMemoryGeometryChunks({});
  EmbreeDevice device;
  std::vector<layout::Triangle> records;
  for (std::size_t first = 0; first < count; first += kInMemoryChunkTriangles) {
    records.clear();
    for (std::size_t i = first; i < std::min(count, first + kInMemoryChunkTriangles); ++i)
      records.push_back(MakeSortRecord(scene, i));
    chunks.push_back(ConstructSbvh(device.get(), records));
  }
  return InMemoryGeometryChunks(std::move(chunks));
}

}  // namespace

Bounds3 SceneTriangleBounds(const Scene& scene) { return scene.TriangleBounds(); }

DirectionalDisc DirectionalLightDisc(const Bounds3& scene_bounds, glm::vec3 direction) {
  DirectionalDisc disc;
  const float len = glm::length(direction);
  if (scene_bounds.empty() || !(len > 0)) return disc;
  const glm::vec3 lo(scene_bounds.lo[0], scene_bounds.lo[1], scene_bounds.lo[2]);
  const glm::vec3 hi(scene_bounds.hi[0], scene_bounds.hi[1], scene_bounds.hi[2]);
  const glm::vec3 c = 0.5f * (lo + hi);
  const float r = 0.5f * glm::length(hi - lo);
  disc.radius = r;
  // Outside the bounding sphere with a margin that survives float rounding of large centres.
  const float margin = 0.05f * r + 1e-4f * (glm::length(c) + r);
  disc.centre = c - (direction / len) * (r + margin);
  return disc;
}

Bounds3 VplPositionBounds(const Scene& scene) {
  const Bounds3 tri = SceneTriangleBounds(scene);
  Bounds3 b = tri;
  for (const PunctualLight& l : scene.lights) {
    glm::vec3 p = l.position;
    if (l.kind == PunctualKind::kDirectional) {
      const DirectionalDisc d = DirectionalLightDisc(tri, l.direction);
      if (d.radius <= 0) continue;
      p = d.centre;
    }
    const float q[3] = {p.x, p.y, p.z};
    b.Extend(q);
  }
  return b;
}

VplStats GenerateVpls(const Scene& scene, const VplGenerationParams& params,
                      const std::function<void(const Vpl&, std::uint32_t bounce)>& sink) {
  // Only triangles that emit or are hit matter; without emitters no chunk is ever traced.
  const InMemoryGeometryChunks chunks = ChunksOf(scene);
  return GenerateVpls(scene, chunks, params, sink);
}

VplStats GenerateVpls(const Scene& scene, const GeometryChunkSource& geometry,
                      const VplGenerationParams& params,
                      const std::function<void(const Vpl&, std::uint32_t bounce)>& sink) {
  VplStats stats;
  stats.vpls_per_bounce.assign(params.bounces + 1, 0);
  stats.power_per_bounce.assign(params.bounces + 1, {0, 0, 0});

  Tracer tracer;
  tracer.scene = &scene;
  tracer.geometry = &geometry;
  tracer.threads =
      params.threads ? params.threads : std::max(1u, std::min(std::thread::hardware_concurrency(), 8u));
  tracer.bounces = params.bounces;
  const Bounds3 bounds = SceneTriangleBounds(scene);
  if (!bounds.empty()) {
    tracer.extent = std::max(
        {bounds.hi[0] - bounds.lo[0], bounds.hi[1] - bounds.lo[1], bounds.hi[2] - bounds.lo[2], 1e-30f});
  }

  // The emitters and their powers.
  // The emissive triangles only: a streamed scene keeps them in memory from its import.
  for (const IndexedTriangle& emissive : scene.EmissiveTriangles()) {
    const std::size_t i = std::size_t(emissive.index);
    const SceneTriangle& t = emissive.triangle;
    if (t.material >= scene.materials.size())
      ThrowBadInput("VPL generation: triangle " + std::to_string(i) + " names material " +
                    std::to_string(t.material) + " of " + std::to_string(scene.materials.size()));
    const layout::Material& m = scene.materials[t.material];
    if (!(m.flags & layout::kMaterialEmissive)) continue;
    const glm::vec3 ke = ClampNonNegative(m.emission);
    const double area = 0.5 * double(glm::length(glm::cross(t.p[1] - t.p[0], t.p[2] - t.p[0])));
    const double sides = (m.flags & layout::kMaterialDoubleSided) ? 2.0 : 1.0;
    Emitter e{EmitterType::kTriangle, std::uint32_t(i), ke * float(kPiD * area * sides), 0};
    e.triangle = t;
    e.weight = LuminanceOf(e.power);
    if (!(e.weight > 0) || !std::isfinite(e.weight)) continue;
    tracer.emitters.push_back(e);
    ++stats.emissive_triangles;
  }
  std::vector<Vpl> punctual_vpls;
  for (std::size_t i = 0; i < scene.lights.size(); ++i) {
    const PunctualLight& l = scene.lights[i];
    Emitter e{EmitterType::kPoint, std::uint32_t(i), glm::vec3(0), 0};
    e.position = l.position;
    const glm::vec3 intensity = ClampNonNegative(&l.intensity.x);
    Vpl vpl = MakeVpl(l.position, glm::vec3(0), glm::vec3(0));
    if (l.kind != PunctualKind::kPoint) {
      const float len = glm::length(l.direction);
      if (!(len > 0) || !std::isfinite(len))
        ThrowBadInput("VPL generation: light " + std::to_string(i) + " has no direction");
      e.axis = l.direction / len;
    }
    switch (l.kind) {
      case PunctualKind::kPoint:
        e.power = intensity * float(4.0 * kPiD);
        break;
      case PunctualKind::kSpot: {
        e.type = EmitterType::kSpot;
        const float outer = std::clamp(l.outer_cone, 0.0f, kPi);
        const float inner = std::clamp(l.inner_cone, 0.0f, outer);
        e.cos_outer = std::cos(outer);
        e.cos_inner = std::cos(inner);
        e.intensity = intensity;
        e.power = intensity * SpotSolidAngle(e.cos_outer, e.cos_inner);
        const float axis[3] = {e.axis.x, e.axis.y, e.axis.z};
        EncodeSpotNormal(axis, e.cos_outer, e.cos_inner, vpl.normal);
        break;
      }
      case PunctualKind::kDirectional: {
        e.type = EmitterType::kDirectional;
        e.disc = DirectionalLightDisc(bounds, e.axis);
        const float area = kPi * e.disc.radius * e.disc.radius;
        e.power = intensity * area;
        Basis(e.axis, e.disc_t, e.disc_b);
        const float dir[3] = {e.axis.x, e.axis.y, e.axis.z};
        EncodeDirectionalNormal(dir, area, vpl.normal);
        vpl.position[0] = e.disc.centre.x;
        vpl.position[1] = e.disc.centre.y;
        vpl.position[2] = e.disc.centre.z;
        break;
      }
    }
    e.weight = LuminanceOf(e.power);
    if (!(e.weight > 0) || !std::isfinite(e.weight)) continue;
    vpl.energy[0] = e.power.x;
    vpl.energy[1] = e.power.y;
    vpl.energy[2] = e.power.z;
    punctual_vpls.push_back(vpl);
    tracer.emitters.push_back(e);
    ++stats.punctual_lights;
  }
  for (const Emitter& e : tracer.emitters)
    for (int k = 0; k < 3; ++k) stats.emitted_power[k] += e.power[k];

  // Punctual lights are their own direct-light VPLs.
  auto deposit = [&](const Vpl& v, std::uint32_t bounce) {
    ++stats.vpls;
    ++stats.vpls_per_bounce[bounce];
    for (int k = 0; k < 3; ++k) stats.power_per_bounce[bounce][k] += v.energy[k];
    sink(v, bounce);
  };
  if (params.vpl_count == 0) return stats;
  for (const Vpl& v : punctual_vpls) deposit(v, 0);

  // Without bounces a path from a punctual light yields nothing: draw from triangles only.
  double total = 0;
  for (std::uint32_t i = 0; i < tracer.emitters.size(); ++i) {
    if (params.bounces == 0 && tracer.emitters[i].type != EmitterType::kTriangle) continue;
    total += tracer.emitters[i].weight;
    tracer.selectable.push_back(i);
    tracer.cdf.push_back(total);
  }
  tracer.total_weight = total;
  if (tracer.selectable.empty()) return stats;
  const std::uint64_t remaining =
      params.vpl_count > punctual_vpls.size() ? params.vpl_count - punctual_vpls.size() : 0;
  if (remaining == 0) return stats;

  if (scene.triangle_count() > std::size_t(std::numeric_limits<std::uint32_t>::max()))
    ThrowResourceLimit("VPL generation: " + std::to_string(scene.triangle_count()) +
                       " triangles exceed the 32-bit primitive ids");

  // Pilot: the mean number of VPLs per path, from an independent stream (one wave).
  const std::uint64_t pilot_seed = SplitMix64(params.seed ^ 0x5EEDF00Dull);
  std::uint64_t pilot_vpls = 0;
  tracer.TraceWave(pilot_seed, 0, kPilotPaths, 1.0, [&](const Vpl&, std::uint32_t) { ++pilot_vpls; });
  if (pilot_vpls == 0) {
    LogWarn("VPL generation: no light path reached a surface; only punctual VPLs were made");
    return stats;
  }
  const double mean = double(pilot_vpls) / double(kPilotPaths);
  std::uint64_t n_paths = std::uint64_t(std::llround(double(remaining) / mean));
  n_paths = std::clamp<std::uint64_t>(n_paths, 1, std::max<std::uint64_t>(1, 8 * params.vpl_count));
  stats.paths = n_paths;
  const double scale = 1.0 / double(n_paths);

  // Waves of at most wave_bytes of path state; each wave costs `bounces` passes over the
  // geometry chunks, so the waves are as large as the budget allows.
  const std::uint64_t wave_paths =
      std::max<std::uint64_t>(kPilotPaths, params.wave_bytes / kWaveBytesPerPath);
  Progress progress("VPL paths", n_paths);
  for (std::uint64_t begin = 0; begin < n_paths; begin += wave_paths) {
    const std::uint64_t end = std::min(n_paths, begin + wave_paths);
    tracer.TraceWave(params.seed, begin, end, scale, deposit);
    progress.Set(end);
  }
  stats.passes = tracer.passes;
  stats.chunks_loaded = tracer.chunks_loaded;
  progress.Finish();
  return stats;
}

}  // namespace ooc::prep
