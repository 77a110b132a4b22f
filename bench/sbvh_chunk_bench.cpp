// sbvh_chunk_bench: CONSTRUCTSBVH on the geometry chunks of a scene, without the rest of prep.
// Imports SCENE with ooc-prep's importer, sorts the triangles by the same 64-bit Morton code
// as OUTOFCORESORTTRIANGLES (in memory), cuts them into --chunk-triangles chunks as READCHUNK
// does, and builds the first --chunks of them with ConstructSbvh (all when 0). Prints one JSON
// object: build seconds (wall and process CPU), references per triangle, nodes, and the SAH
// cost of the trees (traversal 1, intersection 1, relative to each chunk's root box), so that
// a faster build that makes worse trees shows.
//
//   sbvh_chunk_bench SCENE [--chunks N] [--chunk-triangles N] [--threads T] [--repeat N]
//                    [--reference scene|chunk]
//
// --reference: the split_reference of ConstructSbvh, the scene's box as ooc-prep passes it
// (default) or none (each chunk's own box, as ooc-prep before 2026-12-15).
//
// For `perf record -g` on one chunk's build: --chunks 1 --repeat 20.
#include <time.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <nlohmann/json.hpp>
#include <string>
#include <utility>
#include <vector>

#include "ooc/format/error.h"
#include "ooc/prep/geometry/embree_device.h"
#include "ooc/prep/geometry/geometry_chunks.h"
#include "ooc/prep/geometry/morton.h"
#include "ooc/prep/geometry/sbvh.h"
#include "ooc/prep/import/scene.h"

namespace {

using Clock = std::chrono::steady_clock;

double ProcessCpuSeconds() {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return double(ts.tv_sec) + 1e-9 * double(ts.tv_nsec);
}

double HalfArea(const float lo[3], const float hi[3]) {
  const double dx = double(hi[0]) - lo[0], dy = double(hi[1]) - lo[1], dz = double(hi[2]) - lo[2];
  if (dx < 0 || dy < 0 || dz < 0) return 0.0;
  return dx * dy + dy * dz + dz * dx;
}

// SAH cost of a chunk's tree: sum over slots of area(slot) / area(root) × (1 for an inner
// child, count for a leaf), plus 1 for the root node.
double SahCost(const ooc::GeometryChunk& chunk) {
  const ooc::layout::BvhNode& root = chunk.nodes[0];
  float lo[3], hi[3];
  for (int k = 0; k < 3; ++k)
    lo[k] = std::min(root.lo0[k], root.lo1[k]), hi[k] = std::max(root.hi0[k], root.hi1[k]);
  if (root.count[1] == 0 && root.child[1] == ooc::layout::kInvalidIndex)
    for (int k = 0; k < 3; ++k) lo[k] = root.lo0[k], hi[k] = root.hi0[k];
  const double a_root = HalfArea(lo, hi);
  if (a_root <= 0) return 0.0;
  double cost = 1.0;
  for (const ooc::layout::BvhNode& n : chunk.nodes)
    for (int s = 0; s < 2; ++s) {
      if (n.count[s] == 0 && n.child[s] == ooc::layout::kInvalidIndex) continue;
      const double a = HalfArea(s == 0 ? n.lo0 : n.lo1, s == 0 ? n.hi0 : n.hi1) / a_root;
      cost += a * (n.count[s] > 0 ? double(n.count[s]) : 1.0);
    }
  return cost;
}

}  // namespace

