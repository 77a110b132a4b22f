// Surface samples of a view: primary visibility from the view's pinhole camera, traced
// against the two-level geometry — the top level is each geometry chunk's box, the low level
// the chunk's SBVH — one chunk at a time, as the view stage reads the chunks back from the
// archive with their shading chunks. So the view needs no in-core acceleration structure over
// the whole scene, and no scene file: `ooc-prep view` adds views to a finished archive.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "ooc/format/chunks.h"
#include "ooc/format/error.h"
#include "ooc/format/layout.h"
#include "ooc/format/shading_chunk.h"
#include "ooc/prep/geometry/chunk_tracer.h"
#include "ooc/prep/import/camera.h"
#include "ooc/prep/import/scene.h"
#include "ooc/prep/import/texture_store.h"

namespace ooc::prep {

struct PrimaryStats {
  std::uint64_t rays = 0;  // N (+ 1, adaptive) per pixel; the coverage rays are counted apart
  std::uint64_t hits = 0;
  std::uint64_t emitter_hits = 0;       // samples on the front of an emitter (visible emitters)
  std::uint64_t chunks_traced = 0;      // chunks whose box some ray entered
  std::uint64_t refined_pixels = 0;     // adaptive: pixels that kept all their jittered samples
  std::uint64_t refine_candidates = 0;  // two passes: pixels whose jittered rays were traced
  std::uint64_t textured_samples = 0;   // samples on a material with a base colour texture
  std::uint64_t coverage_rays = 0;      // AddEmitterCoverageRays' rays
  std::uint64_t coverage_pixels = 0;    // pixels weighted by their emitter coverage rays
  std::uint64_t coverage_samples = 0;   // samples those took from coverage rays (a part no kept ray saw)
};

// How a view's pixels are sampled (--spp, --adaptive-spp).
struct PixelSampling {
  std::uint32_t spp = 1;  // samples per pixel; with `adaptive`, the most a pixel keeps
  // Trace a centre ray and spp jittered ones per pixel; a pixel whose rays all see the same
  // surface (PixelIsUniform: also the same texture colour) keeps only the centre sample, the
  // others keep the spp jittered ones.
  bool adaptive = false;
  std::uint64_t seed = 1;
  // Keep each ray's corner texture coordinates (24 B per ray), which Samples and the adaptive
  // test read only with a non-empty TextureStore: a view of a scene without textures sets false.
  bool texture_uv = true;
  // Adaptive only: trace in two passes (AddRefinementRays) — one centre ray per pixel first,
  // then the spp jittered rays only in the candidate pixels, whose centre hit differs from one
  // of its 8 neighbours' (both sides of an edge); a candidate then keeps its jittered samples
  // where PixelIsUniform says its own rays differ, as in one pass. false: one pass, every
  // pixel's centre and spp rays.
  bool refine_from_centres = true;
};

// The direction of the camera ray through image point (x, y), in pixels from the top-left
// corner (not normalised).
glm::vec3 CameraRayDirection(const Camera& camera, std::uint32_t width, std::uint32_t height, float x,
                             float y);

// The surface a camera ray sees: its sample (pixel and weight are left for the caller), the
// triangle's geometric normal turned toward the ray's origin, which the adaptive sampling's
// uniformity test compares, and the triangle's corner texture coordinates (SceneTriangle::uv),
// which give the sample's texture colour at the hit's barycentrics.
struct SurfaceHit {
  layout::SurfaceSample sample{};
  glm::vec3 geometric_normal{0};
  glm::vec2 uv[3]{};
};

// The one computation of a surface sample from a camera ray's hit, for every view prep makes:
// the point interpolated on the triangle (barycentrics of `hit`), the shading normal
// interpolated from the corner normals (the geometric one where they are zero), both turned to
// the side the ray comes from (reflection is two-sided), the material with kSampleBackFace when
// that is the triangle's back, wo = -dir. Precondition: hit.hit(), dir unit length.
SurfaceHit SurfaceSampleFromHit(const SceneTriangle& tri, const ClosestHit& hit, const glm::vec3& dir);

class PrimaryVisibility {
 public:
  // spp rays per pixel: one through the centre when spp == 1, else stratified jitter from
  // `seed` (a box pixel filter), plus the centre ray when adaptive. Deterministic. Each ray
  // starts at the camera's near clip plane and ends at its far one (Camera::near_clip,
  // far_clip): geometry nearer or farther along the viewing direction is not seen.
  PrimaryVisibility(const Camera& camera, std::uint32_t width, std::uint32_t height,
                    const PixelSampling& sampling);

