// The manifest chunk (ChunkKind::kManifest, id 0): UTF-8 JSON text that summarizes the archive
// (scene, counts, views). Its shape is specified in docs/format.md "Manifest"; keys beyond the
// required ones are allowed and preserved, so newer writers can add to it.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace ooc {

class ArchiveReader;

inline constexpr const char* kManifestFormat = "ooc-manifest";
inline constexpr int kManifestVersion = 1;

// What was imported: the manifest's "scene" object as prep writes it.
struct ManifestScene {
  std::string source;  // the input's file name
  // The input's absolute path when it was prepped (format 1.3; empty when absent): where
  // `ooc-prep view --gltf-cameras` looks for the scene's cameras.
  std::string source_path;
  std::uint64_t triangles = 0;
  std::uint64_t materials = 0;
  std::uint64_t punctual_lights = 0;
  std::uint64_t vpls = 0;
  std::uint32_t bounces = 0;
  std::uint64_t seed = 0;  // the random seed of the light paths and the surface samples
  std::uint64_t dropped_triangles = 0;
};

// The camera a view was prepared with (the view's "camera" object).
struct ManifestCamera {
  std::array<float, 3> eye{}, target{}, up{};
  float fov_deg = 0;     // full opening angle along fov_axis
  std::string fov_axis;  // "x", "y" or "smaller"
  // Clip distances along the viewing direction (1.4, optional): written only when set, so a view
  // without clipping has the manifest bytes it had before.
  std::optional<float> near_clip;  // >= 0, finite
  std::optional<float> far_clip;   // > near_clip, finite
};

// The per-view options prep made a view with (the view's "prep" object, format 1.3), which
// `ooc-prep view` takes as its defaults for a new view.
struct ManifestViewPrep {
  bool adaptive_spp = false;
  std::uint32_t max_cut = 0;  // the view chunk's max_cut_size
  std::uint64_t device_budget = 0, block_bytes = 0;
  std::uint32_t min_split_samples = 0, min_split_vpls = 0;
  // PARTITIONMATRIX's initial light cut depth ("initial_light_depth", optional: 2 where absent,
  // the depth of every view made before the key; written only where it is not 2).
  std::uint32_t initial_light_depth = 2;
};
// The deepest initial light cut a view may ask for (2^8 initial light nodes).
inline constexpr std::uint32_t kMaxInitialLightDepth = 8;

// One entry of the manifest's "views": written by ManifestViewJson, read by ManifestViews.
struct ManifestView {
  std::string name;                     // non-empty, unique in the manifest
  std::uint64_t width = 0, height = 0;  // "resolution": [width, height], positive
  std::optional<std::uint64_t> spp;     // samples per pixel; positive
  std::uint64_t samples = 0;
  std::uint64_t submatrices = 0;
  std::uint64_t mesh_blocks = 0;
  std::uint64_t light_blocks = 0;
  std::uint64_t vertices = 0;    // graph vertices
  std::uint64_t view_chunk = 0;  // id of the view's kView chunk; 0 when the key is absent
  // The view's graph file, relative to the archive's directory; never empty when the key is
  // present, empty when it is absent.
  std::string graph_file;
  // The mesh block without chunks that the vertices of submatrices without a potential
  // occluder name (below mesh_blocks); the key is null or absent when there is none.
  std::optional<std::uint32_t> empty_mesh_block;
  // The id of the view's first light block and first mesh block (format 1.3; 0 when absent):
  // submatrix records name light block light_block_first + their light_block, graph vertices
  // mesh block mesh_block_first + their mesh block. Non-zero for a view added to a finished
  // archive (the archive then sets kFeatureViewBlockFirst); written only when non-zero.
  std::uint64_t light_block_first = 0;
  std::uint64_t mesh_block_first = 0;
  // The camera prep traced the view's primary rays from (absent in hand-made manifests).
  std::optional<ManifestCamera> camera;
  // The view's own scene analysis (format 1.3: the effects object, with visible_emitters and
  // occlusion for this view); null when absent, then the manifest's "effects" hold.
  nlohmann::json effects;
  std::optional<ManifestViewPrep> prep;
};

