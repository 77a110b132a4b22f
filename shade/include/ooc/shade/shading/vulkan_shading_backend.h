// The Vulkan side of OUTOFCORESHADING: the ShadingBackend the scheduler drives. Blocks are read
// from the archive by the host I/O thread, verified, and uploaded into device buffers counted
// against the device budget; Visit records SAMPLELIGHTCUTS, VISIBILITYTEST and INTEGRATE.
#pragma once

#include <cstdint>
#include <functional>
#include <future>
#include <map>
#include <memory>
#include <optional>
#include <span>
#include <vector>

#include "ooc/format/archive.h"
#include "ooc/format/view_chunk.h"
#include "ooc/shade/core/cut_state.h"
#include "ooc/shade/core/eviction.h"
#include "ooc/shade/core/host_block_cache.h"
#include "ooc/shade/core/io_thread.h"
#include "ooc/shade/core/scheduler.h"
#include "ooc/shade/core/travel_graph.h"
#include "ooc/shade/vulkan/compute_pipeline.h"
#include "ooc/shade/vulkan/device_memory.h"
#include "ooc/shade/vulkan/vulkan_context.h"

namespace ooc::shade {

// One pass of SAMPLELIGHTCUTS over a submatrix: the submatrices the scheduler sees. Without
// --exact each archive submatrix is one pass; with --exact a submatrix's VPLs are split into
// passes of max_cut leaves, each its own scheduler submatrix (same samples, light block and
// mesh blocks), so the per-submatrix state keeps the size prep budgeted for. The scheduler's
// blocks are the archive's: light block l of the travel graph is archive light block l.
struct ShadingPass {
  std::uint32_t submatrix = 0;  // in the view
  std::uint32_t exact_first = 0, exact_count = 0;
  // Cut entries per sample that the pass's state holds (PassCutCapacity), and their bytes
  // (CutEntryBytes: 2 for narrow entries, shading_layout.glsl).
  std::uint32_t cut_capacity = 1;
  std::uint32_t cut_entry_bytes = 4;
  // The samples the pass shades, indexed in the resident sample buffers: the submatrix's own
  // range in a render of one window, its part of the window (from the window's first sample)
  // in a render of several (sample windows, prepared_view.h).
  std::uint32_t sample_first = 0, sample_count = 0;
};

struct ShadingSetup {
  const VulkanContext* context = nullptr;
  DeviceBudget* budget = nullptr;
  const ArchiveReader* archive = nullptr;
  const ViewChunk* view = nullptr;
  std::vector<ShadingPass> passes;
  std::vector<std::size_t> light_block_entry;                // per light block: archive index
  std::vector<std::vector<std::size_t>> mesh_block_entries;  // per mesh block: geometry chunk indices
  const Buffer* samples = nullptr;
  const Buffer* materials = nullptr;
  const Buffer* accum = nullptr;
  // The samples' texture colours (one RGB9E5 word per sample) when the `textures` effect is
  // simulated: the kernels' kTextures variant multiplies each sample's diffuse colour by it.
  // Null: the untextured kernels.
  const Buffer* texture_color = nullptr;
  bool exact = false;
  bool glossy = false;  // run the glossy kernel variants
  // CutState::kRecomputed: the scratch the cut of the vertex being visited is rebuilt in (the
  // largest pass's samples x capacity x entry bytes); the states are then occlusion bits. Null
  // for kStored.
  const Buffer* cut_scratch = nullptr;
  float error = 0.01f;
  float min_distance2 = 0;
  bool error_bound = false;  // INTEGRATE bounds each sample's lightcut error (SampleAccum::error_bound)
  // Set: VISIBILITYTEST runs in slices of about kSliceSeconds each, and this is called between
  // them; it may throw to stop the render (a cancelled service job), so a cancel waits for one
  // slice, not for the whole vertex. Unset (the CLI): one dispatch per vertex.
  std::function<void()> between_slices;
  // VISIBILITYTEST with one invocation per sample looping over its entries (true) or one per
  // (sample, entry) (false); nullopt: the loop on CPU devices (lavapipe), entries elsewhere.
  std::optional<bool> visibility_per_sample;
  // The host block cache's pool (--host-budget less what shade holds besides blocks): blocks in
  // flight and blocks kept as prepared, host_block_cache.h. 0: no cache, every load read from
  // disk and prepared (shade without --host-budget).
  std::uint64_t host_cache_bytes = 0;
  Eviction host_eviction = Eviction::kMin;
};

// Upper bounds of the device bytes a light block, a mesh block and a pass's state allocate (the
// travel graph's sizes), from the archive's payload sizes; `slack` is StorageBufferSlack, added
// per buffer.
std::uint64_t LightBlockDeviceBytes(const ArchiveReader& archive, std::size_t entry, std::uint64_t slack);
std::uint64_t MeshBlockDeviceBytes(const ArchiveReader& archive,
                                   std::span<const std::size_t> geometry_entries, std::uint64_t slack);
// What each block costs on the host (HostBlockCost), indexed by HostBlockKey with the archive's
// light-block count: light blocks by their payload, mesh blocks by their payloads and prepared
// arrays (MeshBlockDeviceBytes without slack bounds those).
std::vector<HostBlockCost> HostBlockCosts(const ArchiveReader& archive,
                                          std::span<const std::size_t> light_block_entry,
                                          std::span<const std::vector<std::size_t>> mesh_block_entries);
// The bytes of one cut entry of a pass over a light block of `light_block_leaves` leaves: 2
// (narrow entries: index, leaf and occluded bits) when the block has at most
// kNarrowCutMaxLeaves leaves, so every index fits 14 bits; else 4 (the reference, with
// kCutOccludedBit once occluded).
std::uint32_t CutEntryBytes(std::uint32_t light_block_leaves);
// cut_capacity entries of entry_bytes per sample.
std::uint64_t PassStateBytes(std::uint32_t sample_count, std::uint32_t cut_capacity,
                             std::uint32_t entry_bytes, std::uint64_t slack);
// CutState::kRecomputed: one occlusion bit per cut entry, in whole 32-bit words per sample.
std::uint64_t CutBitsStateBytes(std::uint32_t sample_count, std::uint32_t cut_capacity, std::uint64_t slack);
// The cut entries a pass needs per sample: its leaves with --exact (at least 1), else the
// light block's leaf count capped at max_cut (a lightcut never has more nodes than its tree has
// leaves, so the cuts are the same as with max_cut entries); rounded up to even where the
// entries are narrow (entry_bytes 2), so a sample's entries fill whole words. On the scenes of
// docs/strategies.md most light blocks hold far fewer than 64 VPLs.
std::uint32_t PassCutCapacity(bool exact, std::uint32_t exact_count, std::uint32_t light_block_leaves,
                              std::uint32_t max_cut, std::uint32_t entry_bytes);

// What the kernels did, from their work counters (shading_layout.glsl's kWork*).
struct WorkCounts {
  std::uint64_t cut_refinements = 0;    // SAMPLELIGHTCUTS: nodes replaced by their two children
  std::uint64_t visibility_tests = 0;   // VISIBILITYTEST: (segment, mesh block) pairs traced
  std::uint64_t chunk_traversals = 0;   // (segment, chunk) pairs whose chunk box the segment crosses
  std::uint64_t bvh_nodes_visited = 0;  // BVH nodes fetched
  std::uint64_t triangles_tested = 0;   // ray/triangle tests
  std::uint64_t capped_cuts = 0;        // lightcuts the capacity ended before --error did
  float max_capped_bound = 0;           // the largest relative error bound a capped cut kept
};

class VulkanShadingBackend final : public ShadingBackend {
 public:
  explicit VulkanShadingBackend(ShadingSetup setup);
  ~VulkanShadingBackend() override;

