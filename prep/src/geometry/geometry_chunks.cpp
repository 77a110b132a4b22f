// Algorithm 1 of the paper, lines 2–9: the geometry chunks and their two-level hierarchy.
//
//   OUTOFCORESORTTRIANGLES()
//   while READCHUNK() != EOF
//     CONSTRUCTSBVH(); CREATEANDSTREAMOUTCHUNK(); mesh_representive_list ← root
//   CONSTRUCTHIGHLEVELHLBVH(mesh_representive_list)
//
// The sorter's merge pushes the sorted triangles into READCHUNK; each completed chunk goes to a
// worker thread for its SBVH and payloads while the merge goes on, and is streamed out in chunk
// order, so at most kGeometryChunksInFlight + 1 chunks exist at any time (their memory is taken
// from the sort's share of the budget).
#include "ooc/prep/geometry/geometry_chunks.h"

#include <chrono>
#include <cmath>
#include <deque>
#include <future>
#include <mutex>
#include <string>
#include <utility>

#include "ooc/format/error.h"
#include "ooc/format/log.h"
#include "ooc/prep/geometry/embree_device.h"
#include "ooc/prep/geometry/hlbvh.h"
#include "ooc/prep/geometry/morton.h"
#include "ooc/prep/geometry/sbvh.h"

namespace ooc::prep {
namespace {

// CREATEANDSTREAMOUTCHUNK: hands the chunk and its payloads to the archive writer; only its
// bounds (the "mesh_representive_list" entry of Algorithm 1 of the paper) and its size stay.
void CreateAndStreamOutChunk(
    std::uint32_t chunk_index, const GeometryChunk& chunk, EncodedChunk&& encoded,
    const std::function<void(std::uint32_t, const GeometryChunk&, EncodedChunk&&)>& stream_out,
    GeometryStageResult& result) {
  if (stream_out) stream_out(chunk_index, chunk, std::move(encoded));
  result.chunk_bounds.push_back(chunk.bounds);
  result.chunk_triangles.push_back(chunk.triangles.size());
  result.references += chunk.refs.size();
}

}  // namespace

Bounds3 SceneBounds(const Scene& scene) {
  // A streamed import summed its bounds while appending; its cleaning dropped non-finite vertices.
  if (scene.streamed()) return scene.TriangleBounds();
  Bounds3 bounds;
  for (std::size_t i = 0; i < scene.triangles.size(); ++i)
    for (const glm::vec3& p : scene.triangles[i].p) {
      if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z))
        ThrowBadInput("scene triangle " + std::to_string(i) + " has a non-finite vertex");
      const float v[3] = {p.x, p.y, p.z};
      bounds.Extend(v);
    }
  return bounds;
}

layout::Triangle MakeSortRecord(const Scene& scene, std::uint64_t index) {
  return MakeSortRecord(scene, index, scene.triangle(index));
}

layout::Triangle MakeSortRecord(const Scene& scene, std::uint64_t index, const SceneTriangle& s) {
  if (s.material >= scene.materials.size())
    ThrowBadInput("scene triangle " + std::to_string(index) + " names material " +
                  std::to_string(s.material) + " of " + std::to_string(scene.materials.size()));
  layout::Triangle t{};
  for (int k = 0; k < 3; ++k) {
    t.v0[k] = s.p[0][k];
    t.v1[k] = s.p[1][k];
    t.v2[k] = s.p[2][k];
  }
  t.material = s.material;
  t.prim_id = std::uint32_t(index);
  const std::uint32_t mflags = scene.materials[s.material].flags;
  t.flags = 0;
  if (mflags & layout::kMaterialEmissive) {
    t.flags |= layout::kTriangleEmissive;
    if (mflags & layout::kMaterialDoubleSided) t.flags |= layout::kTriangleDoubleSidedEmitter;
  }
  return t;
}