// The whole manifest as prep writes it; "format" and "version" are kManifestFormat and
// kManifestVersion.
struct Manifest {
  std::string generator;  // e.g. "ooc-prep 0.1.0"
  ManifestScene scene;
  std::vector<ManifestView> views;
  nlohmann::json effects;  // the scene analysis (an object), stored as is; null: no "effects" key
};

// Checks the required shape: an object with "format" == "ooc-manifest", an integer "version"
// (a newer one → Error(kUnsupported)), an optional string "generator", an optional "scene"
// object, an optional "effects" object of objects (each with an optional bool "simulated" and
// string "why": what shade and inspect read), and a "views" array whose
// entries have "name" (non-empty string, unique), "resolution" ([width, height], positive
// integers), and non-negative integers "samples", "submatrices", "mesh_blocks",
// "light_blocks", "vertices"; where present, "spp" a positive integer, "view_chunk" a
// non-negative integer, "graph_file" a non-empty string and "empty_mesh_block" null or a mesh
// block id below "mesh_blocks"; "light_block_first" and "mesh_block_first" non-negative
// integers; "camera" an object of "eye", "target", "up" (3 numbers each), "fov_deg" (a number in
// (0, 180)), "fov_axis" ("x", "y" or "smaller") and, where present, "near_clip" (finite, >= 0)
// and "far_clip" (finite, beyond near_clip); "effects" as the manifest's; "prep" an object
// of "adaptive_spp" (bool) and positive integers "max_cut", "device_budget", "block_bytes",
// "min_split_samples", "min_split_vpls", and where present "initial_light_depth" (an integer
// from 0 to kMaxInitialLightDepth). Throws Error(kBadInput) naming `where` and the value's
// JSON pointer (JsonReader), never a nlohmann exception.
void ValidateManifest(const nlohmann::json& manifest, const std::string& where);

// The JSON of one view entry and of the whole manifest: the one place their keys are written.
// A view's "view_chunk" and "empty_mesh_block" (null for none) are always written, "graph_file",
// "spp", "camera", "effects" and "prep" when set, "light_block_first" and "mesh_block_first" when
// non-zero; the manifest's "effects" when not null, the scene's "source_path" when not empty.
nlohmann::json ManifestViewJson(const ManifestView& view);
nlohmann::json ManifestJson(const Manifest& manifest);

// Compact JSON text of `manifest` (sorted keys, so the bytes are deterministic).
// Precondition: ValidateManifest passes (it is called and its Error propagates).
std::vector<std::byte> EncodeManifest(const nlohmann::json& manifest);
std::vector<std::byte> EncodeManifest(const Manifest& manifest);  // EncodeManifest(ManifestJson(m))

// Parses and validates a manifest payload. Safe on untrusted input (malformed JSON, deep
// nesting and wrong types all throw Error(kBadInput) naming `where`).
nlohmann::json ParseManifest(std::span<const std::byte> payload, const std::string& where);

// Reads, checksum-verifies and parses the archive's manifest chunk (kManifest, id 0).
// Throws Error(kBadInput) when the archive has none.
nlohmann::json ReadManifest(const ArchiveReader& archive);

// The effects a render of `view` simulates: the view's own "effects" where it has them, else the
// manifest's (null when neither has any).
const nlohmann::json& ViewEffects(const nlohmann::json& manifest, const ManifestView& view);

// The typed view entries, in manifest order, of a manifest that passed ValidateManifest (as
// ParseManifest's and ReadManifest's results have): absent optional keys read as documented at
// ManifestView, other keys are ignored.
std::vector<ManifestView> ManifestViews(const nlohmann::json& manifest);
// The view entry named `name`, or nullopt. Same precondition as ManifestViews.
std::optional<ManifestView> FindManifestView(const nlohmann::json& manifest, std::string_view name);

}  // namespace ooc