  std::uint64_t BeginLoad(BlockId b, std::uint64_t bytes) override;
  void WaitLoaded(BlockId b) override;
  void Free(BlockId b) override;
  void AllocateState(std::uint32_t pass, std::uint64_t bytes) override;
  void FreeState(std::uint32_t pass) override;
  // Records the vertex's kernels and submits them; FinishVisit waits for them.
  void Visit(std::uint32_t vertex, bool first_of_submatrix, bool last_of_submatrix) override;
  void FinishVisit(std::uint32_t vertex) override;
  double IoBusySeconds() const override;

  // After the scheduler ran: the kernels' work counters, their device times (timestamps), and
  // the host's record / submit / wait times of the batches (one per vertex).
  WorkCounts ReadWorkCounts();
  const KernelTimer& timer() const { return timer_; }
  const BatchHostTimes& host_times() const { return batch_.host_times(); }

  void SetGraph(const TravelGraph* graph) { graph_ = graph; }
  // The next sample window: its passes and travel graph, after the scheduler finished the last
  // (no load in flight). Keeps the resident blocks, which the next window's scheduler adopts
  // (BlockResidency::ResidentBlocks, SchedulerOptions::resident), and drops any state; the
  // counters, timers and pipelines (built for the first window's passes; a window's capacities
  // are no larger) stay. `loads`: the block loads the scheduler will begin in the window
  // (ScheduledLoads), the future the host cache evicts by; empty: least recently used.
  void SetWindow(std::vector<ShadingPass> passes, const TravelGraph* graph,
                 std::span<const BlockId> loads = {});
  const HostCacheStats& host_cache_stats() const { return host_cache_.stats(); }
  // Seconds the I/O thread spent preparing blocks read from disk (verifying, decoding,
  // collapsing the BVHs): what a host-cache hit saves besides the read. Read after the loads.
  double prepare_seconds() const { return prepare_s_; }
  std::uint64_t bytes_read() const { return bytes_read_; }
  std::uint64_t bytes_uploaded() const { return uploader_.bytes_uploaded(); }
  std::uint64_t traversal_failures() const { return traversal_failures_; }
  const char* variant() const { return setup_.glossy ? "glossy" : "diffuse"; }
  bool visibility_per_sample() const { return visibility_per_sample_; }

