// The buffer simulator of the paper's "Non-deterministic Strategies" (Algorithms 5 and 6: SWAPIN,
// buffer.INITIALIZE): it "acts similarly as the true buffer except it does not actually handle
// memory but emulates a successive virtual space".
//
// Here it is exact: it replays the scheduler of scheduler.cpp (Algorithm 3 with NEXTIO's
// prefetch, HASENOUGHBUFFER, LOCKBLOCK / UNLOCKBLOCK, per-submatrix state from the submatrix's
// first vertex on the path to its last) with the accounting of block_residency.cpp (reserve +
// blocks in core + live submatrix states <= budget; when a load needs room, the least recently
// used unlocked blocks are evicted, or under Eviction::kMin the ones used farthest in the
// future), at the real device budget and prefetch depth. The
// scheduler's decisions depend only on the path, the byte sizes, the budget, the reserve and the
// prefetch depth, never on timing, so for a whole path the simulator's loads, evictions, bytes
// and peak equal what Scheduler::Run reports (a test checks this on a fake backend).
//
// It is incremental, as the strategies need: SwapIn(v) appends v to the path and advances the
// replayed scheduler until v is scheduled. Everything the scheduler decides before that point
// depends only on the path so far and on which submatrices still have vertices to come (known:
// the path is a permutation), so nothing is ever revised.
//
// In-core vertices (the paper: "u_incore_list <- SWAPIN(u_current)"): the swapped-in vertices whose
// two blocks have stayed in core since their own swap-in. The simulator keeps their count |W|
// and, per block, how many of them use it, which is all the DISTANCE sums of Algorithms 5-6 need:
// for a candidate c of light block l and mesh block j,
//   sum over w in W of EdgeWeight(w, c) = |W|·(S_l + M_j) - n_light(l)·S_l - n_mesh(j)·M_j.
//
// Cost: SwapIn is amortised O(1) plus O(1) per block evicted and per in-core vertex that leaves
// W (each vertex joins W once and leaves at most once). Memory O(V + blocks).
//
// Under kMin the simulator must be given the whole path up front (the future it evicts by), and
// SwapIn must follow it: that is PredictPath. The strategies that build a path vertex by vertex
// (local, ant, random) cannot know their future, so their simulators evict by LRU
// (detail::SearchSimulatorOptions); every finished path is then judged by PredictPath under the
// policy the scheduler will run.
//
// Checkpoint / Rollback let the ants of Algorithm 6 run from one buffer state many times: every
// write after Checkpoint is logged and Rollback undoes them, in time proportional to the writes.
#pragma once

#include <cstdint>
#include <optional>
#include <span>
#include <vector>

#include "ooc/shade/core/eviction.h"
#include "ooc/shade/core/travel_graph.h"

namespace ooc::shade {

struct BufferSimulatorOptions {
  std::uint64_t budget_bytes = 0;           // SchedulerOptions::budget_bytes
  std::uint64_t reserve_bytes = 0;          // SchedulerOptions::reserve_bytes
  std::uint32_t max_prefetch_vertices = 0;  // SchedulerOptions::max_prefetch_vertices
  Eviction eviction = Eviction::kLru;       // SchedulerOptions::eviction
};

struct SimulationStats {
  std::uint64_t loads = 0;         // blocks loaded
  std::uint64_t evictions = 0;     // blocks evicted
  std::uint64_t bytes_loaded = 0;  // the predicted I/O
  std::uint64_t peak_bytes = 0;    // reserve + blocks + states, at most the budget
};

class BufferSimulator {
 public:
  // An empty buffer (only the reserve held) for `graph`, which must outlive the simulator.
  // Throws ooc::Error kResourceLimit, as BlockResidency does, when the budget cannot hold the
  // reserve plus the largest vertex with its state. Under options.eviction == kMin, `planned`
  // is the whole path to come (a permutation, OOC_CHECK on its length; it must outlive the
  // simulator) and every SwapIn must append its next vertex; under kLru it is ignored.
  BufferSimulator(const TravelGraph& graph, BufferSimulatorOptions options,
                  std::span<const std::uint32_t> planned = {});

  // Blocks another run left on the device (the previous sample window's, as keys in
  // BlockResidency::ResidentBlocks order): held and evictable before the first SwapIn, as the
  // scheduler's SchedulerOptions::resident. Precondition: nothing swapped in, none in core.
  void Adopt(std::span<const std::uint32_t> keys);
  // The end of the replayed run: every vertex swapped in is visited and unlocked. Then
  // ResidentKeys is what the scheduler hands the next window. Precondition: every vertex of the
  // graph swapped in.
  void Finish();
  // The resident blocks' keys, least recently used first (kLru) or ascending (kMin).
  std::vector<std::uint32_t> ResidentKeys() const;

