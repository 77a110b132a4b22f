// PACKCHUNKINTOBLOCK (the paper's "Out-of-core Data Preparation"): light blocks, mesh blocks and
// the graph vertices.
#include "ooc/prep/view/pack.h"

#include <algorithm>
#include <bit>
#include <numeric>
#include <string>

#include "ooc/format/error.h"
#include "ooc/format/units.h"

namespace ooc::prep {

PackResult PackChunkIntoBlock(std::span<const Submatrix> submatrices,
                              std::span<const std::uint64_t> chunk_bytes, std::uint64_t block_bytes) {
  if (submatrices.size() > kMaxSubmatrices)
    ThrowResourceLimit(std::to_string(submatrices.size()) + " submatrices exceed the graph's " +
                       std::to_string(kMaxSubmatrices) + " (19-bit submatrix id): raise --device-budget");
  const std::size_t chunk_count = chunk_bytes.size();
  const std::size_t words = (chunk_count + 63) / 64;
  for (const Submatrix& s : submatrices) OOC_CHECK(s.potential_mesh_chunks.size() == words);
  PackResult result;
  const std::uint32_t submatrix_count = std::uint32_t(submatrices.size());

  // Light blocks: one per distinct light subtree, numbered by first use.
  result.submatrix_light_block.resize(submatrix_count);
  {
    std::vector<std::uint32_t> order(submatrix_count);
    std::iota(order.begin(), order.end(), 0u);
    auto key = [&](std::uint32_t s) {
      return std::pair(submatrices[s].light.chunk, submatrices[s].light.node);
    };
    std::stable_sort(order.begin(), order.end(),
                     [&](std::uint32_t a, std::uint32_t b) { return key(a) < key(b); });
    // Group equal refs; the group's block id is assigned in order of its smallest submatrix.
    std::vector<std::pair<std::uint32_t, std::size_t>> groups;  // (first submatrix, start in order)
    for (std::size_t i = 0; i < order.size(); ++i)
      if (i == 0 || key(order[i]) != key(order[i - 1])) groups.push_back({order[i], i});
    std::vector<std::size_t> group_end(groups.size());
    for (std::size_t g = 0; g < groups.size(); ++g)
      group_end[g] = g + 1 < groups.size() ? groups[g + 1].second : order.size();
    std::vector<std::size_t> by_first(groups.size());
    std::iota(by_first.begin(), by_first.end(), std::size_t(0));
    std::sort(by_first.begin(), by_first.end(),
              [&](std::size_t a, std::size_t b) { return groups[a].first < groups[b].first; });
    for (std::size_t g : by_first) {
      LightBlock block;
      block.node = submatrices[groups[g].first].light;
      block.leaf_count = submatrices[groups[g].first].light_leaf_count;
      for (std::size_t i = groups[g].second; i < group_end[g]; ++i) {
        block.submatrices.push_back(order[i]);
        result.submatrix_light_block[order[i]] = std::uint32_t(result.light_blocks.size());
      }
      result.light_blocks.push_back(std::move(block));
    }
  }

  // Bit columns: column c = which submatrices may hit chunk c (the transpose of the bits).
  const std::size_t column_words = (std::size_t(submatrix_count) + 63) / 64;
  std::vector<std::uint64_t> columns(chunk_count * column_words, 0);
  for (std::uint32_t s = 0; s < submatrix_count; ++s) {
    const auto& bits = submatrices[s].potential_mesh_chunks;
    for (std::size_t w = 0; w < words; ++w)
      for (std::uint64_t word = bits[w]; word; word &= word - 1) {
        const std::size_t c = w * 64 + std::size_t(std::countr_zero(word));
        OOC_CHECK(c < chunk_count);
        columns[c * column_words + s / 64] |= std::uint64_t(1) << (s % 64);
      }
  }
  auto column = [&](std::size_t c) {
    return std::span<const std::uint64_t>(&columns[c * column_words], column_words);
  };
  auto is_zero = [&](std::size_t c) {
    for (std::uint64_t w : column(c))
      if (w) return false;
    return true;
  };

  // Mesh blocks: group chunks by identical column (sort by column, ties by index), then cut
  // each group in chunk order into blocks that fit block_bytes.
  std::vector<std::uint32_t> chunks;
  for (std::uint32_t c = 0; c < chunk_count; ++c)
    if (column_words > 0 && !is_zero(c)) chunks.push_back(c);
  std::uint64_t largest = 0;
  for (std::uint32_t c : chunks) largest = std::max(largest, chunk_bytes[c]);
  if (largest > block_bytes)
    ThrowResourceLimit("a mesh chunk of " + FormatBytes(largest) + " does not fit --block-bytes " +
                       FormatBytes(block_bytes) + ": raise --block-bytes to at least " +
                       std::to_string(largest) + " (or lower --chunk-triangles)");
  std::stable_sort(chunks.begin(), chunks.end(), [&](std::uint32_t a, std::uint32_t b) {
    const auto ca = column(a), cb = column(b);
    return std::lexicographical_compare(ca.begin(), ca.end(), cb.begin(), cb.end());
  });
  std::vector<MeshBlock> blocks;
  for (std::size_t i = 0; i < chunks.size(); ++i) {
    const bool same_group = i > 0 && std::equal(column(chunks[i]).begin(), column(chunks[i]).end(),
                                                column(chunks[i - 1]).begin());
    if (!same_group || blocks.back().bytes + chunk_bytes[chunks[i]] > block_bytes) blocks.emplace_back();
    blocks.back().chunks.push_back(chunks[i]);
    blocks.back().bytes += chunk_bytes[chunks[i]];
  }
  if (blocks.size() > kMaxMeshBlocks)
    ThrowResourceLimit(std::to_string(blocks.size()) + " mesh blocks exceed the graph's " +
                       std::to_string(kMaxMeshBlocks) + " (13-bit mesh block id): raise --block-bytes " +
                       "(now " + FormatBytes(block_bytes) + ") or --chunk-triangles");
  std::sort(blocks.begin(), blocks.end(),
            [](const MeshBlock& a, const MeshBlock& b) { return a.chunks[0] < b.chunks[0]; });
  result.chunk_mesh_block.assign(chunk_count, kNoMeshBlock);
  for (std::uint32_t b = 0; b < blocks.size(); ++b)
    for (std::uint32_t c : blocks[b].chunks) result.chunk_mesh_block[c] = b;
  result.mesh_blocks = std::move(blocks);

  // Vertices: per submatrix the distinct blocks of its set bits, ascending.
  std::vector<std::uint32_t> block_ids;
  for (std::uint32_t s = 0; s < submatrix_count; ++s) {
    block_ids.clear();
    const auto& bits = submatrices[s].potential_mesh_chunks;
    for (std::size_t w = 0; w < words; ++w)
      for (std::uint64_t word = bits[w]; word; word &= word - 1)
        block_ids.push_back(result.chunk_mesh_block[w * 64 + std::size_t(std::countr_zero(word))]);
    std::sort(block_ids.begin(), block_ids.end());
    block_ids.erase(std::unique(block_ids.begin(), block_ids.end()), block_ids.end());
    if (block_ids.empty()) block_ids.push_back(kNoMeshBlock);
    for (std::uint32_t b : block_ids) result.vertices.push_back({s, b});
  }
  return result;
}

}  // namespace ooc::prep
