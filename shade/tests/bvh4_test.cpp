// CollapseToBvh4 (ooc/shade/shading/bvh4.h): a binary BVH as a 4-wide one with the same leaves
// and boxes, within the node count, byte and stack bounds the renderer relies on. Random binary
// BVHs of every shape (balanced, caterpillars, empty slots); visibility_test.cpp traces both on
// the device.
#include "ooc/shade/shading/bvh4.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <random>
#include <tuple>
#include <vector>

#include "ooc/format/bounds.h"
#include "ooc/format/error.h"

namespace ooc::shade {
namespace {

using layout::Bvh4Node;
using layout::BvhNode;
using layout::kInvalidIndex;

using Box = std::array<float, 6>;  // lo xyz, hi xyz

// A binary BVH over `leaf_count` unit leaves (leaf i: refs [i, i + 1), box around point i), split
// at a random point of each range, or (caterpillar) one leaf off the front at every level.
struct RandomBvh {
  std::vector<BvhNode> nodes;
  std::vector<std::array<float, 3>> points;
  std::mt19937& rng;
  bool caterpillar;

  RandomBvh(std::mt19937& r, std::uint32_t leaf_count, bool chain) : rng(r), caterpillar(chain) {
    std::uniform_real_distribution<float> u(-10.0f, 10.0f);
    for (std::uint32_t i = 0; i < leaf_count; ++i) points.push_back({u(rng), u(rng), u(rng)});
    nodes.emplace_back();
    if (leaf_count == 1) {
      SetSlot(nodes[0], 0, 0, 1, Range(0, 1));
      SetSlot(nodes[0], 1, kInvalidIndex, 0, Bounds3{});  // an empty slot
    } else {
      Fill(0, 0, leaf_count);
    }
  }

  Bounds3 Range(std::uint32_t b, std::uint32_t e) const {
    Bounds3 box;
    for (std::uint32_t i = b; i < e; ++i) {
      const float lo[3] = {points[i][0] - 0.5f, points[i][1] - 0.5f, points[i][2] - 0.5f};
      const float hi[3] = {points[i][0] + 0.5f, points[i][1] + 0.5f, points[i][2] + 0.5f};
      box.Extend(lo);
      box.Extend(hi);
    }
    return box;
  }

  static void SetSlot(BvhNode& n, int k, std::uint32_t child, std::uint32_t count, const Bounds3& b) {
    for (int a = 0; a < 3; ++a) {
      (k == 0 ? n.lo0 : n.lo1)[a] = b.empty() ? 0.0f : b.lo[a];
      (k == 0 ? n.hi0 : n.hi1)[a] = b.empty() ? 0.0f : b.hi[a];
    }
    n.child[k] = child;
    n.count[k] = count;
  }

