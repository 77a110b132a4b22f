// The Least Recently Used list of unlocked in-core blocks (the paper's "Out-of-core Shading",
// after Algorithm 3): when a block must be loaded and free space is short, the least recently
// used unlocked blocks are evicted first.
//
// Keys are dense block keys 0 .. key_count-1 (TravelGraph::BlockKey). An intrusive doubly
// linked list over two arrays: Touch, Remove, PopLeastRecentlyUsed and Contains are O(1) and
// never allocate after construction.
#pragma once

#include <cstdint>
#include <optional>
#include <vector>

namespace ooc::shade {

class Lru {
 public:
  // An empty list for keys 0 .. key_count-1.
  explicit Lru(std::uint32_t key_count);

  // Makes `key` the most recently used entry, inserting it if absent. Precondition: key <
  // key_count (OOC_CHECK).
  void Touch(std::uint32_t key);
  // Takes `key` out of the list; returns whether it was in. Precondition: key < key_count.
  bool Remove(std::uint32_t key);
  // Takes out and returns the least recently used key, or nullopt when empty.
  std::optional<std::uint32_t> PopLeastRecentlyUsed();
  // The least recently used key without removing it, or nullopt when empty.
  std::optional<std::uint32_t> LeastRecentlyUsed() const;
  bool Contains(std::uint32_t key) const;
  std::uint32_t size() const { return size_; }
  bool empty() const { return size_ == 0; }
  // Keys from least to most recently used (for tests and debugging; O(size)).
  std::vector<std::uint32_t> Order() const;

 private:
  static constexpr std::uint32_t kNil = 0xFFFFFFFFu;
  std::vector<std::uint32_t> prev_, next_;  // neighbours towards head_ / tail_, kNil at the ends
  std::vector<bool> in_;
  std::uint32_t head_ = kNil;  // least recently used
  std::uint32_t tail_ = kNil;  // most recently used
  std::uint32_t size_ = 0;
};

}  // namespace ooc::shade
