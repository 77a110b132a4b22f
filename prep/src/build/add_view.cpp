// `ooc-prep view` (add_view.h): the view stage of `ooc-prep build` against a finished archive,
// its chunks appended in place, committed by one header write.
#include "ooc/prep/build/add_view.h"

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <set>

#include "ooc/format/archive.h"
#include "ooc/format/error.h"
#include "ooc/format/json_reader.h"
#include "ooc/format/log.h"
#include "ooc/format/manifest.h"
#include "ooc/format/open_beneath.h"
#include "ooc/format/units.h"
#include "ooc/prep/import/scene.h"
#include "ooc/prep/view/camera_path.h"
#include "stages.h"

namespace ooc::prep {
namespace {

namespace fs = std::filesystem;

fs::path ScratchDirFor(const fs::path& archive) {
  fs::path p = archive;
  p += ".view-tmp-" + std::to_string(::getpid());
  return p;
}

// The scratch directory beside the archive; removed on every exit path.
class ScratchDir {
 public:
  explicit ScratchDir(const fs::path& archive) : path_(ScratchDirFor(archive)) {
    std::error_code ec;
    fs::create_directories(path_, ec);
    if (ec) ThrowWriteFailure(path_.string() + ": cannot create the scratch directory: " + ec.message());
  }
  ~ScratchDir() {
    std::error_code ec;
    fs::remove_all(path_, ec);
  }
  const fs::path& path() const { return path_; }

 private:
  fs::path path_;
};

// One view to add: its name and the camera flags for it (the frame's over the command's).
struct Frame {
  std::string name;
  CameraOverride camera;
  std::optional<Camera> base;  // a glTF camera, which the flags then adjust
  std::string where;           // the camera path entry ("FILE: /cameras/3"), or empty
  Camera resolved;             // the flags over the base: the view's camera
};

std::string FrameName(const std::string& name, std::size_t i) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "-%04zu", i);
  return name + buf;
}

// The perspective cameras of a glTF file (its whole import; the triangles go to `scratch`).
std::vector<Camera> GltfCameras(const fs::path& gltf, const fs::path& scratch) {
  std::string ext = gltf.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return char(std::tolower(c)); });
  if (ext != ".gltf" && ext != ".glb")
    ThrowBadArguments("--gltf-cameras: " + gltf.string() + " is not a glTF file (.gltf or .glb)");
  const Scene scene = ImportSceneStreamed(gltf, scratch / "triangles.bin");
  if (scene.cameras.empty()) ThrowBadInput(gltf.string() + ": the glTF has no perspective camera");
  return scene.cameras;
}

std::vector<Frame> Frames(const ViewOptions& o, const nlohmann::json& manifest, const Camera& base,
                          const fs::path& scratch) {
  if (o.camera_path && o.gltf_cameras)
    ThrowBadArguments("--camera-path and --gltf-cameras exclude each other");
  std::vector<Frame> frames;
  if (o.camera_path) {
    const std::vector<CameraOverride> path = ReadCameraPath(*o.camera_path);
    for (std::size_t i = 0; i < path.size(); ++i)
      frames.push_back({FrameName(o.view, i), OverlayCamera(o.camera, path[i]), std::nullopt,
                        o.camera_path->string() + ": /cameras/" + std::to_string(i)});
  } else if (o.gltf_cameras) {
    fs::path gltf = o.gltf;
    if (gltf.empty()) {
      // The archive remembers its source's absolute path (manifest scene.source_path).
      const JsonReader root(manifest, "manifest");
      const auto scene = root.Find("scene");
      const auto source = scene ? scene->Find("source_path") : std::nullopt;
      if (!source)
        ThrowBadArguments(o.archive.string() +
                          ": the archive does not record its scene file; name the glTF: "
                          "--gltf-cameras FILE");
      gltf = source->String();
      std::error_code ec;
      if (!fs::exists(gltf, ec))
        ThrowBadInput(o.archive.string() + ": its scene file " + gltf.string() +
                      " is gone; name the glTF: --gltf-cameras FILE");
    }
    const std::vector<Camera> cameras = GltfCameras(gltf, scratch);
    for (std::size_t i = 0; i < cameras.size(); ++i)
      frames.push_back(
          {FrameName(o.view, i), o.camera, cameras[i], gltf.string() + ": camera " + std::to_string(i)});
  } else {
    frames.push_back({o.view, o.camera, std::nullopt, ""});
  }
  // Every camera is resolved before any work, so a bad one fails at once.
  for (Frame& f : frames) {
    try {
      f.resolved = ResolveCamera(f.base ? f.base : std::optional<Camera>(base), f.camera);
    } catch (const Error& e) {
      if (f.where.empty()) throw;
      ThrowBadInput(f.where + ": " + e.what());
    }
  }
  return frames;
}

