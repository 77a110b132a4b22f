// The sample windows' boundaries (see sample_windows.h).
#include "ooc/shade/core/sample_windows.h"

#include <algorithm>

#include "ooc/format/error.h"

namespace ooc::shade {

std::vector<std::uint32_t> WindowEnds(std::span<const SampleRange> ranges, std::uint32_t samples,
                                      std::uint64_t capacity) {
  OOC_CHECK(capacity >= 1);
  std::vector<std::uint32_t> ends;
  if (samples == 0) return ends;
  // split[b]: the ranges with first < b < first + count, which a boundary at b cuts.
  std::vector<std::int64_t> split(std::size_t(samples) + 1, 0);
  for (const SampleRange& r : ranges) {
    const std::uint64_t lo = r.first, hi = std::min<std::uint64_t>(std::uint64_t(r.first) + r.count, samples);
    if (hi <= lo + 1) continue;  // a range of one sample (or none here) cannot be cut
    split[lo + 1] += 1;
    split[hi] -= 1;
  }
  for (std::size_t b = 1; b <= samples; ++b) split[b] += split[b - 1];
  std::uint64_t start = 0;
  while (start < samples) {
    const std::uint64_t limit = std::min<std::uint64_t>(samples, start + capacity);
    if (limit == samples) {
      ends.push_back(samples);
      break;
    }
    const std::uint64_t lowest = start + std::max<std::uint64_t>(1, capacity / 2);
    std::uint64_t best = limit;
    for (std::uint64_t b = limit; b >= lowest && b > start; --b) {
      if (split[b] < split[best]) best = b;
      if (split[best] == 0) break;
    }
    ends.push_back(std::uint32_t(best));
    start = best;
  }
  return ends;
}

std::uint64_t SplitRanges(std::span<const SampleRange> ranges, std::span<const std::uint32_t> ends) {
  std::uint64_t split = 0;
  for (const SampleRange& r : ranges) {
    if (r.count <= 1) continue;
    // The first end past the range's first sample; it splits the range when inside it.
    const auto it = std::upper_bound(ends.begin(), ends.end(), r.first);
    split += it != ends.end() && std::uint64_t(*it) < std::uint64_t(r.first) + r.count;
  }
  return split;
}

}  // namespace ooc::shade
