// Simulate only the effects a scene calls for: which light-transport
// effects the scene needs, each with the reason, decided once in prep and stored in the
// manifest ("effects"), so inspect prints them and shade picks its kernels from them.
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>

#include "ooc/prep/import/scene.h"

namespace ooc::prep {

struct AnalysisInputs {
  std::uint32_t bounces = 0;          // --bounces after any --effects override
  std::uint64_t direct_vpls = 0;      // VPLs of bounce 0
  std::uint64_t bounce_vpls = 0;      // VPLs of bounces 1..K
  std::uint64_t emitter_samples = 0;  // surface samples on the front of an emitter
  std::uint64_t submatrices = 0;
  std::uint64_t submatrices_with_occluders = 0;  // a shaft meets at least one mesh chunk
  std::uint64_t textured_samples = 0;            // surface samples on a material with a base colour texture
  // Materials with a base colour texture (AnalyzeScene counts those triangles use itself).
  std::uint64_t textured_materials = 0;
};

// Materials that triangles use and that have a base colour texture (TextureStore): their
// albedo varies over the surface, at the view's samples and at the light paths' bounces.
std::uint64_t TexturedMaterialCount(const Scene& scene);

// Materials that triangles use and that have a glossy lobe (kMaterialGlossy and a non-black
// specular colour): the "glossy" effect is simulated iff this is non-zero. The view chunk
// stores the samples' wo only then (the glossy lobe is its only reader).
std::uint64_t GlossyMaterialCount(const Scene& scene);

// The effects object: {NAME: {"simulated": bool, "why": str, ...}} for NAME in direct,
// indirect, glossy, visible_emitters, textures, occlusion (the keys of the stats and the manifest).
nlohmann::json AnalyzeScene(const Scene& scene, const AnalysisInputs& in);

// The ones that depend on the view, visible_emitters, textures and occlusion (from
// emitter_samples, textured_samples with textured_materials, submatrices and
// submatrices_with_occluders), as AnalyzeScene has them: what `ooc-prep view` recomputes for a
// view it adds to an archive.
nlohmann::json AnalyzeViewEffects(const AnalysisInputs& in);

}  // namespace ooc::prep
