// Surface samples of a view from its primary rays, traced chunk by chunk (primary_visibility.h).
#include "ooc/prep/view/primary_visibility.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <glm/geometric.hpp>
#include <thread>

#include "ooc/format/error.h"
#include "ooc/prep/view/triangle_shading.h"

namespace ooc::prep {
namespace {

// A counter-based hash (PCG-style output mix): the jitter of a sample depends only on
// (seed, pixel, index), never on thread scheduling.
float Hash01(std::uint64_t seed, std::uint64_t a, std::uint64_t b) {
  std::uint64_t x = seed * 0x9E3779B97F4A7C15ull ^ (a + 0x632BE59BD9B4E019ull) * 0xBF58476D1CE4E5B9ull ^
                    b * 0x94D049BB133111EBull;
  x ^= x >> 31;
  x *= 0xD6E8FEB86659FD93ull;
  x ^= x >> 32;
  return float(x >> 40) * (1.0f / 16777216.0f);
}

// The stratified jittered offset of sample s of a pixel within its g × g grid.
float JitterU(std::uint64_t seed, std::uint32_t pixel, std::uint32_t s, std::uint32_t grid) {
  return (float(s % grid) + Hash01(seed, pixel, 2 * s)) / float(grid);
}
float JitterV(std::uint64_t seed, std::uint32_t pixel, std::uint32_t s, std::uint32_t grid) {
  return (float(s / grid % grid) + Hash01(seed, pixel, 2 * s + 1)) / float(grid);
}

}  // namespace

namespace {

// The camera's frame, computed once per view rather than once per ray (CameraRayDirection's
// arithmetic, unchanged: the same directions bit for bit).
struct CameraFrame {
  CameraFrame(const Camera& c, std::uint32_t width, std::uint32_t height)
      : w(float(width)), h(float(height)) {
    forward = glm::normalize(c.target - c.eye);
    right = glm::normalize(glm::cross(forward, c.up));
    up = glm::cross(right, forward);
    const float t = std::tan(0.5f * c.fov_deg * 3.14159265358979f / 180.0f);
    const float aspect = float(width) / float(height);
    const bool along_x = c.fov_axis == FovAxis::kX || (c.fov_axis == FovAxis::kSmaller && width <= height);
    half_w = along_x ? t : t * aspect;
    half_h = along_x ? t / aspect : t;
  }
  glm::vec3 Direction(float x, float y) const {
    const float sx = (2.0f * x / w - 1.0f) * half_w;
    const float sy = (1.0f - 2.0f * y / h) * half_h;
    return forward + sx * right + sy * up;
  }
  glm::vec3 forward, right, up;
  float w, h, half_w, half_h;
};

// Runs body(first, last) over [0, n) in up to two parts on their own threads (the ray setup of a
// view: 256² pixels at 9 spp are 655 k rays).
template <class Body>
void ParallelRanges(std::size_t n, const Body& body) {
  const unsigned threads = n < 4096 ? 1u : std::max(1u, std::min(std::thread::hardware_concurrency(), 8u));
  std::vector<std::thread> pool;
  for (unsigned t = 1; t < threads; ++t)
    pool.emplace_back([&, t] { body(n * t / threads, n * (t + 1) / threads); });
  body(0, n / threads);
  for (auto& th : pool) th.join();
}

}  // namespace

glm::vec3 CameraRayDirection(const Camera& c, std::uint32_t width, std::uint32_t height, float x, float y) {
  return CameraFrame(c, width, height).Direction(x, y);
}

PrimaryVisibility::PrimaryVisibility(const Camera& camera, std::uint32_t width, std::uint32_t height,
                                     const PixelSampling& sampling)
    : eye_(camera.eye), adaptive_(sampling.adaptive && sampling.spp > 1), keep_uv_(sampling.texture_uv) {
  const std::uint32_t spp = sampling.spp;
  spp_ = spp;
  two_pass_ = adaptive_ && sampling.refine_from_centres;
  // Stratify spp over a g × g grid (g = ceil(sqrt(spp))), one jittered sample per stratum; the
  // adaptive mode's centre ray comes first; in two passes, the centre rays alone, the jittered
  // ones after them (AddRefinementRays).
  const std::uint32_t grid = std::uint32_t(std::ceil(std::sqrt(double(spp))));
  rays_per_pixel_ = two_pass_ ? 1 : spp + (adaptive_ ? 1 : 0);
  const std::size_t n = std::size_t(width) * height * rays_per_pixel_;
  dirs_.resize(n);
  pixels_.resize(n);
  const CameraFrame frame(camera, width, height);
  ParallelRanges(height, [&](std::size_t y0, std::size_t y1) {
    for (std::uint32_t py = std::uint32_t(y0); py < y1; ++py)
      for (std::uint32_t px = 0; px < width; ++px) {
        const std::uint32_t pixel = py * width + px;
        std::size_t r = std::size_t(pixel) * rays_per_pixel_;
        auto add = [&](float u, float v) {
          dirs_[r] = glm::normalize(frame.Direction(float(px) + u, float(py) + v));
          pixels_[r++] = pixel;
        };
        if (spp == 1 || adaptive_) add(0.5f, 0.5f);
        if (spp == 1 || two_pass_) continue;
        for (std::uint32_t s = 0; s < spp; ++s)
          add(JitterU(sampling.seed, pixel, s, grid), JitterV(sampling.seed, pixel, s, grid));
      }
  });
  camera_ = camera;
  width_ = width;
  height_ = height;
  seed_ = sampling.seed;
  primary_rays_ = n;
  InitRays(0);
}

void PrimaryVisibility::InitRays(std::size_t first, bool grow_primary) {
  const std::size_t n = dirs_.size();
  if (grow_primary) {
    hits_.Grow(n - first);
    surfaces_.Grow(n - first);
    if (keep_uv_) uvs_.Grow(n - first);
  } else {
    hits_.Resize(first, n);
    surfaces_.Resize(first, n);
    if (keep_uv_) uvs_.Resize(first, n);
  }
  trace_first_ = first;
  // The clip planes: ray r starts at near / cos θ (its origin moves there, so the tracer's t
  // counts from the plane) and ends at far / cos θ, θ its angle to the viewing direction.
  // Without clipping every ray keeps the eye as its origin and an unbounded t, as before.
  const bool near = camera_.near_clip > 0, far = std::isfinite(camera_.far_clip);
  if (near || far) {
    const glm::vec3 forward = glm::normalize(camera_.target - camera_.eye);
    if (near) origins_.resize(n);
    for (std::size_t r = first; r < n; ++r) {
      const float cos_theta = glm::dot(dirs_[r], forward);
      const float t_near = near ? camera_.near_clip / cos_theta : 0.0f;
      if (near) origins_[r] = eye_ + t_near * dirs_[r];
      if (far) hits_[r].t = std::max(0.0f, camera_.far_clip / cos_theta - t_near);
    }
  }
}

int PrimaryVisibility::EmitterClass(std::span<const layout::Material> materials, std::size_t r) const {
  if (!hits_[r].hit()) return -1;
  const std::uint32_t sample_material = surfaces_[r].material;
  const std::uint32_t material = sample_material & layout::kSampleMaterialMask;
  if (material >= materials.size()) return -1;
  const auto& m = materials[material];
  const bool visible =
      (m.flags & layout::kMaterialEmissive) &&
      (!(sample_material & layout::kSampleBackFace) || (m.flags & layout::kMaterialDoubleSided));
  return visible ? int(material) : -1;
}

std::size_t PrimaryVisibility::AddEmitterCoverageRays(std::span<const layout::Material> materials) {
  if (spp_ < 2 || primary_rays_ != dirs_.size()) return 0;
  OOC_CHECK(!two_pass_ || refined_);  // the jittered rays first: the coverage test reads them
  // Which pixels' rays see an emitter's front, and which see something else (or nothing).
  const std::size_t pixels = std::size_t(width_) * height_;
  std::vector<std::uint8_t> seen(pixels, 0);  // bit 0: an emitter, bit 1: anything else
  for (std::size_t r = 0; r < primary_rays_; ++r) seen[pixels_[r]] |= EmitterClass(materials, r) >= 0 ? 1 : 2;
  coverage_first_.assign(pixels, kNoCoverage);
  const std::uint32_t g = kCoverageGrid;
  const CameraFrame frame(camera_, width_, height_);
  for (std::uint32_t py = 0; py < height_; ++py)
    for (std::uint32_t px = 0; px < width_; ++px) {
      std::uint8_t around = 0;          // the 3 x 3 neighbourhood: an emitter's edge may lie in a
      for (int dy = -1; dy <= 1; ++dy)  // pixel none of whose own rays saw it
        for (int dx = -1; dx <= 1; ++dx) {
          const int x = int(px) + dx, y = int(py) + dy;
          if (x >= 0 && y >= 0 && x < int(width_) && y < int(height_))
            around |= seen[std::size_t(y) * width_ + x];
        }
      if (around != 3) continue;
      const std::uint32_t pixel = py * width_ + px;
      coverage_first_[pixel] = dirs_.size();
      for (std::uint32_t s = 0; s < g * g; ++s) {
        const float u = (float(s % g) + Hash01(seed_ ^ 0xC0FFEE5EEDull, pixel, 2 * s)) / float(g);
        const float v = (float(s / g) + Hash01(seed_ ^ 0xC0FFEE5EEDull, pixel, 2 * s + 1)) / float(g);
        dirs_.push_back(glm::normalize(frame.Direction(float(px) + u, float(py) + v)));
        pixels_.push_back(pixel);
      }
      ++coverage_pixels_;
    }
  const std::size_t added = dirs_.size() - primary_rays_;
  InitRays(primary_rays_);
  return added;
}

bool PrimaryVisibility::CentresDiffer(const std::vector<glm::vec3>& colour, std::size_t a,
                                      std::size_t b) const {
  const ClosestHit &ha = hits_[a], &hb = hits_[b];
  if (ha.hit() != hb.hit()) return true;
  if (!ha.hit()) return false;  // both miss
  if (!colour.empty()) {
    const glm::vec3 &ca = colour[a], &cb = colour[b];
    if (ca.x >= 0.0f && cb.x >= 0.0f) {
      const glm::vec3 d = glm::abs(ca - cb);
      if (d.x > kTextureTolerance || d.y > kTextureTolerance || d.z > kTextureTolerance) return true;
    }
  }
  if (ha.prim == hb.prim) return false;
  const RaySurface &sa = surfaces_[a], &sb = surfaces_[b];
  if (sa.material != sb.material) return true;  // also an emitter's edge, or the other side
  const glm::vec3 &na = sa.geometric_normal, &nb = sb.geometric_normal;
  if (glm::dot(na, nb) < 0.95f) return true;
  const glm::vec3 pa = Origin(a) + ha.t * dirs_[a], pb = Origin(b) + hb.t * dirs_[b];
  const float ta = 0.01f * (origins_.empty() ? ha.t : glm::length(pa - eye_));
  const float tb = 0.01f * (origins_.empty() ? hb.t : glm::length(pb - eye_));
  return std::abs(glm::dot(pb - pa, na)) > ta || std::abs(glm::dot(pa - pb, nb)) > tb;
}

std::size_t PrimaryVisibility::AddRefinementRays(const TextureStore& textures) {
  if (!two_pass_ || refined_) return 0;
  OOC_CHECK(primary_rays_ == dirs_.size() && trace_first_ == 0);
  refined_ = true;
  const std::size_t pixels = std::size_t(width_) * height_;
  // The centre hits' base colours, where they are on a textured material (-1 elsewhere).
  std::vector<glm::vec3> colour;
  if (!textures.empty()) {
    OOC_CHECK(keep_uv_);
    colour.assign(pixels, glm::vec3(-1.0f));
    for (std::size_t r = 0; r < pixels; ++r) {
      const std::uint32_t material = surfaces_[r].material & layout::kSampleMaterialMask;
      if (hits_[r].hit() && textures.HasBaseColor(material))
        colour[r] = textures.BaseColorAt(material, InterpolateUv(uvs_[r].uv, hits_[r].u, hits_[r].v));
    }
  }
  // Each pair of 8-neighbours once (right, and the three below): both are refined where they differ.
  std::vector<std::uint8_t> refine(pixels, 0);
  for (std::uint32_t py = 0; py < height_; ++py)
    for (std::uint32_t px = 0; px < width_; ++px) {
      const std::size_t a = std::size_t(py) * width_ + px;
      const int offsets[4][2] = {{1, 0}, {-1, 1}, {0, 1}, {1, 1}};
      for (const auto& o : offsets) {
        const int x = int(px) + o[0], y = int(py) + o[1];
        if (x < 0 || x >= int(width_) || y >= int(height_)) continue;
        const std::size_t b = std::size_t(y) * width_ + std::size_t(x);
        if ((refine[a] && refine[b]) || !CentresDiffer(colour, a, b)) continue;
        refine[a] = refine[b] = 1;
      }
    }
  refine_first_.assign(pixels, kNoCoverage);
  const std::size_t first = dirs_.size();
  const std::uint32_t grid = std::uint32_t(std::ceil(std::sqrt(double(spp_))));
  const CameraFrame frame(camera_, width_, height_);
  for (std::uint32_t pixel = 0; pixel < pixels; ++pixel) {
    if (!refine[pixel]) continue;
    refine_first_[pixel] = dirs_.size();
    const float px = float(pixel % width_), py = float(pixel / width_);
    for (std::uint32_t s = 0; s < spp_; ++s) {
      dirs_.push_back(glm::normalize(
          frame.Direction(px + JitterU(seed_, pixel, s, grid), py + JitterV(seed_, pixel, s, grid))));
      pixels_.push_back(pixel);
    }
  }
  primary_rays_ = dirs_.size();
  InitRays(first, true);
  return dirs_.size() - first;
}

SurfaceHit SurfaceSampleFromHit(const SceneTriangle& tri, const ClosestHit& h, const glm::vec3& dir) {
  const float b1 = h.u, b2 = h.v, b0 = 1.0f - b1 - b2;
  // Interpolating the vertices keeps the point on the triangle's plane, which the shader's
  // ray offsets rely on (eye + t·d drifts off it at large t).
  const glm::vec3 p = b0 * tri.p[0] + b1 * tri.p[1] + b2 * tri.p[2];
  glm::vec3 ng = glm::normalize(glm::cross(tri.p[1] - tri.p[0], tri.p[2] - tri.p[0]));
  glm::vec3 ns = b0 * tri.n[0] + b1 * tri.n[1] + b2 * tri.n[2];
  const float ns_len = glm::length(ns);
  ns = ns_len > 1e-12f ? ns / ns_len : ng;
  const glm::vec3 wo = -dir;
  std::uint32_t material = tri.material & layout::kSampleMaterialMask;
  if (glm::dot(ng, wo) < 0.0f) {
    ng = -ng;
    material |= layout::kSampleBackFace;
  }
  if (glm::dot(ns, ng) < 0.0f) ns = -ns;
  SurfaceHit out;
  for (int k = 0; k < 3; ++k) {
    out.sample.position[k] = p[k];
    out.sample.normal[k] = ns[k];
    out.sample.wo[k] = wo[k];
  }
  out.sample.material = material;
  out.geometric_normal = ng;
  for (int c = 0; c < 3; ++c) out.uv[c] = tri.uv[c];
  return out;
}

void PrimaryVisibility::TraceChunk(const GeometryChunk& chunk, const ShadingChunk& shading) {
  OOC_CHECK(shading.fields == 0 || shading.triangle_count == chunk.triangles.size());
  // Only the rays not traced yet: all of them, then the emitter coverage rays.
  const std::size_t first = trace_first_, n = dirs_.size() - first;
  const glm::vec3 eye[1] = {eye_};
  const std::span<const glm::vec3> origins = origins_.empty()
                                                 ? std::span<const glm::vec3>(eye)
                                                 : std::span<const glm::vec3>(origins_).subspan(first, n);
  std::vector<std::uint8_t> updated(n, 0);
  if (!TraceChunkClosestHits(chunk, origins, std::span<const glm::vec3>(dirs_).subspan(first, n),
                             hits_.Tail(first), 0, updated))
    return;
  ++chunks_traced_;
  // The rays this chunk took: their surfaces come from its triangles (scene prim id → the
  // chunk's triangle index, whose shading record has the same index).
  std::vector<std::pair<std::uint32_t, std::uint32_t>> by_prim(chunk.triangles.size());
  for (std::size_t i = 0; i < chunk.triangles.size(); ++i)
    by_prim[i] = {chunk.triangles[i].prim_id, std::uint32_t(i)};
  std::sort(by_prim.begin(), by_prim.end());
  for (std::size_t r = first; r < hits_.size(); ++r) {
    if (!updated[r - first]) continue;
    const ClosestHit& h = hits_[r];
    const auto it = std::lower_bound(by_prim.begin(), by_prim.end(), std::make_pair(h.prim, 0u));
    OOC_CHECK(it != by_prim.end() && it->first == h.prim);
    const SurfaceHit hit = SurfaceSampleFromHit(
        ChunkSceneTriangle(chunk.triangles[it->second], shading, it->second), h, dirs_[r]);
    RaySurface& out = surfaces_[r];
    std::copy(hit.sample.position, hit.sample.position + 3, out.position);
    out.material = hit.sample.material;
    std::copy(hit.sample.normal, hit.sample.normal + 3, out.normal);
    out.geometric_normal = hit.geometric_normal;
    if (keep_uv_) std::copy(hit.uv, hit.uv + 3, uvs_[r].uv);
  }
}

bool PrimaryVisibility::AnyRayEnters(const Bounds3& box) const {
  const std::size_t first = trace_first_, n = dirs_.size() - first;
  const glm::vec3 eye[1] = {eye_};
  return AnyRayEntersBox(box,
                         origins_.empty() ? std::span<const glm::vec3>(eye)
                                          : std::span<const glm::vec3>(origins_).subspan(first, n),
                         std::span<const glm::vec3>(dirs_).subspan(first, n), hits_.Tail(first));
}

bool PrimaryVisibility::TextureVaries(const TextureStore& textures, std::size_t centre, std::size_t first,
                                      std::size_t count) const {
  glm::vec3 lo(1e30f), hi(-1e30f);
  for (std::size_t i = 0; i <= count; ++i) {
    const std::size_t r = i == 0 ? centre : first + i - 1;
    const std::uint32_t material = surfaces_[r].material & layout::kSampleMaterialMask;
    if (!textures.HasBaseColor(material)) continue;
    OOC_CHECK(keep_uv_);  // a view with textures keeps the rays' texture coordinates
    const glm::vec3 c = textures.BaseColorAt(material, InterpolateUv(uvs_[r].uv, hits_[r].u, hits_[r].v));
    lo = glm::min(lo, c);
    hi = glm::max(hi, c);
  }
  return hi.x - lo.x > kTextureTolerance || hi.y - lo.y > kTextureTolerance ||
         hi.z - lo.z > kTextureTolerance;
}

bool PrimaryVisibility::PixelIsUniform(const TextureStore& textures, std::size_t centre, std::size_t first,
                                       std::size_t count) const {
  const ClosestHit& h0 = hits_[centre];
  bool same_prim = true;
  for (std::size_t r = first; r < first + count; ++r) {
    if (hits_[r].hit() != h0.hit()) return false;
    same_prim = same_prim && hits_[r].prim == h0.prim;
  }
  if (!h0.hit()) return true;  // all miss
  // A texture edge inside the pixel (only on textured materials: other scenes decide as before).
  if (!textures.empty() && TextureVaries(textures, centre, first, count)) return false;
  if (same_prim) return true;  // one triangle (the eye sees one side)
  // Different triangles: compare what they are, as the rays' surfaces recorded them.
  auto frame = [&](std::size_t r, glm::vec3& p, glm::vec3& ng, std::uint32_t& material) {
    ng = surfaces_[r].geometric_normal;
    p = Origin(r) + hits_[r].t * dirs_[r];
    material = surfaces_[r].material;
  };
  glm::vec3 p0, n0;
  std::uint32_t m0;
  frame(centre, p0, n0, m0);
  const float tolerance = 0.01f * (origins_.empty() ? h0.t : glm::length(p0 - eye_));
  for (std::size_t r = first; r < first + count; ++r) {
    if (hits_[r].prim == h0.prim) continue;
    glm::vec3 p, n;
    std::uint32_t m;
    frame(r, p, n, m);
    if (m != m0 || glm::dot(n, n0) < 0.95f || std::abs(glm::dot(p - p0, n0)) > tolerance) return false;
  }
  return true;
}

std::vector<layout::SurfaceSample> PrimaryVisibility::Samples(
    std::span<const layout::Material> materials, const TextureStore& textures, PrimaryStats* stats,
    std::vector<std::uint32_t>* texture_color) const {
  std::vector<layout::SurfaceSample> samples;
  const bool with_textures = texture_color && !textures.empty();
  OOC_CHECK(!with_textures || keep_uv_);
  if (texture_color) texture_color->clear();
  PrimaryStats st;
  st.rays = primary_rays_;
  st.coverage_rays = dirs_.size() - primary_rays_;
  st.chunks_traced = chunks_traced_;
  auto add = [&](std::size_t r, float weight) {
    if (!hits_[r].hit()) return;
    const RaySurface& surface = surfaces_[r];
    layout::SurfaceSample smp{};
    std::copy(surface.position, surface.position + 3, smp.position);
    smp.material = surface.material;
    std::copy(surface.normal, surface.normal + 3, smp.normal);
    for (int k = 0; k < 3; ++k) smp.wo[k] = -dirs_[r][k];  // as SurfaceSampleFromHit sets it
    smp.pixel = pixels_[r];
    smp.weight = weight;
    samples.push_back(smp);
    const std::uint32_t material = smp.material & layout::kSampleMaterialMask;
    if (with_textures) {
      texture_color->push_back(SampleTextureColor(textures, material, uvs_[r].uv, hits_[r].u, hits_[r].v));
      if (textures.HasBaseColor(material)) ++st.textured_samples;
    }
    ++st.hits;
    OOC_CHECK(material < materials.size());
    const auto& m = materials[material];
    if ((m.flags & layout::kMaterialEmissive) &&
        (!(smp.material & layout::kSampleBackFace) || (m.flags & layout::kMaterialDoubleSided)))
      ++st.emitter_hits;
  };
  std::vector<std::size_t> kept;
  std::vector<float> weights;
  std::vector<std::pair<int, std::uint32_t>> classes;  // (emitter class, coverage rays)
  const std::size_t pixel_count = std::size_t(width_) * height_;
  for (std::uint32_t pixel = 0; pixel < pixel_count; ++pixel) {
    kept.clear();
    const std::size_t first = std::size_t(pixel) * rays_per_pixel_;
    if (two_pass_) {
      const std::size_t rf = refine_first_.empty() ? kNoCoverage : refine_first_[pixel];
      if (rf != kNoCoverage) ++st.refine_candidates;
      // A candidate whose own rays agree keeps its centre, as in one pass (the same rays decide).
      if (rf == kNoCoverage || PixelIsUniform(textures, pixel, rf, spp_)) {
        kept.push_back(pixel);  // the centre ray
      } else {
        ++st.refined_pixels;
        for (std::size_t r = rf; r < rf + spp_; ++r) kept.push_back(r);
      }
    } else if (!adaptive_) {
      for (std::size_t r = first; r < first + rays_per_pixel_; ++r) kept.push_back(r);
    } else if (PixelIsUniform(textures, first, first + 1, rays_per_pixel_ - 1)) {
      kept.push_back(first);  // the centre ray
    } else {
      ++st.refined_pixels;
      for (std::size_t r = first + 1; r < first + rays_per_pixel_; ++r) kept.push_back(r);
    }
    weights.assign(kept.size(), 1.0f / float(kept.size()));
    const std::size_t cov = coverage_first_.empty() ? kNoCoverage : coverage_first_[pixel];
    if (cov != kNoCoverage) {
      // Stratified by what the coverage rays see: each emitter (its material, front side) and
      // the rest get the fraction of the pixel the kCoverageGrid² rays give them, shared by the
      // kept rays of that class; a class no kept ray saw gets its first coverage ray as a sample.
      // The emitted radiance is one value per emitter, so the pixel's emission is then its
      // coverage to 1 / kCoverageGrid², however few of the kept rays saw it.
      constexpr std::uint32_t n = kCoverageGrid * kCoverageGrid;
      classes.clear();
      for (std::size_t r = cov; r < cov + n; ++r) {
        const int c = EmitterClass(materials, r);
        auto it = std::find_if(classes.begin(), classes.end(), [c](const auto& e) { return e.first == c; });
        if (it == classes.end())
          classes.push_back({c, 1});
        else
          ++it->second;
      }
      const std::size_t kept_before = kept.size();
      std::vector<int> kept_class(kept_before);
      for (std::size_t i = 0; i < kept_before; ++i) kept_class[i] = EmitterClass(materials, kept[i]);
      for (const auto& [c, count] : classes) {
        if (std::find(kept_class.begin(), kept_class.end(), c) != kept_class.end()) continue;
        // No kept ray saw class c: its first coverage ray that hit becomes a sample, in place of
        // a ray of the class with the most kept rays when the pixel has spp already (a pixel
        // keeps at most spp samples).
        std::size_t r = cov;
        while (r < cov + n && !(EmitterClass(materials, r) == c && hits_[r].hit())) ++r;
        if (r == cov + n) continue;  // the rest of the pixel is a miss: nothing to shade
        if (kept.size() < spp_) {
          kept.push_back(r);
          kept_class.push_back(c);
          weights.push_back(0.0f);
          ++st.coverage_samples;
          continue;
        }
        std::size_t most = kept.size();
        std::uint32_t most_count = 1;
        for (std::size_t i = 0; i < kept.size(); ++i) {
          const auto k = std::uint32_t(std::count(kept_class.begin(), kept_class.end(), kept_class[i]));
          if (k > most_count) most = i, most_count = k;
        }
        if (most == kept.size()) continue;  // every kept ray is the only one of its class
        kept[most] = r;
        kept_class[most] = c;
        ++st.coverage_samples;
      }
      double total = 0;
      for (std::size_t i = 0; i < kept.size(); ++i) {
        const int c = kept_class[i];
        const auto it =
            std::find_if(classes.begin(), classes.end(), [c](const auto& e) { return e.first == c; });
        // A class the coverage rays did not see gets nothing; the others share their coverage.
        weights[i] = it == classes.end() ? 0.0f
                                         : float(it->second) / float(n) /
                                               float(std::count(kept_class.begin(), kept_class.end(), c));
        total += weights[i];
      }
      // The weights sum to 1 unless a class could not be given a sample (see above).
      if (total > 0)
        for (float& w : weights) w = float(double(w) / total);
      ++st.coverage_pixels;
    }
    for (std::size_t i = 0; i < kept.size(); ++i)
      if (weights[i] > 0.0f) add(kept[i], weights[i]);
  }
  if (texture_color && st.textured_samples == 0) texture_color->clear();
  if (stats) *stats = st;
  return samples;
}

}  // namespace ooc::prep
