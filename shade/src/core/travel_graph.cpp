// BUILDGRAPH and the neighbour search of the paper ("Data Layout of the Graph", "Neighbor
// Searching in Graph").
#include "ooc/shade/core/travel_graph.h"

#include <algorithm>
#include <limits>
#include <string>

#include "ooc/format/descriptor.h"
#include "ooc/format/error.h"

namespace ooc::shade {
namespace {

std::uint64_t SaturatingAdd(std::uint64_t a, std::uint64_t b) {
  return a > std::numeric_limits<std::uint64_t>::max() - b ? std::numeric_limits<std::uint64_t>::max()
                                                           : a + b;
}

void CheckSizes(const std::vector<std::uint64_t>& sizes, const char* what) {
  for (std::size_t k = 0; k < sizes.size(); ++k) {
    if (sizes[k] > Descriptor::kMaxAddress) {
      ThrowBadInput("graph: " + std::string(what) + " " + std::to_string(k) + " has " +
                    std::to_string(sizes[k]) + " bytes, above the descriptor's 2^56 address range");
    }
  }
}

// Counting sort of ids into CSR lists by `key`, each list then ordered by (weight, group, id).
// Keys >= list_count (kNoMeshBlock, after validation) belong to no list.
template <typename KeyOf, typename WeightOf, typename GroupOf>
void BuildCsr(std::uint32_t list_count, std::uint32_t vertex_count, KeyOf key_of, WeightOf weight_of,
              GroupOf group_of, std::vector<std::uint32_t>& offsets, std::vector<std::uint32_t>& items) {
  offsets.assign(std::size_t(list_count) + 1, 0);
  for (std::uint32_t v = 0; v < vertex_count; ++v) {
    const std::uint32_t key = key_of(v);
    if (key < list_count) ++offsets[key + 1];
  }
  for (std::uint32_t k = 0; k < list_count; ++k) offsets[k + 1] += offsets[k];
  items.assign(offsets[list_count], 0);
  std::vector<std::uint32_t> fill(offsets.begin(), offsets.end() - 1);
  for (std::uint32_t v = 0; v < vertex_count; ++v) {
    const std::uint32_t key = key_of(v);
    if (key < list_count) items[fill[key]++] = v;
  }
  for (std::uint32_t k = 0; k < list_count; ++k) {
    std::sort(items.begin() + offsets[k], items.begin() + offsets[k + 1],
              [&](std::uint32_t a, std::uint32_t b) {
                const std::uint64_t wa = weight_of(a), wb = weight_of(b);
                if (wa != wb) return wa < wb;
                const std::uint32_t ga = group_of(a), gb = group_of(b);
                return ga != gb ? ga < gb : a < b;
              });
  }
}

}  // namespace

std::uint32_t EncodeGraphNode(TravelVertex v) {
  OOC_CHECK(v.submatrix < kMaxNodeSubmatrices && v.mesh_block <= kNoMeshBlock);
  return (v.submatrix << kNodeMeshBits) | v.mesh_block;
}

int TravelGraph::BlocksOf(std::uint32_t v, BlockId out[2]) const {
  const TravelVertex& t = vertices[v];
  out[0] = LightBlockId(submatrix_light_block[t.submatrix]);
  if (t.mesh_block == kNoMeshBlock) return 1;
  out[1] = MeshBlockId(t.mesh_block);
  return 2;
}

std::uint64_t TravelGraph::VertexBytes(std::uint32_t v) const {
  const TravelVertex& t = vertices[v];
  return LightBytesOfSubmatrix(t.submatrix) + MeshBytesOrZero(t.mesh_block);
}

std::uint64_t TravelGraph::EdgeWeight(std::uint32_t from, std::uint32_t to) const {
  const TravelVertex& a = vertices[from];
  const TravelVertex& b = vertices[to];
  std::uint64_t w = 0;
  const std::uint32_t lb = submatrix_light_block[b.submatrix];
  if (submatrix_light_block[a.submatrix] != lb) w += light_block_bytes[lb];
  if (a.mesh_block != b.mesh_block) w += MeshBytesOrZero(b.mesh_block);
  return w;
}

std::vector<TravelNeighbor> TravelGraph::Neighbors(std::uint32_t v) const {
  std::vector<TravelNeighbor> out;
  const TravelVertex& t = vertices[v];
  const std::uint32_t l = submatrix_light_block[t.submatrix];
  for (std::uint32_t i : SubmatricesOfLightBlock(l)) {
    for (std::uint32_t u : VerticesOfSubmatrix(i)) {
      if (u != v) out.push_back({u, EdgeWeight(v, u)});
    }
  }
  // A vertex sharing both blocks is on both lists: take the mesh list's only where the light
  // lists did not already give it.
  if (t.mesh_block != kNoMeshBlock) {
    for (std::uint32_t u : VerticesOfMeshBlock(t.mesh_block)) {
      if (u != v && submatrix_light_block[vertices[u].submatrix] != l) out.push_back({u, EdgeWeight(v, u)});
    }
  }
  std::sort(out.begin(), out.end(), [](const TravelNeighbor& a, const TravelNeighbor& b) {
    return a.weight != b.weight ? a.weight < b.weight : a.vertex < b.vertex;
  });
  return out;
}

std::uint64_t TravelGraph::TotalBlockBytes() const {
  std::uint64_t total = 0;
  for (std::uint32_t l = 0; l < light_block_count(); ++l)
    if (light_offsets[l + 1] > light_offsets[l]) total = SaturatingAdd(total, light_block_bytes[l]);
  for (std::uint32_t j = 0; j < mesh_block_count(); ++j)
    if (mesh_offsets[j + 1] > mesh_offsets[j]) total = SaturatingAdd(total, mesh_block_bytes[j]);
  return total;
}

TravelGraph BuildGraph(std::span<const TravelVertex> vertices,
                       std::vector<std::uint32_t> submatrix_light_block,
                       std::vector<std::uint64_t> light_block_bytes, std::vector<std::uint64_t> state_bytes,
                       std::vector<std::uint64_t> mesh_block_bytes) {
  if (state_bytes.size() != submatrix_light_block.size()) {
    ThrowBadInput("graph: " + std::to_string(state_bytes.size()) + " submatrix state sizes for " +
                  std::to_string(submatrix_light_block.size()) + " submatrices");
  }
  if (vertices.size() >= std::numeric_limits<std::uint32_t>::max() ||
      state_bytes.size() >= std::numeric_limits<std::uint32_t>::max() ||
      light_block_bytes.size() >= std::numeric_limits<std::uint32_t>::max()) {
    ThrowBadInput("graph: " + std::to_string(vertices.size()) + " vertices / " +
                  std::to_string(state_bytes.size()) + " submatrices / " +
                  std::to_string(light_block_bytes.size()) + " light blocks exceed 32-bit ids");
  }
  for (std::size_t i = 0; i < submatrix_light_block.size(); ++i) {
    if (submatrix_light_block[i] >= light_block_bytes.size()) {
      ThrowBadInput("graph: submatrix " + std::to_string(i) + " names light block " +
                    std::to_string(submatrix_light_block[i]) + " of " +
                    std::to_string(light_block_bytes.size()));
    }
  }
  if (mesh_block_bytes.size() > kNoMeshBlock) {
    ThrowResourceLimit("graph: " + std::to_string(mesh_block_bytes.size()) + " mesh blocks exceed the " +
                       std::to_string(kNoMeshBlock) +
                       " that a 13-bit graph node can name; raise --block-bytes");
  }
  CheckSizes(light_block_bytes, "light block");
  CheckSizes(state_bytes, "submatrix state");
  CheckSizes(mesh_block_bytes, "mesh block");

  TravelGraph g;
  g.vertices.assign(vertices.begin(), vertices.end());
  g.submatrix_light_block = std::move(submatrix_light_block);
  g.light_block_bytes = std::move(light_block_bytes);
  g.state_bytes = std::move(state_bytes);
  g.mesh_block_bytes = std::move(mesh_block_bytes);
  const std::uint32_t n = g.vertex_count();
  for (std::uint32_t v = 0; v < n; ++v) {
    const TravelVertex& t = g.vertices[v];
    if (t.submatrix >= g.submatrix_count()) {
      ThrowBadInput("graph: vertex " + std::to_string(v) + " names submatrix " + std::to_string(t.submatrix) +
                    " of " + std::to_string(g.submatrix_count()));
    }
    if (t.mesh_block != kNoMeshBlock && t.mesh_block >= g.mesh_block_count()) {
      ThrowBadInput("graph: vertex " + std::to_string(v) + " names mesh block " +
                    std::to_string(t.mesh_block) + " of " + std::to_string(g.mesh_block_count()));
    }
  }
  BuildCsr(
      g.submatrix_count(), n, [&](std::uint32_t v) { return g.vertices[v].submatrix; },
      [&](std::uint32_t v) { return g.MeshBytesOrZero(g.vertices[v].mesh_block); },
      [](std::uint32_t) { return 0u; }, g.submatrix_offsets, g.submatrix_vertices);
  BuildCsr(
      g.mesh_block_count(), n, [&](std::uint32_t v) { return g.vertices[v].mesh_block; },
      [&](std::uint32_t v) { return g.LightBytesOfSubmatrix(g.vertices[v].submatrix); },
      [&](std::uint32_t v) { return g.LightBlockOf(v); }, g.mesh_offsets, g.mesh_vertices);
  BuildCsr(
      g.light_block_count(), g.submatrix_count(), [&](std::uint32_t i) { return g.submatrix_light_block[i]; },
      [](std::uint32_t) { return std::uint64_t{0}; }, [](std::uint32_t) { return 0u; }, g.light_offsets,
      g.light_submatrices);
  for (std::uint32_t i = 0; i < g.submatrix_count(); ++i) {
    const auto list = g.VerticesOfSubmatrix(i);
    if (list.empty()) {
      ThrowBadInput("graph: submatrix " + std::to_string(i) +
                    " has no vertex, so its samples would never be shaded");
    }
    // Duplicates of (i, j) are adjacent after sorting by mesh block within the list.
    std::vector<std::uint32_t> meshes;
    meshes.reserve(list.size());
    for (std::uint32_t v : list) meshes.push_back(g.vertices[v].mesh_block);
    std::sort(meshes.begin(), meshes.end());
    const auto dup = std::adjacent_find(meshes.begin(), meshes.end());
    if (dup != meshes.end()) {
      ThrowBadInput("graph: the pair (submatrix " + std::to_string(i) + ", mesh block " +
                    (*dup == kNoMeshBlock ? std::string("none") : std::to_string(*dup)) +
                    ") appears more than once");
    }
  }
  return g;
}

TravelGraph BuildGraph(std::span<const TravelVertex> vertices, std::vector<std::uint64_t> submatrix_bytes,
                       std::vector<std::uint64_t> state_bytes, std::vector<std::uint64_t> mesh_block_bytes) {
  std::vector<std::uint32_t> own(submatrix_bytes.size());
  for (std::size_t i = 0; i < own.size(); ++i) own[i] = std::uint32_t(i);
  return BuildGraph(vertices, std::move(own), std::move(submatrix_bytes), std::move(state_bytes),
                    std::move(mesh_block_bytes));
}

std::uint64_t PathEdgeWeight(const TravelGraph& graph, std::span<const std::uint32_t> path) {
  std::uint64_t total = 0;
  for (std::size_t k = 0; k < path.size(); ++k) {
    OOC_CHECK(path[k] < graph.vertex_count());
    total =
        SaturatingAdd(total, k == 0 ? graph.VertexBytes(path[0]) : graph.EdgeWeight(path[k - 1], path[k]));
  }
  return total;
}

}  // namespace ooc::shade
