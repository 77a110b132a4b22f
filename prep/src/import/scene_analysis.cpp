// Which effects a scene calls for, each with its reason (scene_analysis.h).
#include "ooc/prep/import/scene_analysis.h"

#include <string>

namespace ooc::prep {
namespace {

nlohmann::json Effect(bool simulated, std::string why) {
  return {{"simulated", simulated}, {"why", std::move(why)}};
}

bool NonBlack(const float c[3]) { return c[0] > 0 || c[1] > 0 || c[2] > 0; }

}  // namespace

// Both read the triangles per material (Scene::MaterialTriangleCounts), which a streamed
// scene keeps from its import: no pass over the triangles.
std::uint64_t GlossyMaterialCount(const Scene& scene) {
  const std::vector<std::uint64_t> used = scene.MaterialTriangleCounts();
  std::uint64_t n = 0;
  for (std::size_t m = 0; m < scene.materials.size(); ++m) {
    const layout::Material& mat = scene.materials[m];
    if (used[m] && (mat.flags & layout::kMaterialGlossy) && NonBlack(mat.specular)) ++n;
  }
  return n;
}

std::uint64_t TexturedMaterialCount(const Scene& scene) {
  const std::vector<std::uint64_t> used = scene.MaterialTriangleCounts();
  std::uint64_t n = 0;
  for (std::size_t m = 0; m < scene.materials.size(); ++m)
    if (used[m] && scene.textures.HasBaseColor(std::uint32_t(m))) ++n;
  return n;
}

nlohmann::json AnalyzeScene(const Scene& scene, const AnalysisInputs& in) {
  std::uint64_t emissive_triangles = 0, reflective_materials = 0;
  const std::uint64_t glossy_materials = GlossyMaterialCount(scene);
  const std::vector<std::uint64_t> used = scene.MaterialTriangleCounts();
  for (std::size_t m = 0; m < scene.materials.size(); ++m) {
    if (!used[m]) continue;
    const layout::Material& mat = scene.materials[m];
    if (mat.flags & layout::kMaterialEmissive) emissive_triangles += used[m];
    if (NonBlack(mat.diffuse)) ++reflective_materials;
  }
  std::uint64_t points = 0, spots = 0, directionals = 0;
  for (const PunctualLight& l : scene.lights) {
    if (l.kind == PunctualKind::kPoint)
      ++points;
    else if (l.kind == PunctualKind::kSpot)
      ++spots;
    else
      ++directionals;
  }

  nlohmann::json e;
  {
    std::string types;
    auto add = [&](std::uint64_t n, const char* what) {
      if (n) types += (types.empty() ? "" : ", ") + std::to_string(n) + " " + what;
    };
    add(emissive_triangles, "emissive triangles");
    add(points, "point lights");
    add(spots, "spot lights");
    add(directionals, "directional lights");
    const bool direct = in.direct_vpls > 0;
    e["direct"] = Effect(direct, direct ? "light sources: " + types : "the scene has no light source");
    e["direct"]["light_types"] = {
        {"area", emissive_triangles}, {"point", points}, {"spot", spots}, {"directional", directionals}};
  }
  if (in.bounces == 0)
    e["indirect"] = Effect(false, "--bounces 0: direct light only, no bounce VPLs traced");
  else if (reflective_materials == 0)
    e["indirect"] = Effect(false, "every material is black: light cannot bounce");
  else if (in.bounce_vpls == 0)
    e["indirect"] = Effect(false, "no light path reached a surface");
  else
    e["indirect"] = Effect(
        true, std::to_string(in.bounces) + " bounce(s) asked and " + std::to_string(reflective_materials) +
                  " reflecting material(s): " + std::to_string(in.bounce_vpls) + " bounce VPLs");
  e["glossy"] = glossy_materials
                    ? Effect(true, std::to_string(glossy_materials) + " material(s) with a specular lobe")
                    : Effect(false, "every material is diffuse");
  AnalysisInputs view = in;
  view.textured_materials = TexturedMaterialCount(scene);
  e.update(AnalyzeViewEffects(view));
  return e;
}

nlohmann::json AnalyzeViewEffects(const AnalysisInputs& in) {
  nlohmann::json e;
  e["visible_emitters"] =
      in.emitter_samples
          ? Effect(true, std::to_string(in.emitter_samples) + " surface samples see an emitter's front")
          : Effect(false, "the camera sees no emitter");
  // The kernels read per-sample texture colours only where the camera sees a textured
  // material; the light paths' bounces read the textures in prep whatever the camera sees.
  const std::uint64_t textured = in.textured_materials;
  if (in.textured_samples)
    e["textures"] = Effect(true, std::to_string(textured) + " material(s) with a base colour texture: " +
                                     std::to_string(in.textured_samples) + " surface samples read them");
  else if (textured)
    e["textures"] = Effect(false, "the camera sees none of the " + std::to_string(textured) +
                                      " textured material(s) (their textures still colour the bounce VPLs)");
  else
    e["textures"] = Effect(false, "no material has a base colour texture");
  e["occlusion"] =
      in.submatrices_with_occluders
          ? Effect(true, std::to_string(in.submatrices_with_occluders) + " of " +
                             std::to_string(in.submatrices) + " submatrices have a potential occluder")
          : Effect(false, "no submatrix's shafts meet a mesh chunk: no shadow rays needed");
  return e;
}

}  // namespace ooc::prep
