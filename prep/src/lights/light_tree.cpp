// CONSTRUCTKDTREE and CONSTRUCTHIGHLEVELKDTREE of Algorithm 1 of the paper (lines 13 and 18):
// the light trees of [Walter et al. 2006] in the SoA layout of the paper's "Data Layout of
// Hierarchies". Conventions in
// light_tree.h.
#include "ooc/prep/lights/light_tree.h"

#include <algorithm>
#include <cmath>
#include <functional>
#include <string>

#include "ooc/format/error.h"

namespace ooc::prep {
namespace {

constexpr double kPiD = 3.14159265358979323846;
constexpr std::uint32_t kMaxItems = 0x7FFFFFFFu;  // child references keep bit 31 for leaves

struct Cone {
  double axis[3] = {0, 0, 1};
  double cos = kConeAllDirections;
  bool special() const { return cos < -1.0; }
};

Cone SpecialCone(double code) {
  Cone c;
  c.cos = code;
  return c;
}

Cone LeafCone(const float normal[3]) {
  switch (VplKindOf(normal)) {
    case VplKind::kIsotropic:
      return SpecialCone(kConeAllDirections);
    case VplKind::kSpot:
    case VplKind::kDirectional:
      return SpecialCone(kConeRefine);
    case VplKind::kCosine:
      break;
  }
  const double x = normal[0], y = normal[1], z = normal[2];
  const double l = std::sqrt(x * x + y * y + z * z);  // >= 0.5 for a kCosine VPL
  Cone c;
  c.axis[0] = x / l;
  c.axis[1] = y / l;
  c.axis[2] = z / l;
  c.cos = 1.0;
  return c;
}

// The smallest cone containing both ([Walter 2005]'s bounding cone of two cones), padded.
Cone MergeCones(const Cone& a, const Cone& b) {
  if (a.special() || b.special()) return SpecialCone(std::min(a.cos, b.cos));  // -3 beats -2
  const double ta = std::acos(std::clamp(a.cos, -1.0, 1.0));
  const double tb = std::acos(std::clamp(b.cos, -1.0, 1.0));
  const double d =
      std::clamp(a.axis[0] * b.axis[0] + a.axis[1] * b.axis[1] + a.axis[2] * b.axis[2], -1.0, 1.0);
  const double delta = std::acos(d);
  if (delta + tb <= ta) return a;
  if (delta + ta <= tb) return b;
  const double theta = 0.5 * (ta + delta + tb);
  if (theta + kConePadding >= kPiD) return SpecialCone(kConeAllDirections);
  const double t = theta - ta;  // rotate a's axis toward b's by t
  Cone c;
  // The slerp toward b divides by sin(delta), which near 0 or pi is rounding: two unit axes
  // exactly opposite in float give a . b = -1 + 3e-16 (their norms round), so delta = pi - 2e-8,
  // while a + b is exactly 0 and the slerp 0 / 0 (a museum of 30 M VPLs hit this). Below
  // sin(delta) = 1e-6 the axes are parallel or opposite to within 1e-6 rad, and rotating a by t
  // about any perpendicular stays inside the cone's padding (1e-5 rad).
  const double s = std::sin(delta);
  if (s > 1e-6) {
    const double wa = std::sin(delta - t) / s, wb = std::sin(t) / s;
    for (int k = 0; k < 3; ++k) c.axis[k] = wa * a.axis[k] + wb * b.axis[k];
  } else {
    // Antiparallel axes: every great circle through a passes through b; take one.
    double p[3];
    if (std::fabs(a.axis[0]) < 0.9) {
      p[0] = 0;
      p[1] = a.axis[2];
      p[2] = -a.axis[1];  // a × x
    } else {
      p[0] = -a.axis[2];
      p[1] = 0;
      p[2] = a.axis[0];  // a × y
    }
    const double pl = std::sqrt(p[0] * p[0] + p[1] * p[1] + p[2] * p[2]);
    for (int k = 0; k < 3; ++k) c.axis[k] = a.axis[k] * std::cos(t) + p[k] / pl * std::sin(t);
  }
  const double l = std::sqrt(c.axis[0] * c.axis[0] + c.axis[1] * c.axis[1] + c.axis[2] * c.axis[2]);
  if (!(l > 0.5)) return SpecialCone(kConeAllDirections);  // a unit vector in exact arithmetic
  for (double& x : c.axis) x /= l;
  c.cos = std::cos(theta + kConePadding);
  return c;
}

// One element below the tree being built: a VPL (point bounds) or a chunk root.
struct Item {
  double energy[3];
  Cone cone;
  float lo[3], hi[3];
};

struct Subtree {
  std::uint32_t ref;
  double energy[3];
  Cone cone;
  Bounds3 bounds;
};

// Top-down builder shared by both trees. Items are addressed through `order`, which the split
// function may permute inside [begin, end); leaf k of the result is items[order[k]].
class Builder {
 public:
  using Split = std::function<std::uint32_t(std::uint32_t begin, std::uint32_t end, const Bounds3&)>;

