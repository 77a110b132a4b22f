// The submatrix-geometry graph (the paper's "Data Layout of the Graph"): node ids, both
// orderings, and the graph file.
#include "ooc/format/graph.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstring>
#include <random>
#include <set>

#include "ooc/format/archive.h"
#include "ooc/format/error.h"
#include "test_data.h"

namespace ooc {
namespace {

using test::ExpectError;
using test::TempDir;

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

// Recomputes both checksums after a test edited the bytes.
void Reseal(std::vector<std::byte>& b) {
  const std::span<const std::byte> all(b);
  StoreAt<std::uint64_t>(b, 40, Checksum64(all.subspan(64)));
  StoreAt<std::uint64_t>(b, 56, Checksum64(all.first(56)));
}

Graph RandomGraph(std::uint32_t s, std::uint32_t m, std::size_t n, unsigned seed) {
  std::mt19937 rng(seed);
  std::vector<GraphVertex> v;
  for (std::size_t i = 0; i < n; ++i) v.push_back({std::uint32_t(rng() % s), std::uint32_t(rng() % m)});
  return BuildGraph(s, m, v);
}

TEST(NodeId, Bits) {
  EXPECT_EQ(MakeNodeId(0, 0), 0u);
  EXPECT_EQ(MakeNodeId(0, 8191), 8191u);
  EXPECT_EQ(MakeNodeId(1, 0), 8192u);
  EXPECT_EQ(MakeNodeId(524287, 8191), 0xFFFFFFFFu);
  EXPECT_EQ(MakeNodeId(5, 3), (5u << 13) | 3u);
  for (std::uint32_t s : {0u, 1u, 77u, 524287u})
    for (std::uint32_t m : {0u, 1u, 4095u, 8191u}) {
      const std::uint32_t id = MakeNodeId(s, m);
      EXPECT_EQ(NodeIdSubmatrix(id), s);
      EXPECT_EQ(NodeIdMeshBlock(id), m);
    }
}

TEST(NodeId, OverflowIsAResourceLimitNamingTheOption) {
  ExpectError([] { MakeNodeId(0, 8192); }, ExitCode::kResourceLimit,
              {"more than 8192 mesh blocks: raise --block-bytes"});
  ExpectError([] { MakeNodeId(524288, 0); }, ExitCode::kResourceLimit,
              {"more than 524288 submatrices: raise --device-budget"});
  ExpectError([] { MakeNodeId(0xFFFFFFFFu, 0xFFFFFFFFu); }, ExitCode::kResourceLimit, {"raise"});
  ExpectError([] { BuildGraph(1, 8193, {}); }, ExitCode::kResourceLimit, {"--block-bytes"});
  ExpectError([] { BuildGraph(524289, 1, {}); }, ExitCode::kResourceLimit, {"--device-budget"});
  EXPECT_NO_THROW(BuildGraph(524288, 8192, {}));
}

TEST(Graph, BuildFillsBothOrderings) {
  const GraphVertex v[] = {{2, 1}, {0, 0}, {2, 0}, {1, 1}, {2, 1}, {0, 1}};  // one duplicate
  const Graph g = BuildGraph(4, 2, v);
  EXPECT_EQ(g.vertex_count(), 5u);
  EXPECT_EQ(g.submatrix_index, (std::vector<std::uint64_t>{0, 2, 3, 5, 5}));
  EXPECT_EQ(g.mesh_index, (std::vector<std::uint64_t>{0, 2, 5}));
  auto ids = [](std::span<const std::uint32_t> s) { return std::vector<std::uint32_t>(s.begin(), s.end()); };
  EXPECT_EQ(ids(g.SubmatrixVertices(0)), (std::vector<std::uint32_t>{MakeNodeId(0, 0), MakeNodeId(0, 1)}));
  EXPECT_EQ(ids(g.SubmatrixVertices(1)), (std::vector<std::uint32_t>{MakeNodeId(1, 1)}));
  EXPECT_EQ(ids(g.SubmatrixVertices(2)), (std::vector<std::uint32_t>{MakeNodeId(2, 0), MakeNodeId(2, 1)}));
  EXPECT_TRUE(g.SubmatrixVertices(3).empty());
  EXPECT_EQ(ids(g.MeshBlockVertices(0)), (std::vector<std::uint32_t>{MakeNodeId(0, 0), MakeNodeId(2, 0)}));
  EXPECT_EQ(ids(g.MeshBlockVertices(1)),
            (std::vector<std::uint32_t>{MakeNodeId(0, 1), MakeNodeId(1, 1), MakeNodeId(2, 1)}));
  EXPECT_NO_THROW(ValidateGraph(g, "g"));
}

TEST(Graph, RandomGraphsKeepTheSameVertexSetInBothArrays) {
  for (unsigned seed = 1; seed <= 5; ++seed) {
    const Graph g = RandomGraph(50, 20, 400, seed);
    std::multiset<std::uint32_t> a(g.submatrix_data.begin(), g.submatrix_data.end());
    std::multiset<std::uint32_t> b(g.mesh_data.begin(), g.mesh_data.end());
    EXPECT_EQ(a, b);
    for (std::uint32_t j = 0; j < g.mesh_block_count; ++j)
      for (std::uint32_t id : g.MeshBlockVertices(j)) EXPECT_EQ(NodeIdMeshBlock(id), j);
    EXPECT_NO_THROW(ValidateGraph(g, "g"));
  }
}

TEST(GraphFile, RoundTripThroughFile) {
  TempDir dir;
  const Graph g = RandomGraph(30, 9, 120, 7);
  const auto path = dir / "v.oocg";
  WriteGraphFile(g, path);
  EXPECT_FALSE(std::filesystem::exists(path.string() + ".tmp-" + std::to_string(::getpid())));
  EXPECT_EQ(ReadGraphFile(path), g);
  const std::vector<std::byte> bytes = test::ReadBytes(path);
  EXPECT_EQ(bytes, EncodeGraphFile(g));
  EXPECT_EQ(std::memcmp(bytes.data(), "OOCGRAPH", 8), 0);
  EXPECT_EQ(GraphFromMemory(bytes), g);
  const Graph empty = BuildGraph(0, 0, {});
  EXPECT_EQ(GraphFromMemory(EncodeGraphFile(empty)), empty);
}

TEST(GraphFile, WriteFailureAndMissingFile) {
  ExpectError([] { WriteGraphFile(BuildGraph(0, 0, {}), "/nonexistent-dir/g.oocg"); },
              ExitCode::kWriteFailure, {"/nonexistent-dir/g.oocg"});
  ExpectError([] { ReadGraphFile("/nonexistent/g.oocg"); }, ExitCode::kBadInput, {"cannot open graph file"});
}

TEST(GraphFile, EveryTruncatedPrefixRejected) {
  const std::vector<std::byte> bytes = EncodeGraphFile(RandomGraph(6, 5, 20, 3));
  for (std::size_t n = 0; n < bytes.size(); ++n)
    ExpectError([&] { GraphFromMemory(std::span(bytes.data(), n), "t.oocg"); }, ExitCode::kBadInput,
                {"t.oocg: "});
}

TEST(GraphFile, EveryFlippedByteRejected) {
  const std::vector<std::byte> bytes = EncodeGraphFile(RandomGraph(6, 5, 20, 4));
  for (std::size_t pos = 0; pos < bytes.size(); ++pos) {
    std::vector<std::byte> b = bytes;
    b[pos] ^= std::byte{0x04};
    EXPECT_THROW(GraphFromMemory(b), Error) << "byte " << pos;
  }
}

class GraphCorruption : public ::testing::Test {
 protected:
  void SetUp() override {
    g_ = BuildGraph(3, 4, std::vector<GraphVertex>{{0, 0}, {0, 3}, {1, 1}, {2, 0}, {2, 2}});
    bytes_ = EncodeGraphFile(g_);
  }
  // Byte offsets of the arrays for this graph (docs/format.md "Graph file").
  std::size_t SubIndex(std::size_t i) const { return 64 + 8 * i; }
  std::size_t SubData(std::size_t k) const { return 64 + 8 * 4 + 4 * k; }
  std::size_t MeshIndex(std::size_t j) const { return 64 + 8 * 4 + 4 * 5 + 4 /*pad*/ + 8 * j; }
  std::size_t MeshData(std::size_t k) const { return MeshIndex(5) + 4 * k; }
  void ExpectRejected(std::vector<std::byte> b, const std::string& what) {
    Reseal(b);
    ExpectError([&] { GraphFromMemory(b, "bad.oocg"); }, ExitCode::kBadInput, {"bad.oocg", what});
  }
  Graph g_;
  std::vector<std::byte> bytes_;
};

TEST_F(GraphCorruption, LayoutMatchesTheSpec) {
  EXPECT_EQ(bytes_.size(), MeshData(5));
  EXPECT_EQ(LoadAt<std::uint64_t>(bytes_, SubIndex(3)), 5u);
  EXPECT_EQ(LoadAt<std::uint32_t>(bytes_, SubData(1)), MakeNodeId(0, 3));
  EXPECT_EQ(LoadAt<std::uint64_t>(bytes_, MeshIndex(4)), 5u);
  EXPECT_EQ(LoadAt<std::uint32_t>(bytes_, MeshData(1)), MakeNodeId(2, 0));
  std::vector<std::byte> b = bytes_;
  Reseal(b);
  EXPECT_EQ(b, bytes_);
}

TEST_F(GraphCorruption, IdsOutOfRange) {
  auto b = bytes_;
  StoreAt<std::uint32_t>(b, SubData(1), MakeNodeId(0, 3) + 1);  // mesh block 4 of 4
  ExpectRejected(b, "is not a vertex of submatrix 0");
  b = bytes_;
  StoreAt<std::uint32_t>(b, SubData(2), MakeNodeId(2, 1));  // in submatrix 1's segment
  ExpectRejected(b, "is not a vertex of submatrix 1");
  b = bytes_;
  StoreAt<std::uint32_t>(b, MeshData(4), MakeNodeId(3, 3));  // submatrix 3 of 3
  ExpectRejected(b, "is not a vertex of mesh block 3");
}

TEST_F(GraphCorruption, IndexArrays) {
  auto b = bytes_;
  StoreAt<std::uint64_t>(b, SubIndex(1), 3);
  StoreAt<std::uint64_t>(b, SubIndex(2), 2);  // decreasing
  ExpectRejected(b, "smaller than the one before");
  b = bytes_;
  StoreAt<std::uint64_t>(b, SubIndex(3), 4);
  ExpectRejected(b, "not at the vertex count");
  b = bytes_;
  StoreAt<std::uint64_t>(b, MeshIndex(0), 1);
  ExpectRejected(b, "does not start at 0");
}

TEST_F(GraphCorruption, DifferentVertexSetsOrOrder) {
  auto b = bytes_;
  // Mesh block 2 holds (2, 2); claim (1, 2) instead: in range and in its segment, but not a
  // vertex of the submatrix array.
  StoreAt<std::uint32_t>(b, MeshData(3), MakeNodeId(1, 2));
  ExpectRejected(b, "missing from the submatrix data array");
  b = bytes_;
  // Swap the two vertices of submatrix 0: unsorted.
  StoreAt<std::uint32_t>(b, SubData(0), MakeNodeId(0, 3));
  StoreAt<std::uint32_t>(b, SubData(1), MakeNodeId(0, 0));
  ExpectRejected(b, "not sorted");
}

TEST_F(GraphCorruption, HeaderFields) {
  auto b = bytes_;
  StoreAt<std::uint16_t>(b, 8, 2);
  Reseal(b);
  ExpectError([&] { GraphFromMemory(b); }, ExitCode::kUnsupported,
              {"graph format version 2.0 is newer than this build"});
  b = bytes_;
  StoreAt<std::uint32_t>(b, 12, 1u << 9);
  Reseal(b);
  ExpectError([&] { GraphFromMemory(b); }, ExitCode::kUnsupported, {"feature flag bit 9"});
  b = bytes_;
  StoreAt<std::uint32_t>(b, 20, 8193);
  ExpectRejected(b, "more than node ids hold");
  b = bytes_;
  StoreAt<std::uint64_t>(b, 24, 13);  // more vertices than 3 x 4
  ExpectRejected(b, "more than submatrices x mesh blocks");
  b = bytes_;
  StoreAt<std::uint64_t>(b, 24, 6);  // counts need a bigger file
  ExpectRejected(b, "its counts need");
  b = bytes_;
  b.push_back(std::byte{0});
  ExpectRejected(b, "trailing");
  b = bytes_;
  std::memcpy(b.data(), "OOCGRAPX", 8);
  ExpectRejected(b, "bad magic");
}

}  // namespace
}  // namespace ooc
