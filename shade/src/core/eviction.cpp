// Eviction policies of the in-core buffer (see eviction.h).
#include "ooc/shade/core/eviction.h"

#include <string>

#include "ooc/format/error.h"

namespace ooc::shade {

Eviction ParseEviction(std::string_view name) {
  std::string expected;
  for (std::size_t i = 0; i < std::size(kEvictionChoices); ++i) {
    if (name == kEvictionChoices[i].name) return kEvictionChoices[i].value;
    expected += std::string(i == 0                                 ? ""
                            : i + 1 == std::size(kEvictionChoices) ? " or "
                                                                   : ", ") +
                kEvictionChoices[i].name;
  }
  ThrowBadArguments("--eviction '" + std::string(name) + "': unknown; expected " + expected);
}

const char* EvictionName(Eviction eviction) {
  for (const EvictionChoice& c : kEvictionChoices)
    if (c.value == eviction) return c.name;
  return "unknown";
}

std::vector<std::uint32_t> NextUses(const TravelGraph& graph, std::span<const std::uint32_t> path) {
  std::vector<std::uint32_t> next(2 * path.size(), kNeverUsed);
  // One backward pass: seen[key] is the nearest later position that reads the block.
  std::vector<std::uint32_t> seen(graph.block_count(), kNeverUsed);
  for (std::size_t p = path.size(); p-- > 0;) {
    const std::uint32_t v = path[p];
    OOC_CHECK(v < graph.vertex_count());
    const std::uint32_t light = graph.LightBlockOf(v);
    next[2 * p] = seen[light];
    seen[light] = std::uint32_t(p);
    const std::uint32_t j = graph.vertices[v].mesh_block;
    if (j != kNoMeshBlock) {
      const std::uint32_t key = graph.BlockKey(MeshBlockId(j));
      next[2 * p + 1] = seen[key];
      seen[key] = std::uint32_t(p);
    }
  }
  return next;
}

FarthestNextUse::FarthestNextUse(std::uint32_t key_count) : next_use_(key_count, kAbsent) {}

void FarthestNextUse::Insert(std::uint32_t key, std::uint32_t next_use) {
  OOC_CHECK(key < next_use_.size() && next_use_[key] == kAbsent);
  next_use_[key] = next_use;
  order_.emplace(next_use, key);
}

bool FarthestNextUse::Remove(std::uint32_t key) {
  OOC_CHECK(key < next_use_.size());
  if (next_use_[key] == kAbsent) return false;
  order_.erase({std::uint32_t(next_use_[key]), key});
  next_use_[key] = kAbsent;
  return true;
}

std::optional<std::uint32_t> FarthestNextUse::PopFarthest() {
  if (order_.empty()) return std::nullopt;
  const std::uint32_t key = std::prev(order_.end())->second;
  Remove(key);
  return key;
}

bool FarthestNextUse::FreesBeyond(const TravelGraph& graph, std::uint64_t bytes, std::uint32_t horizon,
                                  std::uint32_t skip_a, std::uint32_t skip_b) const {
  std::uint64_t freed = 0;
  for (auto it = order_.rbegin(); it != order_.rend() && freed < bytes; ++it) {
    if (it->first < horizon) return false;
    if (it->second != skip_a && it->second != skip_b) freed += graph.BlockBytes(graph.BlockOfKey(it->second));
  }
  return freed >= bytes;
}

void LockedNextUses::Lock(bool was_locked, std::uint32_t previous, std::uint32_t next_use) {
  if (was_locked) Unlock(previous);
  uses_.insert(next_use);
}

void LockedNextUses::Unlock(std::uint32_t next_use) {
  const auto it = uses_.find(next_use);
  OOC_CHECK(it != uses_.end());
  uses_.erase(it);
}

bool PrefetchDoesNoHarm(const TravelGraph& graph, const FarthestNextUse& evictable,
                        const LockedNextUses& locked, std::uint64_t missing, std::uint64_t free_bytes,
                        std::uint32_t own_a, std::uint32_t own_b) {
  if (missing <= free_bytes) return true;
  return evictable.FreesBeyond(graph, missing - free_bytes, locked.Largest(), own_a, own_b);
}

}  // namespace ooc::shade
