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
#include "ooc/format/units.h"
#include "ooc/format/version.h"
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

}  // namespace

int main(int argc, char** argv) {
  using namespace ooc;
  CLI::App app{"ooc-prep: convert scenes into an out-of-core many-lights archive"};
  app.footer(kExitCodeHelp);
  app.set_version_flag("--version", std::string("ooc-prep ") + OOC_VERSION_STRING);
  app.require_subcommand(1);

  prep::BuildOptions o;
  std::string eye, target, up, fov_axis, resolution, block_bytes, device_budget, host_budget;
  float fov = 0;
  auto* build =
      app.add_subcommand("build", "Convert INPUT (.obj, .ply, .gltf, .glb, Mitsuba 3 .xml) into an archive");
  build->add_option("INPUT", o.input, "Scene file")->required();
  build->add_option("-o,--output", o.output, "Archive to write (OUT.ooc)")->required();
  build->add_option("--eye", eye, "Camera position X,Y,Z (inputs without a camera)");
  build->add_option("--target", target, "Camera target X,Y,Z");
  build->add_option("--up", up, "Camera up X,Y,Z");
  auto* fov_opt = build->add_option("--fov", fov, "Full field of view in degrees along --fov-axis");
  build->add_option("--fov-axis", fov_axis, "x | y | smaller (default smaller)");
  auto* resolution_opt = build->add_option(
      "--resolution", resolution, "Image size WxH (default 256x256, or a Mitsuba XML scene's film size)");
  build->add_option("--spp", o.spp, "Surface samples per pixel, stratified and jittered (default 1)")
      ->check(CLI::PositiveNumber);
  build->add_flag("--adaptive-spp", o.adaptive_spp,
                  "--spp samples only in pixels whose surface varies (edges, silhouettes, creases); "
                  "one at the centre elsewhere");
  build->add_option("--max-cut", o.max_cut_size,
                    "Most lightcut nodes a sample keeps per submatrix, 1-256; the per-sample state is "
                    "budgeted for it (default 64)");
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
  build->add_option("--seed", o.seed, "Random seed (default 1)");
  build->add_option("--chunk-triangles", o.chunk_triangles, "Triangles per geometry chunk (default 65536)")
      ->check(CLI::PositiveNumber);
  build->add_option("--chunk-vpls", o.chunk_vpls, "VPLs per light chunk (default 65536)")
      ->check(CLI::PositiveNumber);
  build->add_option("--block-bytes", block_bytes, "Largest mesh block (default 16MiB)");
  build->add_option("--device-budget", device_budget, "Device memory a submatrix must fit (default 512MiB)");
  build->add_option("--host-budget", host_budget, "Host memory for in-core sorting (default 1GiB)");
  build
      ->add_option(
          "--min-split-samples", o.min_split_samples,
          "PARTITIONMATRIX splits sample nodes for visibility only while they hold this many samples "
          "(default 1024; 1 = the paper's rule)")
      ->check(CLI::PositiveNumber);
  build
      ->add_option("--min-split-vpls", o.min_split_vpls,
                   "... and light nodes only while they hold this many VPLs "
                   "(default 1024; 1 = the paper's rule)")
      ->check(CLI::PositiveNumber);
  build->add_option("--view", o.view, "View name (default main)");
  build->add_flag("--json", o.json, "Print a JSON summary on stdout");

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
      if (!eye.empty()) o.camera.eye = prep::ParseVec3(eye, "--eye");
      if (!target.empty()) o.camera.target = prep::ParseVec3(target, "--target");
      if (!up.empty()) o.camera.up = prep::ParseVec3(up, "--up");
      if (fov_opt->count() > 0) o.camera.fov_deg = fov;
      if (!fov_axis.empty()) o.camera.fov_axis = prep::ParseFovAxis(fov_axis);
      if (!resolution.empty()) {
        // from_chars, not sscanf("%u"): 4294967297 must not wrap to 1.
        const std::size_t x = resolution.find('x');
        const std::uint64_t w =
            x == std::string::npos ? 0 : ParseCount(resolution.substr(0, x), "--resolution");
        const std::uint64_t h =
            x == std::string::npos ? 0 : ParseCount(resolution.substr(x + 1), "--resolution");
        if (w == 0 || h == 0 || w > 65536 || h > 65536)
          ThrowBadArguments("--resolution: '" + resolution +
                            "' is not WxH with sides 1-65536 (e.g. 512x512)");
        o.width = unsigned(w);
        o.height = unsigned(h);
      }
      o.resolution_given = resolution_opt->count() > 0;
      o.bounces_given = bounces_opt->count() > 0;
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
      if (!block_bytes.empty()) o.block_bytes = ParseSize(block_bytes, "--block-bytes");
      if (!device_budget.empty()) o.device_budget = ParseSize(device_budget, "--device-budget");
      if (!host_budget.empty()) o.host_budget = ParseSize(host_budget, "--host-budget");
      RemoveTemporariesOnSignal(prep::BuildTemporaries(o));
      const nlohmann::json summary = prep::Build(o);
      if (o.json) std::cout << summary.dump(2) << "\n";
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
