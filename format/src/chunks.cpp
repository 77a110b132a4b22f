// Typed chunk payloads: geometry chunks (per-chunk SBVH + triangles, [Stich 2009]), light trees
// (the VPL kd-tree SoA of the paper's "Data Layout of Hierarchies") and materials. Bytes in
// docs/format.md.
//
// The decoders validate everything a traversal kernel later trusts: sizes and offsets by
// subtraction, child indices, leaf ranges, reference ranges, the tree shape and finite floats.
#include "ooc/format/chunks.h"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <limits>

#include "bytes.h"
#include "ooc/format/error.h"
#include "ooc/format/octahedral.h"
#include "ooc/format/rgb9e5.h"

namespace ooc {

using detail::AlignUp;
using detail::Load;
using detail::RangeFits;
using detail::Store;
using layout::kArrayAlignment;
using layout::kInvalidIndex;

namespace {

// An encoder's input that fails validation is a bug in the caller: report it and abort.
template <typename F>
void CheckPrecondition(F&& validate) {
  try {
    validate();
  } catch (const Error& e) {
    std::fprintf(stderr, "internal error: encoder precondition failed: %s\n", e.what());
    std::abort();
  }
}

bool AllFinite(const float* v, std::size_t n) {
  for (std::size_t i = 0; i < n; ++i)
    if (!std::isfinite(v[i])) return false;
  return true;
}
bool AnyNaN(const float* v, std::size_t n) {
  for (std::size_t i = 0; i < n; ++i)
    if (std::isnan(v[i])) return true;
  return false;
}

// One array of a payload: where it starts and how many bytes it holds.
struct ArraySpan {
  const char* name;
  std::uint64_t offset;
  std::uint64_t bytes;
};

// Arrays must be 256-aligned, after the 64-byte header, in the given order, without overlap,
// and inside the payload. Everything is compared by subtraction against the payload size.
void CheckArrays(std::span<const ArraySpan> arrays, std::uint64_t header_bytes, std::uint64_t size,
                 const std::string& where) {
  std::uint64_t prev_end = header_bytes;
  for (const ArraySpan& a : arrays) {
    if (a.offset % kArrayAlignment != 0)
      ThrowBadInput(where + ": " + a.name + " offset " + std::to_string(a.offset) +
                    " is not 256-byte aligned");
    if (a.offset < prev_end)
      ThrowBadInput(where + ": " + a.name + " at payload offset " + std::to_string(a.offset) +
                    " overlaps the header or the previous array (which ends at " + std::to_string(prev_end) +
                    ")");
    if (!RangeFits(a.offset, a.bytes, size))
      ThrowBadInput(where + ": " + a.name + " (" + std::to_string(a.bytes) + " bytes at payload offset " +
                    std::to_string(a.offset) + ") runs past the end of the " + std::to_string(size) +
                    "-byte payload");
    prev_end = a.offset + a.bytes;
  }
}

// Canonical offsets: each array at the next 256-byte boundary after the previous one.
std::vector<std::uint32_t> LayOut(std::span<const std::uint64_t> bytes, std::uint64_t* total) {
  std::vector<std::uint32_t> offsets;
  std::uint64_t end = 64;
  for (std::uint64_t b : bytes) {
    const std::uint64_t off = AlignUp(end, kArrayAlignment);
    OOC_CHECK(off <= UINT32_MAX);  // payload offsets are 32-bit: a chunk stays under 4 GiB
    offsets.push_back(std::uint32_t(off));
    end = off + b;
  }
  OOC_CHECK(end <= UINT32_MAX);
  *total = end;
  return offsets;
}

void ValidateGeometry(const GeometryChunk& c, const std::string& where) {
  const std::uint64_t n = c.nodes.size(), r = c.refs.size(), t = c.triangles.size();
  if (n > UINT32_MAX || r > UINT32_MAX || t > UINT32_MAX) ThrowBadInput(where + ": geometry chunk too large");
  if (n == 0 && (r != 0 || t != 0))
    ThrowBadInput(where + ": geometry chunk has " + std::to_string(t) + " triangles but no BVH nodes");
  if (AnyNaN(c.bounds.lo, 3) || AnyNaN(c.bounds.hi, 3))
    ThrowBadInput(where + ": geometry chunk bounds are NaN");
  for (std::uint64_t i = 0; i < n; ++i) {
    const layout::BvhNode& node = c.nodes[i];
    const std::string at = where + ": BVH node " + std::to_string(i);
    if (AnyNaN(node.lo0, 3) || AnyNaN(node.hi0, 3) || AnyNaN(node.lo1, 3) || AnyNaN(node.hi1, 3))
      ThrowBadInput(at + ": NaN in a child box");
    for (int k = 0; k < 2; ++k) {
      const std::uint32_t child = node.child[k], count = node.count[k];
      if (count == 0) {
        // Children after their parent: any traversal from node 0 terminates.
        if (child != kInvalidIndex && (child <= i || child >= n))
          ThrowBadInput(at + ": child " + std::to_string(k) + " = " + std::to_string(child) +
                        " is not a node index in (" + std::to_string(i) + ", " + std::to_string(n) + ")");
      } else if (child > r || count > r - child) {
        ThrowBadInput(at + ": leaf " + std::to_string(k) + " references [" + std::to_string(child) + ", +" +
                      std::to_string(count) + ") beyond the " + std::to_string(r) + " triangle references");
      }
    }
  }
  for (std::uint64_t i = 0; i < r; ++i)
    if (c.refs[i] >= t)
      ThrowBadInput(where + ": triangle reference " + std::to_string(i) + " = " + std::to_string(c.refs[i]) +
                    " is not below the triangle count " + std::to_string(t));
  for (std::uint64_t i = 0; i < t; ++i) {
    const layout::Triangle& tri = c.triangles[i];
    if (!AllFinite(tri.v0, 3) || !AllFinite(tri.v1, 3) || !AllFinite(tri.v2, 3))
      ThrowBadInput(where + ": triangle " + std::to_string(i) + " (scene primitive " +
                    std::to_string(tri.prim_id) + ") has a non-finite vertex");
  }
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// Geometry chunks.

std::vector<std::byte> EncodeGeometryChunk(const GeometryChunk& chunk) {
  CheckPrecondition([&] { ValidateGeometry(chunk, "EncodeGeometryChunk"); });
  const std::uint64_t sizes[3] = {chunk.nodes.size() * sizeof(layout::BvhNode), chunk.refs.size() * 4,
                                  chunk.triangles.size() * sizeof(layout::Triangle)};
  std::uint64_t total = 0;
  const std::vector<std::uint32_t> off = LayOut(sizes, &total);
  std::vector<std::byte> out(static_cast<std::size_t>(total));
  GeometryChunkHeader h;
  h.node_count = std::uint32_t(chunk.nodes.size());
  h.ref_count = std::uint32_t(chunk.refs.size());
  h.triangle_count = std::uint32_t(chunk.triangles.size());
  for (int k = 0; k < 3; ++k) h.bounds[k] = chunk.bounds.lo[k], h.bounds[3 + k] = chunk.bounds.hi[k];
  h.nodes_offset = off[0];
  h.refs_offset = off[1];
  h.triangles_offset = off[2];
  std::memcpy(out.data(), &h, sizeof h);  // all 32-bit little-endian fields, no padding
  detail::StoreArray(out, h.nodes_offset, chunk.nodes);
  detail::StoreArray(out, h.refs_offset, chunk.refs);
  detail::StoreArray(out, h.triangles_offset, chunk.triangles);
  return out;
}

GeometryChunkHeader DecodeGeometryChunkHeader(std::span<const std::byte> payload, const std::string& where) {
  if (payload.size() < kGeometryChunkHeaderBytes)
    ThrowBadInput(where + ": geometry payload of " + std::to_string(payload.size()) +
                  " bytes is smaller than its 64-byte header");
  GeometryChunkHeader h;
  std::memcpy(&h, payload.data(), sizeof h);
  if (h.flags != 0) ThrowBadInput(where + ": geometry chunk has unknown flags " + detail::Hex64(h.flags));
  if (AnyNaN(h.bounds, 6)) ThrowBadInput(where + ": geometry chunk bounds are NaN");
  const ArraySpan arrays[3] = {
      {"BVH node array", h.nodes_offset, std::uint64_t(h.node_count) * sizeof(layout::BvhNode)},
      {"triangle reference array", h.refs_offset, std::uint64_t(h.ref_count) * 4},
      {"triangle array", h.triangles_offset, std::uint64_t(h.triangle_count) * sizeof(layout::Triangle)},
  };
  CheckArrays(arrays, kGeometryChunkHeaderBytes, payload.size(), where);
  return h;
}

GeometryChunk DecodeGeometryChunk(std::span<const std::byte> payload, const std::string& where) {
  const GeometryChunkHeader h = DecodeGeometryChunkHeader(payload, where);
  GeometryChunk c;
  c.nodes = detail::LoadArray<layout::BvhNode>(payload, h.nodes_offset, h.node_count);
  c.refs = detail::LoadArray<std::uint32_t>(payload, h.refs_offset, h.ref_count);
  c.triangles = detail::LoadArray<layout::Triangle>(payload, h.triangles_offset, h.triangle_count);
  for (int k = 0; k < 3; ++k) c.bounds.lo[k] = h.bounds[k], c.bounds.hi[k] = h.bounds[3 + k];
  ValidateGeometry(c, where);
  return c;
}

// ---------------------------------------------------------------------------------------------
// Light trees.

namespace {

// A compact light block's constants: the box origin and step (3 + 3), the energy scale, a zero.
constexpr std::uint64_t kCompactConstantsBytes = 32;

// The arrays of a light-tree payload in header order, with their sizes for N leaves and M
// internal nodes; leaf_bounce (format 1.2) last, when the header's flag says it is there.
std::vector<ArraySpan> LightArrays(const layout::LightTreeHeader& h) {
  const std::uint64_t n = h.leaf_count, m = h.internal_count;
  if (h.flags & layout::kLightTreeCompact) {  // format 1.5, §1.9.1
    std::vector<ArraySpan> arrays = {
        {"leaf_energy", h.leaf_energy_offset, 4 * n},
        {"leaf_position", h.leaf_position_offset, 12 * n},
        {"leaf_normal", h.leaf_normal_offset, (h.flags & layout::kLightTreeRawNormals ? 12 : 4) * n},
        {"node_energy", h.node_energy_offset, 12 * m},
        {"node_cone", h.node_cone_offset, 8 * m},
        {"node_bounds", h.node_bounds_offset, 12 * m},
        {"node_links", h.node_children_offset, 8 * m},
        {"block_constants", h.node_leaf_count_offset, kCompactConstantsBytes},
    };
    if (h.flags & layout::kLightTreeLeafBounce)
      arrays.push_back({"leaf_indirect", h.leaf_bounce_offset, 4 * ((n + 31) / 32)});
    return arrays;
  }
  std::vector<ArraySpan> arrays = {
      {"leaf_energy", h.leaf_energy_offset, 12 * n},    {"leaf_position", h.leaf_position_offset, 12 * n},
      {"leaf_normal", h.leaf_normal_offset, 12 * n},    {"node_energy", h.node_energy_offset, 12 * m},
      {"node_cone", h.node_cone_offset, 16 * m},        {"node_bounds", h.node_bounds_offset, 24 * m},
      {"node_children", h.node_children_offset, 8 * m}, {"node_leaf_count", h.node_leaf_count_offset, 4 * m},
      {"node_index", h.node_index_offset, 8 * (n + m)},
  };
  if (h.flags & layout::kLightTreeLeafBounce) arrays.push_back({"leaf_bounce", h.leaf_bounce_offset, 4 * n});
  return arrays;
}

// The flag bits the format defines (the others are the builder's, carried through).
constexpr std::uint32_t kFormatLightTreeFlags =
    layout::kLightTreeLeafBounce | layout::kLightTreeCompact | layout::kLightTreeRawNormals;

std::string RefName(std::uint32_t ref) {
  return IsLightLeafRef(ref) ? "leaf " + std::to_string(LightRefIndex(ref)) : "node " + std::to_string(ref);
}

}  // namespace

void ValidateLightTree(const LightTree& t, const std::string& where) {
  const std::uint64_t n = t.leaf_energy.size() / 3, m = t.node_energy.size() / 3;
  if (t.leaf_energy.size() != 3 * n || t.leaf_position.size() != 3 * n || t.leaf_normal.size() != 3 * n ||
      t.node_energy.size() != 3 * m || t.node_cone.size() != 4 * m || t.node_bounds.size() != 6 * m ||
      t.node_children.size() != 2 * m || t.node_leaf_count.size() != m || t.node_index.size() != 2 * (n + m))
    ThrowBadInput(where + ": light tree arrays have inconsistent sizes");
  if (!t.leaf_bounce.empty() && t.leaf_bounce.size() != n)
    ThrowBadInput(where + ": light tree has " + std::to_string(t.leaf_bounce.size()) +
                  " leaf_bounce entries for " + std::to_string(n) + " leaves");
  if (n >= layout::kLightLeafBit || m >= layout::kLightLeafBit)
    ThrowBadInput(where + ": light tree has too many nodes for 31-bit references");
  if (m != (n == 0 ? 0 : n - 1))
    ThrowBadInput(where + ": light tree with " + std::to_string(n) + " leaves has " + std::to_string(m) +
                  " internal nodes; a binary tree has leaves - 1");
  if (n == 0) {
    if (t.root != kInvalidIndex) ThrowBadInput(where + ": empty light tree has a root");
    return;
  }
  auto valid_ref = [&](std::uint32_t ref) { return IsLightLeafRef(ref) ? LightRefIndex(ref) < n : ref < m; };
  if (!valid_ref(t.root))
    ThrowBadInput(where + ": light tree root reference " + detail::Hex64(t.root) + " is out of range");

  auto check_floats = [&](const std::vector<float>& v, const char* name, std::size_t per, bool non_negative) {
    // A branch-free scan first (it vectorises): the element-wise search below runs only to name
    // the first bad value. |x| <= FLT_MAX is false for NaN and ±Inf.
    bool bad = false;
    if (non_negative) {
      for (const float x : v) bad |= !(x >= 0.0f && x <= std::numeric_limits<float>::max());
    } else {
      for (const float x : v) bad |= !(std::fabs(x) <= std::numeric_limits<float>::max());
    }
    if (!bad) return;
    for (std::size_t i = 0; i < v.size(); ++i)
      if (!std::isfinite(v[i]) || (non_negative && v[i] < 0.0f))
        ThrowBadInput(where + ": " + name + " of element " + std::to_string(i / per) + " is " +
                      (std::isfinite(v[i]) ? "negative" : "not finite"));
  };
  check_floats(t.leaf_energy, "leaf_energy", 3, true);
  check_floats(t.leaf_position, "leaf_position", 3, false);
  check_floats(t.leaf_normal, "leaf_normal", 3, false);
  check_floats(t.node_energy, "node_energy", 3, true);
  check_floats(t.node_cone, "node_cone", 4, false);
  check_floats(t.node_bounds, "node_bounds", 6, false);

  // Walk from the root: every node exactly once (so it is a tree, and acyclic), parents as
  // node_index says; record internal nodes in pre-order for the leaf-range pass below.
  std::vector<std::uint8_t> seen(std::size_t(n + m), 0);
  std::vector<std::uint32_t> preorder;
  preorder.reserve(std::size_t(m));
  std::vector<std::pair<std::uint32_t, std::uint32_t>> stack{{t.root, kInvalidIndex}};  // (ref, parent)
  std::size_t visited = 0;
  while (!stack.empty()) {
    const auto [ref, parent] = stack.back();
    stack.pop_back();
    const std::uint64_t slot = IsLightLeafRef(ref) ? LightRefIndex(ref) : n + ref;
    if (seen[slot]) ThrowBadInput(where + ": light tree " + RefName(ref) + " is reached twice (not a tree)");
    seen[slot] = 1;
    ++visited;
    if (t.node_index[2 * slot] != parent)
      ThrowBadInput(where + ": light tree " + RefName(ref) + " records parent " +
                    std::to_string(t.node_index[2 * slot]) + ", its parent is " +
                    (parent == kInvalidIndex ? std::string("none (root)") : std::to_string(parent)));
    if (IsLightLeafRef(ref)) continue;
    preorder.push_back(ref);
    for (int k = 1; k >= 0; --k) {
      const std::uint32_t child = t.node_children[2 * ref + k];
      if (!valid_ref(child))
        ThrowBadInput(where + ": light tree node " + std::to_string(ref) + " child " + std::to_string(k) +
                      " = " + detail::Hex64(child) + " is out of range");
      stack.push_back({child, ref});
    }
  }
  if (visited != n + m)
    ThrowBadInput(where + ": light tree reaches " + std::to_string(visited) + " of its " +
                  std::to_string(n + m) + " nodes from the root");

  // Leaf ranges bottom-up: leaves are in tree order, so each node's leaves are the adjacent
  // union of its children's.
  std::vector<std::uint32_t> first(static_cast<std::size_t>(m)), count(static_cast<std::size_t>(m));
  auto range = [&](std::uint32_t ref) {
    return IsLightLeafRef(ref) ? std::pair<std::uint32_t, std::uint32_t>{LightRefIndex(ref), 1}
                               : std::pair<std::uint32_t, std::uint32_t>{first[ref], count[ref]};
  };
  for (std::uint64_t i = 0; i < n; ++i)
    if (t.node_index[2 * i + 1] != i)
      ThrowBadInput(where + ": light tree leaf " + std::to_string(i) + " records first leaf " +
                    std::to_string(t.node_index[2 * i + 1]));
  for (auto it = preorder.rbegin(); it != preorder.rend(); ++it) {
    const std::uint32_t j = *it;
    const auto a = range(t.node_children[2 * j]), b = range(t.node_children[2 * j + 1]);
    if (a.first + a.second != b.first && b.first + b.second != a.first)
      ThrowBadInput(where + ": light tree node " + std::to_string(j) + ": children's leaves [" +
                    std::to_string(a.first) + ", +" + std::to_string(a.second) + ") and [" +
                    std::to_string(b.first) + ", +" + std::to_string(b.second) +
                    ") are not adjacent (leaves not in tree order)");
    first[j] = std::min(a.first, b.first);
    count[j] = a.second + b.second;
    if (t.node_leaf_count[j] != count[j])
      ThrowBadInput(where + ": light tree node " + std::to_string(j) + " records " +
                    std::to_string(t.node_leaf_count[j]) + " leaves, it has " + std::to_string(count[j]));
    if (t.node_index[2 * (n + j) + 1] != first[j])
      ThrowBadInput(where + ": light tree node " + std::to_string(j) + " records first leaf " +
                    std::to_string(t.node_index[2 * (n + j) + 1]) + ", it is " + std::to_string(first[j]));
  }
}

namespace {

// The header's first eight array offsets, which both layouts keep in the same slots (the
// compact layout gives some of them other contents, docs/format.md §1.9.1).
void SetArrayOffsets(layout::LightTreeHeader& h, std::span<const std::uint32_t> off) {
  h.leaf_energy_offset = off[0];
  h.leaf_position_offset = off[1];
  h.leaf_normal_offset = off[2];
  h.node_energy_offset = off[3];
  h.node_cone_offset = off[4];
  h.node_bounds_offset = off[5];
  h.node_children_offset = off[6];
  h.node_leaf_count_offset = off[7];
}

}  // namespace

std::uint64_t LightTreePayloadBytes(std::uint64_t n, std::uint64_t m, bool bounce) {
  const std::uint64_t sizes[10] = {12 * n, 12 * n, 12 * n, 12 * m,      16 * m,
                                   24 * m, 8 * m,  4 * m,  8 * (n + m), 4 * n};
  // LayOut's arithmetic without its 32-bit checks: a bound may exceed what one chunk can hold.
  std::uint64_t end = 64;
  for (int k = 0; k < (bounce ? 10 : 9); ++k) end = AlignUp(end, kArrayAlignment) + sizes[k];
  return end;
}

std::vector<std::byte> EncodeLightTree(const LightTree& tree) {
  CheckPrecondition([&] { ValidateLightTree(tree, "EncodeLightTree"); });
  layout::LightTreeHeader h{};
  h.leaf_count = tree.leaf_count();
  h.internal_count = tree.internal_count();
  h.root = tree.root;
  const bool bounce = tree.has_leaf_bounce();
  h.flags = (tree.flags & ~kFormatLightTreeFlags) | (bounce ? layout::kLightTreeLeafBounce : 0u);
  const std::uint64_t n = h.leaf_count, m = h.internal_count;
  const std::uint64_t sizes[10] = {12 * n, 12 * n, 12 * n, 12 * m,      16 * m,
                                   24 * m, 8 * m,  4 * m,  8 * (n + m), 4 * n};
  std::uint64_t total = 0;
  // Without bounces the payload is byte for byte what format 1.1 wrote.
  const std::vector<std::uint32_t> off = LayOut(std::span(sizes, bounce ? 10 : 9), &total);
  SetArrayOffsets(h, off);
  h.node_index_offset = off[8];
  if (bounce) h.leaf_bounce_offset = off[9];
  std::vector<std::byte> out(static_cast<std::size_t>(total));
  std::memcpy(out.data(), &h, sizeof h);
  detail::StoreArray(out, h.leaf_energy_offset, tree.leaf_energy);
  detail::StoreArray(out, h.leaf_position_offset, tree.leaf_position);
  detail::StoreArray(out, h.leaf_normal_offset, tree.leaf_normal);
  detail::StoreArray(out, h.node_energy_offset, tree.node_energy);
  detail::StoreArray(out, h.node_cone_offset, tree.node_cone);
  detail::StoreArray(out, h.node_bounds_offset, tree.node_bounds);
  detail::StoreArray(out, h.node_children_offset, tree.node_children);
  detail::StoreArray(out, h.node_leaf_count_offset, tree.node_leaf_count);
  detail::StoreArray(out, h.node_index_offset, tree.node_index);
  if (bounce) detail::StoreArray(out, h.leaf_bounce_offset, tree.leaf_bounce);
  return out;
}

layout::LightTreeHeader DecodeLightTreeHeader(std::span<const std::byte> payload, const std::string& where) {
  if (payload.size() < sizeof(layout::LightTreeHeader))
    ThrowBadInput(where + ": light-tree payload of " + std::to_string(payload.size()) +
                  " bytes is smaller than its 64-byte header");
  layout::LightTreeHeader h;
  std::memcpy(&h, payload.data(), sizeof h);
  // A full binary tree: checked before any array is sized from the counts.
  if (h.internal_count != (h.leaf_count == 0 ? 0u : h.leaf_count - 1))
    ThrowBadInput(where + ": light tree with " + std::to_string(h.leaf_count) + " leaves has " +
                  std::to_string(h.internal_count) + " internal nodes; a binary tree has leaves - 1");
  CheckArrays(LightArrays(h), sizeof(layout::LightTreeHeader), payload.size(), where);
  return h;
}

// ---------------------------------------------------------------------------------------------
// Compact light blocks (format 1.5, docs/format.md §1.9.1).

namespace {

constexpr float kNormalLevels = 32767.0f;  // 15-bit octahedral leaf normals
constexpr float kAxisLevels = 65535.0f;    // 16-bit octahedral cone axes
constexpr std::uint32_t kBoundLevels = 65535;
// Angles the decoding may differ by on the device (normalize, float rounding), added to every
// cone widening.
constexpr double kAngleMargin = 1e-6;

// The angle between a direction and a unit vector (atan2 keeps small angles exact).
double AngleBetween(const double a[3], const float b[3]) {
  const double c[3] = {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
  const double dot = a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
  return std::atan2(std::sqrt(c[0] * c[0] + c[1] * c[1] + c[2] * c[2]), dot);
}

// The octahedral code (qu, qv on `levels` steps) of direction d (non-zero) whose decoding is
// nearest to it, among the four around its exact coordinates; returns that angular error. The
// nearest is the one of largest cosine (in double: the candidates are about 1e-4 rad apart, far
// above its rounding), so only the chosen one's angle is computed (atan2 was 40 % of the
// encoding, which runs for every VPL and light node of a prep).
double OctEncode(const float d[3], float levels, std::uint32_t* qu, std::uint32_t* qv) {
  double n[3] = {d[0], d[1], d[2]};
  const double len = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
  for (double& x : n) x /= len;
  const double l1 = std::fabs(n[0]) + std::fabs(n[1]) + std::fabs(n[2]);
  double u = n[0] / l1, v = n[1] / l1;
  if (n[2] < 0) {
    const double pu = (1 - std::fabs(v)) * (u >= 0 ? 1 : -1), pv = (1 - std::fabs(u)) * (v >= 0 ? 1 : -1);
    u = pu;
    v = pv;
  }
  const double fu = (u + 1) / 2 * levels, fv = (v + 1) / 2 * levels;
  double best_cos = -2;
  float best[3] = {0, 0, 1};
  for (int a = 0; a < 2; ++a)
    for (int b = 0; b < 2; ++b) {
      const double cu = std::clamp(std::floor(fu) + a, 0.0, double(levels));
      const double cv = std::clamp(std::floor(fv) + b, 0.0, double(levels));
      float dec[3];
      OctDecode(std::uint32_t(cu), std::uint32_t(cv), levels, dec);
      const double dd = double(dec[0]) * dec[0] + double(dec[1]) * dec[1] + double(dec[2]) * dec[2];
      const double c = (n[0] * dec[0] + n[1] * dec[1] + n[2] * dec[2]) / std::sqrt(dd);
      if (c > best_cos) {
        best_cos = c;
        std::copy(dec, dec + 3, best);
        *qu = std::uint32_t(cu), *qv = std::uint32_t(cv);
      }
    }
  return AngleBetween(n, best);
}

// A 16-bit bound coordinate as the kernels decode it: origin + q * step, in either of the two
// float evaluations a compiler may pick (a fused multiply-add or two roundings).
float BoundLow(std::uint32_t q, float origin, float step) {
  return std::min(origin + float(q) * step, std::fma(float(q), step, origin));
}
float BoundHigh(std::uint32_t q, float origin, float step) {
  return std::max(origin + float(q) * step, std::fma(float(q), step, origin));
}
float BoundDecoded(std::uint32_t q, float origin, float step) { return origin + float(q) * step; }

// The largest q whose decoding is at most x, and the smallest whose decoding is at least x.
std::uint32_t QuantizeDown(float x, float origin, float step) {
  if (!(step > 0.0f)) return 0;
  double f = std::floor((double(x) - origin) / step);
  std::uint32_t q = std::uint32_t(std::clamp(f, 0.0, double(kBoundLevels)));
  while (q > 0 && BoundHigh(q, origin, step) > x) --q;
  return q;
}
std::uint32_t QuantizeUp(float x, float origin, float step) {
  if (!(step > 0.0f)) return 0;
  double f = std::ceil((double(x) - origin) / step);
  std::uint32_t q = std::uint32_t(std::clamp(f, 0.0, double(kBoundLevels)));
  while (q < kBoundLevels && BoundLow(q, origin, step) < x) ++q;
  return q;
}

// Rounds a non-negative double up to a float.
float RoundUp(double d) {
  float f = float(d);
  if (double(f) < d) f = std::nextafter(f, std::numeric_limits<float>::infinity());
  return f;
}
float RoundDown(double d) {
  float f = float(d);
  if (double(f) > d) f = std::nextafter(f, -std::numeric_limits<float>::infinity());
  return f;
}

void DecodeCompactEnergy(std::uint32_t code, float scale, float out[3]) {
  DecodeRgb9e5(code, out);
  for (int k = 0; k < 3; ++k) out[k] *= scale;
}

bool IsSpecialNormal(const float* n) { return n[0] >= 2.0f || n[0] <= -2.0f; }
bool IsZeroNormal(const float* n) { return n[0] * n[0] + n[1] * n[1] + n[2] * n[2] < 0.25f; }

std::vector<std::uint64_t> CompactSizes(std::uint64_t n, std::uint64_t m, bool bounce, bool raw_normals) {
  std::vector<std::uint64_t> sizes = {4 * n,  12 * n, (raw_normals ? 12 : 4) * n, 12 * m, 8 * m,
                                      12 * m, 8 * m,  kCompactConstantsBytes};
  if (bounce) sizes.push_back(4 * ((n + 31) / 32));
  return sizes;
}

}  // namespace

std::uint64_t CompactLightBlockPayloadBytes(std::uint64_t n, std::uint64_t m, bool bounce, bool raw_normals) {
  std::uint64_t end = 64;
  for (std::uint64_t b : CompactSizes(n, m, bounce, raw_normals)) end = AlignUp(end, kArrayAlignment) + b;
  return end;
}

std::vector<std::byte> EncodeCompactLightBlock(const LightTree& tree) {
  CheckPrecondition([&] { ValidateLightTree(tree, "EncodeCompactLightBlock"); });
  const std::uint32_t n = tree.leaf_count(), m = tree.internal_count();
  // ExtractLightBlock's order: node j's internal child 0 is j + 1, a leaf child 0 its first leaf.
  for (std::uint32_t j = 0; j < m; ++j) {
    const std::uint32_t c0 = tree.node_children[2 * j], first = tree.node_index[2 * (n + j) + 1];
    OOC_CHECK(IsLightLeafRef(c0) ? LightRefIndex(c0) == first : c0 == j + 1);
    OOC_CHECK(IsLightLeafRef(tree.node_children[2 * j + 1]) || tree.node_children[2 * j + 1] > j);
  }
  bool raw_normals = false;
  for (std::uint32_t i = 0; i < n; ++i) raw_normals |= IsSpecialNormal(&tree.leaf_normal[3 * i]);
  const bool bounce = tree.has_leaf_bounce();

  // Leaf energies: RGB9E5 times a scale that puts the largest channel at 2^15.
  float max_channel = 0;
  for (float e : tree.leaf_energy) max_channel = std::max(max_channel, e);
  const float scale = max_channel > 0 ? max_channel / 32768.0f : 1.0f;
  OOC_CHECK(scale > 0 && std::isfinite(scale));
  std::vector<std::uint32_t> leaf_energy(n);
  std::vector<double> sum(3 * std::size_t(n + m));  // decoded energies, leaves then nodes
  for (std::uint32_t i = 0; i < n; ++i) {
    const float* e = &tree.leaf_energy[3 * i];
    leaf_energy[i] = EncodeRgb9e5(e[0] / scale, e[1] / scale, e[2] / scale);
    float d[3];
    DecodeCompactEnergy(leaf_energy[i], scale, d);
    for (int k = 0; k < 3; ++k) sum[3 * i + k] = d[k];
  }
  // Leaf normals and their rounding (for the cones above them).
  std::vector<std::uint32_t> leaf_normal(raw_normals ? 0 : n);
  std::vector<double> normal_error(n + m, 0.0);
  if (!raw_normals)
    for (std::uint32_t i = 0; i < n; ++i) {
      const float* nn = &tree.leaf_normal[3 * i];
      if (IsZeroNormal(nn)) {
        leaf_normal[i] = layout::kCompactNormalZero;
        continue;
      }
      std::uint32_t qu = 0, qv = 0;
      normal_error[i] = OctEncode(nn, kNormalLevels, &qu, &qv);
      leaf_normal[i] = qu | qv << 15;
    }
  // Bottom-up (pre-order reversed: children after their parent) sums and largest normal errors.
  auto slot = [&](std::uint32_t ref) { return IsLightLeafRef(ref) ? LightRefIndex(ref) : n + ref; };
  for (std::uint32_t j = m; j-- > 0;) {
    const std::size_t a = slot(tree.node_children[2 * j]), b = slot(tree.node_children[2 * j + 1]);
    for (int k = 0; k < 3; ++k) sum[3 * (n + j) + k] = sum[3 * a + k] + sum[3 * b + k];
    normal_error[n + j] = std::max(normal_error[a], normal_error[b]);
  }
  std::vector<float> node_energy(3 * std::size_t(m));
  for (std::size_t k = 0; k < node_energy.size(); ++k)
    node_energy[k] = RoundUp(sum[3 * std::size_t(n) + k] * (1 + 1e-12));

  // The block's box: origin and step per axis, so that origin + 65535 step covers the box.
  float origin[3] = {0, 0, 0}, step[3] = {0, 0, 0};
  if (m > 0) {
    for (int a = 0; a < 3; ++a) {
      float lo = std::numeric_limits<float>::max(), hi = -std::numeric_limits<float>::max();
      for (std::uint32_t j = 0; j < m; ++j) {
        lo = std::min(lo, tree.node_bounds[6 * j + a]);
        hi = std::max(hi, tree.node_bounds[6 * j + 3 + a]);
      }
      origin[a] = lo;
      float s = float((double(hi) - lo) / kBoundLevels);
      if (!std::isfinite(s))
        ThrowResourceLimit("EncodeCompactLightBlock: a light block " + std::to_string(double(hi) - lo) +
                           " wide cannot be quantized in floats");
      while (BoundLow(kBoundLevels, lo, s) < hi)
        s = std::nextafter(s, std::numeric_limits<float>::infinity());
      step[a] = s;
    }
  }
  std::vector<std::uint32_t> node_bounds(3 * std::size_t(m));
  std::vector<std::uint32_t> node_cone(2 * std::size_t(m)), links(2 * std::size_t(m));
  for (std::uint32_t j = 0; j < m; ++j) {
    std::uint32_t q[6];
    for (int a = 0; a < 3; ++a) {
      q[a] = QuantizeDown(tree.node_bounds[6 * j + a], origin[a], step[a]);
      q[3 + a] = QuantizeUp(tree.node_bounds[6 * j + 3 + a], origin[a], step[a]);
    }
    node_bounds[3 * j] = q[0] | q[1] << 16;
    node_bounds[3 * j + 1] = q[2] | q[3] << 16;
    node_bounds[3 * j + 2] = q[4] | q[5] << 16;
    // The cone: the axis's and the leaves' normals' rounding widen it.
    const float* cone = &tree.node_cone[4 * j];
    float cos_half = cone[3];
    std::uint32_t axis = 0;
    if (cos_half >= -1.0f) {
      const double len2 = double(cone[0]) * cone[0] + double(cone[1]) * cone[1] + double(cone[2]) * cone[2];
      if (len2 > 0) {
        std::uint32_t qu = 0, qv = 0;
        const double widen = OctEncode(cone, kAxisLevels, &qu, &qv) + normal_error[n + j] + kAngleMargin;
        axis = qu | qv << 16;
        const double theta = std::acos(std::min(1.0, double(cos_half))) + widen;
        cos_half = theta >= 3.141592653589793 ? -1.0f : std::max(-1.0f, RoundDown(std::cos(theta)));
      } else {
        cos_half = -1.0f;  // no axis: every direction
      }
    }
    node_cone[2 * j] = axis;
    std::memcpy(&node_cone[2 * j + 1], &cos_half, 4);
    const std::uint32_t c0 = tree.node_children[2 * j];
    links[2 * j] = tree.node_children[2 * j + 1];
    links[2 * j + 1] =
        tree.node_index[2 * (n + j) + 1] | (IsLightLeafRef(c0) ? layout::kCompactFirstChildLeaf : 0u);
  }
  std::vector<std::uint32_t> indirect(bounce ? (n + 31) / 32 : 0);
  if (bounce)
    for (std::uint32_t i = 0; i < n; ++i)
      if (tree.leaf_bounce[i] != 0) indirect[i / 32] |= 1u << (i % 32);
  const std::vector<float> constants = {origin[0], origin[1], origin[2], step[0],
                                        step[1],   step[2],   scale,     0.0f};

  layout::LightTreeHeader h{};
  h.leaf_count = n;
  h.internal_count = m;
  h.root = tree.root;
  h.flags = (tree.flags & ~kFormatLightTreeFlags) | layout::kLightTreeCompact |
            (raw_normals ? layout::kLightTreeRawNormals : 0u) | (bounce ? layout::kLightTreeLeafBounce : 0u);
  const std::vector<std::uint64_t> sizes = CompactSizes(n, m, bounce, raw_normals);
  std::uint64_t total = 0;
  const std::vector<std::uint32_t> off = LayOut(sizes, &total);
  SetArrayOffsets(h, off);
  h.node_index_offset = 0;
  if (bounce) h.leaf_bounce_offset = off[8];
  std::vector<std::byte> out(static_cast<std::size_t>(total));
  std::memcpy(out.data(), &h, sizeof h);
  detail::StoreArray(out, h.leaf_energy_offset, leaf_energy);
  detail::StoreArray(out, h.leaf_position_offset, tree.leaf_position);
  if (raw_normals) {
    detail::StoreArray(out, h.leaf_normal_offset, tree.leaf_normal);
  } else {
    detail::StoreArray(out, h.leaf_normal_offset, leaf_normal);
  }
  detail::StoreArray(out, h.node_energy_offset, node_energy);
  detail::StoreArray(out, h.node_cone_offset, node_cone);
  detail::StoreArray(out, h.node_bounds_offset, node_bounds);
  detail::StoreArray(out, h.node_children_offset, links);
  detail::StoreArray(out, h.node_leaf_count_offset, constants);
  if (bounce) detail::StoreArray(out, h.leaf_bounce_offset, indirect);
  return out;
}

namespace {

// The compact block's arrays back to a LightTree (the values the kernels read), validated.
LightTree DecodeCompactLightTree(std::span<const std::byte> payload, const layout::LightTreeHeader& h,
                                 const std::string& where, bool validate) {
  const std::uint64_t n = h.leaf_count, m = h.internal_count;
  if (h.node_index_offset != 0)
    ThrowBadInput(where + ": compact light block has a node_index offset (" +
                  std::to_string(h.node_index_offset) + "); it has no node index");
  const std::vector<float> c = detail::LoadArray<float>(payload, h.node_leaf_count_offset, 8);
  for (int k = 0; k < 8; ++k)
    if (!std::isfinite(c[k]))
      ThrowBadInput(where + ": compact light block constant " + std::to_string(k) + " is not finite");
  if (c[3] < 0 || c[4] < 0 || c[5] < 0 || !(c[6] > 0))
    ThrowBadInput(where + ": compact light block has a negative box step or a non-positive energy scale");
  LightTree t;
  t.root = h.root;
  t.flags = h.flags & ~kFormatLightTreeFlags;
  const auto energy = detail::LoadArray<std::uint32_t>(payload, h.leaf_energy_offset, n);
  t.leaf_energy.resize(3 * n);
  for (std::uint64_t i = 0; i < n; ++i) DecodeCompactEnergy(energy[i], c[6], &t.leaf_energy[3 * i]);
  t.leaf_position = detail::LoadArray<float>(payload, h.leaf_position_offset, 3 * n);
  if (h.flags & layout::kLightTreeRawNormals) {
    t.leaf_normal = detail::LoadArray<float>(payload, h.leaf_normal_offset, 3 * n);
  } else {
    const auto normal = detail::LoadArray<std::uint32_t>(payload, h.leaf_normal_offset, n);
    t.leaf_normal.assign(3 * n, 0.0f);
    for (std::uint64_t i = 0; i < n; ++i)
      if (!(normal[i] & layout::kCompactNormalZero))
        OctDecode(normal[i] & 0x7FFF, (normal[i] >> 15) & 0x7FFF, kNormalLevels, &t.leaf_normal[3 * i]);
  }
  t.node_energy = detail::LoadArray<float>(payload, h.node_energy_offset, 3 * m);
  const auto cone = detail::LoadArray<std::uint32_t>(payload, h.node_cone_offset, 2 * m);
  const auto bounds = detail::LoadArray<std::uint32_t>(payload, h.node_bounds_offset, 3 * m);
  const auto links = detail::LoadArray<std::uint32_t>(payload, h.node_children_offset, 2 * m);
  t.node_cone.resize(4 * m);
  t.node_bounds.resize(6 * m);
  t.node_children.resize(2 * m);
  t.node_leaf_count.assign(m, 0);
  t.node_index.assign(2 * (n + m), kInvalidIndex);
  for (std::uint64_t j = 0; j < m; ++j) {
    OctDecode(cone[2 * j] & 0xFFFF, cone[2 * j] >> 16, kAxisLevels, &t.node_cone[4 * j]);
    std::memcpy(&t.node_cone[4 * j + 3], &cone[2 * j + 1], 4);
    for (int k = 0; k < 6; ++k) {
      const std::uint32_t q = (bounds[3 * j + k / 2] >> (16 * (k % 2))) & 0xFFFF;
      t.node_bounds[6 * j + k] = BoundDecoded(q, c[k % 3], c[3 + k % 3]);
    }
    const std::uint32_t first = links[2 * j + 1] & ~layout::kCompactFirstChildLeaf;
    t.node_children[2 * j] =
        links[2 * j + 1] & layout::kCompactFirstChildLeaf ? LightLeafRef(first) : std::uint32_t(j + 1);
    t.node_children[2 * j + 1] = links[2 * j];
    t.node_index[2 * (n + j) + 1] = first;
  }
  for (std::uint64_t i = 0; i < n; ++i) t.node_index[2 * i + 1] = std::uint32_t(i);
  if (h.flags & layout::kLightTreeLeafBounce) {
    const auto bits = detail::LoadArray<std::uint32_t>(payload, h.leaf_bounce_offset, (n + 31) / 32);
    t.leaf_bounce.resize(n);
    for (std::uint64_t i = 0; i < n; ++i) t.leaf_bounce[i] = (bits[i / 32] >> (i % 32)) & 1u;
  }
  // Parents and leaf counts from a walk (checked: every reference in range, each node reached
  // once); ValidateLightTree then checks the tree as for the full layout, the first leaves too.
  if (n > 0) {
    auto valid = [&](std::uint32_t ref) { return IsLightLeafRef(ref) ? LightRefIndex(ref) < n : ref < m; };
    auto slot = [&](std::uint32_t ref) { return IsLightLeafRef(ref) ? LightRefIndex(ref) : n + ref; };
    if (!valid(t.root))
      ThrowBadInput(where + ": light tree root reference " + detail::Hex64(t.root) + " is out of range");
    std::vector<std::uint8_t> seen(std::size_t(n + m), 0);
    std::vector<std::uint32_t> preorder;
    std::vector<std::uint32_t> stack{t.root};
    while (!stack.empty()) {
      const std::uint32_t ref = stack.back();
      stack.pop_back();
      if (seen[slot(ref)])
        ThrowBadInput(where + ": light tree " + RefName(ref) + " is reached twice (not a tree)");
      seen[slot(ref)] = 1;
      if (IsLightLeafRef(ref)) continue;
      preorder.push_back(ref);
      for (int k = 0; k < 2; ++k) {
        const std::uint32_t child = t.node_children[2 * ref + k];
        if (!valid(child))
          ThrowBadInput(where + ": light tree node " + std::to_string(ref) + " child " + std::to_string(k) +
                        " = " + detail::Hex64(child) + " is out of range");
        t.node_index[2 * slot(child)] = ref;
        stack.push_back(child);
      }
    }
    for (auto it = preorder.rbegin(); it != preorder.rend(); ++it)
      for (int k = 0; k < 2; ++k) {
        const std::uint32_t child = t.node_children[2 * *it + k];
        t.node_leaf_count[*it] += IsLightLeafRef(child) ? 1 : t.node_leaf_count[child];
      }
  }
  if (validate) ValidateLightTree(t, where);
  return t;
}

}  // namespace

LightTree DecodeLightTree(std::span<const std::byte> payload, const std::string& where) {
  return DecodeLightTree(payload, where, true);
}

LightTree DecodeLightTree(std::span<const std::byte> payload, const std::string& where, bool validate) {
  const layout::LightTreeHeader h = DecodeLightTreeHeader(payload, where);
  if (h.flags & layout::kLightTreeCompact) return DecodeCompactLightTree(payload, h, where, validate);
  const std::uint64_t n = h.leaf_count, m = h.internal_count;
  LightTree t;
  t.root = h.root;
  t.flags = h.flags & ~kFormatLightTreeFlags;
  t.leaf_energy = detail::LoadArray<float>(payload, h.leaf_energy_offset, 3 * n);
  t.leaf_position = detail::LoadArray<float>(payload, h.leaf_position_offset, 3 * n);
  t.leaf_normal = detail::LoadArray<float>(payload, h.leaf_normal_offset, 3 * n);
  t.node_energy = detail::LoadArray<float>(payload, h.node_energy_offset, 3 * m);
  t.node_cone = detail::LoadArray<float>(payload, h.node_cone_offset, 4 * m);
  t.node_bounds = detail::LoadArray<float>(payload, h.node_bounds_offset, 6 * m);
  t.node_children = detail::LoadArray<std::uint32_t>(payload, h.node_children_offset, 2 * m);
  t.node_leaf_count = detail::LoadArray<std::uint32_t>(payload, h.node_leaf_count_offset, m);
  t.node_index = detail::LoadArray<std::uint32_t>(payload, h.node_index_offset, 2 * (n + m));
  if (h.flags & layout::kLightTreeLeafBounce)
    t.leaf_bounce = detail::LoadArray<std::uint32_t>(payload, h.leaf_bounce_offset, n);
  if (validate) ValidateLightTree(t, where);
  return t;
}

// ---------------------------------------------------------------------------------------------
// Materials.

namespace {

void ValidateMaterial(const layout::Material& mat, std::size_t i, const std::string& where) {
  const std::string at = where + ": material " + std::to_string(i);
  auto colour = [&](const float* v, const char* name) {
    for (int k = 0; k < 3; ++k)
      if (!std::isfinite(v[k]) || v[k] < 0.0f) ThrowBadInput(at + ": " + name + " is negative or not finite");
  };
  colour(mat.diffuse, "diffuse");
  colour(mat.specular, "specular");
  colour(mat.emission, "emission");
  if (!std::isfinite(mat.roughness) || mat.roughness < 0.0f)
    ThrowBadInput(at + ": roughness is negative or not finite");
  const std::uint32_t known =
      layout::kMaterialEmissive | layout::kMaterialGlossy | layout::kMaterialDoubleSided;
  if (mat.flags & ~known) ThrowBadInput(at + ": unknown flags " + detail::Hex64(mat.flags & ~known));
}

}  // namespace

std::vector<std::byte> EncodeMaterials(std::span<const layout::Material> materials) {
  CheckPrecondition([&] {
    for (std::size_t i = 0; i < materials.size(); ++i) ValidateMaterial(materials[i], i, "EncodeMaterials");
  });
  std::vector<std::byte> out(materials.size_bytes());
  if (!materials.empty()) std::memcpy(out.data(), materials.data(), out.size());
  return out;
}

std::vector<layout::Material> DecodeMaterials(std::span<const std::byte> payload, const std::string& where) {
  if (payload.size() % sizeof(layout::Material) != 0)
    ThrowBadInput(where + ": materials payload of " + std::to_string(payload.size()) +
                  " bytes is not a whole number of 48-byte materials");
  std::vector<layout::Material> out =
      detail::LoadArray<layout::Material>(payload, 0, payload.size() / sizeof(layout::Material));
  for (std::size_t i = 0; i < out.size(); ++i) ValidateMaterial(out[i], i, where);
  return out;
}

}  // namespace ooc