  // SWAPIN: appends v to the simulated path and replays the scheduler until v is scheduled.
  // Returns the bytes loaded for v. Preconditions (OOC_CHECK): v < vertex_count, not swapped in,
  // and FitsNow(v) (the scheduler's up-front path check would pass at this position).
  std::uint64_t SwapIn(std::uint32_t v);
  // Whether swapping in v now passes the scheduler's path check at this position: reserve +
  // live states (with v's own) + v's blocks <= budget.
  bool FitsNow(std::uint32_t v) const;
  // Whether swapping in v keeps every completion of the path within the budget: FitsNow, and
  // when v opens a new submatrix beside others still open, room for all their states plus the
  // largest vertex of any of them. The strategies pick only such vertices, so they never trap
  // themselves in a path the scheduler rejects. O(1).
  bool CanSwapIn(std::uint32_t v) const;

  bool swapped(std::uint32_t v) const { return vertex_swapped_[v] != 0; }
  std::uint32_t swapped_count() const { return std::uint32_t(path_.size()); }
  const std::vector<std::uint32_t>& path() const { return path_; }
  bool in_core(BlockId b) const { return block_resident_[graph_.BlockKey(b)] != 0; }
  // Bytes of v's blocks that are not in core now (what swapping it in would load).
  std::uint64_t MissingBlockBytes(std::uint32_t v) const;

  // The in-core vertex set W (see the file comment).
  bool InCoreVertex(std::uint32_t v) const;
  std::uint32_t in_core_vertex_count() const { return w_count_; }
  std::uint32_t InCoreVerticesOfLightBlock(std::uint32_t l) const { return block_w_count_[l]; }
  // 0 for kNoMeshBlock.
  std::uint32_t InCoreVerticesOfMeshBlock(std::uint32_t j) const {
    return j == kNoMeshBlock ? 0 : block_w_count_[graph_.light_block_count() + j];
  }
  // sum over w in W of EdgeWeight(w, c): Algorithm 5's cost of candidate c. O(1).
  double DistanceSum(std::uint32_t c) const;
  // Light / mesh blocks used by at least one in-core vertex, in no particular order.
  std::span<const std::uint32_t> active_light_blocks() const {
    return {active_light_.data(), active_light_size_};
  }
  std::span<const std::uint32_t> active_mesh_blocks() const {
    return {active_mesh_.data(), active_mesh_size_};
  }
  // Submatrices with a swapped-in vertex and a vertex still to come (their state is live).
  std::span<const std::uint32_t> open_submatrices() const { return {open_.data(), open_size_}; }
  bool submatrix_open(std::uint32_t i) const { return open_pos_[i] != kNone; }
  bool submatrix_started(std::uint32_t i) const { return sub_started_[i] != 0; }

  // Residency changes, for strategies that keep per-block sums: when enabled, every load and
  // eviction appends (block key, now in core) to residency_events(), which the caller clears.
  // Not rolled back by Rollback; enable it only where no checkpoint is used.
  struct ResidencyEvent {
    std::uint32_t key;
    bool in_core;
  };
  void EnableResidencyEvents(bool on) { events_on_ = on; }
  std::vector<ResidencyEvent>& residency_events() { return events_; }

  const SimulationStats& stats() const { return stats_; }
  const TravelGraph& graph() const { return graph_; }
  const BufferSimulatorOptions& options() const { return options_; }

  // Starts logging every change; Rollback() then returns to this state (any number of times)
  // until EndCheckpoint(). Preconditions: eviction kLru; Checkpoint only when none is active;
  // Rollback and EndCheckpoint only when one is.
  void Checkpoint();
  void Rollback();
  void EndCheckpoint();

  static constexpr std::uint32_t kNone = 0xFFFFFFFFu;

 private:
  struct UndoEntry {
    void* at;
    std::uint32_t size;
    alignas(8) unsigned char old[8];
  };
  template <typename T>
  void Set(T& field, T value);

  std::uint32_t LightKey(std::uint32_t v) const { return graph_.LightBlockOf(v); }
  std::uint32_t MeshKey(std::uint32_t v) const;  // kNone for kNoMeshBlock
  std::uint64_t KeyBytes(std::uint32_t key) const;
  bool LruValid(std::uint32_t index) const;
  void Touch(std::uint32_t key);
  void Lock(std::uint32_t key, std::uint32_t next_use);
  void Unlock(std::uint32_t key);
  void Hold(std::uint64_t bytes);
  void Evict(std::uint32_t key);
  void MakeRoom(std::uint64_t bytes);
  bool HasEnoughBuffer(std::uint32_t position, bool needs_state) const;
  // BlockResidency::PrefetchDoesNoHarm of path_[position]; true under kLru.
  bool PrefetchDoesNoHarm(std::uint32_t position, bool needs_state) const;
  void Schedule(std::uint32_t position, bool needs_state);
  void FinishVisit();
  void JoinW(std::uint32_t v);
  void SetInsert(std::vector<std::uint32_t>& items, std::vector<std::uint32_t>& pos, std::uint32_t& size,
                 std::uint32_t x);
  void SetErase(std::vector<std::uint32_t>& items, std::vector<std::uint32_t>& pos, std::uint32_t& size,
                std::uint32_t x);

