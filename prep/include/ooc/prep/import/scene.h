// The imported scene: what every importer produces and the rest of prep consumes.
//
// Triangles are flat (three positions each) because everything downstream sorts, chunks and
// ships triangles one by one; shading normals stay per triangle because only the hits of
// primary visibility and of the light paths read them, by triangle index.
//
// Two ways to hold the triangles (the out-of-core preparation of Algorithm 1 of the paper):
// * in memory (ImportScene, and scenes built by hand in tests): Scene::triangles;
// * streamed (ImportSceneStreamed, what `ooc-prep build` uses): the importer appends every
//   kept triangle to a SceneTriangleFile on disk and keeps in memory only what prep needs
//   without reading the file: the count, the bounds, the triangles per material and the
//   emissive triangles (the VPL emitters). OUTOFCORESORTTRIANGLES reads the file front to back;
//   the hits of primary visibility and of the light paths read their triangle by index.
// The accessors below (triangle_count, triangle, ForEachTriangle, TriangleBounds,
// MaterialTriangleCounts, EmissiveTriangles) give the same answers for both.
#pragma once

#include <array>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <glm/vec2.hpp>
#include <glm/vec3.hpp>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include "ooc/format/bounds.h"
#include "ooc/format/layout.h"
#include "ooc/prep/import/camera.h"
#include "ooc/prep/import/texture_store.h"

namespace ooc::prep {

struct SceneTriangle {
  glm::vec3 p[3];
  std::uint32_t material = 0;
  // Per-corner shading normals (unit), or all zero when the input has none: then the
  // geometric normal shades.
  glm::vec3 n[3]{};
  // Per-corner texture coordinates as the file stores them (a glTF TEXCOORD_n, an OBJ vt) on
  // triangles whose material has a texture, else all zero; the material's
  // TextureBinding::transform maps them to image space (texture_store.h).
  glm::vec2 uv[3]{};
};
static_assert(sizeof(SceneTriangle) == 100, "SceneTriangleFile records are the struct's bytes");

// A triangle with its index in import order (Triangle::prim_id).
struct IndexedTriangle {
  std::uint64_t index = 0;
  SceneTriangle triangle;
};

// The triangles of a streamed import: SceneTriangle records in import order in a binary file
// (triangle i at byte i * sizeof(SceneTriangle), host byte order: a scratch file that lives
// only as long as this object, never an interchange format), plus the summary the importer
// accumulates while appending. Host memory: a 1 MiB write buffer while appending, the
// emissive triangles (108 B each) and 8 B per material. Reads are thread-safe once writing
// is finished.
class SceneTriangleFile {
 public:
  // Creates (truncates) `path`; the file is removed again when the object is destroyed.
  // Throws Error(kWriteFailure) naming the path.
  explicit SceneTriangleFile(std::filesystem::path path);
  ~SceneTriangleFile();
  SceneTriangleFile(const SceneTriangleFile&) = delete;
  SceneTriangleFile& operator=(const SceneTriangleFile&) = delete;

  // Appends triangle size(); `emissive` keeps a copy in memory for EmissiveTriangles().
  // Precondition: before FinishWriting(), finite vertices (the importer's cleaning).
  // Throws Error(kWriteFailure) naming the file and byte offset.
  void Append(const SceneTriangle& t, bool emissive);
  // Flushes the write buffer; the file is read-only from here on. Throws kWriteFailure.
  void FinishWriting();

  const std::filesystem::path& path() const { return path_; }
  std::uint64_t size() const { return count_; }
  const Bounds3& bounds() const { return bounds_; }  // of every vertex
  // Triangles per material index (sized to the largest index used + 1).
  const std::vector<std::uint64_t>& material_triangles() const { return material_triangles_; }
  const std::vector<IndexedTriangle>& emissive() const { return emissive_; }

  // Triangle `index` (< size()), read with one pread. Precondition: FinishWriting() was called.
  // Throws Error(kBadInput) naming the file and offset when the file was truncated under us.
  SceneTriangle Read(std::uint64_t index) const;
  // Triangles `indices` (ascending, each < size()) into out[k] = Read(indices[k]), with one pread
  // per run of nearby indices (gaps of up to 64 triangles are read through): the triangles of a
  // geometry chunk, in Morton order, lie in such runs of the import order. Errors as for Read.
  void ReadSorted(std::span<const std::uint64_t> indices, std::span<SceneTriangle> out) const;
  // Calls fn(index, triangle) for every triangle in index order, reading the file front to back
  // through a buffer of about 1 MiB. Errors of fn propagate; read errors as for Read.
  void Scan(const std::function<void(std::uint64_t, const SceneTriangle&)>& fn) const;

 private:
  void Flush();