Camera FromManifest(const ManifestCamera& c) {
  Camera camera;
  camera.eye = {c.eye[0], c.eye[1], c.eye[2]};
  camera.target = {c.target[0], c.target[1], c.target[2]};
  camera.up = {c.up[0], c.up[1], c.up[2]};
  camera.fov_deg = c.fov_deg;
  camera.fov_axis = ParseFovAxis(c.fov_axis);
  if (c.near_clip) camera.near_clip = *c.near_clip;
  if (c.far_clip) camera.far_clip = *c.far_clip;
  return camera;
}

// The view parameters of a new view: the options where set, else the first view's.
ViewParams BaseParams(const ViewOptions& o, const nlohmann::json& manifest,
                      const std::vector<ManifestView>& views) {
  ViewParams p;  // the build defaults (BuildOptions) where the archive says nothing
  const BuildOptions defaults;
  p.width = defaults.width;
  p.height = defaults.height;
  p.spp = defaults.spp;
  p.max_cut_size = defaults.max_cut_size;
  p.device_budget = defaults.device_budget;
  p.block_bytes = defaults.block_bytes;
  p.min_split_samples = defaults.min_split_samples;
  p.min_split_vpls = defaults.min_split_vpls;
  p.initial_light_depth = defaults.initial_light_depth;
  if (!views.empty()) {
    const ManifestView& first = views.front();
    p.width = std::uint32_t(first.width);
    p.height = std::uint32_t(first.height);
    p.spp = std::uint32_t(first.spp.value_or(1));
    if (first.camera) p.camera = FromManifest(*first.camera);
    if (const auto& prep = first.prep) {
      p.adaptive_spp = prep->adaptive_spp;
      p.max_cut_size = prep->max_cut;
      p.device_budget = prep->device_budget;
      p.block_bytes = prep->block_bytes;
      p.min_split_samples = prep->min_split_samples;
      p.min_split_vpls = prep->min_split_vpls;
      p.initial_light_depth = prep->initial_light_depth;
    }
  }
  if (o.width) p.width = *o.width;
  if (o.height) p.height = *o.height;
  if (o.spp) p.spp = *o.spp;
  if (o.adaptive_spp) p.adaptive_spp = *o.adaptive_spp;
  if (o.max_cut_size) p.max_cut_size = *o.max_cut_size;
  if (o.device_budget) p.device_budget = *o.device_budget;
  if (o.block_bytes) p.block_bytes = *o.block_bytes;
  if (o.min_split_samples) p.min_split_samples = *o.min_split_samples;
  if (o.min_split_vpls) p.min_split_vpls = *o.min_split_vpls;
  if (o.initial_light_depth) p.initial_light_depth = *o.initial_light_depth;
  p.raise_split_floors = !o.min_split_samples && !o.min_split_vpls;
  p.light_cache_bytes = std::uint64_t(double(o.host_budget) * kLightCacheBudgetFraction);
  // The archive's seed, as build used it: the same pixel jitter and light block representatives
  // as a build with this camera.
  const JsonReader root(manifest, o.archive.string() + ": manifest");
  if (const auto scene = root.Find("scene"))
    if (const auto seed = scene->Find("seed")) p.seed = seed->Unsigned();
  // wo is stored only where a glossy lobe reads it (the archive's scene analysis).
  p.glossy = true;
  if (const auto effects = root.Find("effects"))
    if (const auto glossy = effects->Find("glossy"))
      if (const auto simulated = glossy->Find("simulated")) p.glossy = simulated->Bool();
  return p;
}

std::uint64_t NextId(const ArchiveWriter& writer, ChunkKind kind) {
  std::uint64_t next = 0;
  for (const ChunkEntry& e : writer.entries())
    if (e.kind == kind) next = std::max(next, e.id + 1);
  return next;
}

