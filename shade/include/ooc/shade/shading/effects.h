// Which effects a render simulates, so that a scene costs only the effects it calls for: prep's
// scene analysis (the manifest's "effects"), with --effects overrides for experiments.
#pragma once

#include <nlohmann/json.hpp>
#include <span>
#include <string>

#include "ooc/format/layout.h"

namespace ooc::shade {

struct Effects {
  bool glossy = false;           // the glossy kernel variants (Phong lobe) instead of diffuse-only
  bool occlusion = true;         // shadow rays (VISIBILITYTEST) at all
  bool visible_emitters = true;  // emitters seen by the camera show their radiance
  bool textures = false;         // the kernels' kTextures variant: per-sample texture colours
  nlohmann::json report;         // the stats' "effects": {NAME: {"simulated", "why"}}
};

// Starts from manifest_effects (an object, or null for archives without one: then derived from
// the materials) and applies `overrides` ("glossy=off,occlusion=on"). Forcing off an effect the
// scene needs logs a warning that the answer changes. Throws Error(kBadArguments) for an unknown
// name or value, or an effect decided in prep (direct, indirect: re-run ooc-prep).
// `textures` is simulated exactly when the view carries its samples' texture colours
// (`view_has_texture_colors`, the view chunk's kViewTextureColor array): the manifest's reason
// is kept, and a view added later whose samples see no textured material renders without.
// textures=off renders with the materials' colours alone; textures=on on a view without
// texture colours is kBadArguments (re-run ooc-prep).
// glossy=on is safe on an archive whose view stores no wo (every material diffuse): the view
// decoder rebuilds wo from the stored eye (docs/format.md §1.10), so the glossy kernels read a
// true direction, not zeros.
Effects ResolveEffects(const nlohmann::json& manifest_effects, std::span<const layout::Material> materials,
                       const std::string& overrides, bool view_has_texture_colors = false);

}  // namespace ooc::shade
