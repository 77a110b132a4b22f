// Graphs, checks and a null backend shared by the strategy tests (strategy_*_test.cpp,
// eviction_test.cpp).
#pragma once

#include <algorithm>
#include <cstdint>
#include <random>
#include <set>
#include <vector>

#include "ooc/shade/core/scheduler.h"
#include "ooc/shade/core/travel_graph.h"

namespace ooc::shade::testing {

// Random vertices, shuffled: each submatrix gets 1..max_degree distinct mesh blocks anywhere, or
// (one time in 16) the single vertex (i, kNoMeshBlock). The callers draw the block sizes next
// from the same generator.
inline std::vector<TravelVertex> RandomVertices(std::uint32_t submatrices, std::uint32_t mesh_blocks,
                                                std::uint32_t max_degree, std::mt19937& rng) {
  std::vector<TravelVertex> vertices;
  for (std::uint32_t i = 0; i < submatrices; ++i) {
    if (rng() % 16 == 0) {
      vertices.push_back({i, kNoMeshBlock});
      continue;
    }
    const std::uint32_t degree = 1 + rng() % max_degree;
    std::set<std::uint32_t> meshes;
    while (meshes.size() < std::min(degree, mesh_blocks)) meshes.insert(rng() % mesh_blocks);
    for (std::uint32_t j : meshes) vertices.push_back({i, j});
  }
  std::shuffle(vertices.begin(), vertices.end(), rng);
  return vertices;
}

// Submatrices over mesh blocks "near" them (as Morton-ordered chunks give), some without any.
// With share > 1, runs of about `share` consecutive submatrices read one light block (as
// PARTITIONMATRIX's sample splits against one light subtree give); else each has its own.
inline TravelGraph CoherentGraph(std::uint32_t submatrices, std::uint32_t mesh_blocks, std::uint32_t degree,
                                 std::uint32_t seed, std::uint64_t state_bytes = 50,
                                 std::uint32_t share = 1) {
  std::mt19937 rng(seed);
  std::vector<TravelVertex> vertices;
  for (std::uint32_t i = 0; i < submatrices; ++i) {
    if (rng() % 16 == 0) {
      vertices.push_back({i, kNoMeshBlock});
      continue;
    }
    std::set<std::uint32_t> js;
    const std::uint32_t d = 1 + rng() % degree;
    const std::uint32_t centre = i * mesh_blocks / submatrices;
    while (js.size() < std::min(d, mesh_blocks)) js.insert((centre + rng() % (2 * degree)) % mesh_blocks);
    for (std::uint32_t j : js) vertices.push_back({i, j});
  }
  std::shuffle(vertices.begin(), vertices.end(), rng);
  std::vector<std::uint64_t> sub(submatrices), state(submatrices), mesh(mesh_blocks);
  for (auto& b : sub) b = 100 + rng() % 400;
  for (auto& b : state) b = state_bytes + rng() % (state_bytes + 1);
  for (auto& b : mesh) b = 500 + rng() % 1500;
  if (share <= 1) return BuildGraph(vertices, sub, state, mesh);
  std::vector<std::uint32_t> light_of(submatrices);
  std::uint32_t l = 0;
  for (std::uint32_t i = 0; i < submatrices; ++i) {
    if (i > 0 && rng() % share == 0) ++l;
    light_of[i] = l;
  }
  sub.resize(l + 1);
  for (auto& b : sub) b *= share;  // a light block holds the subtree its submatrices split
  return BuildGraph(vertices, light_of, sub, state, mesh);
}

// The scheduler's device side, reduced to what comparing it with the simulator needs.
class NullBackend : public ShadingBackend {
 public:
  std::uint64_t BeginLoad(BlockId, std::uint64_t) override { return next_ += 64; }
  void WaitLoaded(BlockId) override {}
  void Free(BlockId) override {}
  void AllocateState(std::uint32_t, std::uint64_t) override {}
  void FreeState(std::uint32_t) override {}
  void Visit(std::uint32_t, bool, bool) override {}

 private:
  std::uint64_t next_ = 0;
};

inline bool IsPermutation(const TravelGraph& g, const std::vector<std::uint32_t>& path) {
  if (path.size() != g.vertex_count()) return false;
  std::vector<bool> seen(g.vertex_count(), false);
  for (std::uint32_t v : path) {
    if (v >= g.vertex_count() || seen[v]) return false;
    seen[v] = true;
  }
  return true;
}

// 10^5 vertices: 25,000 submatrices of 4 vertices each over 8,000 mesh blocks, spatially coherent
// (mesh blocks near the submatrix's position, as Morton-ordered chunks give).
inline TravelGraph HundredThousandVertexGraph() {
  std::mt19937 rng(3);
  std::vector<TravelVertex> vertices;
  const std::uint32_t submatrices = 25000, meshes = 8000;
  for (std::uint32_t i = 0; i < submatrices; ++i) {
    std::set<std::uint32_t> js;
    while (js.size() < 4) js.insert((i * meshes / submatrices + rng() % 64) % meshes);
    for (std::uint32_t j : js) vertices.push_back({i, j});
  }
  std::vector<std::uint64_t> sub(submatrices), state(submatrices, 64), mesh(meshes);
  for (auto& b : sub) b = 1000 + rng() % 100000;
  for (auto& b : mesh) b = 1000 + rng() % 100000;
  return BuildGraph(vertices, sub, state, mesh);
}

}  // namespace ooc::shade::testing
