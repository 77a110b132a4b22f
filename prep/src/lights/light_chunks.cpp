// The light half of Algorithm 1 of the paper, lines 11–18 (see light_chunks.h):
//   OUTOFCORESORTVPL(); while READCHUNK() != EOF { CONSTRUCTKDTREE(); CREATEANDSTREAMOUTCHUNK();
//   VPL_chunk_list ← root } CONSTRUCTHIGHLEVELKDTREE(VPL_chunk_list).
#include "ooc/prep/lights/light_chunks.h"

#include <algorithm>
#include <deque>
#include <future>
#include <string>
#include <thread>

#include "ooc/format/error.h"
#include "ooc/format/log.h"
#include "ooc/prep/geometry/external_sort.h"
#include "ooc/prep/geometry/morton.h"

namespace ooc::prep {
namespace {

// The sort record: a VPL with the bounce that deposited it, which goes on to the chunk tree's
// leaf_bounce (the direct / indirect AOV split of ooc-shade).
struct SortedVpl {
  Vpl vpl;
  std::uint32_t bounce;
};
static_assert(sizeof(SortedVpl) == 40);

// OUTOFCORESORTVPL: generation feeds the external sorter directly, so the VPLs never need to
// fit in memory unsorted.
VplStats OutOfCoreSortVpl(const Scene& scene, const GeometryChunkSource* geometry,
                          const VplGenerationParams& generation, const Bounds3& morton_bounds,
                          ExternalSorter<SortedVpl>& sorter) {
  auto sink = [&](const Vpl& v, std::uint32_t bounce) {
    sorter.Add(MortonCode64(v.position, morton_bounds), SortedVpl{v, bounce});
  };
  return geometry ? GenerateVpls(scene, *geometry, generation, sink) : GenerateVpls(scene, generation, sink);
}

// READCHUNK: cuts a stream of `total` sorted VPLs into chunks whose sizes differ by at most
// one, calling on_chunk (VPLs, their bounces) for each as soon as it is complete.
class ChunkReader {
 public:
  using OnChunk = std::function<void(std::span<const Vpl>, std::span<const std::uint32_t>)>;
  ChunkReader(std::uint64_t total, std::uint64_t chunk_vpls, OnChunk on_chunk)
      : on_chunk_(std::move(on_chunk)) {
    chunks_ = total == 0 ? 0 : (total + chunk_vpls - 1) / chunk_vpls;
    base_ = chunks_ ? total / chunks_ : 0;
    larger_ = chunks_ ? total % chunks_ : 0;
    buffer_.reserve(std::size_t(chunks_ ? base_ + (larger_ ? 1 : 0) : 0));
    bounces_.reserve(buffer_.capacity());
  }
  void Push(const SortedVpl& v) {
    buffer_.push_back(v.vpl);
    bounces_.push_back(v.bounce);
    const std::uint64_t size = base_ + (index_ < larger_ ? 1 : 0);
    if (buffer_.size() == size) {
      on_chunk_(buffer_, bounces_);
      buffer_.clear();
      bounces_.clear();
      ++index_;
    }
  }
  std::uint64_t chunks_read() const { return index_; }
  std::uint64_t chunks() const { return chunks_; }

 private:
  OnChunk on_chunk_;
  std::uint64_t chunks_ = 0, base_ = 0, larger_ = 0, index_ = 0;
  std::vector<Vpl> buffer_;
  std::vector<std::uint32_t> bounces_;
};

// A chunk's CONSTRUCTKDTREE and the summary of its root, made on a worker thread.
struct BuiltLightChunk {
  LightTree tree;
  LightChunkSummary root;
};

// CREATEANDSTREAMOUTCHUNK: hands the chunk's tree to the archive writer and keeps its root.
void CreateAndStreamOutChunk(std::uint32_t chunk_index, const BuiltLightChunk& chunk,
                             const std::function<void(std::uint32_t, const LightTree&)>& stream_out,
                             LightStageResult& result) {
  stream_out(chunk_index, chunk.tree);
  result.chunk_summaries.push_back(chunk.root);  // VPL_chunk_list ← root
  result.chunk_bounds.push_back(chunk.root.bounds);
  result.chunk_vpls.push_back(chunk.root.vpls);
}

// The chunks' trees, built on worker threads while the sorted stream goes on, and streamed out
// in chunk order: at most kInFlight chunks at a time (each its VPLs, bounces and tree, about
// 160 B a VPL). Each tree depends only on its chunk's VPLs, so the archive is the same as with
// one thread; a chunk's error is thrown at its turn.
class LightChunkPipeline {
 public:
  LightChunkPipeline(const std::function<void(std::uint32_t, const LightTree&)>& stream_out,
                     LightStageResult& result)
      : stream_out_(stream_out), result_(result) {}
  ~LightChunkPipeline() {
    for (std::future<BuiltLightChunk>& f : pending_)
      if (f.valid()) f.wait();
  }
  void Add(std::span<const Vpl> vpls, std::span<const std::uint32_t> bounces) {
    while (pending_.size() >= kInFlight) StreamOutFront();
    pending_.push_back(
        std::async(std::launch::async, [v = std::vector<Vpl>(vpls.begin(), vpls.end()),
                                        b = std::vector<std::uint32_t>(bounces.begin(), bounces.end())] {
          BuiltLightChunk chunk{ConstructKdTree(v, b), {}};
          chunk.root = SummarizeLightTree(chunk.tree);
          return chunk;
        }));
  }
  void Finish() {
    while (!pending_.empty()) StreamOutFront();
  }