  // Closest hits of every ray against one chunk (both faces; Triangle::prim_id names the scene
  // triangle and breaks ties, so the order of the chunks does not matter). A ray whose closest
  // hit is now in this chunk gets its SurfaceHit from the chunk triangle and its record in
  // `shading` (the chunk's shading chunk: one record per triangle, in triangle order; or no
  // fields at all, for geometric normals). Call once per chunk, in any order.
  // After the first pass over the chunks, the rays traced since the last call to
  // AddEmitterCoverageRays.
  void TraceChunk(const GeometryChunk& chunk, const ShadingChunk& shading);
  // With more than one ray per pixel (--spp > 1, adaptive or not), after every chunk was traced
  // once: adds kCoverageGrid² stratified jittered rays to each pixel whose 3 × 3 neighbourhood
  // has rays on an emitter's visible side and rays elsewhere, and returns how many (0: nothing
  // to trace). The caller then traces every chunk again (TraceChunk, AnyRayEnters), and Samples
  // weights such a pixel's samples by what its coverage rays see (a pixel still keeps at most
  // spp samples): a visible emitter's edge is
  // a fraction of the pixel that a few samples get all or nothing of (its thin edge, seen
  // obliquely, is a sliver that 16 samples mostly miss), which the coverage rays measure to
  // 1 / kCoverageGrid². Only prep's primary rays pay for them; the samples stay as many.
  std::size_t AddEmitterCoverageRays(std::span<const layout::Material> materials);
  // Adaptive with refine_from_centres, after every chunk was traced once (the centre rays):
  // adds the spp jittered rays (the directions the single pass traces) to each pixel whose
  // centre hit differs from one of its 8 neighbours' centre hits (CentresDiffer), and returns
  // how many (0: nothing to trace, or not that mode). The caller then traces every chunk again
  // before AddEmitterCoverageRays. A straight edge that crosses a pixel separates its centre
  // from some neighbour's, so that pixel and the neighbour are candidates; Samples refines a
  // candidate as one pass would (PixelIsUniform of its centre and jittered rays), so the two
  // passes keep the same samples as one except in a pixel a feature thinner than a pixel
  // crosses between the centres (no centre sees it: it stays unrefined).
  std::size_t AddRefinementRays(const TextureStore& textures);
  static constexpr std::uint32_t kCoverageGrid = 16;
  // Whether some ray could still hit something inside `box` (a chunk no ray enters need not be
  // read).
  bool AnyRayEnters(const Bounds3& box) const;

  // The SurfaceSamples of the rays a pixel keeps that hit, in pixel order, each weighted by
  // 1 / (the rays its pixel keeps), so the resolve's weighted sum is the box filter; in the
  // pixels of AddEmitterCoverageRays, each emitter and the rest weighted by their coverage
  // (stratification by what the pixel sees; the weights still sum to 1).
  // `materials` (the archive's) count the samples that see an emitter's front. `texture_color`,
  // when given, gets each sample's texture colour (SampleTextureColor of `textures` at the
  // sample's texture coordinates, in sample order), or is left empty when `textures` is.
  std::vector<layout::SurfaceSample> Samples(std::span<const layout::Material> materials,
                                             const TextureStore& textures, PrimaryStats* stats,
                                             std::vector<std::uint32_t>* texture_color = nullptr) const;

  std::size_t ray_count() const { return dirs_.size(); }

 private:
  // A per-ray array in two parts, the primary rays' and the coverage rays' (InitRays sizes the
  // part of the rays it sets up), so that adding the coverage rays does not reallocate and copy
  // the primary rays' entries (tens of MB at 256² and 9 spp).
  template <class T>
  class PassArray {
   public:
    void Resize(std::size_t first, std::size_t n) {
      if (first == 0) {
        primary_.resize(n);
        split_ = n;
      } else {
        OOC_CHECK(first == split_);
        rest_.resize(n - split_);
      }
    }
    T& operator[](std::size_t r) { return r < split_ ? primary_[r] : rest_[r - split_]; }
    const T& operator[](std::size_t r) const { return r < split_ ? primary_[r] : rest_[r - split_]; }
    // The entries [first, size()); first is 0 (then there are no coverage rays yet) or the split.
    std::span<T> Tail(std::size_t first) {
      OOC_CHECK(rest_.empty() ? first <= split_ : first == split_);
      return rest_.empty() ? std::span<T>(primary_).subspan(first) : std::span<T>(rest_);
    }
    std::span<const T> Tail(std::size_t first) const {
      OOC_CHECK(rest_.empty() ? first <= split_ : first == split_);
      return rest_.empty() ? std::span<const T>(primary_).subspan(first) : std::span<const T>(rest_);
    }
    std::size_t size() const { return split_ + rest_.size(); }
    // Appends n entries to the primary part (before any coverage rays).
    void Grow(std::size_t n) {
      OOC_CHECK(rest_.empty());
      primary_.resize(primary_.size() + n);
      split_ = primary_.size();
    }

