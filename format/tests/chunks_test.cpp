// Geometry-chunk, light-tree and materials payloads: round trips and rejected corruptions.
#include "ooc/format/chunks.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <limits>

#include "ooc/format/error.h"
#include "test_data.h"

namespace ooc {
namespace {

using test::ExpectError;

template <typename T>
void StoreAt(std::vector<std::byte>& b, std::size_t off, T v) {
  std::memcpy(b.data() + off, &v, sizeof v);
}
template <typename T>
T LoadAt(const std::vector<std::byte>& b, std::size_t off) {
  T v;
  std::memcpy(&v, b.data() + off, sizeof v);
  return v;
}

bool SameBytes(const void* a, const void* b, std::size_t n) { return n == 0 || std::memcmp(a, b, n) == 0; }

// --- Geometry -------------------------------------------------------------------------------

TEST(GeometryChunk, RoundTrip) {
  for (std::uint32_t n : {0u, 1u, 2u, 3u, 7u, 64u, 1000u}) {
    const GeometryChunk c = test::MakeGeometry(n);
    const std::vector<std::byte> bytes = EncodeGeometryChunk(c);
    const GeometryChunkHeader h = DecodeGeometryChunkHeader(bytes, "g");
    EXPECT_EQ(h.node_count, c.nodes.size());
    EXPECT_EQ(h.ref_count, c.refs.size());
    EXPECT_EQ(h.triangle_count, n);
    EXPECT_EQ(h.nodes_offset, 256u);
    for (std::uint32_t off : {h.nodes_offset, h.refs_offset, h.triangles_offset}) EXPECT_EQ(off % 256, 0u);
    EXPECT_EQ(bytes.size(), h.triangles_offset + 48ull * n);
    const GeometryChunk d = DecodeGeometryChunk(bytes, "g");
    ASSERT_EQ(d.nodes.size(), c.nodes.size());
    ASSERT_EQ(d.refs, c.refs);
    ASSERT_EQ(d.triangles.size(), c.triangles.size());
    EXPECT_TRUE(SameBytes(d.nodes.data(), c.nodes.data(), c.nodes.size() * sizeof(layout::BvhNode)));
    EXPECT_TRUE(
        SameBytes(d.triangles.data(), c.triangles.data(), c.triangles.size() * sizeof(layout::Triangle)));
    EXPECT_EQ(d.bounds, c.bounds);
    EXPECT_EQ(EncodeGeometryChunk(d), bytes);  // canonical
  }
}

TEST(GeometryChunk, EveryTruncatedPrefixRejected) {
  const std::vector<std::byte> bytes = EncodeGeometryChunk(test::MakeGeometry(5));
  for (std::size_t n = 0; n < bytes.size(); ++n)
    ExpectError(
        [&] { DecodeGeometryChunk(std::span(bytes.data(), n), "chunk 3 (geometry) at byte offset 4032"); },
        ExitCode::kBadInput, {"chunk 3 (geometry) at byte offset 4032"});
}

class GeometryCorruption : public ::testing::Test {
 protected:
  void SetUp() override {
    chunk_ = test::MakeGeometry(7);
    bytes_ = EncodeGeometryChunk(chunk_);
    h_ = DecodeGeometryChunkHeader(bytes_, "g");
  }
  std::size_t Node(std::size_t i, std::size_t field) const { return h_.nodes_offset + 64 * i + field; }
  void ExpectRejected(const std::vector<std::byte>& b, const std::string& what) {
    ExpectError([&] { DecodeGeometryChunk(b, "where"); }, ExitCode::kBadInput, {"where", what});
  }
  GeometryChunk chunk_;
  std::vector<std::byte> bytes_;
  GeometryChunkHeader h_;
};

TEST_F(GeometryCorruption, ChildIndexOutOfRangeOrBackwards) {
  ASSERT_GT(chunk_.nodes.size(), 1u);
  ASSERT_EQ(chunk_.nodes[0].count[0], 0u);  // internal child
  auto b = bytes_;
  StoreAt<std::uint32_t>(b, Node(0, 48), h_.node_count);  // == node count
  ExpectRejected(b, "is not a node index");
  b = bytes_;
  StoreAt<std::uint32_t>(b, Node(0, 48), 0);  // points at itself: a cycle
  ExpectRejected(b, "is not a node index");
  b = bytes_;
  StoreAt<std::uint32_t>(b, Node(h_.node_count - 1, 48), 0);  // back to the root
  StoreAt<std::uint32_t>(b, Node(h_.node_count - 1, 56), 0);
  ExpectRejected(b, "is not a node index");
}

TEST_F(GeometryCorruption, LeafRangeBeyondRefs) {
  std::size_t leaf = 0;
  int k = 0;
  for (leaf = 0; leaf < chunk_.nodes.size(); ++leaf)
    if (chunk_.nodes[leaf].count[0] > 0) break;
  ASSERT_LT(leaf, chunk_.nodes.size());
  auto b = bytes_;
  StoreAt<std::uint32_t>(b, Node(leaf, 56 + 4 * k), h_.ref_count + 1);
  ExpectRejected(b, "beyond the");
  b = bytes_;
  StoreAt<std::uint32_t>(b, Node(leaf, 48 + 4 * k), 0xFFFFFFF0u);  // start + count would wrap
  ExpectRejected(b, "beyond the");
}

TEST_F(GeometryCorruption, RefBeyondTriangles) {
  auto b = bytes_;
  StoreAt<std::uint32_t>(b, h_.refs_offset + 4, h_.triangle_count);
  ExpectRejected(b, "is not below the triangle count");
}

TEST_F(GeometryCorruption, NonFiniteFloats) {
  auto b = bytes_;
  StoreAt<float>(b, h_.triangles_offset + 48 * 3 + 20, std::numeric_limits<float>::quiet_NaN());
  ExpectRejected(b, "non-finite vertex");
  b = bytes_;
  StoreAt<float>(b, h_.triangles_offset + 36, std::numeric_limits<float>::infinity());
  ExpectRejected(b, "non-finite vertex");
  b = bytes_;
  StoreAt<float>(b, Node(1, 28), std::numeric_limits<float>::quiet_NaN());
  ExpectRejected(b, "NaN in a child box");
  b = bytes_;
  StoreAt<float>(b, 16, std::numeric_limits<float>::quiet_NaN());
  ExpectRejected(b, "bounds are NaN");
}

TEST_F(GeometryCorruption, HeaderOffsetsAndCounts) {
  auto b = bytes_;
  StoreAt<std::uint32_t>(b, 40, h_.nodes_offset + 4);
  ExpectRejected(b, "not 256-byte aligned");
  b = bytes_;
  StoreAt<std::uint32_t>(b, 40, 0);  // over the header
  ExpectRejected(b, "overlaps the header");
  b = bytes_;
  StoreAt<std::uint32_t>(b, 44, h_.nodes_offset);  // refs over nodes
  ExpectRejected(b, "overlaps");
  b = bytes_;
  StoreAt<std::uint32_t>(b, 8, 0xFFFFFFFFu);  // huge triangle count
  ExpectRejected(b, "runs past the end");
  b = bytes_;
  StoreAt<std::uint32_t>(b, 0, 0);  // no nodes but triangles
  ExpectRejected(b, "no BVH nodes");
  b = bytes_;
  StoreAt<std::uint32_t>(b, 12, 2);
  ExpectRejected(b, "unknown flags");
}

TEST(GeometryChunk, EncoderRejectsInvalidInputAsABug) {
  GeometryChunk c = test::MakeGeometry(3);
  c.refs[0] = 99;
  EXPECT_DEATH(EncodeGeometryChunk(c), "encoder precondition failed");
}

// --- Light trees ----------------------------------------------------------------------------

LightTree WithBouncesForDecode(std::uint32_t n) {
  LightTree t = test::MakeLightTree(n);
  for (std::uint32_t i = 0; i < n; ++i) t.leaf_bounce.push_back(i % 3);
  return t;
}

TEST(LightTree, RoundTrip) {
  for (std::uint32_t n : {0u, 1u, 2u, 3u, 17u, 1000u}) {
    const LightTree t = test::MakeLightTree(n);
    ASSERT_NO_THROW(ValidateLightTree(t, "t")) << n;
    const std::vector<std::byte> bytes = EncodeLightTree(t);
    const layout::LightTreeHeader h = DecodeLightTreeHeader(bytes, "t");
    EXPECT_EQ(h.leaf_count, n);
    EXPECT_EQ(h.internal_count, n ? n - 1 : 0);
    const std::uint32_t offs[] = {h.leaf_energy_offset,   h.leaf_position_offset,   h.leaf_normal_offset,
                                  h.node_energy_offset,   h.node_cone_offset,       h.node_bounds_offset,
                                  h.node_children_offset, h.node_leaf_count_offset, h.node_index_offset};
    for (std::uint32_t o : offs) EXPECT_EQ(o % 256, 0u);
    const LightTree d = DecodeLightTree(bytes, "t");
    EXPECT_EQ(d.root, t.root);
    EXPECT_EQ(d.leaf_energy, t.leaf_energy);
    EXPECT_EQ(d.leaf_position, t.leaf_position);
    EXPECT_EQ(d.leaf_normal, t.leaf_normal);
    EXPECT_EQ(d.node_energy, t.node_energy);
    EXPECT_EQ(d.node_cone, t.node_cone);
    EXPECT_EQ(d.node_bounds, t.node_bounds);
    EXPECT_EQ(d.node_children, t.node_children);
    EXPECT_EQ(d.node_leaf_count, t.node_leaf_count);
    EXPECT_EQ(d.node_index, t.node_index);
    EXPECT_EQ(EncodeLightTree(d), bytes);
  }
  EXPECT_EQ(test::MakeLightTree(1).root, LightLeafRef(0));
}

// DecodeLightTree(..., validate = false), for a payload validated before: the same tree, and a
// bad value the tree check would name gets through (the header and extents are still checked).
TEST(LightTree, DecodeWithoutValidationGivesTheSameTree) {
  const LightTree t = WithBouncesForDecode(1000);
  const std::vector<std::byte> bytes = EncodeLightTree(t);
  const LightTree a = DecodeLightTree(bytes, "t"), b = DecodeLightTree(bytes, "t", false);
  EXPECT_EQ(EncodeLightTree(b), EncodeLightTree(a));
  EXPECT_EQ(b.leaf_bounce, a.leaf_bounce);
  std::vector<std::byte> bad = bytes;
  const layout::LightTreeHeader h = DecodeLightTreeHeader(bytes, "t");
  const float nan = std::numeric_limits<float>::quiet_NaN();
  std::memcpy(bad.data() + h.leaf_energy_offset + 4 * 7, &nan, 4);  // leaf 2's green energy
  ExpectError([&] { DecodeLightTree(bad, "where"); }, ExitCode::kBadInput,
              {"where: leaf_energy of element 2 is not finite"});
  EXPECT_NO_THROW(DecodeLightTree(bad, "where", false));
  ExpectError([&] { DecodeLightTree(std::span<const std::byte>(bytes).first(100), "short", false); },
              ExitCode::kBadInput, {"short"});
}

// Format 1.2: the optional leaf_bounce array after node_index (flag kLightTreeLeafBounce,
// byte offset in the header's word 13). Without it the payload is exactly 1.1's.
LightTree WithBounces(std::uint32_t n) {
  LightTree t = test::MakeLightTree(n);
  for (std::uint32_t i = 0; i < n; ++i) t.leaf_bounce.push_back(i % 3);
  return t;
}

TEST(LightTree, LeafBounceRoundTripAndLayout) {
  for (std::uint32_t n : {1u, 2u, 17u, 1000u}) {
    const LightTree t = WithBounces(n);
    const std::vector<std::byte> plain = EncodeLightTree(test::MakeLightTree(n));
    const std::vector<std::byte> bytes = EncodeLightTree(t);
    const layout::LightTreeHeader h = DecodeLightTreeHeader(bytes, "t");
    EXPECT_EQ(h.flags, layout::kLightTreeLeafBounce) << n;
    EXPECT_EQ(LoadAt<std::uint32_t>(bytes, 52), h.leaf_bounce_offset);
    // At the next 256-byte boundary after node_index; the payload ends with it.
    const std::uint64_t index_end = h.node_index_offset + 8ull * (2 * n - 1);
    EXPECT_EQ(h.leaf_bounce_offset, (index_end + 255) / 256 * 256) << n;
    EXPECT_EQ(bytes.size(), h.leaf_bounce_offset + 4ull * n) << n;
    for (std::uint32_t i = 0; i < n; ++i)
      EXPECT_EQ(LoadAt<std::uint32_t>(bytes, h.leaf_bounce_offset + 4 * i), i % 3);
    // Everything before the new array is the 1.1 payload but for the flag and the offset word.
    auto head = std::vector<std::byte>(bytes.begin(), bytes.begin() + std::ptrdiff_t(index_end));
    StoreAt<std::uint32_t>(head, 12, 0);
    StoreAt<std::uint32_t>(head, 52, 0);
    EXPECT_EQ(head, plain) << n;
    const LightTree d = DecodeLightTree(bytes, "t");
    EXPECT_EQ(d.leaf_bounce, t.leaf_bounce);
    EXPECT_EQ(d.flags, 0u);  // the format's bit is not the builder's
    EXPECT_EQ(EncodeLightTree(d), bytes);
    // A 1.1-style payload decodes without bounces.
    EXPECT_FALSE(DecodeLightTree(plain, "t").has_leaf_bounce());
    EXPECT_EQ(DecodeLightTreeHeader(plain, "t").leaf_bounce_offset, 0u);
  }
  // Builder bits are carried beside the format's.
  LightTree t = WithBounces(4);
  t.flags = 1u;
  EXPECT_EQ(DecodeLightTreeHeader(EncodeLightTree(t), "t").flags, 1u | layout::kLightTreeLeafBounce);
  EXPECT_EQ(DecodeLightTree(EncodeLightTree(t), "t").flags, 1u);
}

TEST(LightTree, LeafBounceRejections) {
  LightTree t = WithBounces(8);
  t.leaf_bounce.pop_back();
  ExpectError([&] { ValidateLightTree(t, "where"); }, ExitCode::kBadInput,
              {"where", "7 leaf_bounce entries for 8"});
  const std::vector<std::byte> bytes = EncodeLightTree(WithBounces(8));
  const std::uint32_t off = LoadAt<std::uint32_t>(bytes, 52);
  auto b = bytes;
  StoreAt<std::uint32_t>(b, 52, off + 4);
  ExpectError([&] { DecodeLightTree(b, "P"); }, ExitCode::kBadInput, {"P: ", "leaf_bounce", "aligned"});
  b = bytes;
  StoreAt<std::uint32_t>(b, 52, LoadAt<std::uint32_t>(b, 48));  // over node_index
  ExpectError([&] { DecodeLightTree(b, "P"); }, ExitCode::kBadInput, {"leaf_bounce", "overlaps"});
  b = bytes;
  b.resize(b.size() - 4);  // the last bounce is cut off
  ExpectError([&] { DecodeLightTree(b, "P"); }, ExitCode::kBadInput, {"leaf_bounce", "runs past the end"});
  // A 1.1 payload with the flag set but no array behind it.
  b = EncodeLightTree(test::MakeLightTree(8));
  StoreAt<std::uint32_t>(b, 12, layout::kLightTreeLeafBounce);
  ExpectError([&] { DecodeLightTree(b, "P"); }, ExitCode::kBadInput, {"leaf_bounce"});
  for (std::size_t n = 0; n < bytes.size(); ++n)
    ExpectError([&] { DecodeLightTree(std::span(bytes.data(), n), "L"); }, ExitCode::kBadInput, {"L: "});
}

TEST(LightTree, EveryTruncatedPrefixRejected) {
  const std::vector<std::byte> bytes = EncodeLightTree(test::MakeLightTree(9));
  for (std::size_t n = 0; n < bytes.size(); ++n)
    ExpectError([&] { DecodeLightTree(std::span(bytes.data(), n), "L"); }, ExitCode::kBadInput, {"L: "});
}

class LightCorruption : public ::testing::Test {
 protected:
  void SetUp() override { tree_ = test::MakeLightTree(8); }
  void ExpectRejected(const LightTree& t, const std::string& what) {
    ExpectError([&] { ValidateLightTree(t, "where"); }, ExitCode::kBadInput, {"where", what});
  }
  LightTree tree_;
};

TEST_F(LightCorruption, References) {
  LightTree t = tree_;
  t.root = 7;  // only 7 internal nodes: 0..6
  ExpectRejected(t, "root reference");
  t = tree_;
  t.node_children[3] = LightLeafRef(8);
  ExpectRejected(t, "out of range");
  t = tree_;
  t.node_children[2 * 6 + 1] = 0;  // back to the root: a cycle
  ExpectRejected(t, "reached twice");
  t = tree_;
  t.node_children[2 * 6 + 1] = t.node_children[2 * 6];  // the same leaf twice
  ExpectRejected(t, "reached twice");
}

TEST_F(LightCorruption, Counts) {
  LightTree t = tree_;
  t.node_leaf_count[2] += 1;
  ExpectRejected(t, "records");
  t = tree_;
  t.node_index[2 * 3] = 5;  // wrong parent of leaf 3
  ExpectRejected(t, "records parent");
  t = tree_;
  t.node_index[2 * (8 + 1) + 1] = 1;  // wrong first leaf of internal node 1
  ExpectRejected(t, "first leaf");
  t = tree_;
  t.node_index[2 * 4 + 1] = 3;  // a leaf's first leaf is itself
  ExpectRejected(t, "first leaf");
  t = tree_;
  t.node_cone.pop_back();
  ExpectRejected(t, "inconsistent sizes");
}

TEST_F(LightCorruption, LeavesOutOfTreeOrder) {
  // Swap leaves 1 and 2 between the two subtrees of node 1 ({0,1} and {2,3}).
  LightTree t = tree_;
  std::uint32_t* a = nullptr;
  std::uint32_t* b = nullptr;
  for (auto& c : t.node_children) {
    if (c == LightLeafRef(1)) a = &c;
    if (c == LightLeafRef(2)) b = &c;
  }
  ASSERT_TRUE(a && b);
  std::swap(*a, *b);
  std::swap(t.node_index[2 * 1], t.node_index[2 * 2]);  // parents follow, so only the order is wrong
  ExpectRejected(t, "not adjacent");
}

TEST_F(LightCorruption, Floats) {
  LightTree t = tree_;
  t.leaf_energy[4] = -1.0f;
  ExpectRejected(t, "negative");
  t = tree_;
  t.leaf_position[0] = std::numeric_limits<float>::quiet_NaN();
  ExpectRejected(t, "not finite");
  t = tree_;
  t.node_bounds[5] = std::numeric_limits<float>::infinity();
  ExpectRejected(t, "node_bounds");
}

TEST_F(LightCorruption, PayloadHeader) {
  const std::vector<std::byte> bytes = EncodeLightTree(tree_);
  auto b = bytes;
  StoreAt<std::uint32_t>(b, 4, 8);  // internal count != leaves - 1
  ExpectError([&] { DecodeLightTree(b, "P"); }, ExitCode::kBadInput, {"leaves - 1"});
  b = bytes;
  StoreAt<std::uint32_t>(b, 0, 0xFFFFFFFFu);
  StoreAt<std::uint32_t>(b, 4, 0xFFFFFFFEu);
  ExpectError([&] { DecodeLightTree(b, "P"); }, ExitCode::kBadInput, {"runs past the end"});
  b = bytes;
  StoreAt<std::uint32_t>(b, 16 + 4 * 8, LoadAt<std::uint32_t>(b, 16 + 4 * 7));  // node_index over leaf counts
  ExpectError([&] { DecodeLightTree(b, "P"); }, ExitCode::kBadInput, {"node_index", "overlaps"});
  b = bytes;
  StoreAt<std::uint32_t>(b, 16, 96);
  ExpectError([&] { DecodeLightTree(b, "P"); }, ExitCode::kBadInput, {"leaf_energy", "aligned"});
  b = bytes;
  StoreAt<std::uint32_t>(b, 8, 0x80000009u);  // root = leaf 9 of 8
  ExpectError([&] { DecodeLightTree(b, "P"); }, ExitCode::kBadInput, {"root reference"});
  // Empty tree with a root.
  b = EncodeLightTree(test::MakeLightTree(0));
  StoreAt<std::uint32_t>(b, 8, 0);
  ExpectError([&] { DecodeLightTree(b, "P"); }, ExitCode::kBadInput, {"empty light tree"});
}

// --- Materials ------------------------------------------------------------------------------

TEST(Materials, RoundTripAndRejections) {
  const std::vector<layout::Material> mats = test::MakeMaterials();
  const std::vector<std::byte> bytes = EncodeMaterials(mats);
  ASSERT_EQ(bytes.size(), 96u);
  const std::vector<layout::Material> d = DecodeMaterials(bytes, "m");
  ASSERT_EQ(d.size(), 2u);
  EXPECT_TRUE(SameBytes(d.data(), mats.data(), 96));
  EXPECT_TRUE(DecodeMaterials({}, "m").empty());
  ExpectError([&] { DecodeMaterials(std::span(bytes.data(), 95), "m"); }, ExitCode::kBadInput, {"48-byte"});
  auto b = bytes;
  StoreAt<float>(b, 48 + 32, std::numeric_limits<float>::quiet_NaN());
  ExpectError([&] { DecodeMaterials(b, "m"); }, ExitCode::kBadInput, {"material 1", "emission"});
  b = bytes;
  StoreAt<float>(b, 4, -0.5f);
  ExpectError([&] { DecodeMaterials(b, "m"); }, ExitCode::kBadInput, {"material 0", "diffuse"});
  b = bytes;
  StoreAt<std::uint32_t>(b, 28, 0x100);
  ExpectError([&] { DecodeMaterials(b, "m"); }, ExitCode::kBadInput, {"unknown flags"});
}

TEST(Bounds3, ExtendIgnoresEmptyBoxes) {
  Bounds3 a;
  const float p[3] = {1, 2, 3};
  a.Extend(p);
  a.Extend(Bounds3{});
  EXPECT_EQ(a.lo[0], 1.0f);
  EXPECT_EQ(a.hi[2], 3.0f);
  EXPECT_FALSE(a.empty());
  EXPECT_TRUE(Bounds3{}.empty());
}

}  // namespace
}  // namespace ooc
