// embree_commit_bench: the yardstick for bench/prep_bench.py. Loads a scene with the same
// importer as ooc-prep (ooc::prep::ImportScene) and times Embree's own in-core build of the same
// triangles at RTC_BUILD_QUALITY_HIGH (SBVH with spatial splits, like the geometry chunks):
// rtcNewScene + one triangle geometry + rtcCommitScene. Prints one JSON object on stdout.
//
//   embree_commit_bench SCENE [--repeat N] [--threads T]
//
// Exit codes as ooc-prep: 1 bad arguments, 2 bad input, 3 unsupported, 5 out of memory.
#include <embree3/rtcore.h>
#include <sys/resource.h>
#include <time.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <new>
#include <nlohmann/json.hpp>
#include <string>

#include "ooc/format/error.h"
#include "ooc/prep/geometry/embree_device.h"
#include "ooc/prep/import/scene.h"

namespace {

using Clock = std::chrono::steady_clock;

double Seconds(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double>(b - a).count();
}

// CPU seconds of all the process's threads: on a shared machine the wall time of a build
// depends on the other load, its CPU time much less.
double ProcessCpuSeconds() {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return double(ts.tv_sec) + 1e-9 * double(ts.tv_nsec);
}

std::uint64_t PeakRssBytes() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return std::uint64_t(u.ru_maxrss) * 1024;  // Linux reports KiB
}

struct CommitTimes {
  double setup_s = 0;       // rtcNewScene, rtcNewGeometry, filling the shared vertex/index buffers
  double commit_s = 0;      // rtcCommitGeometry + rtcCommitScene: the BVH build itself
  double commit_cpu_s = 0;  // CPU seconds of the commit, all threads
};

// One HIGH-quality build of `scene`'s triangles (unindexed, as ooc-prep stores them).
CommitTimes CommitOnce(ooc::prep::EmbreeDevice& device, const ooc::prep::Scene& scene) {
  CommitTimes t;
  const auto t0 = Clock::now();
  RTCScene rtc = rtcNewScene(device);
  rtcSetSceneBuildQuality(rtc, RTC_BUILD_QUALITY_HIGH);
  const std::size_t n = scene.triangles.size();
  RTCGeometry geom = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_TRIANGLE);
  rtcSetGeometryBuildQuality(geom, RTC_BUILD_QUALITY_HIGH);
  auto* v = static_cast<float*>(
      rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 3 * sizeof(float), 3 * n));
  auto* idx = static_cast<unsigned*>(
      rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 3 * sizeof(unsigned), n));
  if (!v || !idx) {
    rtcReleaseGeometry(geom);
    rtcReleaseScene(rtc);
    device.ThrowIfError("embree_commit_bench: vertex buffers");
    throw std::bad_alloc();
  }
  for (std::size_t i = 0; i < n; ++i)
    for (int k = 0; k < 3; ++k) {
      const glm::vec3& p = scene.triangles[i].p[k];
      v[9 * i + 3 * k + 0] = p.x;
      v[9 * i + 3 * k + 1] = p.y;
      v[9 * i + 3 * k + 2] = p.z;
      idx[3 * i + k] = unsigned(3 * i + k);
    }
  const auto t1 = Clock::now();
  const double cpu1 = ProcessCpuSeconds();
  rtcCommitGeometry(geom);
  rtcAttachGeometry(rtc, geom);
  rtcReleaseGeometry(geom);
  rtcCommitScene(rtc);
  const auto t2 = Clock::now();
  t.commit_cpu_s = ProcessCpuSeconds() - cpu1;
  device.ThrowIfError("embree_commit_bench: rtcCommitScene");
  rtcReleaseScene(rtc);
  t.setup_s = Seconds(t0, t1);
  t.commit_s = Seconds(t1, t2);
  return t;
}

}  // namespace

int main(int argc, char** argv) {
  using namespace ooc;
  std::string input;
  int repeat = 1;
  int threads = 0;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if ((a == "--repeat" || a == "--threads") && i + 1 < argc) {
      const int value = std::atoi(argv[++i]);
      (a == "--repeat" ? repeat : threads) = value;
    } else if (a == "-h" || a == "--help") {
      std::printf("usage: embree_commit_bench SCENE [--repeat N] [--threads T]\n");
      return 0;
    } else if (input.empty() && a[0] != '-') {
      input = a;
    } else {
      std::fprintf(stderr, "embree_commit_bench: unexpected argument '%s'\n", a.c_str());
      return int(ExitCode::kBadArguments);
    }
  }
  if (input.empty() || repeat < 1 || threads < 0) {
    std::fprintf(stderr, "usage: embree_commit_bench SCENE [--repeat N>=1] [--threads T>=0]\n");
    return int(ExitCode::kBadArguments);
  }
  try {
    const auto t0 = Clock::now();
    const prep::Scene scene = prep::ImportScene(input);
    const double import_s = Seconds(t0, Clock::now());
    const std::uint64_t rss_after_import = PeakRssBytes();
    prep::EmbreeDevice device(threads > 0 ? "threads=" + std::to_string(threads) : "");
    device.ThrowIfError("embree_commit_bench: rtcNewDevice");
    nlohmann::json out;
    out["scene"] = input;
    out["triangles"] = scene.triangles.size();
    out["import_s"] = import_s;
    out["peak_rss_after_import_bytes"] = rss_after_import;
    double best_commit = 1e300, best_setup = 1e300, best_cpu = 1e300;
    nlohmann::json runs = nlohmann::json::array();
    for (int r = 0; r < repeat; ++r) {
      const CommitTimes t = CommitOnce(device, scene);
      runs.push_back({{"setup_s", t.setup_s}, {"commit_s", t.commit_s}, {"commit_cpu_s", t.commit_cpu_s}});
      best_commit = std::min(best_commit, t.commit_s);
      best_setup = std::min(best_setup, t.setup_s);
      best_cpu = std::min(best_cpu, t.commit_cpu_s);
    }
    out["runs"] = runs;
    out["setup_s"] = best_setup;
    out["commit_s"] = best_commit;  // the best of --repeat runs
    out["commit_cpu_s"] = best_cpu;
    out["triangles_per_s"] = double(scene.triangles.size()) / best_commit;
    out["peak_rss_bytes"] = PeakRssBytes();
    std::cout << out.dump(2) << "\n";
  } catch (const Error& e) {
    std::fprintf(stderr, "embree_commit_bench: error: %s\n", e.what());
    return int(e.code());
  } catch (const std::bad_alloc&) {
    std::fprintf(stderr, "embree_commit_bench: error: out of host memory\n");
    return int(ExitCode::kResourceLimit);
  }
  return 0;
}
