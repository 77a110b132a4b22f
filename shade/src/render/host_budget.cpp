// --host-budget: shade's host memory counted (host_budget.h).
#include "host_budget.h"

#include <sys/resource.h>

#include <algorithm>

#include "clamp_compensation.h"
#include "ooc/format/error.h"
#include "ooc/format/units.h"
#include "ooc/shade/shading/vulkan_shading_backend.h"
#include "shading_layout.glsl"

namespace ooc::shade::detail {
namespace {

template <typename T>
std::uint64_t Bytes(const std::vector<T>& v) {
  return std::uint64_t(v.capacity()) * sizeof(T);
}

std::uint64_t GraphBytes(const TravelGraph& g) {
  return Bytes(g.vertices) + Bytes(g.submatrix_offsets) + Bytes(g.submatrix_vertices) +
         Bytes(g.mesh_offsets) + Bytes(g.mesh_vertices) + Bytes(g.light_offsets) +
         Bytes(g.light_submatrices) + Bytes(g.submatrix_light_block) + Bytes(g.light_block_bytes) +
         Bytes(g.state_bytes) + Bytes(g.mesh_block_bytes);
}

std::string Size(std::uint64_t b) { return FormatBytes(b) + " (" + std::to_string(b) + " B)"; }

}  // namespace

HostFootprint CountHostFootprint(const PreparedView& p, const RenderOptions& o) {
  HostFootprint f;
  f.budget_bytes = o.host_budget;
  const OpenedView& v = p.opened;
  const std::uint64_t pixels = std::uint64_t(v.view.width) * v.view.height;
  const std::uint64_t samples = v.view.samples.size();
  auto add = [&](const char* name, std::uint64_t bytes) { f.fixed.emplace_back(name, bytes); };
  add("view", Bytes(v.view.samples) + Bytes(v.view.submatrices) + Bytes(v.view.texture_color));
  add("materials", Bytes(v.materials));
  add("graph", Bytes(v.graph.submatrix_data) + Bytes(v.graph.submatrix_index) + Bytes(v.graph.mesh_data) +
                   Bytes(v.graph.mesh_index));
  // nlohmann::json's tree: its text's size, doubled for the nodes and strings (an estimate; the
  // manifest is kilobytes where the view is megabytes).
  add("manifest", 2 * std::uint64_t(v.manifest.dump().size()));
  std::uint64_t blocks = 0;
  for (const auto& m : v.mesh_block_entries) blocks += Bytes(m);
  add("archive_index",
      std::uint64_t(v.archive.entries().size()) * sizeof(ChunkEntry) + Bytes(v.light_block_entry) + blocks);
  std::uint64_t graphs = GraphBytes(p.travel), window_lists = 0, window_pixels = 0, window_samples = 0;
  for (const SampleWindow& w : p.windows) {
    graphs += p.windows.size() > 1 ? GraphBytes(w.travel) : 0;  // one window's graph is the view's
    window_lists += Bytes(w.pixels) + Bytes(w.passes.list) + Bytes(w.passes.state_bytes);
    window_pixels = std::max<std::uint64_t>(window_pixels, w.pixels.empty() ? pixels : w.pixels.size());
    window_samples = std::max<std::uint64_t>(window_samples, w.sample_count);
  }
  add("travel_graphs", graphs);
  add("windows", window_lists + Bytes(p.passes.list) + Bytes(p.passes.state_bytes));
  // ResolvedView: the frame's RGB floats and every sample's accumulator, and one window's.
  add("framebuffer", pixels * 12 + samples * sizeof(layout::SampleAccum));
  add("resolve_readback", window_pixels * 12 + window_samples * sizeof(layout::SampleAccum));
  // The EXR's RGB (floats at most), the AOV layers (9 lighting planes, cut size, error bound), the
  // PNG's bytes.
  add("outputs", pixels * (12 + (o.aovs ? 11 * 4 : 0) + (o.png.empty() ? 0 : 3)));
  // The clamp compensation's per-pixel arrays, where it can run (clamp_compensation.h).
  if (ClampCompensationMayRun(o.clamp_compensation, ArchiveBounceCount(v.manifest), bool(p.shard)))
    add("clamp_compensation", pixels * kClampCompensationBytesPerPixel);
  // Two uploaders (the resident buffers', the backend's), 16 MiB of staging each, allocated on
  // the first upload to memory the host cannot map.
  add("upload_staging", p.resident.samples.host_visible() ? 0 : 2 * (std::uint64_t{16} << 20));
  // The I/O thread prepares one block at a time, one chunk after the other: the chunk's decoded
  // copy and its collapsed nodes, and the block's arrays growing (up to twice their size before
  // PrepareBlock trims them).
  const std::vector<HostBlockCost> costs =
      HostBlockCosts(v.archive, v.light_block_entry, v.mesh_block_entries);
  std::uint64_t largest_payload = 0, largest_kept = 0;
  for (std::size_t e : v.light_block_entry)
    largest_payload = std::max(largest_payload, v.archive.PayloadBytes(e));
  for (const auto& m : v.mesh_block_entries)
    for (std::size_t e : m) largest_payload = std::max(largest_payload, v.archive.PayloadBytes(e));
  for (std::size_t k = v.light_block_entry.size(); k < costs.size(); ++k)
    largest_kept = std::max(largest_kept, costs[k].kept_bytes);
  add("prepare_scratch", 2 * largest_payload + largest_kept);
  for (const auto& item : f.fixed) f.fixed_bytes += item.second;

  const std::uint32_t light_blocks = std::uint32_t(v.light_block_entry.size());
  for (const SampleWindow& w : p.windows)
    for (std::uint32_t k = 0; k < w.travel.vertex_count(); ++k) {
      BlockId ids[2];
      const int n = w.travel.BlocksOf(k, ids);
      std::uint64_t need = 0;
      for (int i = 0; i < n; ++i) need += costs[HostBlockKey(ids[i], light_blocks)].in_flight_bytes;
      f.largest_vertex_bytes = std::max(f.largest_vertex_bytes, need);
    }
  f.min_budget_bytes = f.fixed_bytes + f.largest_vertex_bytes;
  if (f.budget_bytes == 0) return f;
  if (f.budget_bytes < f.min_budget_bytes) {
    std::string items;
    for (const auto& item : f.fixed)
      if (item.second > 0) items += (items.empty() ? "" : ", ") + item.first + " " + FormatBytes(item.second);
    ThrowResourceLimit(
        "host budget " + Size(f.budget_bytes) + " is below the " + Size(f.min_budget_bytes) +
        " this render needs: " + Size(f.fixed_bytes) + " held throughout (" + items + ") and " +
        Size(f.largest_vertex_bytes) +
        " for the largest vertex's blocks in flight (read and prepared); raise --host-budget to " +
        "at least " + Size(f.min_budget_bytes));
  }
  f.cache_bytes = f.budget_bytes - f.fixed_bytes;
  return f;
}

nlohmann::json HostFootprintJson(const HostFootprint& f) {
  nlohmann::json items = nlohmann::json::object();
  for (const auto& item : f.fixed) items[item.first] = item.second;
  return {{"budget_bytes", f.budget_bytes},
          {"fixed_bytes", f.fixed_bytes},
          {"fixed", items},
          {"largest_vertex_bytes", f.largest_vertex_bytes},
          {"min_budget_bytes", f.min_budget_bytes},
          {"cache_bytes", f.cache_bytes}};
}

nlohmann::json HostCacheStatsJson(const HostCacheStats& s) {
  return {{"budget_bytes", s.budget_bytes},
          {"hits", s.hits},
          {"misses", s.misses},
          {"bytes_from_disk", s.bytes_from_disk},
          {"evictions", s.evictions},
          {"deferred", s.deferred},
          {"peak_bytes", s.peak_bytes}};
}

std::uint64_t PeakRssBytes() {
  rusage u{};
  if (getrusage(RUSAGE_SELF, &u) != 0) return 0;
  return std::uint64_t(u.ru_maxrss) * 1024;  // kilobytes on Linux
}

}  // namespace ooc::shade::detail