void OutOfCoreSortTriangles(const Scene& scene, const Bounds3& scene_bounds,
                            ExternalSorter<layout::Triangle>& sorter) {
  // A streamed scene is read front to back from its triangle file: the scene's triangles are
  // never all in memory, only the sorter's budget of records.
  scene.ForEachTriangle([&](std::uint64_t i, const SceneTriangle& s) {
    const layout::Triangle t = MakeSortRecord(scene, i, s);
    // Centroid in double: the sum of three large floats must not round away small offsets.
    const float c[3] = {float((double(t.v0[0]) + t.v1[0] + t.v2[0]) / 3.0),
                        float((double(t.v0[1]) + t.v1[1] + t.v2[1]) / 3.0),
                        float((double(t.v0[2]) + t.v1[2] + t.v2[2]) / 3.0)};
    sorter.Add(MortonCode64(c, scene_bounds), t);
  });
}

std::vector<std::uint64_t> ChunkSizes(std::uint64_t total, std::uint64_t chunk) {
  OOC_CHECK(chunk > 0);
  const std::uint64_t n = total / chunk + (total % chunk != 0);
  std::vector<std::uint64_t> sizes(n, n ? total / n : 0);
  for (std::uint64_t i = 0; i < (n ? total % n : 0); ++i) ++sizes[i];
  return sizes;
}

ChunkReader::ChunkReader(std::uint64_t total, std::uint64_t chunk) : sizes_(ChunkSizes(total, chunk)) {}

bool ChunkReader::ReadChunk(const layout::Triangle& triangle) {
  if (complete_) {
    OOC_CHECK(next_ < sizes_.size());  // more elements than announced is a bug of the caller
    current_.clear();
    current_.reserve(sizes_[next_]);
    ++next_;
    complete_ = false;
  }
  current_.push_back(triangle);
  complete_ = current_.size() == sizes_[next_ - 1];
  return complete_;
}

GeometryStageResult BuildGeometryChunks(
    const Scene& scene, std::uint64_t chunk_triangles, std::uint64_t host_budget,
    const std::filesystem::path& temp_dir,
    const std::function<void(std::uint32_t, const GeometryChunk&)>& stream_out) {
  return BuildGeometryChunks(scene, chunk_triangles, host_budget, temp_dir, nullptr,
                             [&](std::uint32_t index, const GeometryChunk& chunk, EncodedChunk&&) {
                               if (stream_out) stream_out(index, chunk);
                             });
}

