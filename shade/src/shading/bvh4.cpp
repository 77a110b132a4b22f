// CollapseToBvh4: a chunk's binary SBVH as a 4-wide BVH (ooc/shade/shading/bvh4.h).
#include "ooc/shade/shading/bvh4.h"

#include <algorithm>
#include <array>
#include <string>
#include <utility>

#include "ooc/format/error.h"

namespace ooc::shade {
namespace {

using layout::Bvh4Node;
using layout::BvhNode;
using layout::kInvalidIndex;

bool IsEmpty(const BvhNode& n, int slot) { return n.count[slot] == 0 && n.child[slot] == kInvalidIndex; }
bool IsInternal(const BvhNode& n, int slot) { return n.count[slot] == 0 && n.child[slot] != kInvalidIndex; }

// One outward slot of a group: the binary node and its slot.
struct Slot {
  std::uint32_t node;
  int slot;
};

// Half the surface area of a slot's box: the probability, up to a constant, that a ray
// crossing the parent's box crosses it.
double SlotArea(const BvhNode& n, int slot) {
  const float* lo = slot == 0 ? n.lo0 : n.lo1;
  const float* hi = slot == 0 ? n.hi0 : n.hi1;
  const double dx = std::max(0.0, double(hi[0]) - lo[0]), dy = std::max(0.0, double(hi[1]) - lo[1]),
               dz = std::max(0.0, double(hi[2]) - lo[2]);
  return dx * dy + dy * dz + dz * dx;
}

// The groups of the cheapest collapse: each binary node v either roots a group (a 4-wide node,
// costing the area of v's box: a ray visits that node when it crosses the box) or joins its
// parent's group, a group holding at most three binary nodes (so at most four outward slots).
// Dynamic programming over the tree, children before parents (higher indices first): best[v][s]
// is the least cost of v's subtree below v's own group, that group holding s nodes of it.
std::vector<bool> SahGroups(std::span<const BvhNode> nodes, const std::vector<bool>& reached) {
  const auto n = std::uint32_t(nodes.size());
  constexpr double kNone = 1e300;
  std::vector<std::array<double, 4>> best(n);
  // choice[v][s]: bit k set when internal child k joins v's group in the best way to size s.
  std::vector<std::array<std::uint8_t, 4>> choice(n);
  std::vector<std::array<std::uint8_t, 4>> child_size(
      n);  // size of each joining child's group, packed 2 bits each
  std::vector<double> area(n, 0.0);
  for (std::uint32_t v = 0; v < n; ++v)
    for (int k = 0; k < 2; ++k)
      if (reached[v] && IsInternal(nodes[v], k)) area[nodes[v].child[k]] = SlotArea(nodes[v], k);
  auto closed = [&](std::uint32_t c) {  // c roots its own group
    double b = kNone;
    for (int s = 1; s <= 3; ++s) b = std::min(b, best[c][s]);
    return b + area[c];
  };
  for (std::uint32_t v = n; v-- > 0;) {
    if (!reached[v]) continue;
    best[v].fill(kNone);
    std::uint32_t kids[2];
    int kid_slot[2], m = 0;
    for (int k = 0; k < 2; ++k)
      if (IsInternal(nodes[v], k)) kid_slot[m] = k, kids[m++] = nodes[v].child[k];
    // Each internal child: closed (joins with 0 nodes) or joining with its group of 1 or 2.
    for (int a = 0; a <= (m > 0 ? 2 : 0); ++a)
      for (int b = 0; b <= (m > 1 ? 2 : 0); ++b) {
        const int size = 1 + a + b;
        if (size > 3) continue;
        double cost = 0;
        if (m > 0) cost += a == 0 ? closed(kids[0]) : best[kids[0]][a];
        if (m > 1) cost += b == 0 ? closed(kids[1]) : best[kids[1]][b];
        if (cost < best[v][size]) {
          best[v][size] = cost;
          choice[v][size] =
              std::uint8_t((a > 0 ? 1u << kid_slot[0] : 0u) | (m > 1 && b > 0 ? 1u << kid_slot[1] : 0u));
          child_size[v][size] = std::uint8_t(a | (b << 2));
        }
      }
  }
  // Reconstruct from the root: its cheapest size, then each joining child's size.
  std::vector<bool> root(n, false);
  std::vector<std::pair<std::uint32_t, int>>
      todo;  // (node, its group's size within its subtree); 0 = roots a group
  todo.emplace_back(0, 0);
  while (!todo.empty()) {
    auto [v, size] = todo.back();
    todo.pop_back();
    if (size == 0) {
      root[v] = true;
      size = 1;
      for (int s = 2; s <= 3; ++s)
        if (best[v][s] < best[v][size]) size = s;
    }
    int m = 0;
    for (int k = 0; k < 2; ++k) {
      if (!IsInternal(nodes[v], k)) continue;
      const int joined = (child_size[v][size] >> (2 * m)) & 3;
      todo.emplace_back(nodes[v].child[k], (choice[v][size] >> k) & 1u ? joined : 0);
      ++m;
    }
  }
  return root;
}

// The groups bottom-up: take a deepest binary node u still ungrouped; its parent p (u itself at
// the root) and p's ungrouped internal children form a group. Those children (u and its
// sibling, at u's depth) have no ungrouped children left, since u is deepest, so a group is a
// binary node with one or two childless-by-now children: three outward slots for two nodes, four
// for three, and every group but the root's holds two or three nodes (at most ceil(N / 2)
// groups). A path through a group descends one binary level per two entries pushed at most.
std::vector<bool> BottomUpGroups(std::span<const BvhNode> nodes, const std::vector<bool>& reached,
                                 const std::vector<std::uint32_t>& parent,
                                 const std::vector<std::uint32_t>& depth) {
  const auto n = std::uint32_t(nodes.size());
  std::vector<std::uint32_t> order;
  for (std::uint32_t i = 0; i < n; ++i)
    if (reached[i]) order.push_back(i);
  std::stable_sort(order.begin(), order.end(),
                   [&](std::uint32_t a, std::uint32_t b) { return depth[a] > depth[b]; });
  std::vector<bool> grouped(n, false), root(n, false);
  for (std::uint32_t u : order) {
    if (grouped[u]) continue;
    const std::uint32_t p = parent[u] == kInvalidIndex ? u : parent[u];
    grouped[p] = true;
    root[p] = true;
    // p's ungrouped internal children join as members (its grouped ones are group roots).
    for (int s = 0; s < 2; ++s)
      if (IsInternal(nodes[p], s)) grouped[nodes[p].child[s]] = true;
  }
  return root;
}

// A group's outward slots, left to right: its root's slots, a member's slot (an internal child
// that roots no group) replaced by that member's slots.
int Outward(std::span<const BvhNode> nodes, const std::vector<bool>& group_root, std::uint32_t v, Slot out[4],
            int count = 0) {
  for (int s = 0; s < 2; ++s) {
    if (IsEmpty(nodes[v], s)) continue;
    if (IsInternal(nodes[v], s) && !group_root[nodes[v].child[s]]) {
      count = Outward(nodes, group_root, nodes[v].child[s], out, count);
    } else {
      OOC_CHECK(count < 4);
      out[count++] = {v, s};
    }
  }
  return count;
}

// The 4-wide nodes of the groups, in depth-first preorder from the root's group, so children
// follow their parents.
std::vector<Bvh4Node> Emit(std::span<const BvhNode> nodes, const std::vector<bool>& group_root) {
  std::vector<Bvh4Node> out;
  std::vector<std::uint32_t> index_of(nodes.size(), kInvalidIndex);
  std::vector<std::uint32_t> todo{0};
  OOC_CHECK(group_root[0]);
  std::vector<std::pair<std::uint32_t, int>> fixups;  // (4-wide node, slot) holding a binary index
  while (!todo.empty()) {
    const std::uint32_t p = todo.back();
    todo.pop_back();
    const auto self = std::uint32_t(out.size());
    index_of[p] = self;
    Bvh4Node q{};
    Slot slots[4];
    const int count = Outward(nodes, group_root, p, slots);
    for (int k = 0; k < 4; ++k) {
      q.child[k] = kInvalidIndex;
      q.count[k] = 0;
      if (k >= count) continue;
      const BvhNode& b = nodes[slots[k].node];
      const int s = slots[k].slot;
      const float* lo = s == 0 ? b.lo0 : b.lo1;
      const float* hi = s == 0 ? b.hi0 : b.hi1;
      q.lo_x[k] = lo[0], q.lo_y[k] = lo[1], q.lo_z[k] = lo[2];
      q.hi_x[k] = hi[0], q.hi_y[k] = hi[1], q.hi_z[k] = hi[2];
      q.child[k] = b.child[s];
      q.count[k] = b.count[s];
      if (b.count[s] == 0) fixups.emplace_back(self, k);
    }
    out.push_back(q);
    // Right to left onto the stack, so the left subtree comes next.
    for (int k = count - 1; k >= 0; --k) {
      const BvhNode& b = nodes[slots[k].node];
      if (b.count[slots[k].slot] == 0) todo.push_back(b.child[slots[k].slot]);
    }
  }
  for (const auto& [node, slot] : fixups) {
    const std::uint32_t c = index_of[out[node].child[slot]];
    OOC_CHECK(c != kInvalidIndex && c > node);
    out[node].child[slot] = c;
  }
  return out;
}

}  // namespace

std::vector<Bvh4Node> CollapseToBvh4(std::span<const BvhNode> nodes, const std::string& where,
                                     Bvh4Grouping grouping) {
  if (nodes.empty()) return {};
  const auto n = std::uint32_t(nodes.size());
  // Parents and depths in one forward pass: children come after their parents.
  std::vector<std::uint32_t> parent(n, kInvalidIndex), depth(n, 0);
  std::vector<bool> reached(n, false);
  reached[0] = true;
  std::uint32_t max_depth = 1;
  for (std::uint32_t i = 0; i < n; ++i) {
    if (!reached[i]) continue;
    for (int s = 0; s < 2; ++s) {
      if (!IsInternal(nodes[i], s)) continue;
      const std::uint32_t c = nodes[i].child[s];
      OOC_CHECK(c > i && c < n);  // DecodeGeometryChunk's invariant
      if (reached[c]) ThrowBadInput(where + ": BVH node " + std::to_string(c) + " is the child of two slots");
      reached[c] = true;
      parent[c] = i;
      depth[c] = depth[i] + 1;
      max_depth = std::max(max_depth, depth[c] + 1);
    }
  }
  if (grouping == Bvh4Grouping::kBottomUp) return Emit(nodes, BottomUpGroups(nodes, reached, parent, depth));
  std::vector<Bvh4Node> out = Emit(nodes, SahGroups(nodes, reached));
  // The bounds the renderer relies on (bvh4.h): the cheapest grouping nearly always keeps them,
  // the bottom-up one always does.
  if (out.size() > (std::size_t(n) + 1) / 2 || Bvh4StackNeed(out) > 2 * max_depth)
    out = Emit(nodes, BottomUpGroups(nodes, reached, parent, depth));
  return out;
}

std::uint32_t Bvh4StackNeed(std::span<const Bvh4Node> nodes) {
  if (nodes.empty()) return 0;
  // Pending entries when a node is reached, in a forward pass (children after parents).
  std::vector<std::uint32_t> pending(nodes.size(), 0);
  std::uint32_t need = 0;
  for (std::size_t i = 0; i < nodes.size(); ++i) {
    std::uint32_t internal = 0;
    for (int k = 0; k < 4; ++k) internal += nodes[i].count[k] == 0 && nodes[i].child[k] != kInvalidIndex;
    if (internal == 0) continue;
    const std::uint32_t below = pending[i] + internal - 1;
    need = std::max(need, below);
    for (int k = 0; k < 4; ++k)
      if (nodes[i].count[k] == 0 && nodes[i].child[k] != kInvalidIndex)
        pending[nodes[i].child[k]] = std::max(pending[nodes[i].child[k]], below);
  }
  return need;
}

}  // namespace ooc::shade