  Builder(std::span<const Item> items, std::vector<std::uint32_t>& order, LightTree& tree,
          std::uint32_t leaf_index_entries, Split split)
      : items_(items),
        order_(order),
        tree_(tree),
        leaf_entries_(leaf_index_entries),
        split_(std::move(split)) {}

  Subtree Build(std::uint32_t begin, std::uint32_t end, std::uint32_t parent) {
    Bounds3 bounds;
    for (std::uint32_t k = begin; k < end; ++k) {
      const Item& it = items_[order_[k]];
      bounds.Extend(it.lo);
      bounds.Extend(it.hi);
    }
    if (end - begin == 1) {
      const Item& it = items_[order_[begin]];
      if (leaf_entries_) {
        tree_.node_index[2 * begin + 0] = parent;
        tree_.node_index[2 * begin + 1] = begin;
      }
      Subtree s{layout::kLightLeafBit | begin, {it.energy[0], it.energy[1], it.energy[2]}, it.cone, bounds};
      return s;
    }
    const std::uint32_t j = tree_.internal_count();
    tree_.node_energy.insert(tree_.node_energy.end(), 3, 0.0f);
    tree_.node_cone.insert(tree_.node_cone.end(), 4, 0.0f);
    tree_.node_bounds.insert(tree_.node_bounds.end(), 6, 0.0f);
    tree_.node_children.insert(tree_.node_children.end(), 2, layout::kInvalidIndex);
    tree_.node_leaf_count.push_back(end - begin);
    tree_.node_index.push_back(parent);
    tree_.node_index.push_back(begin);
    const std::uint32_t mid = split_(begin, end, bounds);
    OOC_CHECK(mid > begin && mid < end);
    const Subtree left = Build(begin, mid, j);
    const Subtree right = Build(mid, end, j);
    Subtree s{j, {}, MergeCones(left.cone, right.cone), bounds};
    for (int k = 0; k < 3; ++k) {
      s.energy[k] = left.energy[k] + right.energy[k];
      tree_.node_energy[3 * j + k] = float(s.energy[k]);
      tree_.node_bounds[6 * j + k] = bounds.lo[k];
      tree_.node_bounds[6 * j + 3 + k] = bounds.hi[k];
      tree_.node_cone[4 * j + k] = float(s.cone.axis[k]);
    }
    tree_.node_cone[4 * j + 3] = float(s.cone.cos);
    tree_.node_children[2 * j + 0] = left.ref;
    tree_.node_children[2 * j + 1] = right.ref;
    return s;
  }

