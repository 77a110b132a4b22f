// OUTOFCORESHADING, Algorithm 3 of the paper (see scheduler.h for where and why it departs from the
// listing).
#include "ooc/shade/core/scheduler.h"

#include <algorithm>
#include <chrono>
#include <string>

#include "ooc/format/error.h"
#include "ooc/format/units.h"

namespace ooc::shade {
namespace {

using Clock = std::chrono::steady_clock;
double Seconds(Clock::time_point since) {
  return std::chrono::duration<double>(Clock::now() - since).count();
}
std::string Bytes(std::uint64_t b) { return FormatBytes(b) + " (" + std::to_string(b) + " B)"; }

}  // namespace

Scheduler::Scheduler(const TravelGraph& graph, std::vector<std::uint32_t> path, ShadingBackend& backend,
                     SchedulerOptions options)
    : graph_(graph),
      path_(std::move(path)),
      backend_(backend),
      options_(std::move(options)),
      residency_(graph, options_.budget_bytes, options_.reserve_bytes, options_.eviction) {
  OOC_CHECK(path_.size() == graph.vertex_count());
  std::vector<bool> seen(graph.vertex_count(), false);
  first_position_.assign(graph.submatrix_count(), kNone);
  last_position_.assign(graph.submatrix_count(), kNone);
  for (std::uint32_t p = 0; p < path_.size(); ++p) {
    const std::uint32_t v = path_[p];
    OOC_CHECK(v < graph.vertex_count() && !seen[v]);
    seen[v] = true;
    const std::uint32_t i = graph.vertices[v].submatrix;
    if (first_position_[i] == kNone) first_position_[i] = p;
    last_position_[i] = p;
  }
  CheckPathFitsBudget();
  if (options_.eviction == Eviction::kMin) next_uses_ = NextUses(graph, path_);
  AdoptCarried();
}

void Scheduler::AdoptCarried() {
  if (options_.resident.empty()) return;
  // Under kMin a carried block waits for its first use on this path (kNeverUsed: none).
  std::vector<std::uint32_t> first_use;
  if (options_.eviction == Eviction::kMin) {
    first_use.assign(graph_.block_count(), kNeverUsed);
    for (std::uint32_t p = path_.size(); p-- > 0;) {
      BlockId blocks[2];
      const int count = graph_.BlocksOf(path_[p], blocks);
      for (int k = 0; k < count; ++k) first_use[graph_.BlockKey(blocks[k])] = p;
    }
  }
  for (const CarriedBlock& c : options_.resident)
    residency_.Adopt(c.block, c.address,
                     first_use.empty() ? kNeverUsed : first_use[graph_.BlockKey(c.block)]);
}

void Scheduler::CheckPathFitsBudget() {
  // At position p the device must hold the reserve, every state alive at p (first <= p <= last)
  // and the vertex's blocks. When CHECKBLOCK has to load p itself nothing else is locked, so
  // this is also what makes that synchronous load always possible.
  std::uint64_t live = 0;
  std::uint32_t live_count = 0;
  for (std::uint32_t p = 0; p < path_.size(); ++p) {
    const std::uint32_t v = path_[p];
    const TravelVertex& t = graph_.vertices[v];
    if (first_position_[t.submatrix] == p) {
      live += graph_.state_bytes[t.submatrix];
      ++live_count;
    }
    const std::uint64_t need = options_.reserve_bytes + live + graph_.VertexBytes(v);
    if (need > path_peak_need_) path_peak_need_ = need;
    if (need > options_.budget_bytes) {
      ThrowResourceLimit(
          "device budget " + Bytes(options_.budget_bytes) + " is below the " + Bytes(need) +
          " that travel path position " + std::to_string(p) + " needs (vertex " + std::to_string(v) +
          ": submatrix " + std::to_string(t.submatrix) +
          (t.mesh_block == kNoMeshBlock ? std::string() : " + mesh block " + std::to_string(t.mesh_block)) +
          ", with " + std::to_string(live_count) + " submatrix states alive, " + Bytes(live) +
          "); raise --device-budget or use --strategy naive1, which keeps one state alive");
    }
    if (last_position_[t.submatrix] == p) {
      live -= graph_.state_bytes[t.submatrix];
      --live_count;
    }
  }
}

std::uint32_t Scheduler::NextVisit() {
  return visit_position_ < path_.size() ? path_[visit_position_++] : kNone;
}

std::uint32_t Scheduler::NextIO() const { return io_position_ < path_.size() ? path_[io_position_] : kNone; }

bool Scheduler::HasEnoughBuffer(std::uint32_t position) const {
  const std::uint32_t v = path_[position];
  return residency_.HasEnoughBuffer(v, first_position_[graph_.vertices[v].submatrix] == position);
}

bool Scheduler::PrefetchDoesNoHarm(std::uint32_t position) const {
  const std::uint32_t v = path_[position];
  return residency_.PrefetchDoesNoHarm(v, first_position_[graph_.vertices[v].submatrix] == position);
}

void Scheduler::LockBlock(std::uint32_t position) {
  BlockId blocks[2];
  const int count = graph_.BlocksOf(path_[position], blocks);
  for (int k = 0; k < count; ++k) {
    // BlocksOf lists the light block, then the mesh block: NextUses' two slots.
    const std::uint32_t slot = blocks[k].kind == BlockKind::kLight ? 0 : 1;
    residency_.Lock(blocks[k],
                    next_uses_.empty() ? kNeverUsed : next_uses_[2 * std::size_t(position) + slot]);
  }
}

void Scheduler::UnlockBlock(std::uint32_t vertex) {
  BlockId blocks[2];
  const int count = graph_.BlocksOf(vertex, blocks);
  for (int k = 0; k < count; ++k) residency_.Unlock(blocks[k]);
}

void Scheduler::AsynchronouslyLoadBlock(std::uint32_t position) {
  OOC_CHECK(position == io_position_);
  const std::uint32_t v = path_[position];
  const std::uint32_t i = graph_.vertices[v].submatrix;
  const bool needs_state = first_position_[i] == position;
  // LOCKBLOCK first: v's resident blocks leave the LRU, so MakeRoom cannot evict them.
  LockBlock(position);
  const std::uint64_t missing = residency_.MissingBytes(v, needs_state);
  for (const BlockId& b : residency_.MakeRoom(missing)) backend_.Free(b);
  if (needs_state) {
    backend_.AllocateState(i, graph_.state_bytes[i]);
    residency_.AllocateState(i);
  }
  BlockId blocks[2];
  const int count = graph_.BlocksOf(v, blocks);
  for (int k = 0; k < count; ++k) {
    if (residency_.in_core(blocks[k])) continue;
    const std::uint64_t address = backend_.BeginLoad(blocks[k], graph_.BlockBytes(blocks[k]));
    residency_.BeginLoad(blocks[k], address);
  }
  ++io_position_;
}

void Scheduler::SynchronouslyLoadBlock(std::uint32_t position) {
  // Nothing beyond `position` is scheduled and the previous vertex is unlocked, so everything
  // resident is evictable and CheckPathFitsBudget guaranteed the room.
  OOC_CHECK(HasEnoughBuffer(position));
  AsynchronouslyLoadBlock(position);
  ++stats_.synchronous_vertices;
}

void Scheduler::CheckBlock(std::uint32_t position) {
  if (io_position_ <= position) SynchronouslyLoadBlock(position);
  const std::uint32_t v = path_[position];
  BlockId blocks[2];
  const int count = graph_.BlocksOf(v, blocks);
  for (int k = 0; k < count; ++k) {
    if (residency_.descriptor(blocks[k]).io_locked()) {
      const auto start = Clock::now();
      backend_.WaitLoaded(blocks[k]);
      stats_.io_wait_s += Seconds(start);
      residency_.CompleteLoad(blocks[k]);
    }
    OOC_CHECK(residency_.descriptor(blocks[k]).resident() && residency_.lock_count(blocks[k]) > 0);
  }
}

SchedulerStats Scheduler::Run() {
  OOC_CHECK(!ran_);
  ran_ = true;
  const auto start = Clock::now();
  const std::uint32_t total = std::uint32_t(path_.size());
  std::uint32_t position = 0;
  std::uint32_t u_visit = NextVisit();
  if (u_visit != kNone) {
    SynchronouslyLoadBlock(0);  // with its LOCKBLOCK
    CheckBlock(0);
  }
  while (u_visit != kNone) {
    CheckBlock(position);
    const TravelVertex& t = graph_.vertices[u_visit];
    const BlockId light_block = LightBlockId(graph_.submatrix_light_block[t.submatrix]);
    const bool first = first_position_[t.submatrix] == position;
    const bool last = last_position_[t.submatrix] == position;
    // The kernels write the submatrix's state while they run.
    residency_.SetGpuWriteLock(light_block, true);
    auto compute_start = Clock::now();
    backend_.Visit(u_visit, first, last);  // SAMPLELIGHTCUTS, VISIBILITYTEST, INTEGRATE
    stats_.compute_s += Seconds(compute_start);

    for (std::uint32_t u_load = NextIO(); u_load != kNone; u_load = NextIO()) {
      if (options_.max_prefetch_vertices != 0 && io_position_ - position > options_.max_prefetch_vertices)
        break;
      if (!HasEnoughBuffer(io_position_) || !PrefetchDoesNoHarm(io_position_)) break;
      AsynchronouslyLoadBlock(io_position_);  // with its LOCKBLOCK
      ++stats_.prefetched_vertices;
    }

    compute_start = Clock::now();
    backend_.FinishVisit(u_visit);
    stats_.compute_s += Seconds(compute_start);
    residency_.SetGpuWriteLock(light_block, false);
    if (last) {
      backend_.FreeState(t.submatrix);
      residency_.FreeState(t.submatrix);
    }
    UnlockBlock(u_visit);
    ++stats_.vertices_visited;
    if (options_.progress) options_.progress(stats_.vertices_visited, total);
    u_visit = NextVisit();
    ++position;
  }
  stats_.residency = residency_.stats();
  stats_.total_s = Seconds(start);
  stats_.io_busy_s = backend_.IoBusySeconds();
  if (stats_.io_busy_s > 0) {
    stats_.io_hidden_fraction = std::clamp(1.0 - stats_.io_wait_s / stats_.io_busy_s, 0.0, 1.0);
  }
  return stats_;
}

SchedulerStats OutOfCoreShading(const TravelGraph& graph, std::vector<std::uint32_t> path,
                                ShadingBackend& backend, SchedulerOptions options) {
  Scheduler scheduler(graph, std::move(path), backend, std::move(options));
  return scheduler.Run();
}

}  // namespace ooc::shade
