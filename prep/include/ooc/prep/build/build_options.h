// Options of `ooc-prep build`. Defaults here are the documented defaults (README, --help).
#pragma once

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "ooc/format/footprint.h"
#include "ooc/prep/import/camera.h"

namespace ooc::prep {

struct BuildOptions {
  std::filesystem::path input;
  std::filesystem::path output;

  CameraOverride camera;  // --eye/--target/--up/--fov/--fov-axis, for inputs without a camera
  // --define NAME=VALUE: a Mitsuba XML scene's parameters ($NAME), over its <default>s.
  std::vector<std::pair<std::string, std::string>> defines;

  std::uint32_t width = 256, height = 256;  // --resolution WxH
  // Set when --resolution / --bounces were given: they win over what the scene file says (a
  // Mitsuba XML's film size and integrator depth); otherwise the scene's values replace the defaults.
  bool resolution_given = false, bounces_given = false;
  std::uint32_t spp = 1;      // --spp: surface samples per pixel (the most, adaptive)
  bool adaptive_spp = false;  // --adaptive-spp: spp only where a pixel's surface varies

  std::uint32_t max_cut_size = kDefaultMaxCutSize;  // --max-cut: lightcut nodes per sample and submatrix

  std::uint64_t vpls = 100000;  // --vpls: VPLs in total
  std::uint32_t bounces = 1;    // --bounces K: indirect bounces (0 = direct light only)
  std::uint64_t seed = 1;       // --seed

  std::uint64_t chunk_triangles = 65536;       // --chunk-triangles
  std::uint64_t chunk_vpls = 65536;            // --chunk-vpls
  std::uint64_t block_bytes = 16ull << 20;     // --block-bytes
  std::uint64_t device_budget = 512ull << 20;  // --device-budget: what a submatrix must fit
  std::uint64_t host_budget = 1ull << 30;      // --host-budget: in-memory sort limit
  // Light chunk trees cached for PARTITIONMATRIX and the light blocks; 0 = kLightCacheBudgetFraction
  // of host_budget (light_chunk_cache.h). Not a CLI flag: tests set it to check that the cache
  // size never changes the output.
  std::uint64_t light_cache_bytes = 0;
  // Import streams the triangles to a file in the scratch directory (ImportSceneStreamed); false
  // holds them in memory (ImportScene). Not a CLI flag: tests set it to check that both
  // give the same archive.
  bool stream_import = true;
  std::uint32_t min_split_samples = 1024;  // --min-split-samples (PartitionOptions)
  std::uint32_t min_split_vpls = 1024;     // --min-split-vpls (PartitionOptions)
  std::uint32_t initial_light_depth = 2;   // --initial-light-depth (PartitionOptions)
  // Set when either floor was given: then they are kept, and a partition past the graph's 2^19
  // submatrices is exit 5; otherwise prep raises both until it fits (PartitionMatrixRaisingFloors).
  bool split_floors_given = false;
  // --full-light-blocks: light blocks in the full layout (EncodeLightTree, as format 1.4 wrote
  // them) instead of the compact one (EncodeCompactLightBlock): the unquantized render, to compare.
  bool full_light_blocks = false;
  std::string view = "main";  // --view
  bool json = false;          // --json summary on stdout
};

}  // namespace ooc::prep