 private:
  struct Resident;
  struct State;
  Resident& Block(BlockId b);
  // Verifies, decodes and repacks a block whose reads completed (on the I/O thread).
  void PrepareBlock(Resident& r) const;
  // A load's start: its reads (on the I/O thread, which then prepares it), or the cache's copy.
  void StartRead(Resident& r);
  void StartFromCache(Resident& r);
  BlockId HostBlockOfKey(std::uint32_t key) const;

  ShadingSetup setup_;
  const TravelGraph* graph_ = nullptr;
  IoThread io_;
  std::uint32_t file_ = 0;
  Uploader uploader_;
  HostBlockCache host_cache_;
  std::uint32_t light_blocks_ = 0;      // the archive's: HostBlockKey
  bool visibility_per_sample_ = false;  // resolved from ShadingSetup before the pipelines
  bool compact_lights_ = false;         // the archive's light blocks are compact (format 1.5)
  // The three kernels compiled without the spot and directional emitters' code (lights.glsl's
  // kOrientedEmitters off), for the light blocks that have none of those VPLs; and with it,
  // built when the first light block that has some is visited.
  struct Kernels;
  const Kernels& KernelsFor(bool oriented_emitters);
  std::unique_ptr<Kernels> kernels_, oriented_kernels_;
  ComputeBatch batch_;
  KernelTimer timer_;
  Buffer dummy_;
  Buffer work_;                                                // the kernels' work counters
  BufferView samples_view_, materials_view_;                   // bindings 0 and 1 as texel buffers
  BufferView texture_color_view_;                              // binding 11 (the dummy without textures)
  std::map<std::uint32_t, std::unique_ptr<Resident>> blocks_;  // by TravelGraph::BlockKey
  std::map<std::uint32_t, std::unique_ptr<State>> states_;     // by pass
  std::uint64_t bytes_read_ = 0, traversal_failures_ = 0;
  mutable double prepare_s_ = 0;  // written on the I/O thread only (PrepareBlock)
};

}  // namespace ooc::shade
