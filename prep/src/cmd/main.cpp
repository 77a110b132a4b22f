// ooc-prep: scene files in, an out-of-core archive (chunks, blocks, hierarchies) and a graph
// per view out. Thin main: parse flags, call ooc_prep, map errors to exit codes.
#include <pthread.h>
#include <signal.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <cctype>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <string>
#include <system_error>
#include <thread>
#include <vector>

#include "ooc/format/error.h"
#include "ooc/format/inspect.h"
#include "ooc/format/manifest.h"
#include "ooc/format/units.h"
#include "ooc/format/version.h"
#include "ooc/prep/build/add_view.h"
#include "ooc/prep/build/build.h"

namespace {

// SIGTERM and SIGINT stop a build without unwinding, so its temporaries beside the output (the
// archive's OUT.tmp-PID, the sorts' OUT.sort-tmp-PID/) would stay. Both signals are blocked in
// every thread (the mask is inherited, so call this before any thread starts) and one thread
// waits for them: it removes the temporaries with ordinary code, not in a signal handler, and
// exits 128 + the signal number, as a shell reports a process the signal killed.
void RemoveTemporariesOnSignal(std::vector<std::filesystem::path> temporaries) {
  sigset_t stop;
  sigemptyset(&stop);
  sigaddset(&stop, SIGTERM);
  sigaddset(&stop, SIGINT);
  pthread_sigmask(SIG_BLOCK, &stop, nullptr);
  std::thread([stop, temporaries = std::move(temporaries)] {
    int sig = 0;
    if (sigwait(&stop, &sig) != 0) return;
    for (const auto& p : temporaries) {
      // A worker may still add a file to the sort directory while it goes: try again.
      std::error_code ec;
      for (int attempt = 0; attempt < 3 && std::filesystem::exists(p, ec); ++attempt)
        std::filesystem::remove_all(p, ec);
    }
    std::fprintf(stderr, "ooc-prep: stopped by %s; removed the temporary files\n",
                 sig == SIGINT ? "SIGINT" : "SIGTERM");
    ::_exit(128 + sig);
  }).detach();
}

// The flags `build` and `view` share, as text until parsed (so both parse them one way).
struct ViewFlags {
  std::string eye, target, up, fov_axis, near_clip, far_clip, resolution, block_bytes, device_budget,
      host_budget;
  float fov = 0;
  CLI::Option* fov_opt = nullptr;
  CLI::Option* resolution_opt = nullptr;
};

void AddCameraFlags(CLI::App* cmd, ViewFlags& f) {
  cmd->add_option("--eye", f.eye, "Camera position X,Y,Z");
  cmd->add_option("--target", f.target, "Camera target X,Y,Z");
  cmd->add_option("--up", f.up, "Camera up X,Y,Z");
  f.fov_opt = cmd->add_option("--fov", f.fov, "Full field of view in degrees along --fov-axis");
  cmd->add_option("--fov-axis", f.fov_axis, "x | y | smaller (default smaller)");
  cmd->add_option("--near-clip", f.near_clip,
                  "Primary rays start this far along the viewing direction: nearer geometry is not seen "
                  "(default 0: from the eye, or a Mitsuba sensor's near_clip)");
  cmd->add_option("--far-clip", f.far_clip,
                  "Primary rays end this far along the viewing direction; inf: unclipped (default inf, "
                  "or a Mitsuba sensor's far_clip)");
  f.resolution_opt = cmd->add_option("--resolution", f.resolution, "Image size WxH");
}

ooc::prep::CameraOverride ParseCamera(const ViewFlags& f) {
  ooc::prep::CameraOverride c;
  if (!f.eye.empty()) c.eye = ooc::prep::ParseVec3(f.eye, "--eye");
  if (!f.target.empty()) c.target = ooc::prep::ParseVec3(f.target, "--target");
  if (!f.up.empty()) c.up = ooc::prep::ParseVec3(f.up, "--up");
  if (f.fov_opt->count() > 0) c.fov_deg = f.fov;
  if (!f.fov_axis.empty()) c.fov_axis = ooc::prep::ParseFovAxis(f.fov_axis);
  if (!f.near_clip.empty()) c.near_clip = ooc::prep::ParseClipDistance(f.near_clip, "--near-clip");
  if (!f.far_clip.empty()) c.far_clip = ooc::prep::ParseClipDistance(f.far_clip, "--far-clip", true);
  return c;
}

// --resolution WxH; false when the flag is absent.
bool ParseResolution(const std::string& resolution, std::uint32_t& width, std::uint32_t& height) {
  using namespace ooc;
  if (resolution.empty()) return false;
  // from_chars, not sscanf("%u"): 4294967297 must not wrap to 1.
  const std::size_t x = resolution.find('x');
  const std::uint64_t w = x == std::string::npos ? 0 : ParseCount(resolution.substr(0, x), "--resolution");
  const std::uint64_t h = x == std::string::npos ? 0 : ParseCount(resolution.substr(x + 1), "--resolution");
  if (w == 0 || h == 0 || w > 65536 || h > 65536)
    ThrowBadArguments("--resolution: '" + resolution + "' is not WxH with sides 1-65536 (e.g. 512x512)");
  width = unsigned(w);
  height = unsigned(h);
  return true;
}

}  // namespace