  // Node `index` over leaves [b, e), e - b >= 2.
  void Fill(std::uint32_t index, std::uint32_t b, std::uint32_t e) {
    std::uint32_t mid = caterpillar ? b + 1 : std::uniform_int_distribution<std::uint32_t>(b + 1, e - 1)(rng);
    const std::uint32_t ranges[2][2] = {{b, mid}, {mid, e}};
    for (int k = 0; k < 2; ++k) {
      const std::uint32_t rb = ranges[k][0], re = ranges[k][1];
      // Leaves of one to three refs, or an internal node.
      const bool leaf = re - rb == 1 || (re - rb <= 3 && std::uniform_int_distribution<int>(0, 2)(rng) == 0);
      if (leaf) {
        SetSlot(nodes[index], k, rb, re - rb, Range(rb, re));
      } else {
        const auto child = std::uint32_t(nodes.size());
        nodes.emplace_back();
        SetSlot(nodes[index], k, child, 0, Range(rb, re));
        Fill(child, rb, re);
      }
    }
  }
};

std::uint32_t Depth(const std::vector<BvhNode>& nodes, std::uint32_t i = 0) {
  std::uint32_t d = 0;
  for (int k = 0; k < 2; ++k)
    if (nodes[i].count[k] == 0 && nodes[i].child[k] != kInvalidIndex)
      d = std::max(d, Depth(nodes, nodes[i].child[k]));
  return d + 1;
}

Box SlotBox(const BvhNode& n, int k) {
  const float* lo = k == 0 ? n.lo0 : n.lo1;
  const float* hi = k == 0 ? n.hi0 : n.hi1;
  return {lo[0], lo[1], lo[2], hi[0], hi[1], hi[2]};
}
Box SlotBox(const Bvh4Node& n, int k) {
  return {n.lo_x[k], n.lo_y[k], n.lo_z[k], n.hi_x[k], n.hi_y[k], n.hi_z[k]};
}
bool Contains(const Box& outer, const Box& inner) {
  for (int a = 0; a < 3; ++a)
    if (inner[a] < outer[a] || inner[a + 3] > outer[a + 3]) return false;
  return true;
}

using Leaf = std::tuple<std::uint32_t, std::uint32_t, Box>;  // first ref, count, box

std::vector<Leaf> BinaryLeaves(const std::vector<BvhNode>& nodes) {
  std::vector<Leaf> out;
  std::vector<std::uint32_t> todo{0};
  while (!todo.empty()) {
    const BvhNode& n = nodes[todo.back()];
    todo.pop_back();
    for (int k = 0; k < 2; ++k) {
      if (n.count[k] > 0)
        out.emplace_back(n.child[k], n.count[k], SlotBox(n, k));
      else if (n.child[k] != kInvalidIndex)
        todo.push_back(n.child[k]);
    }
  }
  std::sort(out.begin(), out.end());
  return out;
}

// Checks the 4-wide BVH's structure (a tree from node 0, children after parents, boxes holding
// their children's boxes) and returns its leaves.
std::vector<Leaf> WideLeaves(const std::vector<Bvh4Node>& nodes) {
  std::vector<Leaf> out;
  std::vector<int> reached(nodes.size(), 0);
  std::vector<std::uint32_t> todo{0};
  reached[0] = 1;
  while (!todo.empty()) {
    const std::uint32_t i = todo.back();
    todo.pop_back();
    const Bvh4Node& n = nodes[i];
    int used = 0;
    for (int k = 0; k < 4; ++k) {
      if (n.count[k] > 0) {
        out.emplace_back(n.child[k], n.count[k], SlotBox(n, k));
        ++used;
      } else if (n.child[k] != kInvalidIndex) {
        const std::uint32_t c = n.child[k];
        EXPECT_GT(c, i);
        EXPECT_LT(c, nodes.size());
        if (c <= i || c >= nodes.size()) continue;
        ++reached[c];
        todo.push_back(c);
        for (int j = 0; j < 4; ++j)
          if (nodes[c].count[j] > 0 || nodes[c].child[j] != kInvalidIndex) {
            EXPECT_TRUE(Contains(SlotBox(n, k), SlotBox(nodes[c], j)));
          }
        ++used;
      } else {
        EXPECT_EQ(SlotBox(n, k), (Box{0, 0, 0, 0, 0, 0}));  // an empty slot: zero box
      }
    }
    EXPECT_GE(used, 1);
  }
  for (int r : reached) EXPECT_EQ(r, 1) << "every node reached exactly once";
  std::sort(out.begin(), out.end());
  return out;
}

TEST(Bvh4Collapse, SameLeavesAndBoxesWithinTheNodeAndStackBounds) {
  std::mt19937 rng(16);
  int shapes = 0, full = 0, wide_nodes = 0, bottom_up_nodes = 0;
  for (int trial = 0; trial < 300; ++trial) {
    const bool chain = trial % 5 == 4;
    const auto leaves = std::uint32_t(std::uniform_int_distribution<int>(1, chain ? 60 : 400)(rng));
    const RandomBvh bvh(rng, leaves, chain);
    for (const Bvh4Grouping grouping : {Bvh4Grouping::kSah, Bvh4Grouping::kBottomUp}) {
      const std::vector<Bvh4Node> wide = CollapseToBvh4(bvh.nodes, "test", grouping);
      ASSERT_FALSE(wide.empty());
      // Every leaf (so every ref, each leaf holding its own refs) reached exactly once, with its box.
      const std::vector<Leaf> a = BinaryLeaves(bvh.nodes), b = WideLeaves(wide);
      EXPECT_EQ(a, b);
      std::uint32_t refs = 0;
      for (const Leaf& l : b) refs += std::get<1>(l);
      EXPECT_EQ(refs, leaves);
      // At most ceil(N / 2) nodes: 128 B each, within the binary nodes' 64 B each plus 64.
      EXPECT_LE(wide.size(), (bvh.nodes.size() + 1) / 2) << "trial " << trial;
      EXPECT_LE(wide.size() * sizeof(Bvh4Node), bvh.nodes.size() * sizeof(BvhNode) + 64);
      // At most two pending entries per binary level.
      const std::uint32_t depth = Depth(bvh.nodes);
      EXPECT_LE(Bvh4StackNeed(wide), 2 * depth);
      if (depth <= layout::kBvhStackSize) {
        EXPECT_LE(Bvh4StackNeed(wide), layout::kBvh4StackSize);
      }
      for (const Bvh4Node& n : wide) {
        int used = 0;
        for (int k = 0; k < 4; ++k) used += n.count[k] > 0 || n.child[k] != kInvalidIndex;
        full += grouping == Bvh4Grouping::kSah && used == 4;
      }
      if (grouping == Bvh4Grouping::kSah) {
        wide_nodes += int(wide.size());
        ++shapes;
      } else {
        bottom_up_nodes += int(wide.size());
      }
    }
  }
  EXPECT_EQ(shapes, 300);
  // The SAH grouping packs nodes at least as tightly as the bottom-up one, overall.
  EXPECT_LE(wide_nodes, bottom_up_nodes);
  EXPECT_GT(full, wide_nodes / 3) << "most nodes should be 4 wide";
}

TEST(Bvh4Collapse, DeepestCaterpillarFitsTheStack) {
  std::mt19937 rng(64);
  // A chain of kBvhStackSize binary levels, the deepest a builder may emit.
  const RandomBvh bvh(rng, layout::kBvhStackSize + 1, true);
  ASSERT_EQ(Depth(bvh.nodes), layout::kBvhStackSize);
  const std::vector<Bvh4Node> wide = CollapseToBvh4(bvh.nodes, "test");
  EXPECT_LE(Bvh4StackNeed(wide), layout::kBvh4StackSize);
  EXPECT_LE(wide.size(), (bvh.nodes.size() + 2) / 3 + 1);  // a chain packs three levels a node
}

TEST(Bvh4Collapse, EmptyAndSharedChildren) {
  EXPECT_TRUE(CollapseToBvh4({}, "test").empty());
  std::mt19937 rng(2);
  RandomBvh bvh(rng, 12, false);
  // Both root slots at the same internal node: not a tree.
  const int k = bvh.nodes[0].count[0] == 0 ? 0 : 1;
  ASSERT_EQ(bvh.nodes[0].count[k], 0u);  // 12 leaves of at most 3 refs: one root slot is internal
  bvh.nodes[0].child[1 - k] = bvh.nodes[0].child[k];
  bvh.nodes[0].count[1 - k] = 0;
  try {
    CollapseToBvh4(bvh.nodes, "chunk 3 (geometry)");
    ADD_FAILURE() << "no error";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ExitCode::kBadInput);
    EXPECT_NE(std::string(e.what()).find("chunk 3 (geometry)"), std::string::npos);
  }
}

}  // namespace
}  // namespace ooc::shade