 private:
  void StreamOutFront() {
    const BuiltLightChunk chunk = pending_.front().get();
    pending_.pop_front();
    CreateAndStreamOutChunk(std::uint32_t(result_.chunk_summaries.size()), chunk, stream_out_, result_);
  }
  const std::size_t kInFlight = std::max(2u, std::thread::hardware_concurrency() + 1);
  const std::function<void(std::uint32_t, const LightTree&)>& stream_out_;
  LightStageResult& result_;
  std::deque<std::future<BuiltLightChunk>> pending_;
};

LightStageResult BuildLightChunksFrom(
    const Scene& scene, const GeometryChunkSource* geometry, VplGenerationParams generation,
    const Bounds3& scene_bounds, std::uint64_t chunk_vpls, std::uint64_t host_budget,
    const std::filesystem::path& temp_dir,
    const std::function<void(std::uint32_t chunk_index, const LightTree&)>& stream_out) {
  if (chunk_vpls == 0 || chunk_vpls > 0x7FFFFFFFull)
    ThrowBadArguments("--chunk-vpls must be between 1 and 2147483647, not " + std::to_string(chunk_vpls));
  LightStageResult result;
  result.morton_bounds = VplPositionBounds(scene);
  if (!scene_bounds.empty()) result.morton_bounds.Extend(scene_bounds);

  // The budget is shared by the sort, the tracer's wave and the geometry chunks it traces.
  // Two chunks: the one traced and the next one, loaded meanwhile (TraceClosestHits).
  const std::uint64_t load_bytes = geometry ? 2 * geometry->LoadBytes() : 0;
  generation.wave_bytes = VplWaveBytes(host_budget, generation.vpl_count, load_bytes);
  const std::uint64_t reserved = generation.wave_bytes + load_bytes;
  const std::uint64_t sort_budget = std::max(ExternalSorter<SortedVpl>::kMinBudgetBytes,
                                             host_budget > reserved ? host_budget - reserved : 0);
  ExternalSorter<SortedVpl> sorter(
      host_budget < ExternalSorter<SortedVpl>::kMinBudgetBytes ? host_budget : sort_budget, temp_dir);
  result.stats = OutOfCoreSortVpl(scene, geometry, generation, result.morton_bounds, sorter);
  OOC_CHECK(sorter.size() == result.stats.vpls);

  LightChunkPipeline pipeline(stream_out, result);
  ChunkReader reader(sorter.size(), chunk_vpls,
                     [&](std::span<const Vpl> chunk, std::span<const std::uint32_t> bounces) {
                       pipeline.Add(chunk, bounces);
                     });
  if (reader.chunks() > 0x7FFFFFFFull)
    ThrowResourceLimit("light chunks: " + std::to_string(reader.chunks()) +
                       " VPL chunks exceed 2^31 - 1 (raise --chunk-vpls)");
  Progress progress("VPL chunks", reader.chunks());
  sorter.Finish([&](std::uint64_t, const SortedVpl& v) {
    reader.Push(v);
    progress.Set(reader.chunks_read());
  });
  pipeline.Finish();
  progress.Finish();
  result.sort_runs = sorter.runs();
  OOC_CHECK(reader.chunks_read() == reader.chunks());

  result.top_level = ConstructHighLevelKdTree(result.chunk_summaries);
  LogInfo("light chunks: " + std::to_string(result.stats.vpls) + " VPLs in " +
          std::to_string(result.chunk_summaries.size()) + " chunks (" + std::to_string(result.sort_runs) +
          " sort runs)");
  return result;
}

}  // namespace

std::uint64_t VplWaveBytes(std::uint64_t host_budget, std::uint64_t vpl_count, std::uint64_t load_bytes) {
  const auto fraction = std::uint64_t(double(host_budget) * kVplWaveBudgetFraction);
  // The sort's buffer holds every VPL when they fit: the VPLs the paths give (about vpl_count,
  // the pilot's estimate being within a few per cent), with a margin for that estimate.
  const double sort_bytes = double(vpl_count) * double(sizeof(ExternalSorter<SortedVpl>::Entry)) * 1.125 +
                            double(ExternalSorter<SortedVpl>::kMinBudgetBytes);
  const double left = double(host_budget) - sort_bytes - double(load_bytes);
  if (!(left > double(fraction))) return fraction;
  return std::uint64_t(std::min(left, double(host_budget) * kVplWaveBudgetMaxFraction));
}

LightStageResult BuildLightChunks(
    const Scene& scene, const VplGenerationParams& generation, const Bounds3& scene_bounds,
    std::uint64_t chunk_vpls, std::uint64_t host_budget, const std::filesystem::path& temp_dir,
    const std::function<void(std::uint32_t chunk_index, const LightTree&)>& stream_out) {
  return BuildLightChunksFrom(scene, nullptr, generation, scene_bounds, chunk_vpls, host_budget, temp_dir,
                              stream_out);
}

LightStageResult BuildLightChunks(
    const Scene& scene, const GeometryChunkSource& geometry, const VplGenerationParams& generation,
    const Bounds3& scene_bounds, std::uint64_t chunk_vpls, std::uint64_t host_budget,
    const std::filesystem::path& temp_dir,
    const std::function<void(std::uint32_t chunk_index, const LightTree&)>& stream_out) {
  return BuildLightChunksFrom(scene, &geometry, generation, scene_bounds, chunk_vpls, host_budget, temp_dir,
                              stream_out);
}

}  // namespace ooc::prep