   private:
    std::vector<T> primary_, rest_;
    std::size_t split_ = 0;
  };
  // Whether the rays [first, first + count) all see one surface: all miss, or all hit the same
  // material on the same side with geometric normals within ~18° and every hit point near the
  // plane of the first (within 1 % of its distance): no emitter edge, silhouette or crease;
  // and, on textured materials of `textures`, base colours within kTextureTolerance of each
  // other (no texture edge).
  // The rays are `centre` and [first, first + count).
  bool PixelIsUniform(const TextureStore& textures, std::size_t centre, std::size_t first,
                      std::size_t count) const;
  // Whether the centre hits of rays a and b see different surfaces: one hits and the other
  // misses; or both hit and differ in base colour (textured materials, kTextureTolerance), or
  // are on different triangles with another material or side, geometric normals more than ~18°
  // apart, or either point off the other's plane by more than 1 % of its distance: the tests of
  // PixelIsUniform, made symmetric, across one pixel instead of within one.
  // `colour`: each centre hit's base colour, -1 where it is on no textured material (or empty).
  bool CentresDiffer(const std::vector<glm::vec3>& colour, std::size_t a, std::size_t b) const;
  // Whether the base colour textures the rays [first, first + count) hit differ by more than
  // kTextureTolerance in some linear channel. Precondition: every ray hit.
  bool TextureVaries(const TextureStore& textures, std::size_t centre, std::size_t first,
                     std::size_t count) const;
  static constexpr float kTextureTolerance = 0.02f;

  const glm::vec3& Origin(std::size_t r) const { return origins_.empty() ? eye_ : origins_[r]; }
  // Sizes hits_ and surfaces_ to the rays and sets up rays [first, end): clip planes, and the
  // rays TraceChunk traces next.
  // grow_primary: the rays [first, end) are AddRefinementRays', part of the primary rays.
  void InitRays(std::size_t first, bool grow_primary = false);
  // The material of the emitter whose visible side ray r sees, or -1 (no emitter, or a miss).
  int EmitterClass(std::span<const layout::Material> materials, std::size_t r) const;
  static constexpr std::size_t kNoCoverage = ~std::size_t(0);
  Camera camera_;
  std::uint32_t width_ = 0, height_ = 0;
  std::uint64_t seed_ = 1;
  std::size_t primary_rays_ = 0;             // rays_per_pixel_ per pixel; the coverage rays follow
  std::size_t trace_first_ = 0;              // the first ray TraceChunk traces
  std::vector<std::size_t> coverage_first_;  // per pixel: its first coverage ray, or kNoCoverage
  std::uint64_t coverage_pixels_ = 0;

  glm::vec3 eye_;
  std::vector<glm::vec3> origins_;  // per ray, on the near clip plane; empty without one (the eye)
  std::uint32_t rays_per_pixel_;    // in the single-pass layout; 1 (the centres) with two_pass_
  bool adaptive_;
  bool two_pass_ = false;  // adaptive with refine_from_centres
  std::uint32_t spp_ = 1;
  // two_pass_: per pixel, its first of spp refinement rays (after the width × height centre
  // rays), or kNoCoverage when the pixel keeps its centre.
  std::vector<std::size_t> refine_first_;
  bool refined_ = false;               // AddRefinementRays was called
  std::vector<glm::vec3> dirs_;        // unit directions
  std::vector<std::uint32_t> pixels_;  // per ray
  PassArray<ClosestHit> hits_;
  // Per ray, what its closest hit so far sees: SurfaceSampleFromHit's result less what Samples
  // sets or recomputes (wo = -dir, pixel, weight), and the texture coordinates apart (only with
  // PixelSampling::texture_uv): 40 B per ray instead of 84, which a 256² view at 9 spp + 1
  // allocates (and first touches) 655 k times.
  struct RaySurface {
    float position[3];
    std::uint32_t material;
    float normal[3];
    glm::vec3 geometric_normal;
  };
  bool keep_uv_ = true;
  PassArray<RaySurface> surfaces_;
  struct RayUv {
    glm::vec2 uv[3];
  };
  PassArray<RayUv> uvs_;  // per ray, with keep_uv_
  std::uint64_t chunks_traced_ = 0;
};

}  // namespace ooc::prep
