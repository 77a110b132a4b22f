// The in-core buffer bookkeeping of Algorithm 3 of the paper: which blocks are on the device,
// which are being loaded, which are locked, the LRU of the evictable ones, and the byte budget.
//
// Every block has the paper's 64-bit descriptor ("Data Layout of Chunks/Blocks",
// ooc/format/descriptor.h), kept true at all times:
//   address         the device offset or handle the backend gave the block while it is in core
//                   (loading or resident); 0 when it is not;
//   I/O lock        set from BeginLoad until CompleteLoad (a load is in flight);
//   resident        set from CompleteLoad (the upload completed) until eviction;
//   GPU write lock  set on the light block of the submatrix whose state the kernels are writing
//                   (the block the state belongs to; light blocks themselves are read-only);
//   CPU write lock  never set here: the host never writes a block in place.
// LOCKBLOCK/UNLOCKBLOCK counts live beside the descriptor (a block may be locked by the vertex
// being visited and by prefetched ones at once). Only blocks that are resident and unlocked are
// evictable (on the LRU, or under --eviction min in the FarthestNextUse of eviction.h), so only
// they are ever evicted.
//
// Bytes: current_bytes = reserve (framebuffer and other fixed allocations, given by the caller)
// + all blocks in core (resident or loading) + all live submatrix states. It never exceeds the
// budget (OOC_CHECK at every reservation), so peak_bytes <= budget.
#pragma once

#include <cstdint>
#include <vector>

#include "ooc/format/descriptor.h"
#include "ooc/shade/core/eviction.h"
#include "ooc/shade/core/lru.h"
#include "ooc/shade/core/travel_graph.h"

namespace ooc::shade {

struct ResidencyStats {
  std::uint64_t loads = 0;          // blocks whose load began
  std::uint64_t evictions = 0;      // blocks evicted to make room
  std::uint64_t bytes_loaded = 0;   // sum of the sizes of the loads
  std::uint64_t current_bytes = 0;  // see the file comment
  std::uint64_t peak_bytes = 0;     // max of current_bytes
  std::uint64_t state_allocations = 0;
  std::uint32_t live_states = 0, peak_live_states = 0;
};

// A block resident when one scheduler run ends, handed to the next (the next sample window's,
// render.cpp): which block, and the address its descriptor held.
struct CarriedBlock {
  BlockId block;
  std::uint64_t address = 0;
};

class BlockResidency {
 public:
  // The bookkeeping for `graph`'s blocks under `budget_bytes`, of which `reserve_bytes` are
  // held from the start. The graph must outlive this object. Up-front check: throws
  // ooc::Error kResourceLimit "device budget X is below the Y needed by the largest vertex
  // (submatrix i + mesh block j); raise --device-budget" when the budget cannot hold the
  // reserve plus the largest vertex (its light block, its state and its mesh block).
  // `eviction` picks which evictable block MakeRoom gives up first (eviction.h).
  BlockResidency(const TravelGraph& graph, std::uint64_t budget_bytes, std::uint64_t reserve_bytes,
                 Eviction eviction = Eviction::kLru);

  // The largest reserve + VertexBytes + state over all vertices, and the vertex attaining it.
  static std::uint64_t LargestVertexNeed(const TravelGraph& graph, std::uint64_t reserve_bytes,
                                         std::uint32_t* vertex = nullptr);

  const Descriptor& descriptor(BlockId b) const { return descriptors_[graph_.BlockKey(b)]; }
  std::uint32_t lock_count(BlockId b) const { return locks_[graph_.BlockKey(b)]; }
  // Resident or loading: its bytes are held.
  bool in_core(BlockId b) const {
    const Descriptor& d = descriptor(b);
    return d.resident() || d.io_locked();
  }
  bool state_allocated(std::uint32_t submatrix) const { return state_live_[submatrix]; }
  std::uint64_t budget_bytes() const { return budget_; }
  std::uint64_t reserve_bytes() const { return reserve_; }
  std::uint64_t free_bytes() const { return budget_ - stats_.current_bytes; }
  // Bytes of the evictable blocks (resident and unlocked).
  std::uint64_t evictable_bytes() const { return evictable_; }
  bool evictable(BlockId b) const;
  Eviction eviction() const { return eviction_; }
  // The evictable blocks in LRU order (empty under kMin).
  const Lru& lru() const { return lru_; }
  const ResidencyStats& stats() const { return stats_; }

