// OUTOFCORESHADING for one view (seed Algorithm 3): open the archive and the view's graph,
// BUILDGRAPH, SEARCHTRAVELPATH, run the scheduler over the Vulkan backend, resolve the samples
// into the framebuffer and write the outputs. `ooc-shade plan` stops after BUILDGRAPH and hands
// the graph to PlanRecord (plan.h).
#include "ooc/shade/render/render.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <fstream>
#include <numeric>
#include <optional>

#include "ooc/format/archive.h"
#include "ooc/format/chunks.h"
#include "ooc/format/error.h"
#include "ooc/format/footprint.h"
#include "ooc/format/graph.h"
#include "ooc/format/log.h"
#include "ooc/format/manifest.h"
#include "ooc/format/units.h"
#include "ooc/format/view_chunk.h"
#include "ooc/shade/core/block_residency.h"
#include "ooc/shade/core/buffer_simulator.h"
#include "ooc/shade/vulkan/compute_pipeline.h"
#include "ooc/shade/vulkan/device_memory.h"
#include "ooc/shade/shading/effects.h"
#include "ooc/shade/output/image_output.h"
#include "ooc/shade/strategies/plan.h"
#include "ooc/shade/core/scheduler.h"
#include "ooc/shade/shading/vulkan_shading_backend.h"
#include "ooc/shade/strategies/strategy.h"
#include "ooc/shade/core/travel_graph.h"
#include "ooc/shade/vulkan/vulkan_context.h"

#include "shading_layout.glsl"

namespace ooc::shaders {
extern const std::span<const std::uint32_t> resolve_spirv;
}

