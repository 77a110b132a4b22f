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

#include "bytes.h"
#include "ooc/format/error.h"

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

// The arrays of a light-tree payload in header order, with their sizes for N leaves and M
// internal nodes; leaf_bounce (format 1.2) last, when the header's flag says it is there.
std::vector<ArraySpan> LightArrays(const layout::LightTreeHeader& h) {
  const std::uint64_t n = h.leaf_count, m = h.internal_count;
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
  h.flags = (tree.flags & ~layout::kLightTreeLeafBounce) | (bounce ? layout::kLightTreeLeafBounce : 0u);
  const std::uint64_t n = h.leaf_count, m = h.internal_count;
  const std::uint64_t sizes[10] = {12 * n, 12 * n, 12 * n, 12 * m,      16 * m,
                                   24 * m, 8 * m,  4 * m,  8 * (n + m), 4 * n};
  std::uint64_t total = 0;
  // Without bounces the payload is byte for byte what format 1.1 wrote.
  const std::vector<std::uint32_t> off = LayOut(std::span(sizes, bounce ? 10 : 9), &total);
  h.leaf_energy_offset = off[0];
  h.leaf_position_offset = off[1];
  h.leaf_normal_offset = off[2];
  h.node_energy_offset = off[3];
  h.node_cone_offset = off[4];
  h.node_bounds_offset = off[5];
  h.node_children_offset = off[6];
  h.node_leaf_count_offset = off[7];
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

LightTree DecodeLightTree(std::span<const std::byte> payload, const std::string& where) {
  const layout::LightTreeHeader h = DecodeLightTreeHeader(payload, where);
  const std::uint64_t n = h.leaf_count, m = h.internal_count;
  LightTree t;
  t.root = h.root;
  t.flags = h.flags & ~layout::kLightTreeLeafBounce;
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
  ValidateLightTree(t, where);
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
