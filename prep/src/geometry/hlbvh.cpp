// CONSTRUCTHIGHLEVELHLBVH (Algorithm 1 of the paper, line 9) after [Pantaleoni and Luebke 2010]:
// Morton codes of the chunk centroids, clusters by the top Morton bits, an LBVH (split at the
// highest differing Morton bit) inside each cluster, and a full-sweep SAH build over the
// clusters for the top levels. Everything is iterative: degenerate inputs cannot overflow
// the call stack.
#include "ooc/prep/geometry/hlbvh.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <numeric>
#include <string>

#include "ooc/format/error.h"
#include "ooc/prep/geometry/morton.h"

namespace ooc::prep {
namespace {

using layout::BvhNode;
using layout::kInvalidIndex;

constexpr std::uint32_t kNone = kInvalidIndex;

// Build-tree node: a leaf names a chunk, an internal node two build-tree children.
struct TreeNode {
  Bounds3 box;
  std::uint32_t chunk = kNone;  // leaf: the chunk index
  std::uint32_t child[2] = {kNone, kNone};
};

double HalfArea(const Bounds3& b) {
  if (b.empty()) return 0.0;
  const double dx = double(b.hi[0]) - b.lo[0], dy = double(b.hi[1]) - b.lo[1], dz = double(b.hi[2]) - b.lo[2];
  const double a = dx * dy + dy * dz + dz * dx;
  return std::isfinite(a) ? a : 0.0;
}

void Centroid(const Bounds3& b, float c[3]) {
  for (int k = 0; k < 3; ++k) c[k] = float(0.5 * (double(b.lo[k]) + double(b.hi[k])));
}

// Computes the boxes of tree[first, end) from their children, children before parents
// (a child always has a larger index than its parent within one build phase, or lies in an
// earlier, finished phase).
void ComputeBoxes(std::vector<TreeNode>& tree, std::size_t first) {
  for (std::size_t i = tree.size(); i-- > first;) {
    TreeNode& n = tree[i];
    if (n.chunk != kNone) continue;
    n.box = tree[n.child[0]].box;
    n.box.Extend(tree[n.child[1]].box);
  }
}

// LBVH over the sorted chunks order[begin, end) (codes ascending): splits each range at the
// highest Morton bit in which its first and last codes differ, in the middle when all equal.
std::uint32_t BuildLbvh(const std::vector<std::uint64_t>& codes, const std::vector<std::uint32_t>& order,
                        std::span<const Bounds3> bounds, std::size_t begin, std::size_t end,
                        std::vector<TreeNode>& tree) {
  const std::size_t phase = tree.size();
  struct Work {
    std::size_t begin, end;
    std::uint32_t parent;
    int slot;
  };
  std::vector<Work> stack{{begin, end, kNone, 0}};
  const std::uint32_t root = std::uint32_t(tree.size());
  while (!stack.empty()) {
    const Work w = stack.back();
    stack.pop_back();
    const auto index = std::uint32_t(tree.size());
    tree.emplace_back();
    if (w.parent != kNone) tree[w.parent].child[w.slot] = index;
    if (w.end - w.begin == 1) {
      tree[index].chunk = order[w.begin];
      tree[index].box = bounds[order[w.begin]];
      continue;
    }
    const std::uint64_t a = codes[w.begin], b = codes[w.end - 1];
    std::size_t split = w.begin + (w.end - w.begin) / 2;
    if (a != b) {
      const int bit = 63 - std::countl_zero(a ^ b);
      const std::uint64_t mask = std::uint64_t(1) << bit;
      // First code in the range with the bit set (codes share all higher bits).
      split = std::size_t(std::partition_point(codes.begin() + std::ptrdiff_t(w.begin),
                                               codes.begin() + std::ptrdiff_t(w.end),
                                               [&](std::uint64_t c) { return (c & mask) == 0; }) -
                          codes.begin());
    }
    stack.push_back({split, w.end, index, 1});
    stack.push_back({w.begin, split, index, 0});
  }
  ComputeBoxes(tree, phase);
  return root;
}

// Full-sweep SAH build over the cluster roots `items` (tree indices); returns the root.
std::uint32_t BuildSah(std::vector<std::uint32_t> items, std::vector<TreeNode>& tree) {
  const std::size_t phase = tree.size();
  auto cen = [&](std::uint32_t item, int axis) {
    float c[3];
    Centroid(tree[item].box, c);
    return c[axis] == c[axis] ? c[axis] : 0.0f;  // NaN would break the sort's ordering
  };
  struct Work {
    std::size_t begin, end;
    std::uint32_t parent;
    int slot;
  };
  std::vector<Work> stack{{0, items.size(), kNone, 0}};
  std::uint32_t root = kNone;
  std::vector<double> right_area(items.size() + 1);
  std::vector<std::uint32_t> order;
  while (!stack.empty()) {
    const Work w = stack.back();
    stack.pop_back();
    std::uint32_t index;
    const std::size_t n = w.end - w.begin;
    if (n == 1) {
      index = items[w.begin];
    } else {
      index = std::uint32_t(tree.size());
      tree.emplace_back();
    }
    if (w.parent == kNone)
      root = index;
    else
      tree[w.parent].child[w.slot] = index;
    if (n == 1) continue;

    double best_cost = INFINITY;
    int best_axis = 0;
    std::size_t best_split = w.begin + n / 2;
    const double mid = double(w.begin) + double(n) / 2.0;
    for (int axis = 0; axis < 3; ++axis) {
      order.assign(items.begin() + std::ptrdiff_t(w.begin), items.begin() + std::ptrdiff_t(w.end));
      std::stable_sort(order.begin(), order.end(),
                       [&](std::uint32_t x, std::uint32_t y) { return cen(x, axis) < cen(y, axis); });
      Bounds3 acc;
      for (std::size_t i = n; i-- > 0;) {
        acc.Extend(tree[order[i]].box);
        right_area[i] = HalfArea(acc);
      }
      acc = Bounds3{};
      for (std::size_t i = 1; i < n; ++i) {
        acc.Extend(tree[order[i - 1]].box);
        const double cost = HalfArea(acc) * double(i) + right_area[i] * double(n - i);
        const std::size_t split = w.begin + i;
        // Ties (flat or identical boxes) go to the most balanced split.
        const bool better = cost < best_cost * (1.0 - 1e-12) ||
                            (cost <= best_cost * (1.0 + 1e-12) &&
                             std::abs(double(split) - mid) < std::abs(double(best_split) - mid));
        if (better) {
          best_cost = cost;
          best_split = split;
          best_axis = axis;
        }
      }
    }
    std::stable_sort(items.begin() + std::ptrdiff_t(w.begin), items.begin() + std::ptrdiff_t(w.end),
                     [&](std::uint32_t x, std::uint32_t y) { return cen(x, best_axis) < cen(y, best_axis); });
    stack.push_back({best_split, w.end, index, 1});
    stack.push_back({w.begin, best_split, index, 0});
  }
  ComputeBoxes(tree, phase);
  return root;
}

void SetSlot(BvhNode& node, int slot, const Bounds3& box, std::uint32_t child, std::uint32_t count) {
  std::copy(box.lo, box.lo + 3, slot == 0 ? node.lo0 : node.lo1);
  std::copy(box.hi, box.hi + 3, slot == 0 ? node.hi0 : node.hi1);
  node.child[slot] = child;
  node.count[slot] = count;
}

}  // namespace

std::vector<BvhNode> ConstructHighLevelHlbvh(std::span<const Bounds3> chunk_bounds) {
  const std::size_t n = chunk_bounds.size();
  if (n >= std::size_t(kInvalidIndex))
    ThrowResourceLimit("CONSTRUCTHIGHLEVELHLBVH: " + std::to_string(n) +
                       " geometry chunks exceed 2^32 - 1 (raise --chunk-triangles)");
  std::vector<BvhNode> nodes(1);
  SetSlot(nodes[0], 0, Bounds3{}, kInvalidIndex, 0);
  SetSlot(nodes[0], 1, Bounds3{}, kInvalidIndex, 0);
  if (n == 0) return nodes;
  if (n == 1) {
    SetSlot(nodes[0], 0, chunk_bounds[0], 0, 1);
    return nodes;
  }

  // Morton codes of the centroids in the centroids' bounds (their full 21 bits per axis).
  Bounds3 centroid_bounds;
  std::vector<float> centroids(3 * n);
  for (std::size_t i = 0; i < n; ++i) {
    Centroid(chunk_bounds[i], &centroids[3 * i]);
    centroid_bounds.Extend(&centroids[3 * i]);
  }
  std::vector<std::uint64_t> key(n);
  for (std::size_t i = 0; i < n; ++i) key[i] = MortonCode64(&centroids[3 * i], centroid_bounds);
  std::vector<std::uint32_t> order(n);
  std::iota(order.begin(), order.end(), 0u);
  std::stable_sort(order.begin(), order.end(),
                   [&](std::uint32_t a, std::uint32_t b) { return key[a] < key[b]; });
  std::vector<std::uint64_t> codes(n);
  for (std::size_t i = 0; i < n; ++i) codes[i] = key[order[i]];

  // One LBVH per cluster of equal top Morton bits, then SAH over the clusters.
  std::vector<TreeNode> tree;
  tree.reserve(2 * n);
  std::vector<std::uint32_t> clusters;
  constexpr int kShift = 63 - kHlbvhClusterBits;
  for (std::size_t begin = 0; begin < n;) {
    std::size_t end = begin + 1;
    while (end < n && (codes[end] >> kShift) == (codes[begin] >> kShift)) ++end;
    clusters.push_back(BuildLbvh(codes, order, chunk_bounds, begin, end, tree));
    begin = end;
  }
  const std::uint32_t root = clusters.size() == 1 ? clusters[0] : BuildSah(std::move(clusters), tree);

  // Flatten depth-first: node 0 = root; leaf children become count-1 slots.
  OOC_CHECK(tree[root].chunk == kNone);  // n >= 2
  nodes.clear();
  nodes.reserve(n - 1);
  struct Work {
    std::uint32_t tree_index;
    std::uint32_t parent;
    int slot;
  };
  std::vector<Work> stack{{root, kNone, 0}};
  while (!stack.empty()) {
    const Work w = stack.back();
    stack.pop_back();
    const auto index = std::uint32_t(nodes.size());
    nodes.emplace_back();
    if (w.parent != kNone) nodes[w.parent].child[w.slot] = index;
    const TreeNode& t = tree[w.tree_index];
    for (int s = 0; s < 2; ++s) {
      const TreeNode& c = tree[t.child[s]];
      if (c.chunk != kNone)
        SetSlot(nodes[index], s, c.box, c.chunk, 1);
      else
        SetSlot(nodes[index], s, c.box, kInvalidIndex, 0);  // child set when it is emitted
    }
    for (int s = 1; s >= 0; --s)
      if (tree[t.child[s]].chunk == kNone) stack.push_back({t.child[s], index, s});
  }
  return nodes;
}

}  // namespace ooc::prep