int main(int argc, char** argv) {
  using namespace ooc;
  CLI::App app{"ooc-prep: convert scenes into an out-of-core many-lights archive"};
  app.footer(kExitCodeHelp);
  app.set_version_flag("--version", std::string("ooc-prep ") + OOC_VERSION_STRING);
  app.require_subcommand(1);

  prep::BuildOptions o;
  ViewFlags bf;
  auto* build =
      app.add_subcommand("build", "Convert INPUT (.obj, .ply, .gltf, .glb, Mitsuba 3 .xml) into an archive");
  build->add_option("INPUT", o.input, "Scene file")->required();
  build->add_option("-o,--output", o.output, "Archive to write (OUT.ooc)")->required();
  // For inputs without a camera (a glTF camera or a Mitsuba sensor is used when absent); the
  // resolution defaults to 256x256, or a Mitsuba XML scene's film size.
  AddCameraFlags(build, bf);
  build->add_option("--spp", o.spp, "Surface samples per pixel, stratified and jittered (default 1)")
      ->check(CLI::PositiveNumber);
  build->add_flag("--adaptive-spp", o.adaptive_spp,
                  "--spp samples only in pixels whose surface varies (edges, silhouettes, creases); "
                  "one at the centre elsewhere. Traces one centre ray per pixel, then the --spp rays "
                  "only where a pixel's centre hit differs from a neighbour's");
  build->add_option("--max-cut", o.max_cut_size,
                    "Most lightcut nodes a sample keeps per submatrix, 1-256; the per-sample state is "
                    "budgeted for it (default 64; 128 and 256 at --initial-light-depth 1 and 0)");
  std::string vpls;  // parsed here: CLI11 lets counts beyond 2^64 through
  build->add_option("--vpls", vpls, "Number of VPLs in total (default 100000)");
  auto* bounces_opt = build->add_option(
      "--bounces", o.bounces,
      "Indirect bounces K; 0 = direct light only (default 1, or a Mitsuba XML scene's max_depth - 2)");
  std::vector<std::string> defines;
  build
      ->add_option("-D,--define", defines,
                   "NAME=VALUE: set the Mitsuba XML scene parameter $NAME (over its <default>); repeatable")
      ->allow_extra_args(false);  // one value per -D, so `-D a=1 scene.xml` leaves the INPUT alone
  build->add_option("--seed", o.seed,
                    "Seed of the VPL paths' scrambled Sobol points and the pixel jitter (default 1)");
  build->add_option("--chunk-triangles", o.chunk_triangles, "Triangles per geometry chunk (default 65536)")
      ->check(CLI::PositiveNumber);
  build->add_option("--chunk-vpls", o.chunk_vpls, "VPLs per light chunk (default 65536)")
      ->check(CLI::PositiveNumber);
  build->add_option("--block-bytes", bf.block_bytes, "Largest mesh block (default 16MiB)");
  build->add_option("--device-budget", bf.device_budget,
                    "Device memory a submatrix must fit (default 512MiB)");
  build->add_option("--host-budget", bf.host_budget,
                    "Host memory for in-core sorting and caches, less the decoded textures (default 1GiB)");
  build
      ->add_option(
          "--min-split-samples", o.min_split_samples,
          "PARTITIONMATRIX splits sample nodes for visibility only while they hold this many samples "
          "(default 1024, doubled with --min-split-vpls's while the partition gives more than 2^17 "
          "submatrices; given, kept, and past the graph's 2^19 that is exit 5; 1 = the paper's rule)")
      ->check(CLI::PositiveNumber);
  build
      ->add_option("--min-split-vpls", o.min_split_vpls,
                   "... and light nodes only while they hold this many VPLs "
                   "(default 1024, raised as --min-split-samples's; 1 = the paper's rule)")
      ->check(CLI::PositiveNumber);
  build
      ->add_option("--initial-light-depth", o.initial_light_depth,
                   "Depth of the light tree where PARTITIONMATRIX starts (default 2: every sample's "
                   "light in at least 4 parts, each cut on its own; 0: one part wherever visibility does "
                   "not split the lights, the fewest shadow rays at a coarse --error, docs/accuracy.md)")
      ->check(CLI::Range(0u, kMaxInitialLightDepth));
  build->add_flag("--full-light-blocks", o.full_light_blocks,
                  "Write light blocks in the full layout of format 1.4 (floats, 121 B per leaf) instead of "
                  "the compact one (about 60 B per leaf): the unquantized render, for comparison");
  build->add_option("--view", o.view, "View name (default main)");
  build->add_flag("--json", o.json, "Print a JSON summary on stdout");

  prep::ViewOptions vo;
  ViewFlags vf;
  std::string camera_path;
  std::uint32_t view_spp = 0, view_max_cut = 0, view_min_split_samples = 0, view_min_split_vpls = 0,
                view_initial_light_depth = 0;
  bool view_adaptive = false, view_no_adaptive = false, view_json = false;
  auto* view = app.add_subcommand(
      "view",
      "Add views (cameras) to a finished ARCHIVE without its scene file: surface samples, partition, "
      "blocks and a graph file per view; the geometry and light chunks are not touched. Options left "
      "out are the archive's first view's");
  view->add_option("ARCHIVE", vo.archive, "Archive to add the views to (written in place)")->required();
  view->add_option("--view", vo.view, "Name of the new view; a camera path's frames are NAME-0000, ...")
      ->required();
  view->add_flag("--replace", vo.replace, "Replace a view of that name instead of refusing");
  AddCameraFlags(view, vf);
  view->add_option("--camera-path", camera_path,
                   "JSON file of cameras (schemas/camera_path.json): one view per camera, NAME-0000, ...");
  auto* gltf_opt = view->add_option("--gltf-cameras", vo.gltf,
                                    "One view per perspective camera of the glTF FILE (default: the "
                                    "archive's scene file, when that was a glTF)")
                       ->expected(0, 1);
  view->add_option("--spp", view_spp, "Surface samples per pixel")->check(CLI::PositiveNumber);
  view->add_flag("--adaptive-spp", view_adaptive, "--spp samples only where a pixel's surface varies");
  view->add_flag("--no-adaptive-spp", view_no_adaptive, "--spp samples in every pixel");
  view->add_option("--max-cut", view_max_cut,
                   "Most lightcut nodes a sample keeps per submatrix, 1-256 (with --initial-light-depth "
                   "and without this, that depth's default, as for build)");
  view->add_option("--block-bytes", vf.block_bytes, "Largest mesh block");
  view->add_option("--device-budget", vf.device_budget, "Device memory a submatrix must fit");
  view->add_option("--host-budget", vf.host_budget,
                   "Host memory; the light chunk cache gets a quarter of what the archive's decoded "
                   "textures leave (default 1GiB)");
  view->add_option("--min-split-samples", view_min_split_samples, "As for build")->check(CLI::PositiveNumber);
  view->add_option("--min-split-vpls", view_min_split_vpls, "As for build")->check(CLI::PositiveNumber);
  view->add_option("--initial-light-depth", view_initial_light_depth, "As for build")
      ->check(CLI::Range(0u, kMaxInitialLightDepth));
  view->add_flag("--json", view_json, "Print a JSON summary on stdout");

  std::string archive;
  bool inspect_json = false;
  auto* inspect = app.add_subcommand("inspect", "Print an archive's contents");
  inspect->add_option("ARCHIVE", archive, "Archive to inspect")->required();
  inspect->add_flag("--json", inspect_json, "Print JSON on stdout");

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int rc = app.exit(e);
    return rc == 0 ? 0 : int(ExitCode::kBadArguments);
  }

  try {
    if (*build) {
      o.camera = ParseCamera(bf);
      ParseResolution(bf.resolution, o.width, o.height);
      o.resolution_given = bf.resolution_opt->count() > 0;
      o.bounces_given = bounces_opt->count() > 0;
      o.split_floors_given = build->count("--min-split-samples") + build->count("--min-split-vpls") > 0;
      if (!build->count("--max-cut")) o.max_cut_size = DefaultMaxCutSize(o.initial_light_depth);
      for (const std::string& d : defines) {
        const std::size_t eq = d.find('=');
        const std::string name = d.substr(0, eq);
        const bool ok = eq != std::string::npos && !name.empty() &&
                        std::all_of(name.begin(), name.end(),
                                    [](unsigned char c) { return std::isalnum(c) || c == '_'; });
        if (!ok) ThrowBadArguments("--define: '" + d + "' is not NAME=VALUE (NAME of letters, digits and _)");
        o.defines.emplace_back(name, d.substr(eq + 1));
      }
      if (!vpls.empty()) o.vpls = ParseCount(vpls, "--vpls");
      if (!bf.block_bytes.empty()) o.block_bytes = ParseSize(bf.block_bytes, "--block-bytes");
      if (!bf.device_budget.empty()) o.device_budget = ParseSize(bf.device_budget, "--device-budget");
      if (!bf.host_budget.empty()) o.host_budget = ParseSize(bf.host_budget, "--host-budget");
      RemoveTemporariesOnSignal(prep::BuildTemporaries(o));
      const nlohmann::json summary = prep::Build(o);
      if (o.json) std::cout << summary.dump(2) << "\n";
    } else if (*view) {
      vo.camera = ParseCamera(vf);
      std::uint32_t w = 0, h = 0;
      if (ParseResolution(vf.resolution, w, h)) vo.width = w, vo.height = h;
      if (!camera_path.empty()) vo.camera_path = camera_path;
      vo.gltf_cameras = gltf_opt->count() > 0;
      if (view_spp) vo.spp = view_spp;
      if (view_adaptive && view_no_adaptive)
        ThrowBadArguments("--adaptive-spp and --no-adaptive-spp exclude each other");
      if (view_adaptive || view_no_adaptive) vo.adaptive_spp = view_adaptive;
      if (view->count("--max-cut")) vo.max_cut_size = view_max_cut;
      if (view_min_split_samples) vo.min_split_samples = view_min_split_samples;
      if (view_min_split_vpls) vo.min_split_vpls = view_min_split_vpls;
      if (view->count("--initial-light-depth")) {
        vo.initial_light_depth = view_initial_light_depth;
        if (!view->count("--max-cut")) vo.max_cut_size = DefaultMaxCutSize(view_initial_light_depth);
      }
      if (!vf.block_bytes.empty()) vo.block_bytes = ParseSize(vf.block_bytes, "--block-bytes");
      if (!vf.device_budget.empty()) vo.device_budget = ParseSize(vf.device_budget, "--device-budget");
      if (!vf.host_budget.empty()) vo.host_budget = ParseSize(vf.host_budget, "--host-budget");
      RemoveTemporariesOnSignal(prep::AddViewTemporaries(vo));
      const nlohmann::json summary = prep::AddViews(vo);
      if (view_json) std::cout << summary.dump(2) << "\n";
    } else if (*inspect) {
      const nlohmann::json info = InspectArchive(archive);
      if (inspect_json)
        std::cout << info.dump(2) << "\n";
      else
        PrintInspect(info, std::cout);
    }
  } catch (const Error& e) {
    std::fprintf(stderr, "ooc-prep: error: %s\n", e.what());
    return int(e.code());
  } catch (const std::bad_alloc&) {
    std::fprintf(stderr, "ooc-prep: error: out of host memory (lower --host-budget or the chunk sizes)\n");
    return int(ExitCode::kResourceLimit);
  }
  return 0;
}
