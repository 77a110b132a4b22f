// OUTOFCORESHADING, Algorithm 3 of the paper: visit the travel path's vertices in order, each
// with its light block and mesh block in core and locked, while the blocks of the following
// vertices load in the background as far as the budget allows.
//
//   u_visit <- NEXTVISIT; SYNCHRONOUSLYLOADBLOCK(u_visit); LOCKBLOCK(u_visit)
//   while u_visit != NULL:
//     CHECKBLOCK(u_visit)                                  wait for its loads
//     SAMPLELIGHTCUTS, VISIBILITYTEST, INTEGRATE(u_visit)  ShadingBackend::Visit (may be async)
//     u_load <- NEXTIO                                     prefetch, overlapped with the kernels
//     while u_load != NULL and HASENOUGHBUFFER(u_load):
//       ASYNCHRONOUSLYLOADBLOCK(u_load); LOCKBLOCK(u_load); u_load <- NEXTIO
//     (ShadingBackend::FinishVisit: the kernels are done)
//     UNLOCKBLOCK(u_visit); u_visit <- NEXTVISIT
//
// This code is written against ShadingBackend, not Vulkan, so it runs with a fake in tests.
// Where it differs from the listing, and why:
// - Eviction is the paper's LRU or, with SchedulerOptions::eviction = kMin, Belady's MIN over the
//   known path (eviction.h). Under kMin, NEXTIO also stops where a prefetch would evict a block
//   needed sooner than a locked one (PrefetchDoesNoHarm, eviction.h); CHECKBLOCK then loads the
//   vertex in its turn.
// - LOCKBLOCK(u_load) takes effect before ASYNCHRONOUSLYLOADBLOCK evicts anything, so making
//   room for one of u_load's blocks can never evict its other, already resident block.
// - A vertex that NEXTIO could not schedule before its turn (the buffer was full of locked
//   blocks) is loaded synchronously by CHECKBLOCK once the previous vertex is unlocked; the
//   listing would wait forever there.
// - Per-submatrix state (the samples' cuts with their occluded flags; in the paper's "Out-of-core
//   Shading" visibility is the AND over the submatrix's mesh blocks) is allocated when the
//   submatrix's first vertex on the path is scheduled for loading and freed after its last
//   vertex ran. It is never evicted, so it is counted in HASENOUGHBUFFER and in the budget.
//   Since the strategy decides how many states live at once, the path is checked up front
//   against the budget (kResourceLimit).
#pragma once

#include <cstdint>
#include <functional>
#include <vector>

#include "ooc/shade/core/block_residency.h"
#include "ooc/shade/core/shading_backend.h"
#include "ooc/shade/core/travel_graph.h"

namespace ooc::shade {

struct SchedulerOptions {
  std::uint64_t budget_bytes = 0;   // --device-budget: the peak of everything counted below
  std::uint64_t reserve_bytes = 0;  // fixed device allocations (framebuffer, ...), held throughout
  // Called after each vertex with (vertices done, vertex count); optional.
  std::function<void(std::uint32_t, std::uint32_t)> progress;
  // At most this many vertices scheduled ahead of the one being visited (bounds the loads in
  // flight, e.g. host staging memory); 0 = as many as the budget allows, Algorithm 3 as written.
  std::uint32_t max_prefetch_vertices = 0;
  // Which evictable block a load that needs room gives up (eviction.h): the paper's LRU, or MIN
  // (farthest next use on `path`, which the scheduler knows whole).
  Eviction eviction = Eviction::kLru;
  // Blocks already on the device when the run starts (the previous sample window's, which the
  // backend kept: BlockResidency::ResidentBlocks of that run), adopted in this order before the
  // first vertex: evictable, and not loaded again where the path uses them. The graph's block
  // ids and sizes must be those of the run that left them.
  std::vector<CarriedBlock> resident;
};

struct SchedulerStats {
  ResidencyStats residency;  // loads, evictions, bytes loaded, peak / current bytes, states
  std::uint32_t vertices_visited = 0;
  std::uint32_t synchronous_vertices = 0;  // loaded by SYNCHRONOUSLYLOADBLOCK or CHECKBLOCK
  std::uint32_t prefetched_vertices = 0;   // scheduled by NEXTIO while another vertex ran
  double total_s = 0;
  double io_wait_s = 0;  // inside ShadingBackend::WaitLoaded
  double compute_s = 0;  // inside Visit + FinishVisit
  double io_busy_s = 0;  // ShadingBackend::IoBusySeconds at the end
  // 1 - io_wait / io_busy, clamped to [0, 1]: the share of the load time that ran behind
  // compute. 0 when the backend does not measure its busy time.
  double io_hidden_fraction = 0;
};

class Scheduler {
 public:
  // Prepares to shade `graph` along `path` (a permutation of its vertices, OOC_CHECK) through
  // `backend`. graph and backend must outlive the scheduler. Throws ooc::Error kResourceLimit
  // up front when options.budget_bytes cannot hold the largest vertex plus the reserve (the
  // message names the vertex and the bytes needed), or when the submatrix states that `path`
  // keeps alive at once do not fit beside a vertex (the message names the path position).
  Scheduler(const TravelGraph& graph, std::vector<std::uint32_t> path, ShadingBackend& backend,
            SchedulerOptions options);

  // OUTOFCORESHADING: runs the whole path once. Precondition: called once.
  SchedulerStats Run();

  const BlockResidency& residency() const { return residency_; }
  const std::vector<std::uint32_t>& path() const { return path_; }
  // Bytes the path needs at its worst position: reserve + live states + the vertex's blocks.
  std::uint64_t PathPeakNeed() const { return path_peak_need_; }

 private:
  static constexpr std::uint32_t kNone = 0xFFFFFFFFu;
  std::uint32_t NextVisit();
  std::uint32_t NextIO() const;
  bool HasEnoughBuffer(std::uint32_t position) const;
  bool PrefetchDoesNoHarm(std::uint32_t position) const;
  void LockBlock(std::uint32_t position);
  void UnlockBlock(std::uint32_t vertex);
  void AsynchronouslyLoadBlock(std::uint32_t position);
  void SynchronouslyLoadBlock(std::uint32_t position);
  void CheckBlock(std::uint32_t position);
  void CheckPathFitsBudget();
  void AdoptCarried();

  const TravelGraph& graph_;
  std::vector<std::uint32_t> path_;
  ShadingBackend& backend_;
  SchedulerOptions options_;
  BlockResidency residency_;
  std::vector<std::uint32_t> first_position_, last_position_;  // per submatrix, on the path
  std::vector<std::uint32_t> next_uses_;                       // NextUses(path_) under kMin
  std::uint32_t visit_position_ = 0;                           // path position of the next NEXTVISIT
  std::uint32_t io_position_ = 0;  // path position of the next vertex NEXTIO returns
  std::uint64_t path_peak_need_ = 0;
  bool ran_ = false;
  SchedulerStats stats_;
};

// OUTOFCORESHADING as one call: Scheduler(graph, path, backend, options).Run().
SchedulerStats OutOfCoreShading(const TravelGraph& graph, std::vector<std::uint32_t> path,
                                ShadingBackend& backend, SchedulerOptions options);

}  // namespace ooc::shade
