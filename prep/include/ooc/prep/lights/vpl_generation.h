// VPL generation by light tracing (the VPLs that OUTOFCORESORTVPL, line 11 of Algorithm 1 of
// the paper, sorts), out of core: the light paths are traced as wavefronts —
// all paths of bounce k of a wave form one batch of rays — against the two-level geometry chunk
// by chunk (chunk_tracer.h), one pass over the geometry chunks per bounce, so no acceleration
// structure over the whole scene is ever built. The emitter list, materials and punctual lights
// stay in memory (they are small).
//
// Emitters are chosen by power: an emissive triangle has π · area · luminance(Ke) (twice that
// when its material is kMaterialDoubleSided; otherwise it emits from its counter-clockwise
// front only), a point light 4π · luminance(I), a spot luminance(I) · SpotSolidAngle (its cone
// with the KHR falloff), a directional light luminance(E) · π r², r the radius of the scene's
// bounding sphere (its paths start on a disc of that radius outside the scene).
//
// Direct light: every path that starts on an emissive triangle deposits a kCosine VPL at its
// start point; each punctual light is itself one direct-light VPL (kIsotropic, kSpot or
// kDirectional, see vpl.h) carrying its whole power, emitted once, before any path VPL.
// Indirect light: the path leaves its emitter (cosine-weighted from a triangle, uniformly in
// the sphere / spot cone from a point / spot, along the direction from the disc), and at each
// hit for bounce b = 1..K it deposits one kCosine VPL (normal = the interpolated shading normal,
// or the geometric one, flipped toward the arriving side) with energy = throughput × albedo, then
// continues cosine-weighted around the shading normal with throughput × albedo. No Russian
// roulette: paths end at bounce K, on a miss, on zero albedo, or when the sampled direction
// points into the geometric surface (possible with shading normals). Every surface is
// two-sided: the normal is flipped toward the side the path arrives from; emitters reflect
// with their diffuse colour like any surface. The albedo is the material's diffuse colour times
// its base colour texture at the hit (TextureStore::AlbedoAt, bilinear), clamped to [0, 1] (the
// glossy lobe does not scatter light paths: a VPL has no lobe).
//
// Energy: N_paths paths, each carrying (emitter power / selection probability) / N_paths, so
// the expected total VPL power of bounce b is the power that reaches bounce b. N_paths is
// chosen so that punctual VPLs + N_paths × (mean VPLs per path) ≈ vpl_count, where the mean
// comes from a pilot run of 4096 paths (capped at N_paths <= 8 · vpl_count when most paths
// escape). The result is deterministic for a seed and independent of the thread count: path i
// draws its decisions (emitter and point, leaving direction, one direction per bounce) as
// Owen-scrambled Sobol pairs of index i (owen_sobol.h), so the N paths are stratified in each
// decision, not independent; the paths are cut into waves of
// VplGenerationParams::wave_bytes of path state, and the VPLs reach the sink wave by wave, in
// each wave bounce by bounce, in each bounce in path order. The pilot is one more wave, so the
// geometry is read (1 + waves) × K times in all.
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <glm/vec3.hpp>
#include <vector>

#include "ooc/format/chunks.h"
#include "ooc/prep/geometry/chunk_tracer.h"
#include "ooc/prep/import/scene.h"
#include "ooc/prep/lights/vpl.h"

namespace ooc::prep {

struct VplGenerationParams {
  std::uint64_t vpl_count = 100000;  // --vpls: the total to aim for
  std::uint32_t bounces = 1;         // --bounces K: 0 = direct-light VPLs only
  std::uint64_t seed = 1;            // --seed
  unsigned threads = 0;              // 0 = std::thread::hardware_concurrency()
  // Host memory for the paths in flight of one wave (about 80 B per path); more paths than
  // fit are traced in several waves, each costing K more passes over the geometry.
  std::uint64_t wave_bytes = 64ull << 20;
};

struct VplStats {
  std::uint64_t paths = 0;                              // N_paths traced
  std::uint64_t vpls = 0;                               // VPLs handed to the sink
  std::vector<std::uint64_t> vpls_per_bounce;           // [0] direct (incl. punctual), [b] bounce b
  std::vector<std::array<double, 3>> power_per_bounce;  // summed RGB energy, same indexing
  std::array<double, 3> emitted_power{0, 0, 0};         // RGB power of all emitters
  std::uint64_t emissive_triangles = 0;                 // with non-zero power
  std::uint64_t punctual_lights = 0;                    // with non-zero power
  std::uint64_t passes = 0;                             // wavefront passes over the geometry (pilot included)
  std::uint64_t chunks_loaded = 0;                      // geometry chunk reads over all passes
};

// The disc from which a directional light's paths start: centre, radius, outside the scene's
// bounding sphere on the side the light comes from. `direction` is the travel direction.
struct DirectionalDisc {
  glm::vec3 centre{0};
  float radius = 0;
};
DirectionalDisc DirectionalLightDisc(const Bounds3& scene_bounds, glm::vec3 direction);

// Bounds of the triangles of `scene` (empty bounds when it has none).
Bounds3 SceneTriangleBounds(const Scene& scene);

// Bounds of every position a VPL of `scene` can have: the triangles, the point/spot positions
// and the directional discs' centres. Used to quantise Morton codes.
Bounds3 VplPositionBounds(const Scene& scene);

// Traces the light paths against `geometry` (chunks whose Triangle::prim_id index
// Scene::triangle(): hits take their shading normals and materials from the scene) and hands
// every VPL to `sink` with its bounce (0 = direct light: on an emitter, or a punctual light;
// b = 1..K for the bounce-b VPLs), in a deterministic order (punctual VPLs, then as the header says). A
// scene without emitters yields no VPLs and reads no chunk. Precondition: the scene passed
// import validation (finite vertices, materials indexed in range) and `geometry` holds its
// triangles; emission and diffuse values are clamped to >= 0 (albedo to <= 1), so
// out-of-range colours cannot create energy. Throws Error(kBadInput) on a triangle whose
// material index is out of range; errors of geometry.Load and of the sink propagate.
// Memory: the wave (wave_bytes) plus one geometry chunk at a time.
VplStats GenerateVpls(const Scene& scene, const GeometryChunkSource& geometry,
                      const VplGenerationParams& params,
                      const std::function<void(const Vpl&, std::uint32_t bounce)>& sink);

// The same against chunks built in memory from the scene's triangles (in index order, 65536 per
// chunk, each with its SBVH): for tests and small scenes. Embree failures of the SBVH build
// become ooc::Error.
VplStats GenerateVpls(const Scene& scene, const VplGenerationParams& params,
                      const std::function<void(const Vpl&, std::uint32_t bounce)>& sink);

// luminance of linear Rec.709 RGB, the weight emitters are chosen by.
inline double Luminance(const float rgb[3]) { return 0.2126 * rgb[0] + 0.7152 * rgb[1] + 0.0722 * rgb[2]; }

}  // namespace ooc::prep