// The graph file for view `name`: ARCHIVE.NAME.oocg, unless a view in the manifest still
// names that file (the view being replaced): then ARCHIVE.NAME.K.oocg for the first K free, so
// the old view keeps its graph file until the new manifest commits.
fs::path GraphPathForNew(const fs::path& archive, const std::string& name,
                         const std::set<std::string>& taken) {
  fs::path p = GraphPathFor(archive, name);
  for (std::uint64_t k = 1; taken.count(p.filename().string()); ++k) {
    p = archive;
    p += "." + name + "." + std::to_string(k) + ".oocg";
  }
  return p;
}

}  // namespace

std::vector<fs::path> AddViewTemporaries(const ViewOptions& o) { return {ScratchDirFor(o.archive)}; }

nlohmann::json AddViews(const ViewOptions& o) {
  const auto t0 = std::chrono::steady_clock::now();
  nlohmann::json summary;
  // Lock the archive for appending first, then read it: no other appender can commit between.
  ArchiveWriter writer = ArchiveWriter::OpenForAppend(o.archive);
  if (o.before_commit_for_test) writer.SetBeforeHeaderHookForTest(o.before_commit_for_test);
  const ArchiveReader archive = ArchiveReader::FromFd(writer.fd(), o.archive.string());
  nlohmann::json manifest = ReadManifest(archive);
  const std::vector<ManifestView> views = ManifestViews(manifest);
  ScratchDir scratch(o.archive);
  ViewParams base = BaseParams(o, manifest, views);
  // One light block layout per archive, which the kernels are specialized for: compact where the
  // archive's blocks are (format 1.5's required bit) or it has none yet, else the full layout.
  base.compact_light_blocks = (archive.header().required_features & kFeatureCompactLightBlocks) != 0 ||
                              archive.FindAll(ChunkKind::kLightBlock).empty();
  {
    ViewParams check = base;
    check.name = o.view;
    CheckViewParams(check);
  }
  const std::vector<Frame> frames = Frames(o, manifest, base.camera, scratch.path());

  // Every name is checked before any work: the views the archive has, and the frames' own.
  std::set<std::string> names, graph_files;
  for (const ManifestView& v : views) {
    names.insert(v.name);
    if (!v.graph_file.empty()) graph_files.insert(v.graph_file);
  }
  std::set<std::string> adding;
  std::vector<ManifestView> replaced;
  for (const Frame& f : frames) {
    ViewParams check;
    check.name = f.name;
    check.device_budget = check.block_bytes = 1;
    CheckViewParams(check);
    if (!adding.insert(f.name).second) ThrowBadArguments("--view: view '" + f.name + "' is made twice");
    if (names.count(f.name)) {
      if (!o.replace)
        ThrowBadArguments(o.archive.string() + ": the archive already has a view '" + f.name +
                          "' (--replace replaces it)");
      replaced.push_back(
          *std::find_if(views.begin(), views.end(), [&](const ManifestView& v) { return v.name == f.name; }));
    }
  }
  std::vector<fs::path> graph_paths;  // per frame, beside the archive
  for (const Frame& f : frames) {
    graph_paths.push_back(GraphPathForNew(o.archive, f.name, graph_files));
    CheckRegularOutput(graph_paths.back(), "graph file");
    graph_files.insert(graph_paths.back().filename().string());
  }

  const auto t_read = std::chrono::steady_clock::now();
  const WrittenChunkReader chunks(o.archive);
  const ArchiveScene scene = ReadArchiveScene(archive.entries(), chunks, o.archive.string());
  // The archive's textures stay in memory for every frame: the light chunk cache gets its share
  // of what they leave of --host-budget, as in a build.
  const std::uint64_t host_left =
      HostBudgetAfterTextures(o.host_budget, scene.textures, "the light chunk cache");
  const std::uint64_t light_cache_bytes = std::uint64_t(double(host_left) * kLightCacheBudgetFraction);
  summary["textures"] = {{"images", scene.textures.image_count()},
                         {"decoded_bytes", scene.textures.bytes()},
                         {"light_cache_budget_bytes", light_cache_bytes}};
  summary["time_s"]["read_archive"] =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t_read).count();
  const nlohmann::json archive_effects =
      manifest.contains("effects") ? manifest["effects"] : nlohmann::json();

  // A replaced view's chunks leave the index (their bytes stay, unreferenced, until the archive
  // is built again); its graph file is removed once the new manifest commits.
  for (const ManifestView& v : replaced) {
    writer.RemoveChunk(ChunkKind::kView, v.view_chunk);
    for (std::uint64_t b = 0; b < v.light_blocks; ++b)
      writer.RemoveChunk(ChunkKind::kLightBlock, v.light_block_first + b);
    for (std::uint64_t b = 0; b < v.mesh_blocks; ++b)
      writer.RemoveChunk(ChunkKind::kMeshBlock, v.mesh_block_first + b);
  }
  std::vector<std::pair<fs::path, fs::path>> graphs;  // scratch -> beside the archive
  summary["views"] = nlohmann::json::array();
  for (std::size_t i = 0; i < frames.size(); ++i) {
    const Frame& f = frames[i];
    nlohmann::json frame_summary;
    StepTimer timer(frame_summary["time_s"]);
    ViewParams p = base;
    p.light_cache_bytes = light_cache_bytes;
    p.name = f.name;
    p.camera = f.resolved;
    // Past every id the new index holds (a reader of the old header reads the old index, so an
    // id a replaced view's chunk had may come back).
    const ViewIds ids{NextId(writer, ChunkKind::kView), NextId(writer, ChunkKind::kLightBlock),
                      NextId(writer, ChunkKind::kMeshBlock)};
    const fs::path& graph = graph_paths[i];
    ViewStageResult view = ViewStage(p, scene, chunks, ids, scratch.path() / graph.filename(), timer, writer);
    view.graph_path = graph;
    view.manifest.graph_file = graph.filename().string();
    graphs.emplace_back(scratch.path() / graph.filename(), graph);
    // The scene-wide analysis of the archive, with this view's visible emitters and occlusion.
    view.manifest.effects = archive_effects.is_object() ? archive_effects : nlohmann::json::object();
    view.manifest.effects.update(AnalyzeViewEffects(view.analysis));
    timer.Stop();

    // A replaced view keeps its place (the first view is what later views default to).
    nlohmann::json& list = manifest["views"];
    const auto same =
        std::find_if(list.begin(), list.end(), [&](const nlohmann::json& e) { return e["name"] == f.name; });
    if (same != list.end())
      *same = ManifestViewJson(view.manifest);
    else
      list.push_back(ManifestViewJson(view.manifest));
    AddViewSummary(p.adaptive_spp, view, frame_summary);
    frame_summary["view"]["graph"] = graph.string();
    frame_summary["lights"]["cache"] = ViewCacheJson(view);
    summary["views"].push_back(frame_summary);
    LogInfo("view " + f.name + ": " + std::to_string(view.manifest.samples) + " samples, " +
            std::to_string(view.manifest.submatrices) + " submatrices, " +
            std::to_string(view.manifest.mesh_blocks) + " mesh blocks, " +
            std::to_string(view.manifest.vertices) + " graph vertices");
  }

  // Commit: the graph files beside the archive (new names only: no view of the old manifest
  // names them), then the manifest, the index and the header. Until the header write the old
  // archive stands, and a failure takes the new graph files away again.
  const auto t_commit = std::chrono::steady_clock::now();
  std::vector<fs::path> placed;
  try {
    for (const auto& [from, to] : graphs) {
      std::error_code ec;
      fs::rename(from, to, ec);
      if (ec) ThrowWriteFailure(to.string() + ": moving the graph file into place failed: " + ec.message());
      placed.push_back(to);
    }
    writer.RemoveChunk(ChunkKind::kManifest, 0);
    writer.AddChunk(ChunkKind::kManifest, 0, EncodeManifest(manifest), 1);
    writer.Finish();
  } catch (...) {
    if (!writer.committed()) {  // the old manifest stands: nothing names the new graph files
      std::error_code ec;
      for (const fs::path& p : placed) fs::remove(p, ec);
    }
    throw;
  }
  // A replaced view's graph file, which no view names any more (serve jobs that opened it keep
  // reading their descriptor).
  const std::vector<ManifestView> now = ManifestViews(manifest);
  for (const ManifestView& v : replaced) {
    if (v.graph_file.empty()) continue;
    const bool still_named = std::any_of(now.begin(), now.end(),
                                         [&](const ManifestView& n) { return n.graph_file == v.graph_file; });
    std::error_code ec;
    if (!still_named) fs::remove(o.archive.parent_path() / v.graph_file, ec);
  }
  summary["time_s"]["commit"] =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t_commit).count();
  summary["archive"] = o.archive.string();
  summary["archive_bytes"] = fs::file_size(o.archive);
  summary["time_s"]["total"] = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  LogInfo("added " + std::to_string(frames.size()) + " view(s) to " + o.archive.string() + " (" +
          FormatBytes(summary["archive_bytes"]) + ")");
  return summary;
}

}  // namespace ooc::prep