GeometryStageResult BuildGeometryChunks(
    const Scene& scene, std::uint64_t chunk_triangles, std::uint64_t host_budget,
    const std::filesystem::path& temp_dir,
    const std::function<EncodedChunk(std::uint32_t, const GeometryChunk&)>& encode,
    const std::function<void(std::uint32_t, const GeometryChunk&, EncodedChunk&&)>& stream_out) {
  using Clock = std::chrono::steady_clock;
  if (chunk_triangles == 0) ThrowBadArguments("--chunk-triangles must be at least 1");
  const std::uint64_t total = scene.triangle_count();
  if (total >= layout::kInvalidIndex)
    ThrowResourceLimit("the scene has " + std::to_string(total) +
                       " triangles; at most 2^32 - 2 are supported");
  const std::uint64_t chunk_bytes =
      std::min(chunk_triangles, std::max<std::uint64_t>(total, 1)) * kChunkBytesPerTriangle;
  const std::uint64_t min_budget = chunk_bytes + ExternalSorter<layout::Triangle>::kMinBudgetBytes;
  if (host_budget < min_budget)
    ThrowResourceLimit("--host-budget " + std::to_string(host_budget) + " bytes cannot hold a chunk of " +
                       std::to_string(chunk_triangles) + " triangles and the sort (needs at least " +
                       std::to_string(min_budget) +
                       " bytes; raise --host-budget or lower --chunk-triangles)");
  // Chunks in flight beside the one the merge fills, as many as the budget spares for them
  // (0: each chunk is built on this thread before the merge goes on).
  std::uint64_t in_flight =
      std::min<std::uint64_t>(kGeometryChunksInFlight, total / std::max<std::uint64_t>(1, chunk_triangles));
  while (in_flight > 0 && host_budget < min_budget + in_flight * chunk_bytes) --in_flight;

  GeometryStageResult result;
  const auto t0 = Clock::now();
  result.scene_bounds = SceneBounds(scene);

  // OUTOFCORESORTTRIANGLES
  ExternalSorter<layout::Triangle> sorter(host_budget - (in_flight + 1) * chunk_bytes, temp_dir);
  sorter.Reserve(total);
  OutOfCoreSortTriangles(scene, result.scene_bounds, sorter);

  EmbreeDevice device;
  ChunkReader reader(total, chunk_triangles);
  double sbvh_seconds = 0.0;
  // CONSTRUCTSBVH and the payloads of one chunk: one SBVH build at a time on the device.
  struct Built {
    GeometryChunk chunk;
    EncodedChunk encoded;
    double sbvh_seconds = 0;
  };
  std::mutex sbvh_mutex;
  auto build = [&](std::uint32_t index, std::vector<layout::Triangle> triangles) {
    Built out;
    {
      const std::lock_guard<std::mutex> lock(sbvh_mutex);
      const auto b0 = Clock::now();
      // The scene's box is the spatial-split reference, as in Embree's build of the whole scene.
      out.chunk = ConstructSbvh(device, triangles, result.scene_bounds);
      out.sbvh_seconds = std::chrono::duration<double>(Clock::now() - b0).count();
    }
    std::vector<layout::Triangle>().swap(triangles);
    if (encode) out.encoded = encode(index, out.chunk);
    return out;
  };
  auto finish = [&](std::uint32_t index, Built&& built) {
    sbvh_seconds += built.sbvh_seconds;
    CreateAndStreamOutChunk(index, built.chunk, std::move(built.encoded), stream_out, result);
  };
  // Declared after everything the jobs use, so that on an exception its destructor waits for
  // the jobs still running before their inputs go away.
  std::deque<std::pair<std::uint32_t, std::future<Built>>> jobs;
  sorter.Finish([&](std::uint64_t, const layout::Triangle& triangle) {
    if (!reader.ReadChunk(triangle)) return;  // READCHUNK: the chunk is not complete yet
    const std::uint32_t index = reader.chunk_index();
    if (in_flight == 0) {
      finish(index, build(index, reader.TakeChunk()));
      return;
    }
    jobs.emplace_back(index, std::async(std::launch::async, build, index, reader.TakeChunk()));
    // CREATEANDSTREAMOUTCHUNK in chunk order: whatever is done at the front, and the oldest
    // when too many are in flight.
    while (!jobs.empty() && (jobs.size() > in_flight || jobs.front().second.wait_for(std::chrono::seconds(
                                                            0)) == std::future_status::ready)) {
      finish(jobs.front().first, jobs.front().second.get());
      jobs.pop_front();
    }
  });
  while (!jobs.empty()) {
    finish(jobs.front().first, jobs.front().second.get());
    jobs.pop_front();
  }
  result.sort_runs = sorter.runs();
  OOC_CHECK(result.chunk_bounds.size() == reader.chunk_count());

  result.top_level = ConstructHighLevelHlbvh(result.chunk_bounds);
  LogInfo("geometry: " + std::to_string(total) + " triangles in " +
          std::to_string(result.chunk_bounds.size()) + " chunks, " + std::to_string(result.references) +
          " SBVH references, " + std::to_string(result.sort_runs) + " sort runs; " +
          std::to_string(std::chrono::duration<double>(Clock::now() - t0).count()) + " s (SBVH " +
          std::to_string(sbvh_seconds) + " s)");
  return result;
}

}  // namespace ooc::prep
