// --host-budget: what shade holds on the host, counted, and the pool the host block cache gets.
//
// Counted against the budget (each item its own line in the stats' "host.fixed"): everything
// that grows with the scene or the image and lives for the whole render — the view (its surface
// samples, submatrix records, texture colours), the materials, the graph file, the manifest,
// the archive's index, the travel graphs of the view and of its windows, the windows' pixel
// lists, the frame's framebuffer and per-sample accumulators (with one window's readback), the
// outputs' buffers (the EXR's RGB, the AOV layers, the PNG), the upload staging (where the
// device is not host-visible) and the I/O thread's scratch for preparing one chunk. The rest of
// the budget is the host block cache's pool (host_block_cache.h): blocks in flight and kept.
//
// Not counted (the stated constant): the program, its libraries, the Vulkan driver and its
// compiled pipelines, thread stacks, the allocator's slack. And on a device whose memory is the
// host's (lavapipe, integrated GPUs) the device budget's allocations are in the RSS too.
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <utility>
#include <vector>

#include "ooc/shade/render/render_options.h"
#include "prepared_view.h"

namespace ooc::shade::detail {

struct HostFootprint {
  std::uint64_t budget_bytes = 0;                            // --host-budget; 0 = none
  std::vector<std::pair<std::string, std::uint64_t>> fixed;  // named, in the order above
  std::uint64_t fixed_bytes = 0;
  // The most a vertex's blocks hold in flight at once (HostBlockCost::in_flight_bytes, its light
  // and mesh block): the pool can never be smaller.
  std::uint64_t largest_vertex_bytes = 0;
  std::uint64_t min_budget_bytes = 0;  // fixed + largest vertex
  std::uint64_t cache_bytes = 0;       // the pool: budget - fixed (0 without a budget)
};

// Counts `p` (after its windows and graphs are built) for options.host_budget. Throws
// ooc::Error kResourceLimit naming the least budget when the budget is below it.
HostFootprint CountHostFootprint(const PreparedView& p, const RenderOptions& options);

// The stats' and plan's "host": budget, fixed (items and total), min_budget_bytes, cache_bytes.
nlohmann::json HostFootprintJson(const HostFootprint& f);

// The stats' "io.host_cache": budget_bytes, hits, misses, bytes_from_disk, evictions, deferred,
// peak_bytes.
nlohmann::json HostCacheStatsJson(const HostCacheStats& s);

// The process's peak resident set (getrusage ru_maxrss), in bytes.
std::uint64_t PeakRssBytes();

}  // namespace ooc::shade::detail