namespace ooc::shade {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

double Since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

const nlohmann::json& FindView(const nlohmann::json& manifest, const std::string& name, const std::string& where) {
  for (const auto& v : manifest["views"])
    if (v["name"] == name) return v;
  std::string names;
  for (const auto& v : manifest["views"]) names += (names.empty() ? "" : ", ") + v["name"].get<std::string>();
  ThrowBadArguments(where + ": no view '" + name + "' (the archive has: " + (names.empty() ? "none" : names) + ")");
}

// The geometry term bound: d² is clamped from below to a fraction of the scene's size squared
// (documented in the README). It removes the 1/d² spikes of VPLs next to a receiver.
constexpr float kMinDistanceFraction = 0.01f;

// Render, or with `plan` set Plan: the two share everything up to SEARCHTRAVELPATH, so a plan
// sees the very graph, budget and reserve a render would.
nlohmann::json RenderOrPlan(const RenderOptions& o, std::optional<std::span<const Strategy>> plan) {
  const auto t0 = Clock::now();
  if (!plan && o.output.empty()) ThrowBadArguments("-o: an output path is required");
  const ArchiveReader archive = ArchiveReader::Open(o.archive);
  const nlohmann::json manifest = ReadManifest(archive);
  const nlohmann::json& vj = FindView(manifest, o.view, archive.name());
  const auto view_index = archive.Find(ChunkKind::kView, vj.value("view_chunk", 0));
  if (!view_index) ThrowBadInput(archive.name() + ": the manifest names view chunk " + std::to_string(vj.value("view_chunk", 0)) + ", which is missing");
  const ViewChunk view = DecodeViewChunk(archive.ReadChunk(*view_index), archive.Where(*view_index));
  const auto materials_index = archive.Find(ChunkKind::kMaterials, 0);
  if (!materials_index) ThrowBadInput(archive.name() + ": no materials chunk");
  const std::vector<layout::Material> materials =
      DecodeMaterials(archive.ReadChunk(*materials_index), archive.Where(*materials_index));
  for (const auto& s : view.samples)
    if ((s.material & layout::kSampleMaterialMask) >= materials.size())
      ThrowBadInput(archive.Where(*view_index) + ": a sample names material " +
                    std::to_string(s.material & layout::kSampleMaterialMask) + " of " + std::to_string(materials.size()));
  const fs::path graph_path = fs::path(o.archive).parent_path() / vj.value("graph_file", std::string());
  const Graph graph = ReadGraphFile(graph_path);
  if (graph.submatrix_count != view.submatrices.size())
    ThrowBadInput(graph_path.string() + ": " + std::to_string(graph.submatrix_count) + " submatrices, but the view has " +
                  std::to_string(view.submatrices.size()));

  // Blocks: light blocks and mesh blocks by id, with the geometry chunks each mesh block names.
  const std::vector<std::size_t> geometry = archive.FindAll(ChunkKind::kGeometry);
  std::vector<std::size_t> geometry_by_id(geometry.size());
  for (std::size_t e : geometry) {
    const auto id = archive.entry(e).id;
    if (id >= geometry.size()) ThrowBadInput(archive.Where(e) + ": geometry chunk ids are not 0..n-1");
    geometry_by_id[id] = e;
  }
  std::vector<std::size_t> light_block_entry;
  for (std::size_t b = 0;; ++b) {
    const auto e = archive.Find(ChunkKind::kLightBlock, b);
    if (!e) break;
    light_block_entry.push_back(*e);
  }
  for (const auto& m : view.submatrices)
    if (m.light_block >= light_block_entry.size())
      ThrowBadInput(archive.Where(*view_index) + ": a submatrix names light block " + std::to_string(m.light_block) +
                    ", which is missing");
  const std::int64_t empty_block = vj.contains("empty_mesh_block") && vj["empty_mesh_block"].is_number()
                                       ? vj["empty_mesh_block"].get<std::int64_t>()
                                       : -1;
  std::vector<std::vector<std::size_t>> mesh_entries(graph.mesh_block_count);
  std::vector<std::uint64_t> mesh_bytes(graph.mesh_block_count, 0);
  for (std::uint32_t j = 0; j < graph.mesh_block_count; ++j) {
    const auto e = archive.Find(ChunkKind::kMeshBlock, j);
    if (!e) ThrowBadInput(archive.name() + ": mesh block " + std::to_string(j) + " is missing");
    const MeshBlock mb = DecodeMeshBlock(archive.ReadChunk(*e), std::uint32_t(geometry.size()), archive.Where(*e));
    for (std::uint32_t c : mb.chunks) mesh_entries[j].push_back(geometry_by_id[c]);
  }

  // Device, budget and the resident per-view buffers (the reserve the scheduler holds back).
  VulkanContextOptions copt;
  copt.device = DeviceSelector::Parse(o.device);
  VulkanContext ctx(copt);
  const std::uint64_t budget_bytes = o.device_budget ? o.device_budget : ctx.device_info().device_local_bytes;
  const std::uint64_t slack = StorageBufferSlack(ctx);
  for (std::uint32_t j = 0; j < graph.mesh_block_count; ++j) mesh_bytes[j] = MeshBlockDeviceBytes(archive, mesh_entries[j], slack);
  {
    // A budget below the largest block can never work: say so up front, naming the block and
    // its size, before the per-view buffers below would fail on a less telling allocation
    // (render_test: BudgetBelowLargestBlockFailsUpFront). The scheduler's own check, with the
    // reserve and the submatrix state added, follows once those are known.
    std::uint64_t largest = 0;
    std::string which;
    for (std::size_t b = 0; b < light_block_entry.size(); ++b)
      if (const std::uint64_t n = LightBlockDeviceBytes(archive, light_block_entry[b], slack); n > largest) {
        largest = n;
        which = "light block " + std::to_string(b);
      }
    for (std::uint32_t j = 0; j < graph.mesh_block_count; ++j)
      if (std::int64_t(j) != empty_block && mesh_bytes[j] > largest) {
        largest = mesh_bytes[j];
        which = "mesh block " + std::to_string(j);
      }
    if (budget_bytes < largest)
      ThrowResourceLimit("device budget " + FormatBytes(budget_bytes) + " (" + std::to_string(budget_bytes) +
                         " B) is below the largest block, " + which + " of " + FormatBytes(largest) + " (" +
                         std::to_string(largest) + " B on the device); raise --device-budget");
  }
  DeviceBudget budget(budget_bytes);
  const std::uint32_t max_cut = std::min<std::uint32_t>(view.max_cut_size ? view.max_cut_size : kDefaultMaxCutSize,
                                                        layout::kMaxCutCapacity);
  // Passes (scheduler submatrices) and their states; BUILDGRAPH follows once the reserve is known.
  // With recomputed cuts a state is the occlusion bits and one scratch holds the cut being used.
  const bool recompute = o.cut_state == CutState::kRecomputed;
  std::uint64_t scratch_bytes = 0;
  std::vector<ShadingPass> passes;
  std::vector<std::vector<std::uint32_t>> passes_of(view.submatrices.size());
  std::vector<std::uint32_t> pass_light_block;
  std::vector<std::uint64_t> state_bytes, light_bytes(light_block_entry.size());
  for (std::size_t b = 0; b < light_block_entry.size(); ++b) light_bytes[b] = LightBlockDeviceBytes(archive, light_block_entry[b], slack);
  for (std::uint32_t i = 0; i < view.submatrices.size(); ++i) {
    const auto& m = view.submatrices[i];
    const std::size_t le = light_block_entry[m.light_block];
    const std::uint32_t leaves = std::uint32_t(archive.entry(le).item_count);
    const std::uint32_t count = o.exact ? std::max<std::uint32_t>(1, (leaves + max_cut - 1) / max_cut) : 1;
    for (std::uint32_t k = 0; k < count; ++k) {
      passes_of[i].push_back(std::uint32_t(passes.size()));
      ShadingPass p{i, k * max_cut, o.exact ? std::min(max_cut, leaves - k * max_cut) : 0};
      p.cut_entry_bytes = o.wide_cut_entries ? 4 : CutEntryBytes(leaves);
      p.cut_capacity = PassCutCapacity(o.exact, p.exact_count, leaves, max_cut, p.cut_entry_bytes);
      passes.push_back(p);
      pass_light_block.push_back(m.light_block);  // shared by its passes and by other submatrices
      state_bytes.push_back(recompute ? CutBitsStateBytes(m.sample_count, p.cut_capacity, slack)
                                      : PassStateBytes(m.sample_count, p.cut_capacity, p.cut_entry_bytes, slack));
      scratch_bytes = std::max(scratch_bytes, PassStateBytes(m.sample_count, p.cut_capacity, p.cut_entry_bytes, 0));
    }
  }
  const std::uint64_t pixels = std::uint64_t(view.width) * view.height;
  std::vector<std::uint32_t> pixel_offsets(pixels + 1, 0), pixel_samples(view.samples.size());
  for (const auto& s : view.samples) ++pixel_offsets[s.pixel + 1];
  for (std::uint64_t p = 0; p < pixels; ++p) pixel_offsets[p + 1] += pixel_offsets[p];
  {
    std::vector<std::uint32_t> fill(pixel_offsets.begin(), pixel_offsets.end() - 1);
    for (std::uint32_t s = 0; s < view.samples.size(); ++s) pixel_samples[fill[view.samples[s].pixel]++] = s;
  }
  Uploader uploader(ctx, budget);
  Buffer samples(ctx, budget, view.samples.size() * sizeof(layout::SurfaceSample), BufferKind::kStorage, "samples");
  Buffer mats(ctx, budget, materials.size() * sizeof(layout::Material), BufferKind::kStorage, "materials");
  Buffer accum(ctx, budget, view.samples.size() * sizeof(layout::SampleAccum), BufferKind::kStorage, "sample accumulators");
  Buffer offsets_buf(ctx, budget, pixel_offsets.size() * 4, BufferKind::kStorage, "pixel offsets");
  Buffer pixel_buf(ctx, budget, pixel_samples.size() * 4, BufferKind::kStorage, "pixel samples");
  Buffer framebuffer(ctx, budget, pixels * 3 * sizeof(float), BufferKind::kStorage, "framebuffer");
  std::optional<Buffer> cut_scratch;
  if (recompute) cut_scratch.emplace(ctx, budget, std::max<std::uint64_t>(scratch_bytes, 4), BufferKind::kStorage, "cut scratch");
  std::uint64_t uploaded = 0;
  uploaded = std::max(uploaded, uploader.Upload(samples, 0, std::span<const layout::SurfaceSample>(view.samples)));
  uploaded = std::max(uploaded, uploader.Upload(mats, 0, std::span<const layout::Material>(materials)));
  uploaded = std::max(uploaded, uploader.Upload(offsets_buf, 0, std::span<const std::uint32_t>(pixel_offsets)));
  uploaded = std::max(uploaded, uploader.Upload(pixel_buf, 0, std::span<const std::uint32_t>(pixel_samples)));
  uploader.WaitIdle();
  {
    ComputeBatch clear(ctx);
    clear.Fill(accum, 0);
    clear.SubmitAndWait();
  }
  const std::uint64_t reserve = budget.current_bytes() + 2 * 4096;  // + the backend's unbound-binding buffer

  const Effects effects = ResolveEffects(manifest.contains("effects") ? manifest["effects"] : nlohmann::json(),
                                        materials, o.effects);
  std::vector<TravelVertex> vertices;
  for (std::uint32_t i = 0; i < graph.submatrix_count; ++i) {
    if (!effects.occlusion) {
      // No shadow rays: one vertex per pass that needs its light block only.
      for (std::uint32_t p : passes_of[i]) vertices.push_back({p, kNoMeshBlock});
      continue;
    }
    for (std::uint32_t id : graph.SubmatrixVertices(i)) {
      const std::uint32_t j = NodeIdMeshBlock(id);
      for (std::uint32_t p : passes_of[i]) vertices.push_back({p, std::int64_t(j) == empty_block ? kNoMeshBlock : j});
    }
  }
  // The empty mesh block never loads: its vertices are kNoMeshBlock, so it has no bytes.
  if (empty_block >= 0 && empty_block < std::int64_t(mesh_bytes.size())) mesh_bytes[empty_block] = 0;
  const TravelGraph travel = BuildGraph(vertices, pass_light_block, light_bytes, state_bytes, mesh_bytes);
  const auto t_search = Clock::now();
  // Issue 5: the strategy flags, plus the device the buffer simulator emulates (the same budget,
  // reserve and prefetch depth as the scheduler below); auto resolves by the measured rule.
  StrategyParams sparams = o.strategy_params;
  sparams.buffer = {budget_bytes, reserve, /*max_prefetch_vertices=*/8, o.eviction};
  ValidateStrategyParams(sparams);
  if (plan) {
    nlohmann::json record = PlanRecord(travel, sparams, *plan);
    record["device_name"] = ctx.device_info().name;
    record["view"] = o.view;
    record["exact"] = o.exact;
    record["cut_state"] = CutStateName(o.cut_state);
    return record;
  }
  Strategy strategy = Strategy::kAuto;  // the one that ran, auto resolved
  std::vector<std::uint32_t> path = SearchTravelPath(travel, ParseStrategy(o.strategy), sparams, &strategy);
  const double search_s = Since(t_search);
  // What the simulator predicts this path loads (nullopt: the scheduler will reject the path).
  // Under both evictions: the stats give what the other would load on the same path too.
  const PredictionByEviction by_eviction = PredictPathByEviction(travel, path, sparams.buffer);
  const std::optional<SimulationStats>& predicted = by_eviction.of(o.eviction);

  // Scene scale for the geometry-term bound.
  float extent = 0;
  if (!view.samples.empty()) {
    float lo[3] = {3e38f, 3e38f, 3e38f}, hi[3] = {-3e38f, -3e38f, -3e38f};
    for (const auto& s : view.samples)
      for (int k = 0; k < 3; ++k) {
        lo[k] = std::min(lo[k], s.position[k]);
        hi[k] = std::max(hi[k], s.position[k]);
      }
    extent = std::sqrt((hi[0] - lo[0]) * (hi[0] - lo[0]) + (hi[1] - lo[1]) * (hi[1] - lo[1]) + (hi[2] - lo[2]) * (hi[2] - lo[2]));
  }

  ShadingSetup setup;
  setup.context = &ctx;
  setup.budget = &budget;
  setup.archive = &archive;
  setup.view = &view;
  setup.passes = passes;
  setup.light_block_entry = light_block_entry;
  setup.mesh_block_entries = mesh_entries;
  setup.samples = &samples;
  setup.materials = &mats;
  setup.accum = &accum;
  setup.exact = o.exact;
  setup.cut_scratch = cut_scratch ? &*cut_scratch : nullptr;
  setup.glossy = effects.glossy;
  setup.error = o.error;
  setup.min_distance2 = (kMinDistanceFraction * extent) * (kMinDistanceFraction * extent);
  SchedulerStats sstats;
  std::uint64_t bytes_read = 0, bytes_uploaded = 0;
  const char* variant = "";
  {
    VulkanShadingBackend backend(setup);
    backend.SetGraph(&travel);
    SchedulerOptions sopt;
    sopt.budget_bytes = budget_bytes;
    sopt.reserve_bytes = reserve;
    // Bounds the host copies of blocks in flight (each load is read into host memory first).
    sopt.max_prefetch_vertices = sparams.buffer.max_prefetch_vertices;  // 8, as the simulator
    sopt.eviction = o.eviction;
    Progress bar("shading", travel.vertex_count());
    sopt.progress = [&](std::uint32_t done, std::uint32_t total) {
      bar.Set(done);
      // serve's hooks (render_options.h): progress for GET /v1/jobs/{id}, and the cancel check.
      if (o.progress) o.progress(total ? double(done) / total : 1.0);
      if (o.cancelled && o.cancelled()) throw RenderCancelled();
    };
    sstats = OutOfCoreShading(travel, std::move(path), backend, sopt);
    bar.Finish();
    bytes_read = backend.bytes_read();
    bytes_uploaded = backend.bytes_uploaded();
    variant = backend.variant();
  }

  // RESOLVE: samples to pixels, plus the emitters the camera sees.
  {
    ComputePipelineDesc d;
    d.name = "resolve";
    d.spirv = shaders::resolve_spirv;
    d.storage_buffer_count = 6;
    d.push_constant_bytes = sizeof(layout::ResolveParams);
    ComputePipeline resolve(ctx, d);
    ComputeBatch batch(ctx);
    const WorkgroupGrid g = MakeWorkgroupGrid(ctx, pixels, layout::kShadingLocalSize);
    layout::ResolveParams rp{view.width, view.height, g.group_count, g.multiplier,
                             effects.visible_emitters ? layout::kResolveVisibleEmitters : 0u};
    const BufferBinding b[6] = {BufferBinding(samples),     BufferBinding(mats),      BufferBinding(accum),
                                BufferBinding(offsets_buf), BufferBinding(pixel_buf), BufferBinding(framebuffer)};
    batch.Dispatch(resolve, b, rp, g);
    batch.SubmitAndWait();
  }
  std::vector<float> rgb(pixels * 3);
  ReadBuffer(ctx, budget, framebuffer, 0, std::span<float>(rgb));
  std::vector<layout::SampleAccum> acc(view.samples.size());
  if (!acc.empty()) ReadBuffer(ctx, budget, accum, 0, std::span<layout::SampleAccum>(acc));
  double clamped = 0, cut_sum = 0, cuts = 0, rays = 0, radiance = 0;
  std::vector<float> cut_aov(pixels, 0.0f);
  for (std::size_t s = 0; s < acc.size(); ++s) {
    clamped += acc[s].clamped_luminance * view.samples[s].weight;
    radiance += (0.2126 * acc[s].radiance[0] + 0.7152 * acc[s].radiance[1] + 0.0722 * acc[s].radiance[2]) * view.samples[s].weight;
    cut_sum += acc[s].cut_size_sum;
    cuts += acc[s].cuts;
    rays += acc[s].shadow_rays;
    cut_aov[view.samples[s].pixel] += acc[s].cut_size_sum * view.samples[s].weight;
  }
  std::vector<ExrChannel> extra;
  // --aovs: the RGB layers direct (bounce-0 VPLs), indirect (bounce >= 1) and emission (the
  // emitters the camera sees, which resolve adds); direct + indirect + emission = R, G, B.
  // They need every light block's leaf_bounce (format 1.2): split_cuts == cuts on every sample.
  std::vector<float> layers;
  if (o.aovs) {
    const bool split = std::all_of(acc.begin(), acc.end(), [](const layout::SampleAccum& a) { return a.split_cuts == a.cuts; });
    if (split) {
      layers.assign(9 * pixels, 0.0f);  // plane (3 * layer + channel) of `pixels` floats
      for (std::size_t s = 0; s < acc.size(); ++s) {
        const layout::SurfaceSample& smp = view.samples[s];
        const layout::Material& m = materials[smp.material & layout::kSampleMaterialMask];
        const bool front = (smp.material & layout::kSampleBackFace) == 0;
        const bool emits = effects.visible_emitters && (m.flags & layout::kMaterialEmissive) &&
                           (front || (m.flags & layout::kMaterialDoubleSided));
        for (int c = 0; c < 3; ++c) {
          layers[(0 + c) * pixels + smp.pixel] += smp.weight * acc[s].direct[c];
          layers[(3 + c) * pixels + smp.pixel] += smp.weight * (acc[s].radiance[c] - acc[s].direct[c]);
          if (emits) layers[(6 + c) * pixels + smp.pixel] += smp.weight * m.emission[c];
        }
      }
      const char* names[3] = {"direct", "indirect", "emission"};
      for (int l = 0; l < 3; ++l)
        for (int c = 0; c < 3; ++c)
          extra.push_back({std::string(names[l]) + "." + "RGB"[c],
                           std::span<const float>(layers).subspan((3 * l + c) * pixels, pixels)});
    } else {
      LogWarn("--aovs: " + archive.name() + " has light blocks without VPL bounce numbers (written before archive " +
              "format 1.2): no direct, indirect and emission layers, only cut_size; re-run ooc-prep for them");
    }
    extra.push_back({"cut_size", cut_aov});
  }
  WriteExr(o.output.string(), int(view.width), int(view.height), rgb, extra);
  if (!o.png.empty()) WritePng(o.png.string(), int(view.width), int(view.height), rgb);

  nlohmann::json stats;
  stats["strategy"] = StrategyName(strategy);  // auto resolved (issue 5)
  stats["eviction"] = EvictionName(o.eviction);
  stats["device_name"] = ctx.device_info().name;
  stats["time_s"] = {{"total", Since(t0)},
                     {"io_wait", sstats.io_wait_s},
                     {"compute", sstats.compute_s},
                     {"search", search_s},
                     {"io_busy", sstats.io_busy_s},
                     {"io_hidden_fraction", sstats.io_hidden_fraction}};
  stats["io"] = {{"bytes_read", bytes_read},
                 {"bytes_uploaded", bytes_uploaded},
                 {"block_loads", sstats.residency.loads},
                 {"evictions", sstats.residency.evictions},
                 // Vertices whose loads NEXTIO began while an earlier vertex ran, and those
                 // loaded in their turn (CHECKBLOCK), which waited for their I/O.
                 {"prefetched_vertices", sstats.prefetched_vertices},
                 {"synchronous_vertices", sstats.synchronous_vertices},
                 // Issue 5: the simulator's prediction and the compulsory I/O (every block once).
                 {"predicted_bytes", predicted ? nlohmann::json(predicted->bytes_loaded) : nlohmann::json()},
                 {"scheduled_bytes", sstats.residency.bytes_loaded},  // same units as predicted_bytes
                 // The same path's prediction under each eviction (one of them is predicted_bytes).
                 {"predicted_bytes_by_eviction", PredictedBytesJson(by_eviction)},
                 {"unique_bytes", travel.TotalBlockBytes()}};
  stats["device"] = {{"budget_bytes", budget_bytes},
                     {"peak_bytes", budget.peak_bytes()},
                     {"reserve_bytes", reserve},
                     {"min_budget_bytes", BlockResidency::LargestVertexNeed(travel, reserve)}};
  // Errors the validation layer reported so far (OOC_VALIDATION=1; 0 without it). Messages at
  // teardown come later: they go to stderr, which the validation CTest entries also scan.
  stats["validation_enabled"] = ctx.validation_enabled();
  stats["validation_errors"] = ctx.validation_error_count();
  stats["graph"] = {{"vertices", graph.vertex_count()},
                    {"submatrices", graph.submatrix_count},
                    {"mesh_blocks", graph.mesh_block_count},
                    {"light_blocks", light_block_entry.size()},
                    {"scheduled_vertices", travel.vertex_count()},
                    // Every pass's state (its samples' cut entries) summed: what all open at once would hold.
                    {"state_bytes", std::accumulate(state_bytes.begin(), state_bytes.end(), std::uint64_t{0})},
                    {"cut_state", CutStateName(o.cut_state)}};
  stats["lightcuts"] = {{"error", o.exact ? 0.0 : o.error},
                        {"exact", o.exact},
                        {"max_cut_size", max_cut},
                        {"mean_cut_size", cuts > 0 ? cut_sum / cuts : 0.0}};
  stats["rays"] = {{"shadow", std::uint64_t(rays)}};
  stats["clamping"] = {{"min_distance", kMinDistanceFraction * extent},
                       {"removed_luminance", clamped},
                       {"kept_luminance", radiance},
                       {"removed_fraction", radiance + clamped > 0 ? clamped / (radiance + clamped) : 0.0}};
  stats["effects"] = effects.report;
  stats["kernels"] = {{"variant", variant}};
  if (!o.stats.empty()) {
    const fs::path tmp = fs::path(o.stats.string() + ".tmp");
    {
      std::ofstream f(tmp);
      f << stats.dump(2) << "\n";
      if (!f) ThrowWriteFailure(o.stats.string() + ": cannot write the stats");
    }
    std::error_code ec;
    fs::rename(tmp, o.stats, ec);
    if (ec) ThrowWriteFailure(o.stats.string() + ": " + ec.message());
  }
  LogInfo("rendered " + o.output.string() + " in " + std::to_string(Since(t0)) + " s: " +
          std::to_string(sstats.residency.loads) + " block loads, " + std::to_string(sstats.residency.evictions) +
          " evictions, peak " + FormatBytes(budget.peak_bytes()));
  return stats;
}

}  // namespace

nlohmann::json Render(const RenderOptions& options) { return RenderOrPlan(options, std::nullopt); }

nlohmann::json Plan(const RenderOptions& options, std::span<const Strategy> strategies) {
  return RenderOrPlan(options, strategies);
}

}  // namespace ooc::shade