  const TravelGraph& graph_;
  BufferSimulatorOptions options_;
  std::span<const std::uint32_t> planned_;       // kMin: the whole path
  std::vector<std::uint32_t> next_uses_;         // kMin: NextUses(planned_)
  FarthestNextUse farthest_;                     // kMin: the evictable blocks
  std::vector<std::uint32_t> block_next_use_;    // kMin: per key, the next_use of its latest Lock
  LockedNextUses locked_next_uses_;              // kMin (not logged: no checkpoints under kMin)
  std::vector<std::uint64_t> max_vertex_bytes_;  // per submatrix: its largest VertexBytes

  // Per block key.
  std::vector<std::uint8_t> block_resident_;
  std::vector<std::uint32_t> block_locks_;
  std::vector<std::uint64_t> block_stamp_;    // LRU time of its last touch
  std::vector<std::uint32_t> block_epoch_;    // evictions so far
  std::vector<std::uint32_t> block_members_;  // head of its list of W candidates in member_pool_
  std::vector<std::uint32_t> block_w_count_;  // in-core vertices using it
  // Per submatrix.
  std::vector<std::uint32_t> sub_remaining_;  // vertices not swapped in yet
  std::vector<std::uint32_t> sub_last_pos_;   // path position of its latest vertex
  std::vector<std::uint8_t> sub_started_, sub_state_live_;
  // Per vertex.
  std::vector<std::uint8_t> vertex_swapped_;
  std::vector<std::uint32_t> vertex_light_epoch_, vertex_mesh_epoch_;  // block epochs at its swap-in
  // Indexed sets (items + position + size).
  std::vector<std::uint32_t> open_, open_pos_;
  std::uint32_t open_size_ = 0;
  std::vector<std::uint32_t> active_light_, active_light_pos_;
  std::uint32_t active_light_size_ = 0;
  std::vector<std::uint32_t> active_mesh_, active_mesh_pos_;
  std::uint32_t active_mesh_size_ = 0;
  // Append-only (truncated by Rollback).
  std::vector<std::uint32_t> path_;
  struct LruEntry {
    std::uint64_t stamp;
    std::uint32_t key;
  };
  std::vector<LruEntry> lru_;  // touches in time order; an entry is live while its stamp is current
  struct Member {
    std::uint32_t vertex, next;
  };
  std::vector<Member> member_pool_;
  // Scalars.
  std::uint32_t lru_head_ = 0;
  std::uint64_t next_stamp_ = 0;
  std::uint64_t current_bytes_ = 0, evictable_bytes_ = 0;
  std::uint32_t visit_pos_ = 0;  // path position of the vertex the replayed scheduler is visiting
  std::uint8_t visiting_ = 0;    // whether visit_pos_'s Visit has begun (its CHECKBLOCK done)
  std::uint64_t open_state_bytes_ = 0, open_max_vertex_bytes_ = 0;
  std::uint32_t w_count_ = 0;
  SimulationStats stats_;

  bool events_on_ = false;
  std::vector<ResidencyEvent> events_;
  bool logging_ = false;
  std::vector<UndoEntry> undo_;
  std::size_t saved_path_ = 0, saved_lru_ = 0, saved_members_ = 0;
};

// The simulator's prediction for a whole path (a permutation of the graph's vertices): what
// Scheduler::Run will load at this budget. nullopt when the path does not pass the scheduler's
// up-front budget check (the scheduler then throws its kResourceLimit message). Throws
// kResourceLimit when the budget cannot hold the largest vertex. Precondition: `path` is a
// permutation (OOC_CHECK).
// With `carried`, the run starts with those blocks resident (Adopt); with `resident_after`, it
// receives the blocks resident at the end (ResidentKeys), for the next window's prediction.
std::optional<SimulationStats> PredictPath(const TravelGraph& graph, std::span<const std::uint32_t> path,
                                           const BufferSimulatorOptions& options,
                                           std::span<const std::uint32_t> carried = {},
                                           std::vector<std::uint32_t>* resident_after = nullptr);

}  // namespace ooc::shade