  std::filesystem::path path_;
  int fd_ = -1;
  bool writing_ = true;
  std::uint64_t count_ = 0;
  std::vector<SceneTriangle> buffer_;  // pending appends
  Bounds3 bounds_;
  std::vector<std::uint64_t> material_triangles_;
  std::vector<IndexedTriangle> emissive_;
};

enum class PunctualKind { kPoint, kSpot, kDirectional };

// KHR_lights_punctual semantics: point/spot intensity in W/sr (candela-like, linear RGB),
// directional irradiance in W/m² along `direction` (the direction light travels).
struct PunctualLight {
  PunctualKind kind = PunctualKind::kPoint;
  glm::vec3 position{0};
  glm::vec3 direction{0, -1, 0};
  glm::vec3 intensity{1};         // already multiplied by color
  float inner_cone = 0.0f;        // spot, radians
  float outer_cone = 0.7853982f;  // spot, radians
};

struct ImportStats {
  std::uint64_t faces_read = 0;            // polygons as they appear in the file
  std::uint64_t triangles = 0;             // kept after triangulation and cleaning
  std::uint64_t dropped_nonfinite = 0;     // a vertex was NaN or Inf
  std::uint64_t dropped_out_of_range = 0;  // an index named no vertex
  std::uint64_t dropped_degenerate = 0;    // zero area (collinear or repeated vertices)
  std::uint64_t dropped() const { return dropped_nonfinite + dropped_out_of_range + dropped_degenerate; }
};

struct Scene {
  // The triangles of an in-memory scene; empty when triangle_file holds them (streamed import).
  // Code past the import reads triangles through the accessors below, never this directly.
  std::vector<SceneTriangle> triangles;
  // The triangles of a streamed import (shared: copies of the Scene read the same file).
  std::shared_ptr<const SceneTriangleFile> triangle_file;
  // SceneTriangle::material indexes this. Material::roughness is glTF's perceptual roughness in
  // [0, 1] (microfacet alpha = roughness²) whatever the format; OBJ's Phong exponent Ns maps
  // to it through alpha = sqrt(2 / (Ns + 2)) (see import_obj.cpp).
  std::vector<layout::Material> materials;
  std::vector<std::string> material_names;  // same size as materials
  std::vector<PunctualLight> lights;
  // The materials' textures (decoded images and their bindings); empty for untextured scenes.
  TextureStore textures;
  std::optional<Camera> camera;  // from the file (glTF, Mitsuba XML), if it has one
  // Every perspective camera of the file in traversal order (glTF; `camera` is the first), for
  // `ooc-prep view --gltf-cameras`.
  std::vector<Camera> cameras;
  // Render settings a scene file carries (Mitsuba XML: the film's width and height, and the
  // integrator's max_depth as --bounces); the build's flags win over them.
  std::optional<std::array<std::uint32_t, 2>> resolution;
  std::optional<std::uint32_t> bounces;
  ImportStats stats;

  bool streamed() const { return triangle_file != nullptr; }
  std::uint64_t triangle_count() const { return streamed() ? triangle_file->size() : triangles.size(); }
  // Triangle `index` (< triangle_count()): a copy (a read of the file when streamed).
  SceneTriangle triangle(std::uint64_t index) const;
  // out[k] = triangle(indices[k]) for ascending indices (a few reads of the file when streamed).
  void ReadTriangles(std::span<const std::uint64_t> indices, std::span<SceneTriangle> out) const;
  // fn(index, triangle) for every triangle in index order (one sequential read when streamed).
  void ForEachTriangle(const std::function<void(std::uint64_t, const SceneTriangle&)>& fn) const;
  // Bounds of every vertex (empty bounds without triangles). In memory the triangles are
  // scanned; non-finite vertices are the caller's to reject (SceneBounds does).
  Bounds3 TriangleBounds() const;
  // Triangles per material index, sized materials.size() (indices out of range are not counted).
  std::vector<std::uint64_t> MaterialTriangleCounts() const;
  // The triangles whose material is kMaterialEmissive, in index order. Throws Error(kBadInput)
  // naming the triangle when one names a material out of range (only possible in memory: the
  // importers never produce one).
  std::vector<IndexedTriangle> EmissiveTriangles() const;
};

// What a scene file's parameters are set to (Mitsuba XML's `$name` in attributes, which its
// <default> elements give otherwise): `ooc-prep build --define NAME=VALUE`.
struct ImportOptions {
  std::vector<std::pair<std::string, std::string>> defines;
  // Host bytes a Mitsuba scene's PLY meshes read ahead on worker threads may hold together (their
  // cleaned triangles, until they are appended in document order; estimated as 8 bytes a byte of
  // the file): a mesh that alone needs more is read on the calling thread, streamed, as are all
  // with 0. `ooc-prep build` gives half of --host-budget.
  std::uint64_t parallel_bytes = 256ull << 20;
};

// Imports an .obj (+ .mtl), .ply (ascii or binary), .gltf/.glb or Mitsuba 3 .xml (docs/mitsuba.md)
// by extension. Errors name the file and the line or element; throws Error kBadInput for a
// missing or malformed file and kUnsupported for an unknown extension or an unsupported required
// feature; kBadArguments for defines given to a format without parameters. Dropped triangles are
// counted in stats and reported in one warning on stderr. Safe on untrusted input.
Scene ImportScene(const std::filesystem::path& path, const ImportOptions& options = {});

// The same, streamed: every kept triangle goes to a SceneTriangleFile created at
// `triangle_file` (in the build's temporary directory) instead of Scene::triangles, so the
// import holds only the formats' vertex arrays (OBJ: positions and normals, 12 B each; PLY:
// the vertex element; glTF: the whole file, as tinygltf loads it) and never the triangles.
// The triangles, their order, materials, lights, camera and stats are exactly ImportScene's.
// Also throws Error(kWriteFailure) for the triangle file. Safe on untrusted input.
Scene ImportSceneStreamed(const std::filesystem::path& path, const std::filesystem::path& triangle_file,
                          const ImportOptions& options = {});

}  // namespace ooc::prep
