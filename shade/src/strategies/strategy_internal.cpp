// The strategies' shared internals (strategy_internal.h): the generator, the simulator options
// and unvisited_list.
#include "strategy_internal.h"

#include <algorithm>
#include <numeric>

#include "ooc/format/error.h"

namespace ooc::shade {
namespace detail {

std::uint64_t NextRandom(std::uint64_t& state) {
  std::uint64_t z = (state += 0x9E3779B97F4A7C15ull);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

double NextUnit(std::uint64_t& state) { return double(NextRandom(state) >> 11) * 0x1.0p-53; }

BufferSimulatorOptions SimulatorOptions(const StrategyParams& params) {
  BufferSimulatorOptions o = params.buffer;
  if (o.budget_bytes == 0) o.budget_bytes = std::numeric_limits<std::uint64_t>::max();
  return o;
}

BufferSimulatorOptions SearchSimulatorOptions(const StrategyParams& params) {
  BufferSimulatorOptions o = SimulatorOptions(params);
  o.eviction = Eviction::kLru;
  return o;
}

std::vector<std::uint32_t> VerticesByBytes(const TravelGraph& graph) {
  const std::uint32_t n = graph.vertex_count();
  std::vector<std::uint64_t> bytes(n);
  for (std::uint32_t v = 0; v < n; ++v) bytes[v] = graph.VertexBytes(v);
  std::vector<std::uint32_t> order(n);
  std::iota(order.begin(), order.end(), 0u);
  std::sort(order.begin(), order.end(), [&](std::uint32_t a, std::uint32_t b) {
    return bytes[a] != bytes[b] ? bytes[a] < bytes[b] : a < b;
  });
  return order;
}

UnvisitedList::UnvisitedList(const TravelGraph& graph, std::uint64_t seed)
    : graph_(graph),
      live_(graph.vertex_count()),
      position_(graph.vertex_count()),
      submatrix_cursor_(graph.submatrix_offsets.begin(), graph.submatrix_offsets.end() - 1),
      mesh_cursor_(graph.mesh_offsets.begin(), graph.mesh_offsets.end() - 1),
      rng_state_(seed) {
  for (std::uint32_t v = 0; v < graph.vertex_count(); ++v) live_[v] = position_[v] = v;
}

void UnvisitedList::Remove(std::uint32_t v) {
  OOC_CHECK(v < position_.size() && position_[v] != kVisited);
  const std::uint32_t at = position_[v];
  const std::uint32_t last = live_.back();
  live_[at] = last;
  position_[last] = at;
  live_.pop_back();
  position_[v] = kVisited;
}

std::uint32_t UnvisitedList::Random() {
  if (live_.empty()) return kNone;
  // Multiply-shift maps 32 random bits onto [0, n) without a modulo's division.
  const std::uint64_t r = NextRandom(rng_state_) >> 32;
  return live_[std::size_t((r * live_.size()) >> 32)];
}

std::uint32_t UnvisitedList::ShortestEdgeInSubmatrix(std::uint32_t i) {
  std::uint32_t& c = submatrix_cursor_[i];
  const std::uint32_t end = graph_.submatrix_offsets[i + 1];
  // Visited entries never become unvisited again, so the cursor only moves forward.
  while (c < end && visited(graph_.submatrix_vertices[c])) ++c;
  return c < end ? graph_.submatrix_vertices[c] : kNone;
}

std::uint32_t UnvisitedList::ShortestEdgeInMeshBlock(std::uint32_t j) {
  if (j == kNoMeshBlock) return kNone;
  std::uint32_t& c = mesh_cursor_[j];
  const std::uint32_t end = graph_.mesh_offsets[j + 1];
  while (c < end && visited(graph_.mesh_vertices[c])) ++c;
  return c < end ? graph_.mesh_vertices[c] : kNone;
}

}  // namespace detail
}  // namespace ooc::shade
