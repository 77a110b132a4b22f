// The imported scene: what every importer produces and the rest of prep consumes.
//
// Triangles are flat (three positions each) because everything downstream sorts, chunks and
// ships triangles one by one; shading normals stay indexed because only primary visibility
// reads them.
#pragma once

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include <glm/vec3.hpp>

#include "ooc/format/layout.h"
#include "ooc/prep/camera.h"

namespace ooc::prep {

struct SceneTriangle {
  glm::vec3 p[3];
  std::uint32_t material = 0;
  // Per-corner shading normals (unit), or all zero when the input has none: then the
  // geometric normal shades.
  glm::vec3 n[3]{};
};

enum class PunctualKind { kPoint, kSpot, kDirectional };

// KHR_lights_punctual semantics: point/spot intensity in W/sr (candela-like, linear RGB),
// directional irradiance in W/m² along `direction` (the direction light travels).
struct PunctualLight {
  PunctualKind kind = PunctualKind::kPoint;
  glm::vec3 position{0};
  glm::vec3 direction{0, -1, 0};
  glm::vec3 intensity{1};        // already multiplied by color
  float inner_cone = 0.0f;       // spot, radians
  float outer_cone = 0.7853982f; // spot, radians
};

struct ImportStats {
  std::uint64_t faces_read = 0;           // polygons as they appear in the file
  std::uint64_t triangles = 0;            // kept after triangulation and cleaning
  std::uint64_t dropped_nonfinite = 0;    // a vertex was NaN or Inf
  std::uint64_t dropped_out_of_range = 0; // an index named no vertex
  std::uint64_t dropped_degenerate = 0;   // zero area (collinear or repeated vertices)
  std::uint64_t dropped() const { return dropped_nonfinite + dropped_out_of_range + dropped_degenerate; }
};

struct Scene {
  std::vector<SceneTriangle> triangles;
  // triangles[i].material indexes this. Material::roughness is glTF's perceptual roughness in
  // [0, 1] (microfacet alpha = roughness²) whatever the format; OBJ's Phong exponent Ns maps
  // to it through alpha = sqrt(2 / (Ns + 2)) (see import_obj.cpp).
  std::vector<layout::Material> materials;
  std::vector<std::string> material_names;  // same size as materials
  std::vector<PunctualLight> lights;
  std::optional<Camera> camera;             // from the file (glTF), if it has one
  ImportStats stats;
};

// Imports an .obj (+ .mtl), .ply (ascii or binary) or .gltf/.glb by extension. Errors name the
// file and the line or element; throws Error kBadInput for a missing or malformed file and
// kUnsupported for an unknown extension or an unsupported required feature. Dropped triangles
// are counted in stats and reported in one warning on stderr. Safe on untrusted input.
Scene ImportScene(const std::filesystem::path& path);

}  // namespace ooc::prep
