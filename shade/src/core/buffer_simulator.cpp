// The buffer simulator of the paper's "Non-deterministic Strategies": an exact replay of
// scheduler.cpp over the accounting of block_residency.cpp (see buffer_simulator.h).
#include "ooc/shade/core/buffer_simulator.h"

#include <algorithm>
#include <cstring>
#include <type_traits>

#include "ooc/format/error.h"
#include "ooc/shade/core/block_residency.h"

namespace ooc::shade {

template <typename T>
void BufferSimulator::Set(T& field, T value) {
  static_assert(sizeof(T) <= sizeof(UndoEntry::old) && std::is_trivially_copyable_v<T>);
  if (logging_) {
    UndoEntry e;
    e.at = &field;
    e.size = sizeof(T);
    std::memcpy(e.old, &field, sizeof(T));
    undo_.push_back(e);
  }
  field = value;
}

BufferSimulator::BufferSimulator(const TravelGraph& graph, BufferSimulatorOptions options,
                                 std::span<const std::uint32_t> planned)
    : graph_(graph),
      options_(options),
      farthest_(options.eviction == Eviction::kMin ? graph.block_count() : 0),
      max_vertex_bytes_(graph.submatrix_count(), 0),
      block_resident_(graph.block_count(), 0),
      block_locks_(graph.block_count(), 0),
      block_stamp_(graph.block_count(), 0),
      block_epoch_(graph.block_count(), 0),
      block_members_(graph.block_count(), kNone),
      block_w_count_(graph.block_count(), 0),
      sub_remaining_(graph.submatrix_count(), 0),
      sub_last_pos_(graph.submatrix_count(), kNone),
      sub_started_(graph.submatrix_count(), 0),
      sub_state_live_(graph.submatrix_count(), 0),
      vertex_swapped_(graph.vertex_count(), 0),
      vertex_light_epoch_(graph.vertex_count(), 0),
      vertex_mesh_epoch_(graph.vertex_count(), 0),
      open_(graph.submatrix_count(), kNone),
      open_pos_(graph.submatrix_count(), kNone),
      active_light_(graph.light_block_count(), kNone),
      active_light_pos_(graph.light_block_count(), kNone),
      active_mesh_(graph.mesh_block_count(), kNone),
      active_mesh_pos_(graph.mesh_block_count(), kNone) {
  // The same up-front check, and message, as the real buffer.
  (void)BlockResidency(graph, options.budget_bytes, options.reserve_bytes);
  for (std::uint32_t v = 0; v < graph.vertex_count(); ++v) {
    const std::uint32_t i = graph.vertices[v].submatrix;
    ++sub_remaining_[i];
    max_vertex_bytes_[i] = std::max(max_vertex_bytes_[i], graph.VertexBytes(v));
  }
  if (options.eviction == Eviction::kMin) {
    OOC_CHECK(planned.size() == graph.vertex_count());
    planned_ = planned;
    next_uses_ = NextUses(graph, planned);
    block_next_use_.assign(graph.block_count(), kNeverUsed);
  }
  path_.reserve(graph.vertex_count());
  current_bytes_ = options.reserve_bytes;
  stats_.peak_bytes = current_bytes_;
}

std::uint32_t BufferSimulator::MeshKey(std::uint32_t v) const {
  const std::uint32_t j = graph_.vertices[v].mesh_block;
  return j == kNoMeshBlock ? kNone : graph_.light_block_count() + j;
}

std::uint64_t BufferSimulator::KeyBytes(std::uint32_t key) const {
  return graph_.BlockBytes(graph_.BlockOfKey(key));
}

std::uint64_t BufferSimulator::MissingBlockBytes(std::uint32_t v) const {
  const std::uint32_t s = LightKey(v), m = MeshKey(v);
  std::uint64_t missing = block_resident_[s] ? 0 : graph_.light_block_bytes[s];
  if (m != kNone && !block_resident_[m]) missing += KeyBytes(m);
  return missing;
}

bool BufferSimulator::InCoreVertex(std::uint32_t v) const {
  if (!vertex_swapped_[v]) return false;
  const std::uint32_t s = LightKey(v), m = MeshKey(v);
  return vertex_light_epoch_[v] == block_epoch_[s] &&
         (m == kNone || vertex_mesh_epoch_[v] == block_epoch_[m]);
}

double BufferSimulator::DistanceSum(std::uint32_t c) const {
  const TravelVertex& t = graph_.vertices[c];
  const std::uint32_t l = LightKey(c);
  const double s = double(graph_.light_block_bytes[l]);
  const double m = double(graph_.MeshBytesOrZero(t.mesh_block));
  return double(w_count_) * (s + m) - double(InCoreVerticesOfLightBlock(l)) * s -
         double(InCoreVerticesOfMeshBlock(t.mesh_block)) * m;
}

bool BufferSimulator::FitsNow(std::uint32_t v) const {
  const std::uint32_t i = graph_.vertices[v].submatrix;
  // A started submatrix with v still to come is open, so its state is in open_state_bytes_.
  const std::uint64_t live = open_state_bytes_ + (sub_started_[i] ? 0 : graph_.state_bytes[i]);
  return options_.reserve_bytes + live + graph_.VertexBytes(v) <= options_.budget_bytes;
}

bool BufferSimulator::CanSwapIn(std::uint32_t v) const {
  if (!FitsNow(v)) return false;
  const std::uint32_t i = graph_.vertices[v].submatrix;
  if (sub_started_[i] || open_size_ == 0) return true;
  // Invariant kept for open submatrices: reserve + their states + the largest vertex of any of
  // them fits, so each of their remaining vertices fits whatever comes between.
  return options_.reserve_bytes + open_state_bytes_ + graph_.state_bytes[i] +
             std::max(open_max_vertex_bytes_, max_vertex_bytes_[i]) <=
         options_.budget_bytes;
}

void BufferSimulator::SetInsert(std::vector<std::uint32_t>& items, std::vector<std::uint32_t>& pos,
                                std::uint32_t& size, std::uint32_t x) {
  Set(items[size], x);
  Set(pos[x], size);
  Set(size, size + 1);
}

void BufferSimulator::SetErase(std::vector<std::uint32_t>& items, std::vector<std::uint32_t>& pos,
                               std::uint32_t& size, std::uint32_t x) {
  const std::uint32_t at = pos[x];
  OOC_CHECK(at != kNone && size > 0);
  const std::uint32_t last = items[size - 1];
  Set(items[at], last);
  Set(pos[last], at);
  Set(pos[x], kNone);
  Set(size, size - 1);
}

bool BufferSimulator::LruValid(std::uint32_t index) const {
  const LruEntry& e = lru_[index];
  return block_resident_[e.key] && block_locks_[e.key] == 0 && block_stamp_[e.key] == e.stamp;
}

void BufferSimulator::Touch(std::uint32_t key) {
  Set(next_stamp_, next_stamp_ + 1);
  Set(block_stamp_[key], next_stamp_);
  lru_.push_back({next_stamp_, key});
}

void BufferSimulator::Lock(std::uint32_t key, std::uint32_t next_use) {
  if (block_resident_[key] && block_locks_[key] == 0) {
    Set(evictable_bytes_, evictable_bytes_ - KeyBytes(key));
    if (options_.eviction == Eviction::kMin) farthest_.Remove(key);
  }
  if (options_.eviction == Eviction::kMin) {
    locked_next_uses_.Lock(block_locks_[key] > 0, block_next_use_[key], next_use);
    block_next_use_[key] = next_use;
  }
  Set(block_locks_[key], block_locks_[key] + 1);
}

void BufferSimulator::Unlock(std::uint32_t key) {
  OOC_CHECK(block_locks_[key] > 0);
  Set(block_locks_[key], block_locks_[key] - 1);
  if (block_locks_[key] == 0 && options_.eviction == Eviction::kMin)
    locked_next_uses_.Unlock(block_next_use_[key]);
  // As BlockResidency::Unlock: the last unlock makes the block the most recently used, or
  // under kMin evictable by the next use of its latest lock.
  if (block_locks_[key] == 0 && block_resident_[key]) {
    if (options_.eviction == Eviction::kMin) {
      farthest_.Insert(key, block_next_use_[key]);
    } else {
      Touch(key);
    }
    Set(evictable_bytes_, evictable_bytes_ + KeyBytes(key));
  }
}

void BufferSimulator::Hold(std::uint64_t bytes) {
  OOC_CHECK(bytes <= options_.budget_bytes - current_bytes_);
  Set(current_bytes_, current_bytes_ + bytes);
  if (current_bytes_ > stats_.peak_bytes) Set(stats_.peak_bytes, current_bytes_);
}

void BufferSimulator::Evict(std::uint32_t key) {
  const std::uint64_t size = KeyBytes(key);
  const std::uint32_t lights = graph_.light_block_count();
  const bool is_mesh = key >= lights;
  // The in-core vertices using this block leave W (checked before the epoch moves on).
  for (std::uint32_t m = block_members_[key]; m != kNone; m = member_pool_[m].next) {
    const std::uint32_t w = member_pool_[m].vertex;
    if (!InCoreVertex(w)) continue;  // already left through its other block
    const std::uint32_t other = is_mesh ? LightKey(w) : MeshKey(w);
    if (other != kNone) {
      Set(block_w_count_[other], block_w_count_[other] - 1);
      if (block_w_count_[other] == 0) {
        if (is_mesh) {
          SetErase(active_light_, active_light_pos_, active_light_size_, other);
        } else {
          SetErase(active_mesh_, active_mesh_pos_, active_mesh_size_, other - lights);
        }
      }
    }
    Set(w_count_, w_count_ - 1);
  }
  Set(block_w_count_[key], 0u);
  if (is_mesh) {
    const std::uint32_t j = key - lights;
    if (active_mesh_pos_[j] != kNone) SetErase(active_mesh_, active_mesh_pos_, active_mesh_size_, j);
  } else if (active_light_pos_[key] != kNone) {
    SetErase(active_light_, active_light_pos_, active_light_size_, key);
  }
  Set(block_epoch_[key], block_epoch_[key] + 1);
  Set(block_members_[key], kNone);
  Set(block_resident_[key], std::uint8_t{0});
  Set(evictable_bytes_, evictable_bytes_ - size);
  Set(current_bytes_, current_bytes_ - size);
  Set(stats_.evictions, stats_.evictions + 1);
  if (events_on_) events_.push_back({key, false});
}

void BufferSimulator::MakeRoom(std::uint64_t bytes) {
  OOC_CHECK(bytes <= options_.budget_bytes - current_bytes_ + evictable_bytes_);
  while (options_.budget_bytes - current_bytes_ < bytes) {
    if (options_.eviction == Eviction::kMin) {
      const std::optional<std::uint32_t> key = farthest_.PopFarthest();
      OOC_CHECK(key.has_value());
      Evict(*key);
      continue;
    }
    // Entries go stale when their block is locked, touched again or evicted; stamps only grow,
    // so a stale entry never comes back and the head only moves forward.
    std::uint32_t head = lru_head_;
    while (head < lru_.size() && !LruValid(head)) ++head;
    OOC_CHECK(head < lru_.size());
    Set(lru_head_, head + 1);
    Evict(lru_[head].key);
  }
}

bool BufferSimulator::HasEnoughBuffer(std::uint32_t position, bool needs_state) const {
  // As BlockResidency::HasEnoughBuffer: the vertex's own evictable blocks do not count, since
  // its LOCKBLOCK takes them off the LRU first.
  const std::uint32_t v = path_[position];
  std::uint64_t missing =
      MissingBlockBytes(v) + (needs_state ? graph_.state_bytes[graph_.vertices[v].submatrix] : 0);
  std::uint64_t own_evictable = 0;
  const std::uint32_t keys[2] = {LightKey(v), MeshKey(v)};
  for (std::uint32_t key : keys) {
    if (key != kNone && block_resident_[key] && block_locks_[key] == 0) own_evictable += KeyBytes(key);
  }
  return missing <= options_.budget_bytes - current_bytes_ + (evictable_bytes_ - own_evictable);
}

bool BufferSimulator::PrefetchDoesNoHarm(std::uint32_t position, bool needs_state) const {
  if (options_.eviction != Eviction::kMin) return true;
  const std::uint32_t v = path_[position];
  const std::uint64_t missing =
      MissingBlockBytes(v) + (needs_state ? graph_.state_bytes[graph_.vertices[v].submatrix] : 0);
  const std::uint32_t light = LightKey(v), mesh = MeshKey(v);
  return shade::PrefetchDoesNoHarm(graph_, farthest_, locked_next_uses_, missing,
                                   options_.budget_bytes - current_bytes_, light,
                                   mesh == kNone ? light : mesh);
}

void BufferSimulator::Schedule(std::uint32_t position, bool needs_state) {
  // Scheduler::AsynchronouslyLoadBlock: LOCKBLOCK, make room, the state, the loads.
  const std::uint32_t v = path_[position];
  const std::uint32_t i = graph_.vertices[v].submatrix;
  const std::uint32_t keys[2] = {LightKey(v), MeshKey(v)};
  for (int k = 0; k < 2; ++k) {
    if (keys[k] == kNone) continue;
    Lock(keys[k],
         options_.eviction == Eviction::kMin ? next_uses_[2 * std::size_t(position) + k] : kNeverUsed);
  }
  MakeRoom(MissingBlockBytes(v) + (needs_state ? graph_.state_bytes[i] : 0));
  if (needs_state) {
    Hold(graph_.state_bytes[i]);
    Set(sub_state_live_[i], std::uint8_t{1});
  }
  for (std::uint32_t key : keys) {
    if (key == kNone || block_resident_[key]) continue;
    const std::uint64_t size = KeyBytes(key);
    Hold(size);
    Set(block_resident_[key], std::uint8_t{1});
    Set(stats_.loads, stats_.loads + 1);
    Set(stats_.bytes_loaded, stats_.bytes_loaded + size);
    if (events_on_) events_.push_back({key, true});
  }
}

void BufferSimulator::FinishVisit() {
  // The end of one iteration of Scheduler::Run: FreeState at the submatrix's last vertex (known
  // here: no vertex of it is still to come), UNLOCKBLOCK, NEXTVISIT.
  const std::uint32_t p = visit_pos_;
  const std::uint32_t u = path_[p];
  const std::uint32_t i = graph_.vertices[u].submatrix;
  if (sub_remaining_[i] == 0 && sub_last_pos_[i] == p) {
    OOC_CHECK(sub_state_live_[i]);
    Set(sub_state_live_[i], std::uint8_t{0});
    Set(current_bytes_, current_bytes_ - graph_.state_bytes[i]);
  }
  const std::uint32_t keys[2] = {LightKey(u), MeshKey(u)};
  for (std::uint32_t key : keys)
    if (key != kNone) Unlock(key);
  Set(visit_pos_, p + 1);
  Set(visiting_, std::uint8_t{0});
}

void BufferSimulator::JoinW(std::uint32_t v) {
  const std::uint32_t keys[2] = {LightKey(v), MeshKey(v)};
  Set(vertex_light_epoch_[v], block_epoch_[keys[0]]);
  if (keys[1] != kNone) Set(vertex_mesh_epoch_[v], block_epoch_[keys[1]]);
  for (std::uint32_t key : keys) {
    if (key == kNone) continue;
    member_pool_.push_back({v, block_members_[key]});
    Set(block_members_[key], std::uint32_t(member_pool_.size() - 1));
    Set(block_w_count_[key], block_w_count_[key] + 1);
    if (block_w_count_[key] == 1) {
      if (key >= graph_.light_block_count()) {
        SetInsert(active_mesh_, active_mesh_pos_, active_mesh_size_, key - graph_.light_block_count());
      } else {
        SetInsert(active_light_, active_light_pos_, active_light_size_, key);
      }
    }
  }
  Set(w_count_, w_count_ + 1);
}

std::uint64_t BufferSimulator::SwapIn(std::uint32_t v) {
  OOC_CHECK(v < graph_.vertex_count() && !vertex_swapped_[v] && FitsNow(v));
  const std::uint32_t position = std::uint32_t(path_.size());
  OOC_CHECK(options_.eviction != Eviction::kMin || planned_[position] == v);
  path_.push_back(v);
  Set(vertex_swapped_[v], std::uint8_t{1});
  const std::uint32_t i = graph_.vertices[v].submatrix;
  const bool needs_state = !sub_started_[i];
  if (needs_state) Set(sub_started_[i], std::uint8_t{1});
  Set(sub_remaining_[i], sub_remaining_[i] - 1);
  Set(sub_last_pos_[i], position);
  if (needs_state && sub_remaining_[i] > 0) {
    SetInsert(open_, open_pos_, open_size_, i);
    Set(open_state_bytes_, open_state_bytes_ + graph_.state_bytes[i]);
    Set(open_max_vertex_bytes_, std::max(open_max_vertex_bytes_, max_vertex_bytes_[i]));
  } else if (!needs_state && sub_remaining_[i] == 0) {
    SetErase(open_, open_pos_, open_size_, i);
    Set(open_state_bytes_, open_state_bytes_ - graph_.state_bytes[i]);
    if (open_size_ == 0) Set(open_max_vertex_bytes_, std::uint64_t{0});
  }

  const std::uint64_t before = stats_.bytes_loaded;
  // Replay Scheduler::Run from where it stopped until NEXTIO hands out `position`.
  for (;;) {
    if (!visiting_) {
      if (visit_pos_ == position) {
        // Nothing is ahead of the visit: CHECKBLOCK (or the first SYNCHRONOUSLYLOADBLOCK) loads
        // it; the path check guarantees the room once every earlier vertex is unlocked.
        OOC_CHECK(HasEnoughBuffer(position, needs_state));
        Schedule(position, needs_state);
        Set(visiting_, std::uint8_t{1});
        break;
      }
      Set(visiting_, std::uint8_t{1});  // CHECKBLOCK of an already scheduled vertex
    }
    // The prefetch loop while visit_pos_ runs.
    const bool too_far =
        options_.max_prefetch_vertices != 0 && position - visit_pos_ > options_.max_prefetch_vertices;
    if (!too_far && HasEnoughBuffer(position, needs_state) && PrefetchDoesNoHarm(position, needs_state)) {
      Schedule(position, needs_state);
      break;
    }
    FinishVisit();
  }
  JoinW(v);
  return stats_.bytes_loaded - before;
}

void BufferSimulator::Checkpoint() {
  // farthest_ and block_next_use_ are not logged.
  OOC_CHECK(!logging_ && options_.eviction == Eviction::kLru);
  logging_ = true;
  undo_.clear();
  saved_path_ = path_.size();
  saved_lru_ = lru_.size();
  saved_members_ = member_pool_.size();
}

void BufferSimulator::Rollback() {
  OOC_CHECK(logging_);
  for (auto it = undo_.rbegin(); it != undo_.rend(); ++it) std::memcpy(it->at, it->old, it->size);
  undo_.clear();
  path_.resize(saved_path_);
  lru_.resize(saved_lru_);
  member_pool_.resize(saved_members_);
}

void BufferSimulator::EndCheckpoint() {
  OOC_CHECK(logging_);
  logging_ = false;
  undo_.clear();
}

void BufferSimulator::Adopt(std::span<const std::uint32_t> keys) {
  OOC_CHECK(path_.empty() && !logging_);
  std::vector<std::uint32_t> first_use;
  if (options_.eviction == Eviction::kMin) {  // as Scheduler::AdoptCarried
    first_use.assign(graph_.block_count(), kNeverUsed);
    for (std::uint32_t p = std::uint32_t(planned_.size()); p-- > 0;) {
      first_use[LightKey(planned_[p])] = p;
      if (MeshKey(planned_[p]) != kNone) first_use[MeshKey(planned_[p])] = p;
    }
  }
  for (std::uint32_t key : keys) {
    OOC_CHECK(key < graph_.block_count() && !block_resident_[key]);
    Hold(KeyBytes(key));
    block_resident_[key] = 1;
    if (options_.eviction == Eviction::kMin) {
      block_next_use_[key] = first_use[key];
      farthest_.Insert(key, first_use[key]);
    } else {
      Touch(key);
    }
    evictable_bytes_ += KeyBytes(key);
  }
}

void BufferSimulator::Finish() {
  OOC_CHECK(path_.size() == graph_.vertex_count());
  while (visit_pos_ < path_.size()) {
    Set(visiting_, std::uint8_t{1});  // CHECKBLOCK of a scheduled vertex
    FinishVisit();
  }
}

std::vector<std::uint32_t> BufferSimulator::ResidentKeys() const {
  std::vector<std::uint32_t> out;
  if (options_.eviction == Eviction::kMin) {
    for (std::uint32_t key = 0; key < graph_.block_count(); ++key)
      if (block_resident_[key]) out.push_back(key);
    return out;
  }
  // The live LRU entries in time order; a locked resident block (none after Finish) has none.
  for (std::size_t i = lru_head_; i < lru_.size(); ++i)
    if (LruValid(std::uint32_t(i))) out.push_back(lru_[i].key);
  return out;
}

std::optional<SimulationStats> PredictPath(const TravelGraph& graph, std::span<const std::uint32_t> path,
                                           const BufferSimulatorOptions& options,
                                           std::span<const std::uint32_t> carried,
                                           std::vector<std::uint32_t>* resident_after) {
  OOC_CHECK(path.size() == graph.vertex_count());
  BufferSimulator sim(graph, options, path);
  sim.Adopt(carried);
  for (std::uint32_t v : path) {
    OOC_CHECK(v < graph.vertex_count() && !sim.swapped(v));
    if (!sim.FitsNow(v)) return std::nullopt;
    sim.SwapIn(v);
  }
  if (resident_after) {
    sim.Finish();
    *resident_after = sim.ResidentKeys();
  }
  return sim.stats();
}

}  // namespace ooc::shade
