// `ooc-prep view`: new views (cameras) on a finished archive, without its scene file and
// without touching its geometry and light chunks: the same view stage as `ooc-prep build`
// (stages.h) runs against the archive's scene half, and the new chunks, index and manifest are
// appended in place (ArchiveWriter::OpenForAppend; docs/format.md "Appending to an archive").
#pragma once

#include <cstdint>
#include <filesystem>
#include <functional>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "ooc/prep/import/camera.h"

namespace ooc::prep {

// Options of `ooc-prep view`. Each per-view option left unset is taken from the archive's
// first view (its manifest entry: camera, resolution, spp, and "prep": adaptive spp, max cut,
// device budget, block bytes, split floors), or the build default where that has none.
struct ViewOptions {
  std::filesystem::path archive;
  std::string view;      // --view NAME; the frames of a camera path are NAME-0000, NAME-0001, ...
  bool replace = false;  // --replace: a view of that name is replaced instead of refused

  CameraOverride camera;                             // --eye/--target/--up/--fov/--fov-axis
  std::optional<std::filesystem::path> camera_path;  // --camera-path FILE.json (camera_path.h)
  // --gltf-cameras [FILE]: one view per perspective camera of the glTF (FILE, or the archive's
  // scene source when it was a glTF and still exists).
  bool gltf_cameras = false;
  std::filesystem::path gltf;

  std::optional<std::uint32_t> width, height;  // --resolution WxH
  std::optional<std::uint32_t> spp;            // --spp
  std::optional<bool> adaptive_spp;            // --adaptive-spp / --no-adaptive-spp
  std::optional<std::uint32_t> max_cut_size;   // --max-cut
  std::optional<std::uint64_t> device_budget;  // --device-budget
  std::optional<std::uint64_t> block_bytes;    // --block-bytes
  std::optional<std::uint32_t> min_split_samples, min_split_vpls;
  std::optional<std::uint32_t> initial_light_depth;  // --initial-light-depth
  std::uint64_t host_budget = 1ull << 30;  // --host-budget: the light chunk cache gets a quarter of what
                                           // the archive's decoded textures leave of it

  // Called after the new chunks and the new index are written and fsynced, before the header
  // that commits them: tests stop the process there, as a crash would. Not a CLI flag.
  std::function<void()> before_commit_for_test;
};

// Adds the views to options.archive, each with its graph file beside the archive
// (ARCHIVE.NAME.oocg), and returns the JSON summary ({"archive", "archive_bytes", "views": [per
// view: "view" (its manifest entry, rays, hits), "partition", "blocks", "time_s"], "time_s"}).
// The archive changes only when every view is made: until the header is rewritten it reads as
// before; an error leaves it as it was (no graph file of a new view stays). Errors:
// kBadArguments for bad options, a camera the flags make invalid, a view name the archive has
// (without `replace`); kBadInput for an archive, camera path or glTF that cannot be read (a JSON
// pointer names the bad camera path value); kUnsupported for an archive without shading chunks
// (written before format 1.3: it needs ooc-prep build again); kWriteFailure when the archive
// cannot be written, is replaced meanwhile or another `ooc-prep view` is adding to it;
// kResourceLimit as for build.
nlohmann::json AddViews(const ViewOptions& options);

// The temporaries AddViews(options) makes in this process: its scratch directory beside the
// archive ("ARCHIVE.view-tmp-PID/": the new graph files until they are moved beside the
// archive, the glTF import's triangles), for a signal handler. An append stopped by a signal
// leaves the archive as it was (the bytes after its end are dropped by the next append).
std::vector<std::filesystem::path> AddViewTemporaries(const ViewOptions& options);

}  // namespace ooc::prep