 private:
  std::span<const Item> items_;
  std::vector<std::uint32_t>& order_;
  LightTree& tree_;
  std::uint32_t leaf_entries_;
  Split split_;
};

bool Finite3(const float* v) { return std::isfinite(v[0]) && std::isfinite(v[1]) && std::isfinite(v[2]); }

}  // namespace

LightTree ConstructKdTree(std::span<const Vpl> vpls) { return ConstructKdTree(vpls, {}); }

LightTree ConstructKdTree(std::span<const Vpl> vpls, std::span<const std::uint32_t> bounces) {
  LightTree tree;
  if (!bounces.empty() && bounces.size() != vpls.size())
    ThrowBadArguments("light tree: " + std::to_string(bounces.size()) + " bounce numbers for " +
                      std::to_string(vpls.size()) + " VPLs");
  if (vpls.empty()) return tree;
  if (vpls.size() > kMaxItems)
    ThrowResourceLimit("light tree: a chunk of " + std::to_string(vpls.size()) + " VPLs exceeds " +
                       std::to_string(kMaxItems) + " (lower --chunk-vpls)");
  const auto n = std::uint32_t(vpls.size());
  std::vector<Item> items(n);
  for (std::uint32_t i = 0; i < n; ++i) {
    const Vpl& v = vpls[i];
    if (!Finite3(v.position) || !Finite3(v.normal) || !Finite3(v.energy))
      ThrowBadInput("light tree: VPL " + std::to_string(i) + " has a non-finite position, normal or energy");
    if (v.energy[0] < 0 || v.energy[1] < 0 || v.energy[2] < 0)
      ThrowBadInput("light tree: VPL " + std::to_string(i) + " has a negative energy");
    Item& it = items[i];
    for (int k = 0; k < 3; ++k) {
      it.energy[k] = v.energy[k];
      it.lo[k] = it.hi[k] = v.position[k];
    }
    it.cone = LeafCone(v.normal);
  }
  std::vector<std::uint32_t> order(n);
  for (std::uint32_t i = 0; i < n; ++i) order[i] = i;
  tree.node_index.assign(2 * std::size_t(n), 0);  // leaf entries; internal ones are appended
  tree.node_energy.reserve(3 * std::size_t(n - 1));
  tree.node_cone.reserve(4 * std::size_t(n - 1));
  tree.node_bounds.reserve(6 * std::size_t(n - 1));
  tree.node_children.reserve(2 * std::size_t(n - 1));
  tree.node_leaf_count.reserve(n - 1);
  tree.node_index.reserve(2 * (2 * std::size_t(n) - 1));
  // Median split along the longest axis; a count median always makes two non-empty halves,
  // also for coincident positions and zero-size boxes.
  auto split = [&](std::uint32_t begin, std::uint32_t end, const Bounds3& b) {
    int axis = 0;
    for (int k = 1; k < 3; ++k)
      if (b.hi[k] - b.lo[k] > b.hi[axis] - b.lo[axis]) axis = k;
    const std::uint32_t mid = begin + (end - begin) / 2;
    std::nth_element(order.begin() + begin, order.begin() + mid, order.begin() + end,
                     [&](std::uint32_t x, std::uint32_t y) {
                       const float px = vpls[x].position[axis], py = vpls[y].position[axis];
                       return px < py || (px == py && x < y);
                     });
    return mid;
  };
  Builder builder(items, order, tree, n, split);
  tree.root = builder.Build(0, n, layout::kInvalidIndex).ref;
  // Leaves in tree order.
  tree.leaf_energy.resize(3 * std::size_t(n));
  tree.leaf_position.resize(3 * std::size_t(n));
  tree.leaf_normal.resize(3 * std::size_t(n));
  for (std::uint32_t k = 0; k < n; ++k) {
    const Vpl& v = vpls[order[k]];
    for (int c = 0; c < 3; ++c) {
      tree.leaf_energy[3 * std::size_t(k) + c] = v.energy[c];
      tree.leaf_position[3 * std::size_t(k) + c] = v.position[c];
      tree.leaf_normal[3 * std::size_t(k) + c] = v.normal[c];
    }
  }
  if (!bounces.empty()) {
    tree.leaf_bounce.resize(n);
    for (std::uint32_t k = 0; k < n; ++k) tree.leaf_bounce[k] = bounces[order[k]];
  }
  OOC_CHECK(tree.internal_count() == n - 1);
  OOC_CHECK(tree.node_index.size() == 2 * (std::size_t(n) + n - 1));
  return tree;
}

LightChunkSummary SummarizeLightTree(const LightTree& tree) {
  OOC_CHECK(tree.root != layout::kInvalidIndex);
  LightChunkSummary s;
  s.vpls = tree.leaf_count();
  if (tree.root & layout::kLightLeafBit) {
    const std::uint32_t i = tree.root & ~layout::kLightLeafBit;
    OOC_CHECK(i < tree.leaf_count());
    const Cone c = LeafCone(&tree.leaf_normal[3 * std::size_t(i)]);
    for (int k = 0; k < 3; ++k) {
      s.energy[k] = tree.leaf_energy[3 * std::size_t(i) + k];
      s.cone[k] = float(c.axis[k]);
    }
    s.cone[3] = float(c.cos);
    s.bounds.Extend(&tree.leaf_position[3 * std::size_t(i)]);
    return s;
  }
  const std::uint32_t j = tree.root;
  OOC_CHECK(j < tree.internal_count());
  for (int k = 0; k < 3; ++k) {
    s.energy[k] = tree.node_energy[3 * std::size_t(j) + k];
    s.bounds.lo[k] = tree.node_bounds[6 * std::size_t(j) + k];
    s.bounds.hi[k] = tree.node_bounds[6 * std::size_t(j) + 3 + k];
  }
  for (int k = 0; k < 4; ++k) s.cone[k] = tree.node_cone[4 * std::size_t(j) + k];
  return s;
}

LightTree ConstructHighLevelKdTree(std::span<const LightChunkSummary> chunks) {
  LightTree tree;
  tree.flags = kLightTreeTopLevel;
  if (chunks.empty()) return tree;
  if (chunks.size() > kMaxItems)
    ThrowResourceLimit("light tree: " + std::to_string(chunks.size()) + " VPL chunks exceed " +
                       std::to_string(kMaxItems) + " (raise --chunk-vpls)");
  const auto n = std::uint32_t(chunks.size());
  std::vector<Item> items(n);
  for (std::uint32_t i = 0; i < n; ++i) {
    const LightChunkSummary& c = chunks[i];
    if (!Finite3(c.energy) || !Finite3(c.cone) || !std::isfinite(c.cone[3]) || !Finite3(c.bounds.lo) ||
        !Finite3(c.bounds.hi) || c.bounds.empty() || c.energy[0] < 0 || c.energy[1] < 0 || c.energy[2] < 0)
      ThrowBadInput("light tree: summary of VPL chunk " + std::to_string(i) + " is invalid");
    Item& it = items[i];
    for (int k = 0; k < 3; ++k) {
      it.energy[k] = c.energy[k];
      it.lo[k] = c.bounds.lo[k];
      it.hi[k] = c.bounds.hi[k];
      it.cone.axis[k] = c.cone[k];
    }
    it.cone.cos = c.cone[3];
    if (!it.cone.special()) {  // re-normalise the float axis for the double merge
      const double l = std::sqrt(it.cone.axis[0] * it.cone.axis[0] + it.cone.axis[1] * it.cone.axis[1] +
                                 it.cone.axis[2] * it.cone.axis[2]);
      if (l > 0) {
        for (double& x : it.cone.axis) x /= l;
      } else {
        it.cone = SpecialCone(kConeAllDirections);
      }
    }
  }
  std::vector<std::uint32_t> order(n);
  for (std::uint32_t i = 0; i < n; ++i) order[i] = i;
  auto split = [](std::uint32_t begin, std::uint32_t end, const Bounds3&) {
    return begin + (end - begin) / 2;
  };
  tree.node_index.assign(2 * std::size_t(n), 0);  // leaf (chunk) entries first
  Builder builder(items, order, tree, n, split);
  tree.root = builder.Build(0, n, layout::kInvalidIndex).ref;
  // The per-chunk digest in the leaf arrays (see kLightTreeTopLevel).
  tree.leaf_energy.resize(3 * std::size_t(n));
  tree.leaf_position.resize(3 * std::size_t(n));
  tree.leaf_normal.assign(3 * std::size_t(n), 0.0f);
  for (std::uint32_t i = 0; i < n; ++i) {
    const LightChunkSummary& c = chunks[i];
    for (int k = 0; k < 3; ++k) {
      tree.leaf_energy[3 * std::size_t(i) + k] = c.energy[k];
      tree.leaf_position[3 * std::size_t(i) + k] = 0.5f * c.bounds.lo[k] + 0.5f * c.bounds.hi[k];
      if (!items[i].cone.special()) tree.leaf_normal[3 * std::size_t(i) + k] = float(items[i].cone.axis[k]);
    }
  }
  OOC_CHECK(tree.internal_count() == n - 1);
  OOC_CHECK(tree.node_index.size() == 2 * (std::size_t(n) + n - 1));
  return tree;
}

}  // namespace ooc::prep
