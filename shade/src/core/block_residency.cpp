// The in-core buffer of the paper's Algorithm 3: descriptors, locks, eviction (LRU or MIN), budget.
#include "ooc/shade/core/block_residency.h"

#include <algorithm>
#include <string>

#include "ooc/format/error.h"
#include "ooc/format/units.h"

namespace ooc::shade {
namespace {

std::string Bytes(std::uint64_t b) { return FormatBytes(b) + " (" + std::to_string(b) + " B)"; }

}  // namespace

std::uint64_t BlockResidency::LargestVertexNeed(const TravelGraph& graph, std::uint64_t reserve_bytes,
                                                std::uint32_t* vertex) {
  // Block sizes are < 2^56 (BuildGraph), so three of them and a reserve below 2^62 cannot wrap.
  std::uint64_t best = 0;
  std::uint32_t best_v = 0;
  for (std::uint32_t v = 0; v < graph.vertex_count(); ++v) {
    const std::uint64_t need = graph.VertexBytes(v) + graph.state_bytes[graph.vertices[v].submatrix];
    if (need > best) {
      best = need;
      best_v = v;
    }
  }
  if (vertex) *vertex = best_v;
  return best + reserve_bytes;
}

BlockResidency::BlockResidency(const TravelGraph& graph, std::uint64_t budget_bytes,
                               std::uint64_t reserve_bytes, Eviction eviction)
    : graph_(graph),
      budget_(budget_bytes),
      reserve_(reserve_bytes),
      eviction_(eviction),
      descriptors_(graph.block_count()),
      locks_(graph.block_count(), 0),
      state_live_(graph.submatrix_count(), false),
      lru_(graph.block_count()),
      farthest_(graph.block_count()),
      next_use_(graph.block_count(), kNeverUsed) {
  if (reserve_bytes > (std::uint64_t{1} << 62)) {
    ThrowResourceLimit("device reserve " + Bytes(reserve_bytes) + " is beyond any device budget");
  }
  std::uint32_t v = 0;
  const std::uint64_t need = LargestVertexNeed(graph, reserve_bytes, &v);
  if (budget_bytes < need) {
    std::string which =
        "submatrix " + std::to_string(graph.vertices.empty() ? 0 : graph.vertices[v].submatrix);
    std::string detail;
    if (!graph.vertices.empty()) {
      const TravelVertex& t = graph.vertices[v];
      if (t.mesh_block != kNoMeshBlock) which += " + mesh block " + std::to_string(t.mesh_block);
      detail = ": light block " + std::to_string(graph.submatrix_light_block[t.submatrix]) + " of " +
               Bytes(graph.LightBytesOfSubmatrix(t.submatrix)) + ", submatrix state " +
               Bytes(graph.state_bytes[t.submatrix]) +
               (t.mesh_block != kNoMeshBlock ? ", mesh block " + Bytes(graph.mesh_block_bytes[t.mesh_block])
                                             : "") +
               ", fixed reserve " + Bytes(reserve_bytes);
    }
    ThrowResourceLimit("device budget " + Bytes(budget_bytes) + " is below the " + Bytes(need) +
                       " needed by the largest vertex (" + which + detail + "); raise --device-budget");
  }
  Hold(reserve_bytes);
}

void BlockResidency::Hold(std::uint64_t bytes) {
  OOC_CHECK(bytes <= free_bytes());  // the peak never passes the budget
  stats_.current_bytes += bytes;
  stats_.peak_bytes = std::max(stats_.peak_bytes, stats_.current_bytes);
}

void BlockResidency::Release(std::uint64_t bytes) {
  OOC_CHECK(bytes <= stats_.current_bytes);
  stats_.current_bytes -= bytes;
}

std::uint64_t BlockResidency::MissingBytes(std::uint32_t v, bool needs_state) const {
  BlockId blocks[2];
  const int count = graph_.BlocksOf(v, blocks);
  std::uint64_t missing = 0;
  for (int k = 0; k < count; ++k) {
    if (!in_core(blocks[k])) missing += graph_.BlockBytes(blocks[k]);
  }
  const std::uint32_t i = graph_.vertices[v].submatrix;
  if (needs_state && !state_live_[i]) missing += graph_.state_bytes[i];
  return missing;
}

bool BlockResidency::HasEnoughBuffer(std::uint32_t v, bool needs_state) const {
  BlockId blocks[2];
  const int count = graph_.BlocksOf(v, blocks);
  std::uint64_t own_evictable = 0;
  for (int k = 0; k < count; ++k) {
    if (evictable(blocks[k])) own_evictable += graph_.BlockBytes(blocks[k]);
  }
  return MissingBytes(v, needs_state) <= free_bytes() + (evictable_ - own_evictable);
}

bool BlockResidency::PrefetchDoesNoHarm(std::uint32_t v, bool needs_state) const {
  if (eviction_ != Eviction::kMin) return true;
  BlockId blocks[2];
  const int count = graph_.BlocksOf(v, blocks);
  const std::uint32_t own_a = graph_.BlockKey(blocks[0]);
  const std::uint32_t own_b = count > 1 ? graph_.BlockKey(blocks[1]) : own_a;
  return shade::PrefetchDoesNoHarm(graph_, farthest_, locked_next_uses_, MissingBytes(v, needs_state),
                                   free_bytes(), own_a, own_b);
}

std::vector<BlockId> BlockResidency::MakeRoom(std::uint64_t bytes) {
  OOC_CHECK(bytes <= free_bytes() + evictable_);
  std::vector<BlockId> evicted;
  while (free_bytes() < bytes) {
    const auto key = eviction_ == Eviction::kMin ? farthest_.PopFarthest() : lru_.PopLeastRecentlyUsed();
    OOC_CHECK(key.has_value());
    Descriptor& d = descriptors_[*key];
    OOC_CHECK(d.resident() && !d.io_locked() && locks_[*key] == 0 && !d.gpu_write_locked());
    const BlockId b = graph_.BlockOfKey(*key);
    const std::uint64_t size = graph_.BlockBytes(b);
    d.set_resident(false);
    d.set_address(0);
    evictable_ -= size;
    Release(size);
    ++stats_.evictions;
    evicted.push_back(b);
  }
  return evicted;
}

bool BlockResidency::evictable(BlockId b) const {
  const std::uint32_t key = graph_.BlockKey(b);
  return eviction_ == Eviction::kMin ? farthest_.Contains(key) : lru_.Contains(key);
}

void BlockResidency::BecomeEvictable(std::uint32_t key) {
  if (eviction_ == Eviction::kMin) {
    farthest_.Insert(key, next_use_[key]);
  } else {
    lru_.Touch(key);
  }
  evictable_ += graph_.BlockBytes(graph_.BlockOfKey(key));
}

void BlockResidency::Lock(BlockId b, std::uint32_t next_use) {
  const std::uint32_t key = graph_.BlockKey(b);
  const bool was_evictable = eviction_ == Eviction::kMin ? farthest_.Remove(key) : lru_.Remove(key);
  if (was_evictable) evictable_ -= graph_.BlockBytes(b);
  if (eviction_ == Eviction::kMin) locked_next_uses_.Lock(locks_[key] > 0, next_use_[key], next_use);
  ++locks_[key];
  next_use_[key] = next_use;
}

void BlockResidency::Unlock(BlockId b) {
  const std::uint32_t key = graph_.BlockKey(b);
  OOC_CHECK(locks_[key] > 0);
  if (--locks_[key] > 0) return;
  if (eviction_ == Eviction::kMin) locked_next_uses_.Unlock(next_use_[key]);
  if (descriptors_[key].resident()) BecomeEvictable(key);
}

void BlockResidency::BeginLoad(BlockId b, std::uint64_t device_address) {
  const std::uint32_t key = graph_.BlockKey(b);
  Descriptor& d = descriptors_[key];
  OOC_CHECK(!d.resident() && !d.io_locked() && device_address <= Descriptor::kMaxAddress);
  const std::uint64_t size = graph_.BlockBytes(b);
  Hold(size);
  d.set_address(device_address);
  d.set_io_locked(true);
  ++stats_.loads;
  stats_.bytes_loaded += size;
}

void BlockResidency::CompleteLoad(BlockId b) {
  const std::uint32_t key = graph_.BlockKey(b);
  Descriptor& d = descriptors_[key];
  OOC_CHECK(d.io_locked() && !d.resident());
  d.set_io_locked(false);
  d.set_resident(true);
  if (locks_[key] == 0) BecomeEvictable(key);
}

void BlockResidency::AllocateState(std::uint32_t submatrix) {
  OOC_CHECK(!state_live_[submatrix]);
  Hold(graph_.state_bytes[submatrix]);
  state_live_[submatrix] = true;
  ++stats_.state_allocations;
  ++stats_.live_states;
  stats_.peak_live_states = std::max(stats_.peak_live_states, stats_.live_states);
}

void BlockResidency::FreeState(std::uint32_t submatrix) {
  OOC_CHECK(state_live_[submatrix]);
  Release(graph_.state_bytes[submatrix]);
  state_live_[submatrix] = false;
  --stats_.live_states;
}

void BlockResidency::SetGpuWriteLock(BlockId b, bool locked) {
  Descriptor& d = descriptors_[graph_.BlockKey(b)];
  OOC_CHECK(d.resident());
  d.set_gpu_write_locked(locked);
}

void BlockResidency::Adopt(BlockId b, std::uint64_t address, std::uint32_t next_use) {
  const std::uint32_t key = graph_.BlockKey(b);
  Descriptor& d = descriptors_[key];
  OOC_CHECK(!d.resident() && !d.io_locked() && address <= Descriptor::kMaxAddress);
  Hold(graph_.BlockBytes(b));
  d.set_address(address);
  d.set_resident(true);
  next_use_[key] = next_use;
  BecomeEvictable(key);
}

std::vector<CarriedBlock> BlockResidency::ResidentBlocks() const {
  std::vector<CarriedBlock> out;
  auto add = [&](std::uint32_t key) {
    const Descriptor& d = descriptors_[key];
    OOC_CHECK(d.resident() && !d.io_locked() && locks_[key] == 0);
    out.push_back({graph_.BlockOfKey(key), d.address()});
  };
  if (eviction_ == Eviction::kLru) {
    for (std::uint32_t key : lru_.Order()) add(key);
  } else {
    for (std::uint32_t key = 0; key < descriptors_.size(); ++key)
      if (descriptors_[key].resident()) add(key);
  }
  return out;
}

}  // namespace ooc::shade