  // Bytes vertex v still needs before it can run: its blocks that are not in core, plus its
  // submatrix's state when `needs_state` and the state is not allocated.
  std::uint64_t MissingBytes(std::uint32_t v, bool needs_state) const;
  // HASENOUGHBUFFER: whether v's missing bytes fit in the free space plus the evictable blocks
  // other than v's own (which v's LOCKBLOCK takes off the LRU before anything is evicted).
  bool HasEnoughBuffer(std::uint32_t v, bool needs_state) const;
  // Whether loading v's missing bytes now, ahead of its turn, keeps to min's prefetch rule
  // (PrefetchDoesNoHarm, eviction.h); always true under kLru. Precondition: HasEnoughBuffer.
  bool PrefetchDoesNoHarm(std::uint32_t v, bool needs_state) const;
  // Evicts evictable blocks (the least recently used first, or under kMin the one used farthest
  // in the future) until `bytes` are free and returns them in
  // eviction order (the caller releases their device memory). Their descriptors lose the
  // resident bit and address. Precondition: bytes <= free_bytes() + evictable_bytes().
  std::vector<BlockId> MakeRoom(std::uint64_t bytes);

  // LOCKBLOCK / UNLOCKBLOCK of one block. A locked block is not evictable; the last unlock of a
  // resident block makes it the most recently used (kLru), or evictable with the `next_use` of
  // its latest Lock: the next path position after that lock's that reads b, kNeverUsed if none
  // (kMin; locks come in path order, so the latest lock is the latest scheduled use).
  // Precondition for Unlock: locked.
  void Lock(BlockId b, std::uint32_t next_use = kNeverUsed);
  void Unlock(BlockId b);
  // A load of b begins: holds BlockBytes(b), sets the I/O lock and the address. Preconditions:
  // b not in core, the bytes free (OOC_CHECK: never above the budget), address <= 2^56-1.
  void BeginLoad(BlockId b, std::uint64_t device_address);
  // The upload of b completed: clears the I/O lock, sets resident; unlocked -> onto the LRU.
  // Precondition: b is loading.
  void CompleteLoad(BlockId b);
  // Holds / releases submatrix i's state bytes. Preconditions: not allocated and the bytes
  // free (AllocateState); allocated (FreeState).
  void AllocateState(std::uint32_t submatrix);
  void FreeState(std::uint32_t submatrix);
  // Sets or clears the GPU write lock of b. Precondition: b is resident.
  void SetGpuWriteLock(BlockId b, bool locked);

  // A block another run left resident (the previous sample window's): held, resident at
  // `address`, unlocked and evictable, as if its load had completed before anything else of this
  // run; under kMin with `next_use`, its first position on this run's path (kNeverUsed if none).
  // Not counted as a load. Preconditions: b not in core, its bytes free (OOC_CHECK).
  void Adopt(BlockId b, std::uint64_t address, std::uint32_t next_use = kNeverUsed);
  // The resident blocks, for the next run to Adopt in this order: least recently used first
  // under kLru, by block key under kMin (where the next run orders them by its own path).
  // Precondition: no block is locked or loading (the run ended).
  std::vector<CarriedBlock> ResidentBlocks() const;

 private:
  void Hold(std::uint64_t bytes);
  void Release(std::uint64_t bytes);
  void BecomeEvictable(std::uint32_t key);
  const TravelGraph& graph_;
  std::uint64_t budget_, reserve_;
  Eviction eviction_;
  std::vector<Descriptor> descriptors_;
  std::vector<std::uint32_t> locks_;
  std::vector<bool> state_live_;
  Lru lru_;                              // kLru
  FarthestNextUse farthest_;             // kMin
  std::vector<std::uint32_t> next_use_;  // per key: the next_use of its latest Lock
  LockedNextUses locked_next_uses_;      // kMin
  std::uint64_t evictable_ = 0;
  ResidencyStats stats_;
};

}  // namespace ooc::shade
