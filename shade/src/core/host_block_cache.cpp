// The host block cache (the host level of the two-level scheme, see host_block_cache.h).
#include "ooc/shade/core/host_block_cache.h"

#include <algorithm>

#include "ooc/format/error.h"

namespace ooc::shade {

HostBlockCache::HostBlockCache(std::vector<HostBlockCost> costs, std::uint64_t budget_bytes,
                               Eviction eviction)
    : costs_(std::move(costs)), budget_(budget_bytes), eviction_(eviction), entries_(costs_.size()) {
  stats_.budget_bytes = budget_bytes;
  if (budget_ > 0)
    for (const HostBlockCost& c : costs_) OOC_CHECK(c.in_flight_bytes <= budget_ && c.kept_bytes <= budget_);
}

HostBlockCache::Rank HostBlockCache::RankOf(std::uint32_t key) const {
  const Entry& e = entries_[key];
  return {e.next_use, ~e.stamp, key};
}

void HostBlockCache::Rerank(std::uint32_t key, std::uint64_t next_use) {
  Entry& e = entries_[key];
  if (e.state == State::kCached) evictable_.erase(RankOf(key));
  e.next_use = next_use;
  if (e.state == State::kCached) evictable_.insert(RankOf(key));
}

void HostBlockCache::SetFuture(std::vector<std::uint32_t> keys) {
  future_ = std::move(keys);
  future_next_.assign(future_.size(), kNever);
  std::vector<std::uint64_t> seen(costs_.size(), kNever);
  for (std::size_t i = future_.size(); i-- > 0;) {
    OOC_CHECK(future_[i] < costs_.size());
    future_next_[i] = seen[future_[i]];
    seen[future_[i]] = i;
  }
  cursor_ = 0;
  future_valid_ = eviction_ == Eviction::kMin;
  // The cached blocks (all of them: a window starts with nothing in flight) ranked anew.
  evictable_.clear();
  evictable_bytes_ = 0;
  for (std::uint32_t k = 0; k < entries_.size(); ++k) {
    Entry& e = entries_[k];
    OOC_CHECK(e.state == State::kAbsent || e.state == State::kCached);
    OOC_CHECK(!e.queued);
    e.next_use = future_valid_ ? seen[k] : 0;
    if (e.state == State::kCached) {
      evictable_.insert(RankOf(k));
      evictable_bytes_ += costs_[k].kept_bytes;
    }
  }
}

void HostBlockCache::DropFuture() {
  future_valid_ = false;
  for (std::uint32_t k = 0; k < entries_.size(); ++k) {
    Rerank(k, 0);
    entries_[k].after = 0;
  }
}

std::pair<std::uint64_t, std::uint64_t> HostBlockCache::Advance(std::uint32_t key) {
  if (!future_valid_) return {0, 0};
  if (cursor_ >= future_.size() || future_[cursor_] != key) {
    // Not the load sequence the future said: least recently used from here on.
    DropFuture();
    return {0, 0};
  }
  const std::uint64_t at = cursor_++;
  return {at, future_next_[at]};
}

void HostBlockCache::Hold(std::uint64_t bytes) {
  stats_.current_bytes += bytes;
  OOC_CHECK(budget_ == 0 || stats_.current_bytes <= budget_);
  stats_.peak_bytes = std::max(stats_.peak_bytes, stats_.current_bytes);
}

void HostBlockCache::Release(std::uint64_t bytes) {
  OOC_CHECK(bytes <= stats_.current_bytes);
  stats_.current_bytes -= bytes;
}

bool HostBlockCache::MakeRoom(std::uint64_t bytes) {
  // Evict only where that makes the room: a request that cannot start keeps the cache as it is.
  if (stats_.current_bytes - evictable_bytes_ + bytes > budget_) return false;
  while (budget_ - stats_.current_bytes < bytes) {
    OOC_CHECK(!evictable_.empty());
    const std::uint32_t key = std::get<2>(*std::prev(evictable_.end()));
    evictable_.erase(std::prev(evictable_.end()));
    evictable_bytes_ -= costs_[key].kept_bytes;
    Entry& e = entries_[key];
    e.state = State::kAbsent;
    e.data.reset();
    Release(costs_[key].kept_bytes);
    ++stats_.evictions;
  }
  return true;
}

std::optional<HostBlockCache::Started> HostBlockCache::TryStart(std::uint32_t key) {
  Entry& e = entries_[key];
  if (e.state == State::kCached) {
    evictable_.erase(RankOf(key));
    evictable_bytes_ -= costs_[key].kept_bytes;
    e.state = State::kPinnedHit;
    ++stats_.hits;
    return Started{key, true};
  }
  OOC_CHECK(e.state == State::kAbsent);
  const HostBlockCost& c = costs_[key];
  if (budget_ > 0 && !MakeRoom(c.in_flight_bytes)) return std::nullopt;
  Hold(c.in_flight_bytes);
  e.state = State::kReading;
  ++stats_.misses;
  stats_.bytes_from_disk += c.read_bytes;
  return Started{key, false};
}

HostBlockCache::Outcome HostBlockCache::Request(std::uint32_t key) {
  OOC_CHECK(key < entries_.size());
  Entry& e = entries_[key];
  OOC_CHECK(!e.queued && (e.state == State::kAbsent || e.state == State::kCached));
  const auto [at, next] = Advance(key);
  if (e.state == State::kCached) evictable_.erase(RankOf(key));
  e.stamp = ++clock_;
  e.next_use = next;
  if (e.state == State::kCached) evictable_.insert(RankOf(key));
  if (queue_head_ < queue_.size()) {
    // Requests start in order: behind a deferred one, this one waits too. Cached meanwhile, it
    // ranks as needed now (the last MIN would evict), its own next use applying once it starts.
    e.queued = true;
    e.after = next;
    Rerank(key, at);
    queue_.push_back(key);
    ++stats_.deferred;
    return Outcome::kDeferred;
  }
  if (const std::optional<Started> s = TryStart(key)) return s->hit ? Outcome::kHit : Outcome::kRead;
  e.queued = true;
  e.after = next;
  queue_.push_back(key);
  ++stats_.deferred;
  return Outcome::kDeferred;
}

std::vector<HostBlockCache::Started> HostBlockCache::Complete(std::uint32_t key,
                                                              std::shared_ptr<const void> prepared) {
  OOC_CHECK(key < entries_.size());
  Entry& e = entries_[key];
  if (e.state == State::kReading) {
    Release(costs_[key].in_flight_bytes);
    if (budget_ > 0) {
      // kept <= in flight, so holding it stays within the budget.
      e.state = State::kCached;
      e.data = std::move(prepared);
      Hold(costs_[key].kept_bytes);
      evictable_.insert(RankOf(key));
      evictable_bytes_ += costs_[key].kept_bytes;
    } else {
      e.state = State::kAbsent;
    }
  } else {
    OOC_CHECK(e.state == State::kPinnedHit);
    e.state = State::kCached;
    evictable_.insert(RankOf(key));
    evictable_bytes_ += costs_[key].kept_bytes;
  }
  std::vector<Started> started;
  while (queue_head_ < queue_.size()) {
    const std::uint32_t front = queue_[queue_head_];
    Entry& f = entries_[front];
    const std::uint64_t after = f.after;
    const std::optional<Started> s = TryStart(front);
    if (!s) break;
    f.queued = false;
    f.next_use = after;  // pinned now, or reading: ranked again at its Complete
    started.push_back(*s);
    ++queue_head_;
  }
  if (queue_head_ == queue_.size()) {
    queue_.clear();
    queue_head_ = 0;
  }
  return started;
}

std::shared_ptr<const void> HostBlockCache::Data(std::uint32_t key) const {
  OOC_CHECK(key < entries_.size());
  return entries_[key].data;
}

namespace {

// A backend that records the loads the scheduler begins and does nothing else.
class RecordingBackend final : public ShadingBackend {
 public:
  std::uint64_t BeginLoad(BlockId b, std::uint64_t) override {
    loads.push_back(b);
    return 1;
  }
  void WaitLoaded(BlockId) override {}
  void Free(BlockId) override {}
  void AllocateState(std::uint32_t, std::uint64_t) override {}
  void FreeState(std::uint32_t) override {}
  void Visit(std::uint32_t, bool, bool) override {}
  std::vector<BlockId> loads;
};

// A backend that drives the host cache as VulkanShadingBackend does, without data.
class HostCacheBackend final : public ShadingBackend {
 public:
  HostCacheBackend(HostBlockCache& cache, std::uint32_t light_blocks)
      : cache_(cache), light_blocks_(light_blocks) {}
  std::uint64_t BeginLoad(BlockId b, std::uint64_t) override {
    cache_.Request(HostBlockKey(b, light_blocks_));
    return 1;
  }
  void WaitLoaded(BlockId b) override {
    const std::uint32_t key = HostBlockKey(b, light_blocks_);
    OOC_CHECK(!cache_.Deferred(key));
    cache_.Complete(key, nullptr);
  }
  void Free(BlockId) override {}
  void AllocateState(std::uint32_t, std::uint64_t) override {}
  void FreeState(std::uint32_t) override {}
  void Visit(std::uint32_t, bool, bool) override {}

 private:
  HostBlockCache& cache_;
  std::uint32_t light_blocks_;
};

}  // namespace

std::vector<BlockId> ScheduledLoads(const TravelGraph& graph, std::vector<std::uint32_t> path,
                                    const SchedulerOptions& options) {
  RecordingBackend backend;
  SchedulerOptions o = options;
  o.progress = nullptr;
  OutOfCoreShading(graph, std::move(path), backend, o);
  return std::move(backend.loads);
}

std::vector<CarriedBlock> ReplayHostCache(const TravelGraph& graph, std::vector<std::uint32_t> path,
                                          const SchedulerOptions& options, HostBlockCache& cache,
                                          std::uint32_t light_blocks) {
  std::vector<std::uint32_t> keys;
  for (const BlockId& b : ScheduledLoads(graph, path, options)) keys.push_back(HostBlockKey(b, light_blocks));
  cache.SetFuture(std::move(keys));
  HostCacheBackend backend(cache, light_blocks);
  SchedulerOptions o = options;
  o.progress = nullptr;
  Scheduler scheduler(graph, std::move(path), backend, std::move(o));
  scheduler.Run();
  return scheduler.residency().ResidentBlocks();
}

}  // namespace ooc::shade
