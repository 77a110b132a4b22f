// Tests of PACKCHUNKINTOBLOCK (pack.h): packing invariants and the graph-width overflow errors.
#include "ooc/prep/view/pack.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <functional>
#include <random>
#include <set>

#include "ooc/format/error.h"

namespace ooc::prep {
namespace {

bool Bit(const Submatrix& s, std::size_t c) { return (s.potential_mesh_chunks[c / 64] >> (c % 64)) & 1; }

void SetBit(Submatrix& s, std::size_t c) { s.potential_mesh_chunks[c / 64] |= std::uint64_t(1) << (c % 64); }

// Submatrices over `chunks` chunks whose columns come from a few patterns (so that many chunks
// share a column), some columns all zero, some submatrices with no chunk at all.
std::vector<Submatrix> RandomSubmatrices(std::mt19937& rng, std::size_t count, std::size_t chunks) {
  std::vector<Submatrix> subs(count);
  for (std::size_t s = 0; s < count; ++s) {
    subs[s].potential_mesh_chunks.assign((chunks + 63) / 64, 0);
    subs[s].light = {std::uint32_t(rng() % 3), std::uint32_t(rng() % 4)};
    subs[s].light_leaf_count = 1 + rng() % 10;
  }
  std::vector<std::vector<bool>> patterns(6, std::vector<bool>(count));
  for (auto& p : patterns)
    for (std::size_t s = 0; s < count; ++s) p[s] = rng() % 3 == 0 && s % 7 != 3;  // s%7==3: empty rows
  for (std::size_t c = 0; c < chunks; ++c) {
    const std::size_t pattern = rng() % 8;  // 6, 7: all-zero column
    if (pattern >= patterns.size()) continue;
    for (std::size_t s = 0; s < count; ++s)
      if (patterns[pattern][s]) SetBit(subs[s], c);
  }
  return subs;
}

TEST(Pack, PackingInvariants) {
  std::mt19937 rng(3);
  const std::size_t chunk_count = 300, sub_count = 70;
  const auto subs = RandomSubmatrices(rng, sub_count, chunk_count);
  std::vector<std::uint64_t> bytes(chunk_count);
  for (auto& b : bytes) b = 1000 + rng() % 9000;
  const std::uint64_t block_bytes = 40000;
  const PackResult r = PackChunkIntoBlock(subs, bytes, block_bytes);

  // Mesh blocks: every chunk with a nonzero column in exactly one block, none other; within
  // block_bytes; identical columns inside a block.
  std::vector<int> seen(chunk_count, 0);
  for (std::uint32_t b = 0; b < r.mesh_blocks.size(); ++b) {
    const MeshBlock& block = r.mesh_blocks[b];
    ASSERT_FALSE(block.chunks.empty());
    std::uint64_t total = 0;
    for (std::uint32_t c : block.chunks) {
      ++seen[c];
      total += bytes[c];
      EXPECT_EQ(r.chunk_mesh_block[c], b);
      for (const Submatrix& s : subs)
        EXPECT_EQ(Bit(s, c), Bit(s, block.chunks[0])) << "chunk " << c << " in block " << b;
    }
    EXPECT_EQ(total, block.bytes);
    EXPECT_LE(block.bytes, block_bytes);
    EXPECT_TRUE(std::is_sorted(block.chunks.begin(), block.chunks.end()));
  }
  std::size_t zero_columns = 0;
  for (std::size_t c = 0; c < chunk_count; ++c) {
    bool any = false;
    for (const Submatrix& s : subs) any |= Bit(s, c);
    EXPECT_EQ(seen[c], any ? 1 : 0) << "chunk " << c;
    if (!any) {
      ++zero_columns;
      EXPECT_EQ(r.chunk_mesh_block[c], kNoMeshBlock);
    }
  }
  EXPECT_GT(zero_columns, 0u);
  // Merging happened: fewer blocks than chunks in blocks, and more than the distinct columns
  // would need without the byte limit (so the limit was exercised).
  EXPECT_LT(r.mesh_blocks.size(), chunk_count - zero_columns);
  EXPECT_GT(r.mesh_blocks.size(), 6u);

  // Vertices match the bits exactly; an empty submatrix gets the single kNoMeshBlock vertex.
  std::set<std::pair<std::uint32_t, std::uint32_t>> expected;
  for (std::uint32_t s = 0; s < sub_count; ++s) {
    bool any = false;
    for (std::size_t c = 0; c < chunk_count; ++c)
      if (Bit(subs[s], c)) expected.insert({s, r.chunk_mesh_block[c]}), any = true;
    if (!any) expected.insert({s, kNoMeshBlock});
  }
  std::set<std::pair<std::uint32_t, std::uint32_t>> got;
  for (const GraphVertex& v : r.vertices)
    EXPECT_TRUE(got.insert({v.submatrix, v.mesh_block}).second) << "duplicate vertex";
  EXPECT_EQ(got, expected);
  EXPECT_TRUE(
      std::is_sorted(r.vertices.begin(), r.vertices.end(), [](const GraphVertex& a, const GraphVertex& b) {
        return std::pair(a.submatrix, a.mesh_block) < std::pair(b.submatrix, b.mesh_block);
      }));
  EXPECT_TRUE(std::any_of(r.vertices.begin(), r.vertices.end(),
                          [](const GraphVertex& v) { return v.mesh_block == kNoMeshBlock; }));

  // Light blocks: one per distinct light node ref, recording exactly its submatrices.
  ASSERT_EQ(r.submatrix_light_block.size(), sub_count);
  std::set<std::pair<std::uint32_t, std::uint32_t>> refs;
  for (const Submatrix& s : subs) refs.insert({s.light.chunk, s.light.node});
  EXPECT_EQ(r.light_blocks.size(), refs.size());
  std::size_t listed = 0;
  for (std::uint32_t b = 0; b < r.light_blocks.size(); ++b) {
    for (std::uint32_t s : r.light_blocks[b].submatrices) {
      EXPECT_EQ(subs[s].light, r.light_blocks[b].node);
      EXPECT_EQ(r.submatrix_light_block[s], b);
      ++listed;
    }
    if (b > 0) {
      EXPECT_LT(r.light_blocks[b - 1].submatrices[0], r.light_blocks[b].submatrices[0]);
    }
  }
  EXPECT_EQ(listed, sub_count);
}

TEST(Pack, NoChunksGiveOneNoMeshVertexPerSubmatrix) {
  std::vector<Submatrix> subs(3);
  const PackResult r = PackChunkIntoBlock(subs, {}, 1024);
  EXPECT_TRUE(r.mesh_blocks.empty());
  ASSERT_EQ(r.vertices.size(), 3u);
  for (std::uint32_t s = 0; s < 3; ++s) EXPECT_EQ(r.vertices[s], (GraphVertex{s, kNoMeshBlock}));
  EXPECT_EQ(r.light_blocks.size(), 1u);  // all three use the same (default) light ref
}

void ExpectResourceLimit(const std::function<void()>& f, const std::string& flag) {
  try {
    f();
    ADD_FAILURE() << "no error";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ExitCode::kResourceLimit);
    EXPECT_NE(std::string(e.what()).find(flag), std::string::npos) << e.what();
  }
}

TEST(Pack, ChunkBiggerThanABlockIsAResourceLimit) {
  std::vector<Submatrix> subs(2);
  for (auto& s : subs) s.potential_mesh_chunks = {0b11};
  const std::vector<std::uint64_t> bytes = {100, 5000};
  ExpectResourceLimit([&] { PackChunkIntoBlock(subs, bytes, 4096); }, "raise --block-bytes to at least 5000");
  EXPECT_NO_THROW(PackChunkIntoBlock(subs, bytes, 5000));
  // A chunk no submatrix touches is never loaded, so its size does not matter.
  for (auto& s : subs) s.potential_mesh_chunks = {0b01};
  EXPECT_NO_THROW(PackChunkIntoBlock(subs, bytes, 4096));
}

TEST(Pack, TooManyMeshBlocksIsAResourceLimit) {
  // 8192 chunks with pairwise distinct columns over 14 submatrices: 8192 blocks > 8191.
  const std::size_t chunk_count = 8192;
  std::vector<Submatrix> subs(14);
  for (auto& s : subs) s.potential_mesh_chunks.assign(chunk_count / 64, 0);
  for (std::size_t c = 0; c < chunk_count; ++c)
    for (std::size_t s = 0; s < subs.size(); ++s)
      if (((c + 1) >> s) & 1) SetBit(subs[s], c);
  const std::vector<std::uint64_t> bytes(chunk_count, 1);
  ExpectResourceLimit([&] { PackChunkIntoBlock(subs, bytes, 1 << 20); }, "raise --block-bytes");
  // One chunk fewer fits exactly (8191 blocks).
  for (auto& s : subs) s.potential_mesh_chunks.back() &= ~(std::uint64_t(1) << 63);
  const PackResult r = PackChunkIntoBlock(subs, bytes, 1 << 20);
  EXPECT_EQ(r.mesh_blocks.size(), kMaxMeshBlocks);
}

TEST(Pack, TooManySubmatricesIsAResourceLimit) {
  std::vector<Submatrix> subs(kMaxSubmatrices + 1);
  ExpectResourceLimit([&] { PackChunkIntoBlock(subs, {}, 1024); }, "raise --device-budget");
}

}  // namespace
}  // namespace ooc::prep
