// Render and Plan: OUTOFCORESHADING for one view (the paper's Algorithm 3) as a sequence of stages.
//
// Render: PreparedView (open the view, budget, passes, resident buffers, BUILDGRAPH), then
// SEARCHTRAVELPATH, the scheduler over the Vulkan backend, RESOLVE, the images and the stats.
// Plan shares PreparedView and hands its travel graph to PlanRecord (plan.h).
#include "ooc/shade/render/render.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numeric>

#include "clamp_compensation.h"
#include "host_budget.h"
#include "ooc/format/error.h"
#include "ooc/format/log.h"
#include "ooc/format/open_beneath.h"
#include "ooc/format/units.h"
#include "ooc/shade/core/block_residency.h"
#include "ooc/shade/core/host_block_cache.h"
#include "ooc/shade/core/scheduler.h"
#include "ooc/shade/render/min_distance.h"
#include "ooc/shade/strategies/plan.h"
#include "outputs.h"
#include "prepared_view.h"
#include "resolve.h"
#include "shard_image.h"
#include "stats.h"

namespace ooc::shade {
namespace {

using Clock = std::chrono::steady_clock;
using detail::PreparedView;

double Since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

// The diagonal of the samples' bounding box: the scene's size as the camera sees it.
float SampleExtent(const ViewChunk& view) {
  if (view.samples.empty()) return 0;
  float lo[3] = {3e38f, 3e38f, 3e38f}, hi[3] = {-3e38f, -3e38f, -3e38f};
  for (const auto& s : view.samples)
    for (int k = 0; k < 3; ++k) {
      lo[k] = std::min(lo[k], s.position[k]);
      hi[k] = std::max(hi[k], s.position[k]);
    }
  return std::sqrt((hi[0] - lo[0]) * (hi[0] - lo[0]) + (hi[1] - lo[1]) * (hi[1] - lo[1]) +
                   (hi[2] - lo[2]) * (hi[2] - lo[2]));
}

// The archive's VPL count (the manifest's scene.vpls; 0 where it has none).
std::uint64_t ArchiveVplCount(const nlohmann::json& manifest) {
  const auto scene = manifest.find("scene");
  if (scene == manifest.end() || !scene->is_object()) return 0;
  const auto vpls = scene->find("vpls");
  return vpls != scene->end() && vpls->is_number_unsigned() ? vpls->get<std::uint64_t>() : 0;
}

struct SearchedPath {
  std::vector<std::uint32_t> path;
  Strategy strategy = Strategy::kAuto;  // the one that ran, auto resolved
  double search_s = 0;
  // What the buffer simulator predicts the path loads under each eviction (the stats give the
  // other eviction's too); nullopt where the scheduler will reject the path.
  PredictionByEviction predicted;
};

// SEARCHTRAVELPATH with --strategy over one window's travel graph, judged by the simulator at
// the render's budget and reserve, from the blocks the previous window left (`carried`).
SearchedPath SearchPath(const PreparedView& p, const TravelGraph& travel, const RenderOptions& o,
                        CarriedByEviction& carried) {
  const auto t = Clock::now();
  SearchedPath r;
  if (travel.vertex_count() == 0) {  // a shard with no submatrix (more shards than submatrices)
    r.strategy = ParseStrategy(o.strategy) == Strategy::kAuto ? Strategy::kNaive1 : ParseStrategy(o.strategy);
    r.predicted = PredictPathByEviction(travel, r.path, p.strategy_params.buffer, &carried);
    return r;
  }
  r.path = SearchTravelPath(travel, ParseStrategy(o.strategy), p.strategy_params, &r.strategy);
  r.search_s = Since(t);
  r.predicted = PredictPathByEviction(travel, r.path, p.strategy_params.buffer, &carried);
  return r;
}

// The windows' predictions summed: loads, evictions and bytes add up, the peak is the largest;
// rejected (nullopt) where any window's path is.
std::optional<SimulationStats> AddPrediction(const std::optional<SimulationStats>& a,
                                             const std::optional<SimulationStats>& b) {
  if (!a || !b) return std::nullopt;
  SimulationStats s;
  s.loads = a->loads + b->loads;
  s.evictions = a->evictions + b->evictions;
  s.bytes_loaded = a->bytes_loaded + b->bytes_loaded;
  s.peak_bytes = std::max(a->peak_bytes, b->peak_bytes);
  return s;
}

void AddSearched(SearchedPath& into, const SearchedPath& w, bool first) {
  into.strategy = w.strategy;
  into.search_s += w.search_s;
  if (first) {
    into.predicted = w.predicted;
  } else {
    into.predicted.min = AddPrediction(into.predicted.min, w.predicted.min);
    into.predicted.lru = AddPrediction(into.predicted.lru, w.predicted.lru);
  }
}

void AddSchedulerStats(SchedulerStats& into, const SchedulerStats& w) {
  ResidencyStats& r = into.residency;
  r.loads += w.residency.loads;
  r.evictions += w.residency.evictions;
  r.bytes_loaded += w.residency.bytes_loaded;
  r.current_bytes = w.residency.current_bytes;
  r.peak_bytes = std::max(r.peak_bytes, w.residency.peak_bytes);
  r.state_allocations += w.residency.state_allocations;
  r.live_states = w.residency.live_states;
  r.peak_live_states = std::max(r.peak_live_states, w.residency.peak_live_states);
  into.vertices_visited += w.vertices_visited;
  into.synchronous_vertices += w.synchronous_vertices;
  into.prefetched_vertices += w.prefetched_vertices;
  into.total_s += w.total_s;
  into.io_wait_s += w.io_wait_s;
  into.compute_s += w.compute_s;
  into.io_busy_s = w.io_busy_s;  // the backend's I/O thread counts across windows
  into.io_hidden_fraction =
      into.io_busy_s > 0 ? std::clamp(1.0 - into.io_wait_s / into.io_busy_s, 0.0, 1.0) : 0.0;
}

struct Shaded {
  SchedulerStats scheduler;
  std::map<std::string, KernelTime> kernel_times;
  bool timestamps = false;
  BatchHostTimes host;
  WorkCounts work;
  std::uint64_t bytes_read = 0, bytes_uploaded = 0;
  const char* variant = "";  // the kernels that ran
  const char* visibility_invocations = "";
  float min_distance = 0;           // the geometry-term bound (min_distance.h)
  float min_distance_fraction = 0;  // ... as a fraction of the samples' extent
  double setup_s = 0;  // creating the backend: the kernels' pipelines (the driver's compile), buffers
  detail::HostFootprint host_memory;
  HostCacheStats host_cache;
  double prepare_s = 0;  // the I/O thread preparing blocks read from disk
};

// OUTOFCORESHADING window by window: each window's samples are loaded into the resident
// buffers, its travel path searched, the scheduler walks it over the Vulkan backend (which loads
// each vertex's blocks and runs SAMPLELIGHTCUTS, VISIBILITYTEST and INTEGRATE into the
// accumulators), and RESOLVE adds the window's part of the frame to `resolved`.
Shaded Shade(PreparedView& p, const RenderOptions& o, SearchedPath& searched,
             detail::ResolvedView& resolved) {
  Shaded r;
  r.host_memory = detail::CountHostFootprint(p, o);  // --host-budget: fails here, before any block loads
  r.min_distance_fraction =
      o.min_distance > 0 ? o.min_distance : MinDistanceFraction(ArchiveVplCount(p.opened.manifest));
  r.min_distance = r.min_distance_fraction * SampleExtent(p.opened.view);
  ShadingSetup setup;
  setup.context = &p.context;
  setup.budget = &p.budget;
  setup.archive = &p.opened.archive;
  setup.view = &p.opened.view;
  setup.passes = p.passes.list;  // the pipelines are sized for every pass; SetWindow follows
  setup.light_block_entry = p.opened.light_block_entry;
  setup.mesh_block_entries = p.opened.mesh_block_entries;
  setup.samples = &p.resident.samples;
  setup.materials = &p.resident.materials;
  setup.accum = &p.resident.accum;
  setup.exact = o.exact;
  setup.cut_scratch = p.resident.cut_scratch ? &p.resident.cut_scratch : nullptr;
  setup.glossy = p.effects.glossy;
  setup.texture_color = p.resident.texture_color ? &p.resident.texture_color : nullptr;
  setup.error = o.error;
  setup.min_distance2 = r.min_distance * r.min_distance;
  setup.error_bound = o.aovs;  // the error_bound layer
  // A render that can be cancelled (a service job) checks between slices of each vertex's
  // VISIBILITYTEST, so a cancel waits for a slice (about 0.1 s), not for the whole vertex.
  if (o.cancelled)
    setup.between_slices = [&o] {
      if (o.cancelled()) throw RenderCancelled();
    };
  setup.visibility_per_sample = o.visibility_per_sample;
  setup.host_cache_bytes = r.host_memory.cache_bytes;
  setup.host_eviction = o.eviction;
  const auto setup_start = Clock::now();
  VulkanShadingBackend backend(setup);
  r.setup_s = Since(setup_start);
  std::uint32_t total = 0, before = 0;
  for (const detail::SampleWindow& w : p.windows) total += w.travel.vertex_count();
  Progress bar("shading", total);
  const ViewChunk& view = p.opened.view;
  resolved.rgb.assign(std::size_t(view.width) * view.height * 3, 0.0f);
  resolved.accum.resize(view.samples.size());
  // The blocks a window ends with stay on the device for the next (the windows share the view's
  // block ids and sizes): its scheduler starts from them, and so does the simulator's prediction.
  std::vector<CarriedBlock> carried;
  CarriedByEviction carried_predicted;
  for (std::size_t k = 0; k < p.windows.size(); ++k) {
    const detail::SampleWindow& w = p.windows[k];
    if (p.windows.size() > 1)
      LoadWindow(p.context, p.resident, view, w.sample_first, w.sample_count, w.pixels);
    else
      LoadWindow(p.context, p.resident, view, 0, w.sample_count, {});
    SearchedPath found = SearchPath(p, w.travel, o, carried_predicted);
    AddSearched(searched, found, k == 0);
    SchedulerOptions sopt;
    sopt.budget_bytes = p.budget.budget_bytes();
    sopt.reserve_bytes = p.reserve_bytes;
    sopt.max_prefetch_vertices = p.strategy_params.buffer.max_prefetch_vertices;  // as the simulator
    sopt.eviction = o.eviction;
    sopt.progress = [&](std::uint32_t done, std::uint32_t) {
      bar.Set(before + done);
      // serve's hooks (render_options.h): progress for GET /v1/jobs/{id}, and the cancel check.
      if (o.progress) o.progress(total ? double(before + done) / total : 1.0);
      if (o.cancelled && o.cancelled()) throw RenderCancelled();
    };
    sopt.resident = std::move(carried);
    // The host cache evicts by the window's loads, which the scheduler fixes (a dry run from the
    // same resident blocks).
    backend.SetWindow(
        w.passes.list, &w.travel,
        r.host_memory.cache_bytes ? ScheduledLoads(w.travel, found.path, sopt) : std::vector<BlockId>{});
    Scheduler scheduler(w.travel, std::move(found.path), backend, std::move(sopt));
    AddSchedulerStats(r.scheduler, scheduler.Run());
    carried = scheduler.residency().ResidentBlocks();
    before += w.travel.vertex_count();
    AddWindow(resolved, detail::Resolve(p, w), w);
    // Its samples' clamped light into their pixels while the accumulators are on the device.
    if (p.compensation)
      p.compensation->GatherWindow(p.resident, p.windows.size() > 1
                                                   ? std::uint64_t(w.pixels.size())
                                                   : std::uint64_t(view.width) * view.height);
  }
  bar.Finish();
  r.work = backend.ReadWorkCounts();
  r.kernel_times = backend.timer().totals();
  r.timestamps = backend.timer().supported();
  r.host = backend.host_times();
  r.bytes_read = backend.bytes_read();
  r.bytes_uploaded = backend.bytes_uploaded();
  r.variant = backend.variant();
  r.visibility_invocations = backend.visibility_per_sample() ? "sample" : "entry";
  r.host_cache = backend.host_cache_stats();
  r.prepare_s = backend.prepare_seconds();
  return r;
}

// The stats record from what the stages measured.
detail::RenderStats CollectStats(const RenderOptions& o, const PreparedView& p, const SearchedPath& searched,
                                 const Shaded& shaded, const detail::ResolvedView& resolved,
                                 const detail::SampleTotals& totals, double total_s) {
  const SchedulerStats& ss = shaded.scheduler;
  detail::RenderStats s;
  s.kernel_times = shaded.kernel_times;
  if (resolved.kernel.dispatches) s.kernel_times["resolve"] = resolved.kernel;
  s.timestamps = shaded.timestamps;
  s.host = shaded.host;
  s.vertices_visited = ss.vertices_visited;
  s.work = shaded.work;
  s.strategy = searched.strategy;
  s.eviction = o.eviction;
  s.device_name = p.context.device_info().name;
  s.time_s = {total_s,      ss.io_wait_s,          ss.compute_s,  searched.search_s,
              ss.io_busy_s, ss.io_hidden_fraction, shaded.setup_s};
  s.io.bytes_read = shaded.bytes_read;
  s.io.bytes_uploaded = shaded.bytes_uploaded;
  s.io.block_loads = ss.residency.loads;
  s.io.evictions = ss.residency.evictions;
  s.io.prefetched_vertices = ss.prefetched_vertices;
  s.io.synchronous_vertices = ss.synchronous_vertices;
  s.io.predicted = searched.predicted;
  s.io.scheduled_bytes = ss.residency.bytes_loaded;
  // The compulsory I/O: every block once, as the windows hand their blocks on (the view's
  // graph); the windows' own summed (what windows starting empty would read at the least); and
  // the least budget any of them needs (one window: the view's).
  s.io.unique_bytes = p.travel.TotalBlockBytes();
  s.io.windows_unique_bytes = 0;
  std::uint64_t min_budget = 0;
  for (const detail::SampleWindow& w : p.windows) {
    s.io.windows_unique_bytes += w.travel.TotalBlockBytes();
    min_budget = std::max(min_budget, BlockResidency::LargestVertexNeed(w.travel, p.reserve_bytes));
  }
  s.device = {p.budget.budget_bytes(), p.budget.peak_bytes(), p.reserve_bytes,    min_budget,
              p.windows.size(),        p.window_capacity,     p.split_submatrices};
  s.validation_enabled = p.context.validation_enabled();
  s.validation_errors = p.context.validation_error_count();
  const std::vector<std::uint64_t>& states = p.passes.state_bytes;
  s.graph = {p.opened.graph.vertex_count(),
             p.opened.graph.submatrix_count,
             p.opened.graph.mesh_block_count,
             p.opened.light_block_entry.size(),
             p.travel.vertex_count(),
             std::accumulate(states.begin(), states.end(), std::uint64_t{0}),
             o.cut_state};
  const double mean_cut_size = totals.cuts > 0 ? totals.cut_size_sum / totals.cuts : 0.0;
  s.lightcuts.error = o.exact ? 0.0 : o.error;
  s.lightcuts.exact = o.exact;
  s.lightcuts.max_cut_size = p.max_cut;
  s.lightcuts.mean_cut_size = mean_cut_size;
  s.lightcuts.capped_cuts = shaded.work.capped_cuts;
  s.lightcuts.cuts = std::uint64_t(totals.cuts);
  s.lightcuts.max_capped_bound = shaded.work.max_capped_bound;
  if (o.aovs && totals.luminance > 0)
    s.lightcuts.error_bound_fraction = totals.error_bound / totals.luminance;
  s.shadow_rays = std::uint64_t(totals.shadow_rays);
  s.clamping = {shaded.min_distance, shaded.min_distance_fraction, totals.clamped_luminance,
                totals.luminance};
  s.effects = p.effects.report;
  s.kernel_variant = shaded.variant;
  s.visibility_invocations = shaded.visibility_invocations;
  s.io.host_cache = shaded.host_cache;
  s.io.prepare_s = shaded.prepare_s;
  s.host_memory = detail::HostFootprintJson(shaded.host_memory);
  s.host_memory["peak_rss_bytes"] = detail::PeakRssBytes();
  return s;
}

// The kernels' dispatches and invocations a render of `p` will launch (what `plan` shows next to
// the I/O): SAMPLELIGHTCUTS once per pass (at every vertex with recomputed cuts), one sample
// per invocation; VISIBILITYTEST once per vertex with a mesh block, one (sample, cut entry) per
// invocation; INTEGRATE once per pass. They do not depend on the travel path.
nlohmann::json PlannedKernels(const PreparedView& p, const RenderOptions& o) {
  std::uint64_t lightcuts[2] = {0, 0}, visibility[2] = {0, 0}, integrate[2] = {0, 0};
  const bool recompute = o.cut_state == CutState::kRecomputed;
  std::vector<bool> seen(p.passes.list.size(), false);
  for (const TravelVertex& v : p.travel.vertices) {
    const ShadingPass& pass = p.passes.list[v.submatrix];
    const std::uint64_t samples = p.opened.view.submatrices[pass.submatrix].sample_count;
    if (samples == 0) continue;
    const detail::VertexInvocations n =
        detail::InvocationsAt(p, v, pass, samples, !seen[v.submatrix], recompute);
    seen[v.submatrix] = true;
    for (auto [count, add] : {std::pair{lightcuts, n.lightcuts}, std::pair{visibility, n.visibility},
                              std::pair{integrate, n.integrate}})
      if (add > 0) {
        ++count[0];
        count[1] += add;
      }
  }
  auto kernel = [](const std::uint64_t(&k)[2]) {
    return nlohmann::json{{"dispatches", k[0]}, {"invocations", k[1]}};
  };
  return {{"SAMPLELIGHTCUTS", kernel(lightcuts)},
          {"VISIBILITYTEST", kernel(visibility)},
          {"INTEGRATE", kernel(integrate)}};
}

// The stats' "shard": which one, its submatrices, and what the model predicted for it.
nlohmann::json ShardStatsJson(const detail::ShardSelection& s) {
  return {{"index", s.spec.index},
          {"count", s.spec.count},
          {"submatrices", s.load.submatrices.size()},
          {"predicted", ToJson(s.load, s.model)}};
}

// The host cache of a render at options.host_budget with `strategy`, without rendering: the path
// the render would search in each window (searched again), replayed over the scheduler and the
// cache (ReplayHostCache).
nlohmann::json PredictHostCache(const PreparedView& p, const RenderOptions& o,
                                const detail::HostFootprint& host, Strategy strategy) {
  const detail::OpenedView& v = p.opened;
  HostBlockCache cache(HostBlockCosts(v.archive, v.light_block_entry, v.mesh_block_entries), host.cache_bytes,
                       o.eviction);
  Strategy chosen = Strategy::kAuto;
  std::vector<CarriedBlock> carried;  // the device's blocks, handed from window to window
  for (const detail::SampleWindow& w : p.windows) {
    if (w.travel.vertex_count() == 0) continue;  // a shard with no submatrix
    SchedulerOptions sopt;
    sopt.budget_bytes = p.budget.budget_bytes();
    sopt.reserve_bytes = p.reserve_bytes;
    sopt.max_prefetch_vertices = p.strategy_params.buffer.max_prefetch_vertices;
    sopt.eviction = o.eviction;
    sopt.resident = std::move(carried);
    std::vector<std::uint32_t> path = SearchTravelPath(w.travel, strategy, p.strategy_params, &chosen);
    carried =
        ReplayHostCache(w.travel, std::move(path), sopt, cache, std::uint32_t(v.light_block_entry.size()));
  }
  nlohmann::json j = detail::HostCacheStatsJson(cache.stats());
  j["strategy"] = StrategyName(chosen);
  return j;
}

}  // namespace

nlohmann::json Render(const RenderOptions& options) {
  const auto t0 = Clock::now();
  if (options.output.empty()) ThrowBadArguments("-o: an output path is required");
  // Before the render: an output that is a device, FIFO or directory fails now, not after it.
  CheckRegularOutput(options.output, "image");
  if (!options.png.empty()) CheckRegularOutput(options.png, "PNG preview");
  if (!options.stats.empty()) CheckRegularOutput(options.stats, "stats file");
  PreparedView p(options);
  SearchedPath searched;
  detail::ResolvedView resolved;
  const Shaded shaded = Shade(p, options, searched, resolved);
  const detail::SampleTotals totals = detail::SumSamples(p.opened.view, resolved.accum);
  // The energy the geometry-term bound removed, given back where it matters (clamp_compensation.h).
  const double removed = totals.clamped_luminance, kept = totals.luminance;
  detail::ClampCompensationResult compensation = detail::DecideClampCompensation(
      options.clamp_compensation, detail::ArchiveBounceCount(p.opened.manifest),
      kept + removed > 0 ? removed / (kept + removed) : 0.0, bool(p.shard));
  if (compensation.applied) {
    OOC_CHECK(p.compensation != nullptr);  // ClampCompensationMayRun holds wherever it applies
    detail::ClampCompensationResult spread = p.compensation->Spread(shaded.min_distance);
    compensation.luminance = spread.luminance;
    compensation.rgb = std::move(spread.rgb);
    for (std::size_t i = 0; i < resolved.rgb.size(); ++i) resolved.rgb[i] += compensation.rgb[i];
    resolved.compensation = std::move(compensation.rgb);
  }
  // The stats before the image, which a shard's carries: the total leaves out the EXR's writing.
  detail::RenderStats render_stats = CollectStats(options, p, searched, shaded, resolved, totals, Since(t0));
  render_stats.clamping.compensation = ClampCompensationName(options.clamp_compensation);
  render_stats.clamping.compensated = compensation.applied;
  render_stats.clamping.compensation_why = compensation.why;
  render_stats.clamping.compensated_luminance = compensation.luminance;
  nlohmann::json stats = detail::StatsJson(render_stats);
  if (p.shard) stats["shard"] = ShardStatsJson(*p.shard);
  detail::WriteImages(options, p, resolved, p.shard ? detail::ShardRecord(options, p, stats) : nullptr);
  if (!options.stats.empty()) detail::WriteStatsFile(options.stats, stats);
  const ResidencyStats& residency = shaded.scheduler.residency;
  LogInfo("rendered " + options.output.string() + " in " + std::to_string(Since(t0)) +
          " s: " + std::to_string(residency.loads) + " block loads, " + std::to_string(residency.evictions) +
          " evictions, peak " + FormatBytes(p.budget.peak_bytes()));
  return stats;
}

nlohmann::json Plan(const RenderOptions& options, std::span<const Strategy> strategies,
                    std::span<const std::uint32_t> shard_counts, const GpuProfile* gpu) {
  const PreparedView p(options);
  // Several windows: each strategy's predictions chain from window to window with the blocks
  // left resident, as the render's scheduler runs (Shade above), and add up as its stats do.
  std::vector<CarriedByEviction> carried;
  nlohmann::json record = PlanRecord(p.windows[0].travel, p.strategy_params, strategies, &carried);
  record["windows_unique_bytes"] = record["unique_bytes"];
  for (std::size_t k = 1; k < p.windows.size(); ++k) {
    const nlohmann::json w = PlanRecord(p.windows[k].travel, p.strategy_params, strategies, &carried);
    record["windows_unique_bytes"] =
        record["windows_unique_bytes"].get<std::uint64_t>() + w["unique_bytes"].get<std::uint64_t>();
    record["min_budget_bytes"] =
        std::max(record["min_budget_bytes"].get<std::uint64_t>(), w["min_budget_bytes"].get<std::uint64_t>());
    for (std::size_t i = 0; i < record["strategies"].size(); ++i) {
      nlohmann::json& row = record["strategies"][i];
      row["search_s"] = row["search_s"].get<double>() + w["strategies"][i]["search_s"].get<double>();
      for (const char* field : {"predicted_bytes", "predicted_bytes_from_empty"})
        for (const char* e : {"min", "lru"}) {
          nlohmann::json& b = row[field][e];
          const nlohmann::json& add = w["strategies"][i][field][e];
          b = b.is_null() || add.is_null()
                  ? nlohmann::json()
                  : nlohmann::json(b.get<std::uint64_t>() + add.get<std::uint64_t>());
        }
    }
  }
  if (p.windows.size() > 1) {
    // The compulsory I/O of the render: every block once (the view's graph), as in its stats.
    record["unique_bytes"] = p.travel.TotalBlockBytes();
    const double unique = double(std::max<std::uint64_t>(1, record["unique_bytes"].get<std::uint64_t>()));
    for (nlohmann::json& row : record["strategies"])
      for (const char* e : {"min", "lru"}) {
        const nlohmann::json& b = row["predicted_bytes"][e];
        row["amplification"][e] =
            b.is_null() ? nlohmann::json() : nlohmann::json(double(b.get<std::uint64_t>()) / unique);
      }
  }
  record["windows"] = {{"count", p.windows.size()},
                       {"window_samples", p.window_capacity},
                       {"split_submatrices", p.split_submatrices}};
  record["device_name"] = p.context.device_info().name;
  record["view"] = options.view;
  record["exact"] = options.exact;
  record["cut_state"] = CutStateName(options.cut_state);
  record["kernels"] = PlannedKernels(p, options);
  const detail::HostFootprint host = detail::CountHostFootprint(p, options);  // exit 5 below the least
  record["host"] = detail::HostFootprintJson(host);
  // Per strategy row, and the first row's as the record's own.
  if (host.cache_bytes) {
    for (std::size_t i = 0; i < strategies.size(); ++i)
      record["strategies"][i]["host_cache"] = PredictHostCache(p, options, host, strategies[i]);
    if (!strategies.empty()) record["host_cache"] = record["strategies"][0]["host_cache"];
  }
  if (!shard_counts.empty())
    record["shards"] =
        ShardPlanJson(p.work, p.light_read_bytes, p.mesh_read_bytes, shard_counts, ShardCostModel{});
  if (gpu) {
    GpuProfile g = *gpu;
    if (!g.kernel_stats.empty())
      CalibrateFromStats(g, ReadKernelStats(g.kernel_stats), record["kernels"], g.kernel_stats);
    record["gpu_profile"] = PredictOnGpuProfile(p, options, g);
  }
  return record;
}

}  // namespace ooc::shade
