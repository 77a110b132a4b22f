// Where the sample windows of a render end (prepared_view.cpp): contiguous ranges of the view's
// samples (sample-tree order) of at most a capacity each, cut where they split no submatrix.
//
// A submatrix split between two windows runs in both: its light block and mesh blocks are read
// for each, and its SAMPLELIGHTCUTS and VISIBILITYTEST dispatches are repeated over fewer
// samples. The submatrices' sample ranges are sample-tree nodes, so they nest or are disjoint;
// then wherever every range holds at most half a window's capacity, some boundary in the second
// half of every window splits none (the end of the outermost range over the window's midpoint),
// and WindowEnds finds it. Where no such boundary exists (a submatrix larger than half a window)
// it takes the one that splits the fewest, the farthest on a tie.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

namespace ooc::shade {

struct SampleRange {
  std::uint32_t first = 0, count = 0;
};

// The windows' end samples, ascending, the last == `samples`: each window [previous end, end)
// holds at most `capacity` samples (>= 1), at least half of it except the last, and ends at the
// farthest boundary in (start + capacity / 2, start + capacity] that splits none of `ranges`
// (any order; ranges past `samples` are clipped), else at the one there that splits the fewest.
// Empty for samples == 0.
std::vector<std::uint32_t> WindowEnds(std::span<const SampleRange> ranges, std::uint32_t samples,
                                      std::uint64_t capacity);

// How many of `ranges` are split by a window boundary (lie in more than one window) of `ends`.
std::uint64_t SplitRanges(std::span<const SampleRange> ranges, std::span<const std::uint32_t> ends);

}  // namespace ooc::shade
