// The stats record of one render: RenderStats to JSON (schemas/stats.json) and the stats file.
#include "stats.h"

#include <fstream>

#include "host_budget.h"
#include "ooc/format/error.h"
#include "ooc/format/open_beneath.h"

namespace ooc::shade::detail {
namespace {

// The stats' names of the kernels: the paper's, and the resolve.
constexpr std::pair<const char*, const char*> kKernelNames[] = {{"lightcuts", "SAMPLELIGHTCUTS"},
                                                                {"cut_visibility", "VISIBILITYTEST"},
                                                                {"integrate", "INTEGRATE"},
                                                                {"resolve", "RESOLVE"}};

nlohmann::json KernelTimesJson(const RenderStats& s) {
  if (!s.timestamps) return nullptr;
  nlohmann::json j = nlohmann::json::object();
  for (const auto& [pipeline, name] : kKernelNames) {
    const auto it = s.kernel_times.find(pipeline);
    j[name] = it == s.kernel_times.end() ? 0.0 : it->second.seconds;
  }
  return j;
}

nlohmann::json DispatchesJson(const RenderStats& s) {
  nlohmann::json j = nlohmann::json::object();
  for (const auto& [pipeline, name] : kKernelNames) {
    const auto it = s.kernel_times.find(pipeline);
    j[name] = it == s.kernel_times.end() ? 0 : it->second.dispatches;
  }
  return j;
}

}  // namespace

nlohmann::json StatsJson(const RenderStats& s) {
  const std::optional<SimulationStats>& predicted = s.io.predicted.of(s.eviction);
  const double clamped = s.clamping.removed_luminance, kept = s.clamping.kept_luminance;
  nlohmann::json j;
  j["strategy"] = StrategyName(s.strategy);
  j["eviction"] = EvictionName(s.eviction);
  j["device_name"] = s.device_name;
  j["time_s"] = {{"total", s.time_s.total},     {"io_wait", s.time_s.io_wait},
                 {"compute", s.time_s.compute}, {"search", s.time_s.search},
                 {"io_busy", s.time_s.io_busy}, {"io_hidden_fraction", s.time_s.io_hidden_fraction},
                 {"setup", s.time_s.setup}};
  j["time_s"]["kernels"] = KernelTimesJson(s);
  // What the host spends per vertex around the kernels: recording, vkQueueSubmit, and waiting
  // for the batch (the wait includes the kernels' own time).
  const double per_vertex = s.vertices_visited ? 1.0 / s.vertices_visited : 0.0;
  j["time_s"]["host_per_vertex"] = {{"record", s.host.record_s * per_vertex},
                                    {"submit", s.host.submit_s * per_vertex},
                                    {"wait", s.host.wait_s * per_vertex}};
  j["io"] = {{"bytes_read", s.io.bytes_read},
             {"bytes_uploaded", s.io.bytes_uploaded},
             {"block_loads", s.io.block_loads},
             {"evictions", s.io.evictions},
             {"prefetched_vertices", s.io.prefetched_vertices},
             {"synchronous_vertices", s.io.synchronous_vertices},
             {"predicted_bytes", predicted ? nlohmann::json(predicted->bytes_loaded) : nlohmann::json()},
             {"scheduled_bytes", s.io.scheduled_bytes},
             {"predicted_bytes_by_eviction", PredictedBytesJson(s.io.predicted)},
             {"unique_bytes", s.io.unique_bytes},
             {"windows_unique_bytes", s.io.windows_unique_bytes},
             {"host_cache", HostCacheStatsJson(s.io.host_cache)}};

  j["io"]["host_cache"]["prepare_s"] = s.io.prepare_s;
  j["host"] = s.host_memory;
  j["device"] = {{"budget_bytes", s.device.budget_bytes},
                 {"peak_bytes", s.device.peak_bytes},
                 {"reserve_bytes", s.device.reserve_bytes},
                 {"min_budget_bytes", s.device.min_budget_bytes},
                 {"windows", s.device.windows},
                 {"window_samples", s.device.window_samples},
                 {"split_submatrices", s.device.split_submatrices}};
  j["validation_enabled"] = s.validation_enabled;
  j["validation_errors"] = s.validation_errors;
  j["graph"] = {{"vertices", s.graph.vertices},
                {"submatrices", s.graph.submatrices},
                {"mesh_blocks", s.graph.mesh_blocks},
                {"light_blocks", s.graph.light_blocks},
                {"scheduled_vertices", s.graph.scheduled_vertices},
                {"state_bytes", s.graph.state_bytes},
                {"cut_state", CutStateName(s.graph.cut_state)}};
  const auto& lc = s.lightcuts;
  j["lightcuts"] = {
      {"error", lc.error},
      {"exact", lc.exact},
      {"max_cut_size", lc.max_cut_size},
      {"mean_cut_size", lc.mean_cut_size},
      {"capped_cuts", lc.capped_cuts},
      {"cuts", lc.cuts},
      {"capped_fraction", lc.cuts ? double(lc.capped_cuts) / double(lc.cuts) : 0.0},
      {"max_capped_bound", lc.capped_cuts ? nlohmann::json(lc.max_capped_bound) : nlohmann::json()},
      {"error_bound_fraction",
       lc.error_bound_fraction ? nlohmann::json(*lc.error_bound_fraction) : nlohmann::json()}};
  j["rays"] = {{"shadow", s.shadow_rays}};
  j["work"] = {{"cut_refinements", s.work.cut_refinements},
               {"visibility_tests", s.work.visibility_tests},
               {"chunk_traversals", s.work.chunk_traversals},
               {"bvh_nodes_visited", s.work.bvh_nodes_visited},
               {"triangles_tested", s.work.triangles_tested}};
  j["clamping"] = {{"min_distance", s.clamping.min_distance},
                   {"min_distance_fraction", s.clamping.min_distance_fraction},
                   {"removed_luminance", clamped},
                   {"kept_luminance", kept},
                   {"removed_fraction", kept + clamped > 0 ? clamped / (kept + clamped) : 0.0},
                   {"compensation", s.clamping.compensation},
                   {"compensated", s.clamping.compensated},
                   {"compensation_why", s.clamping.compensation_why},
                   {"compensated_luminance", s.clamping.compensated_luminance},
                   {"compensated_fraction",
                    kept + clamped > 0 ? s.clamping.compensated_luminance / (kept + clamped) : 0.0}};
  j["effects"] = s.effects;
  j["kernels"] = {{"variant", s.kernel_variant},
                  {"visibility_invocations", s.visibility_invocations},
                  {"dispatches", DispatchesJson(s)},
                  {"batches", s.host.batches}};
  return j;
}

void WriteStatsFile(const std::filesystem::path& path, const nlohmann::json& stats) {
  CheckRegularOutput(path, "stats file");  // "DIR/" would leave DIR/.tmp behind
  const std::filesystem::path tmp = std::filesystem::path(path.string() + ".tmp");
  {
    std::ofstream f(tmp);
    f << stats.dump(2) << "\n";
    f.close();
    if (!f) {
      std::error_code ignored;
      std::filesystem::remove(tmp, ignored);
      ThrowWriteFailure(path.string() + ": cannot write the stats");
    }
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) {
    std::error_code ignored;
    std::filesystem::remove(tmp, ignored);
    ThrowWriteFailure(path.string() + ": " + ec.message());
  }
}

}  // namespace ooc::shade::detail
