// The LRU of unlocked in-core blocks (the paper's "Out-of-core Shading").
#include "ooc/shade/core/lru.h"

#include "ooc/format/error.h"

namespace ooc::shade {

Lru::Lru(std::uint32_t key_count) : prev_(key_count, kNil), next_(key_count, kNil), in_(key_count, false) {}

void Lru::Touch(std::uint32_t key) {
  OOC_CHECK(key < in_.size());
  if (in_[key]) {
    if (tail_ == key) return;
    Remove(key);
  }
  prev_[key] = tail_;
  next_[key] = kNil;
  if (tail_ != kNil) next_[tail_] = key;
  tail_ = key;
  if (head_ == kNil) head_ = key;
  in_[key] = true;
  ++size_;
}

bool Lru::Remove(std::uint32_t key) {
  OOC_CHECK(key < in_.size());
  if (!in_[key]) return false;
  const std::uint32_t p = prev_[key], n = next_[key];
  if (p != kNil)
    next_[p] = n;
  else
    head_ = n;
  if (n != kNil)
    prev_[n] = p;
  else
    tail_ = p;
  prev_[key] = next_[key] = kNil;
  in_[key] = false;
  --size_;
  return true;
}

std::optional<std::uint32_t> Lru::PopLeastRecentlyUsed() {
  if (head_ == kNil) return std::nullopt;
  const std::uint32_t key = head_;
  Remove(key);
  return key;
}

std::optional<std::uint32_t> Lru::LeastRecentlyUsed() const {
  if (head_ == kNil) return std::nullopt;
  return head_;
}

bool Lru::Contains(std::uint32_t key) const { return key < in_.size() && in_[key]; }

std::vector<std::uint32_t> Lru::Order() const {
  std::vector<std::uint32_t> out;
  out.reserve(size_);
  for (std::uint32_t k = head_; k != kNil; k = next_[k]) out.push_back(k);
  return out;
}

}  // namespace ooc::shade