int main(int argc, char** argv) {
  using namespace ooc;
  std::string input;
  std::uint64_t chunks = 0, chunk_triangles = 65536;
  int threads = 0, repeat = 1;
  bool scene_reference = true;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if ((a == "--chunks" || a == "--chunk-triangles" || a == "--threads" || a == "--repeat") &&
        i + 1 < argc) {
      const long long v = std::atoll(argv[++i]);
      if (a == "--chunks") chunks = std::uint64_t(v);
      if (a == "--chunk-triangles") chunk_triangles = std::uint64_t(v);
      if (a == "--threads") threads = int(v);
      if (a == "--repeat") repeat = int(v);
    } else if (a == "--reference" && i + 1 < argc) {
      const std::string v = argv[++i];
      if (v != "scene" && v != "chunk") {
        std::fprintf(stderr, "sbvh_chunk_bench: --reference scene|chunk, not '%s'\n", v.c_str());
        return int(ExitCode::kBadArguments);
      }
      scene_reference = v == "scene";
    } else if (a == "-h" || a == "--help") {
      std::printf(
          "usage: sbvh_chunk_bench SCENE [--chunks N] [--chunk-triangles N] [--threads T] [--repeat N] "
          "[--reference scene|chunk]\n");
      return 0;
    } else if (input.empty() && a[0] != '-') {
      input = a;
    } else {
      std::fprintf(stderr, "sbvh_chunk_bench: unexpected argument '%s'\n", a.c_str());
      return int(ExitCode::kBadArguments);
    }
  }
  if (input.empty() || chunk_triangles == 0 || repeat < 1 || threads < 0) {
    std::fprintf(stderr,
                 "usage: sbvh_chunk_bench SCENE [--chunks N] [--chunk-triangles N>=1] [--threads T]\n");
    return int(ExitCode::kBadArguments);
  }
  try {
    const prep::Scene scene = prep::ImportScene(input);
    const Bounds3 bounds = prep::SceneBounds(scene);
    std::vector<std::pair<std::uint64_t, layout::Triangle>> sorted(scene.triangles.size());
    for (std::size_t i = 0; i < scene.triangles.size(); ++i) {
      const layout::Triangle t = prep::MakeSortRecord(scene, i);
      const float c[3] = {float((double(t.v0[0]) + t.v1[0] + t.v2[0]) / 3.0),
                          float((double(t.v0[1]) + t.v1[1] + t.v2[1]) / 3.0),
                          float((double(t.v0[2]) + t.v1[2] + t.v2[2]) / 3.0)};
      sorted[i] = {prep::MortonCode64(c, bounds), t};
    }
    std::stable_sort(sorted.begin(), sorted.end(),
                     [](const auto& a, const auto& b) { return a.first < b.first; });
    std::vector<layout::Triangle> tris(sorted.size());
    for (std::size_t i = 0; i < sorted.size(); ++i) tris[i] = sorted[i].second;
    std::vector<std::pair<std::uint64_t, layout::Triangle>>().swap(sorted);
    const std::vector<std::uint64_t> sizes = prep::ChunkSizes(tris.size(), chunk_triangles);
    const std::size_t n_chunks = chunks == 0 ? sizes.size() : std::min<std::size_t>(chunks, sizes.size());

    prep::EmbreeDevice device(threads > 0 ? "threads=" + std::to_string(threads) : "");
    device.ThrowIfError("sbvh_chunk_bench: rtcNewDevice");
    double best_wall = 1e300, best_cpu = 1e300;
    std::uint64_t triangles = 0, refs = 0, nodes = 0;
    double sah = 0.0;
    std::vector<double> chunk_cpu(n_chunks, 1e300);
    for (int r = 0; r < repeat; ++r) {
      triangles = refs = nodes = 0;
      sah = 0.0;
      const auto t0 = Clock::now();
      const double c0 = ProcessCpuSeconds();
      std::size_t offset = 0;
      for (std::size_t c = 0; c < n_chunks; ++c) {
        const std::span<const layout::Triangle> span(tris.data() + offset, sizes[c]);
        offset += sizes[c];
        const double cc = ProcessCpuSeconds();
        const GeometryChunk chunk = prep::ConstructSbvh(device, span, scene_reference ? bounds : Bounds3{});
        chunk_cpu[c] = std::min(chunk_cpu[c], ProcessCpuSeconds() - cc);
        triangles += chunk.triangles.size();
        refs += chunk.refs.size();
        nodes += chunk.nodes.size();
        sah += SahCost(chunk) * double(chunk.triangles.size());
      }
      best_wall = std::min(best_wall, std::chrono::duration<double>(Clock::now() - t0).count());
      best_cpu = std::min(best_cpu, ProcessCpuSeconds() - c0);
    }
    nlohmann::json out;
    out["scene"] = input;
    out["chunks"] = n_chunks;
    out["reference"] = scene_reference ? "scene" : "chunk";
    out["triangles"] = triangles;
    out["sbvh_s"] = best_wall;
    out["sbvh_cpu_s"] = best_cpu;
    out["refs_per_triangle"] = double(refs) / double(std::max<std::uint64_t>(triangles, 1));
    out["nodes"] = nodes;
    out["chunk_cpu_s"] = chunk_cpu;
    out["sah_cost"] = sah / double(std::max<std::uint64_t>(triangles, 1));  // triangle-weighted mean
    std::cout << out.dump(2) << "\n";
  } catch (const Error& e) {
    std::fprintf(stderr, "sbvh_chunk_bench: error: %s\n", e.what());
    return int(e.code());
  }
  return 0;
}
