// The stages Render and Plan share: device, budget check, passes, resident buffers, BUILDGRAPH.
#include "prepared_view.h"

#include <algorithm>
#include <optional>
#include <string>

#include "ooc/format/error.h"
#include "ooc/format/footprint.h"
#include "ooc/format/units.h"
#include "ooc/shade/core/block_residency.h"
#include "ooc/shade/core/sample_windows.h"
#include "shading_layout.glsl"

namespace ooc::shade::detail {
namespace {

// Loads the scheduler may have in flight ahead of the vertex being shaded; each is read into
// host memory first, so this bounds the host copies. The buffer simulator emulates the same.
constexpr std::uint32_t kMaxPrefetchVertices = 8;

VulkanContextOptions ContextOptions(const RenderOptions& o) {
  VulkanContextOptions copt;
  copt.device = DeviceSelector::Parse(o.device);
  return copt;
}

// The device bytes of each block (the travel graph's sizes): upper bounds from the archive's
// payload sizes plus StorageBufferSlack per buffer.
struct BlockBytes {
  std::vector<std::uint64_t> light, mesh;
};

BlockBytes DeviceBlockBytes(const OpenedView& v, std::uint64_t slack) {
  BlockBytes b;
  for (std::size_t e : v.light_block_entry) b.light.push_back(LightBlockDeviceBytes(v.archive, e, slack));
  for (const auto& entries : v.mesh_block_entries)
    b.mesh.push_back(MeshBlockDeviceBytes(v.archive, entries, slack));
  return b;
}

// A budget below the largest block can never work: say so up front, naming the block and its
// size, before the resident buffers would fail on a less telling allocation (render_test:
// BudgetBelowLargestBlockFailsUpFront). The scheduler's own check, with the reserve and the
// pass states added, follows once those are known. The empty mesh block never loads.
void CheckLargestBlockFits(std::uint64_t budget_bytes, const BlockBytes& bytes,
                           std::optional<std::uint32_t> empty_mesh_block) {
  std::uint64_t largest = 0;
  std::string which;
  for (std::size_t b = 0; b < bytes.light.size(); ++b)
    if (bytes.light[b] > largest) {
      largest = bytes.light[b];
      which = "light block " + std::to_string(b);
    }
  for (std::uint32_t j = 0; j < bytes.mesh.size(); ++j)
    if (j != empty_mesh_block && bytes.mesh[j] > largest) {
      largest = bytes.mesh[j];
      which = "mesh block " + std::to_string(j);
    }
  if (budget_bytes < largest)
    ThrowResourceLimit("device budget " + FormatBytes(budget_bytes) + " (" + std::to_string(budget_bytes) +
                       " B) is below the largest block, " + which + " of " + FormatBytes(largest) + " (" +
                       std::to_string(largest) + " B on the device); raise --device-budget");
}

// Appends pass `p` of submatrix p.submatrix, its light block and its state for p.sample_count
// samples (MakePasses says what a state holds), and grows the cut scratch to it.
void AddPass(ShadingPasses& r, const ShadingPass& p, std::uint32_t light_block, bool recompute,
             std::uint64_t slack) {
  r.passes_of[p.submatrix].push_back(std::uint32_t(r.list.size()));
  r.list.push_back(p);
  r.light_block.push_back(light_block);
  r.state_bytes.push_back(recompute
                              ? CutBitsStateBytes(p.sample_count, p.cut_capacity, slack)
                              : PassStateBytes(p.sample_count, p.cut_capacity, p.cut_entry_bytes, slack));
  r.cut_scratch_bytes =
      std::max(r.cut_scratch_bytes, PassStateBytes(p.sample_count, p.cut_capacity, p.cut_entry_bytes, 0));
}

// The passes of every submatrix and their states. With recomputed cuts a state is the occlusion
// bits only and one scratch, as large as the largest pass's cut entries, holds the cut in use.
ShadingPasses MakePasses(const RenderOptions& o, const OpenedView& v, std::uint32_t max_cut,
                         std::uint64_t slack) {
  const bool recompute = o.cut_state == CutState::kRecomputed;
  ShadingPasses r;
  r.passes_of.resize(v.view.submatrices.size());
  for (std::uint32_t i = 0; i < v.view.submatrices.size(); ++i) {
    const auto& m = v.view.submatrices[i];
    const std::uint32_t leaves =
        std::uint32_t(v.archive.entry(v.light_block_entry[m.light_block]).item_count);
    const std::uint32_t count = o.exact ? std::max<std::uint32_t>(1, (leaves + max_cut - 1) / max_cut) : 1;
    for (std::uint32_t k = 0; k < count; ++k) {
      ShadingPass p{i, k * max_cut, o.exact ? std::min(max_cut, leaves - k * max_cut) : 0};
      p.sample_first = m.sample_first;
      p.sample_count = m.sample_count;
      p.cut_entry_bytes = o.wide_cut_entries ? 4 : CutEntryBytes(leaves);
      p.cut_capacity = PassCutCapacity(o.exact, p.exact_count, leaves, max_cut, p.cut_entry_bytes);
      AddPass(r, p, m.light_block, recompute, slack);  // a light block is shared by its passes and others
    }
  }
  return r;
}

// What each view submatrix costs, counted as PlannedKernels (render.cpp) counts the whole view:
// SAMPLELIGHTCUTS and INTEGRATE once per pass (SAMPLELIGHTCUTS at every vertex with `recompute`),
// VISIBILITYTEST at every vertex with a mesh block, one (sample, cut entry) each.
std::vector<SubmatrixWork> SubmatrixWorkOf(const OpenedView& v, const ShadingPasses& passes,
                                           const Effects& effects, bool recompute) {
  const std::optional<std::uint32_t> empty_block = v.entry.empty_mesh_block;
  std::vector<SubmatrixWork> work(v.view.submatrices.size());
  for (std::uint32_t i = 0; i < work.size(); ++i) {
    SubmatrixWork& w = work[i];
    w.light_block = v.view.submatrices[i].light_block;
    std::uint64_t vertices = 1, shadowed = 0;
    if (effects.occlusion) {
      vertices = v.graph.SubmatrixVertices(i).size();
      for (std::uint32_t id : v.graph.SubmatrixVertices(i)) {
        const std::uint32_t j = NodeIdMeshBlock(id);
        if (j == empty_block) continue;
        w.mesh_blocks.push_back(j);
        shadowed += !v.mesh_block_entries[j].empty();
      }
    }
    const std::uint64_t samples = v.view.submatrices[i].sample_count;
    for (std::uint32_t p : passes.passes_of[i]) {
      w.lightcuts += samples * (recompute ? vertices : 1);
      w.integrate += samples;
      w.visibility += samples * passes.list[p].cut_capacity * shadowed;
      w.vertices += vertices;
    }
  }
  return work;
}

// The passes of the submatrices `keep` holds (ascending view submatrix ids), renumbered.
ShadingPasses KeepPasses(const ShadingPasses& all, std::span<const std::uint32_t> keep) {
  ShadingPasses r;
  r.passes_of.resize(all.passes_of.size());
  for (std::uint32_t i : keep)
    for (std::uint32_t p : all.passes_of[i]) {
      r.passes_of[i].push_back(std::uint32_t(r.list.size()));
      r.list.push_back(all.list[p]);
      r.light_block.push_back(all.light_block[p]);
      r.state_bytes.push_back(all.state_bytes[p]);
    }
  r.cut_scratch_bytes = all.cut_scratch_bytes;  // the largest of all: an upper bound of the kept
  return r;
}

// BUILDGRAPH over the passes: the view graph's vertices (submatrix, mesh block) become one per
// pass of the submatrix. Without shadow rays a pass needs its light block only, so each pass is
// one vertex without a mesh block; the empty mesh block is never loaded either.
TravelGraph BuildTravelGraph(const OpenedView& v, const ShadingPasses& passes, const Effects& effects,
                             const BlockBytes& bytes) {
  const std::optional<std::uint32_t> empty_block = v.entry.empty_mesh_block;
  std::vector<TravelVertex> vertices;
  for (std::uint32_t i = 0; i < v.graph.submatrix_count; ++i) {
    if (!effects.occlusion) {
      for (std::uint32_t p : passes.passes_of[i]) vertices.push_back({p, kNoMeshBlock});
      continue;
    }
    for (std::uint32_t id : v.graph.SubmatrixVertices(i)) {
      const std::uint32_t j = NodeIdMeshBlock(id);
      for (std::uint32_t p : passes.passes_of[i])
        vertices.push_back({p, j == empty_block ? kNoMeshBlock : j});
    }
  }
  std::vector<std::uint64_t> mesh_bytes = bytes.mesh;
  if (empty_block && *empty_block < mesh_bytes.size()) mesh_bytes[*empty_block] = 0;
  return BuildGraph(vertices, passes.light_block, bytes.light, passes.state_bytes, std::move(mesh_bytes));
}

// The passes of `all` clipped to the samples [first, first + count), with their samples from
// `first` and their states for the clipped counts; `keep[p]` is the window's id of pass p, or ~0
// where the pass has no sample in the window.
ShadingPasses ClipPasses(const ShadingPasses& all, std::uint32_t first, std::uint32_t count, bool recompute,
                         std::uint64_t slack, std::vector<std::uint32_t>& keep) {
  ShadingPasses r;
  r.passes_of.resize(all.passes_of.size());
  keep.assign(all.list.size(), ~0u);
  const std::uint64_t end = std::uint64_t(first) + count;
  for (std::uint32_t i = 0; i < all.passes_of.size(); ++i)
    for (std::uint32_t p : all.passes_of[i]) {
      ShadingPass c = all.list[p];
      const std::uint64_t lo = std::max<std::uint64_t>(c.sample_first, first);
      const std::uint64_t hi = std::min<std::uint64_t>(std::uint64_t(c.sample_first) + c.sample_count, end);
      if (lo >= hi) continue;
      c.sample_first = std::uint32_t(lo - first);
      c.sample_count = std::uint32_t(hi - lo);
      keep[p] = std::uint32_t(r.list.size());
      AddPass(r, c, all.light_block[p], recompute, slack);
    }
  return r;
}

// The window's travel graph: the view graph's vertices of the passes it keeps, renumbered.
TravelGraph ClipTravelGraph(const TravelGraph& all, const ShadingPasses& passes,
                            std::span<const std::uint32_t> keep) {
  std::vector<TravelVertex> vertices;
  for (const TravelVertex& v : all.vertices)
    if (keep[v.submatrix] != ~0u) vertices.push_back({keep[v.submatrix], v.mesh_block});
  return BuildGraph(vertices, passes.light_block, all.light_block_bytes, passes.state_bytes,
                    all.mesh_block_bytes);
}

// The sample ranges of the submatrices the passes shade (one per submatrix).
std::vector<SampleRange> SubmatrixRanges(const ShadingPasses& passes) {
  std::vector<SampleRange> out;
  for (const std::vector<std::uint32_t>& of : passes.passes_of)
    if (!of.empty()) out.push_back({passes.list[of[0]].sample_first, passes.list[of[0]].sample_count});
  return out;
}

// The windows of at most `capacity` samples each, in sample order, cut where they split no
// submatrix where the capacity allows (sample_windows.h: WindowEnds).
std::vector<SampleWindow> MakeWindows(const ViewChunk& view, const ShadingPasses& passes,
                                      const TravelGraph& travel, std::uint64_t capacity, bool recompute,
                                      std::uint64_t slack, std::uint64_t& split_submatrices) {
  std::vector<SampleWindow> out;
  const std::vector<SampleRange> ranges = SubmatrixRanges(passes);
  const std::vector<std::uint32_t> ends = WindowEnds(ranges, std::uint32_t(view.samples.size()), capacity);
  split_submatrices = SplitRanges(ranges, ends);
  std::uint32_t first = 0;
  for (std::uint32_t end : ends) {
    SampleWindow w;
    w.sample_first = first;
    w.sample_count = end - first;
    first = end;
    for (std::uint32_t s = w.sample_first; s < w.sample_first + w.sample_count; ++s)
      w.pixels.push_back(view.samples[s].pixel);
    std::sort(w.pixels.begin(), w.pixels.end());
    w.pixels.erase(std::unique(w.pixels.begin(), w.pixels.end()), w.pixels.end());
    std::vector<std::uint32_t> keep;
    w.passes = ClipPasses(passes, w.sample_first, w.sample_count, recompute, slack, keep);
    w.travel = ClipTravelGraph(travel, w.passes, keep);
    out.push_back(std::move(w));
  }
  return out;
}

}  // namespace

PreparedView::PreparedView(const RenderOptions& o)
    : opened(OpenView(o)),
      context(ContextOptions(o)),
      budget(o.device_budget ? o.device_budget : context.device_info().device_local_bytes) {
  const std::uint64_t slack = StorageBufferSlack(context);
  const BlockBytes block_bytes = DeviceBlockBytes(opened, slack);
  CheckLargestBlockFits(budget.budget_bytes(), block_bytes, opened.entry.empty_mesh_block);
  const ViewChunk& view = opened.view;
  max_cut = std::min<std::uint32_t>(view.max_cut_size ? view.max_cut_size : kDefaultMaxCutSize,
                                    layout::kMaxCutCapacity);
  // The view's own analysis where it has one (a view added by `ooc-prep view` sees other emitters
  // and occluders than the first), else the archive's.
  effects = ResolveEffects(ViewEffects(opened.manifest, opened.entry), opened.materials, o.effects,
                           !view.texture_color.empty());
  passes = MakePasses(o, opened, max_cut, slack);
  const bool recompute = o.cut_state == CutState::kRecomputed;
  // Counted as for stored cuts whatever --cut-state: the partition must not depend on what a
  // node chooses for its memory, so that shards of one frame may differ in it.
  work = SubmatrixWorkOf(opened, passes, effects, false);
  const BlockBytes payload = DeviceBlockBytes(opened, 0);
  light_read_bytes = payload.light;
  mesh_read_bytes = payload.mesh;
  if (o.shard) {
    ShardSelection s{*o.shard, {}, {}};
    s.load = std::move(
        PartitionShards(work, light_read_bytes, mesh_read_bytes, s.spec.count, s.model)[s.spec.index - 1]);
    passes = KeepPasses(passes, s.load.submatrices);
    shard = std::move(s);
  }
  adds_visible_emitters = effects.visible_emitters && (!shard || shard->spec.index == 1);
  travel = BuildTravelGraph(opened, passes, effects, block_bytes);
  // The sample windows: the whole view where the budget holds it next to the largest vertex,
  // else as many samples per window as fit beside that vertex (footprint.h: WindowReserveBytes).
  const std::uint64_t samples = view.samples.size(), pixels = std::uint64_t(view.width) * view.height;
  const std::uint64_t materials = opened.materials.size();
  const std::uint64_t largest = BlockResidency::LargestVertexNeed(travel, 0);
  std::uint32_t widest = 1, widest_entry = 4;  // the largest cut capacity and its entry bytes
  for (const ShadingPass& s : passes.list)
    if (std::uint64_t(s.cut_capacity) * s.cut_entry_bytes > std::uint64_t(widest) * widest_entry)
      widest = s.cut_capacity, widest_entry = s.cut_entry_bytes;
  auto reserve_of = [&](std::uint64_t n, std::uint64_t p, std::uint64_t scratch) {
    return WindowReserveBytes(
        {n, p, materials, effects.textures, recompute ? std::max<std::uint64_t>(scratch, 4) : 0}, slack);
  };
  // CLAMPCOMPENSATION's arrays span the frame whatever the windows (clamp_compensation.h).
  const bool compensation_may_run =
      ClampCompensationMayRun(o.clamp_compensation, ArchiveBounceCount(opened.manifest), bool(shard));
  const std::uint64_t compensation_bytes =
      compensation_may_run ? ClampCompensationDeviceBytes(view.width, view.height, slack) : 0;
  const std::uint64_t whole = reserve_of(samples, pixels, passes.cut_scratch_bytes) + compensation_bytes;
  if (budget.budget_bytes() >= largest + whole || samples == 0) {
    window_capacity = samples;
    windows.push_back({0, std::uint32_t(samples), {}, passes, travel});
    resident = AllocateResidentBuffers(context, budget, samples, pixels, opened.materials, recompute,
                                       passes.cut_scratch_bytes, effects.textures);
  } else {
    const std::uint64_t per_sample =
        WindowBytesPerSample(effects.textures, recompute ? std::uint64_t(widest) * widest_entry : 0);
    const std::uint64_t fixed = reserve_of(0, 0, 0) + compensation_bytes;
    const std::uint64_t least = std::min(samples, kMinWindowSamples);
    window_capacity =
        budget.budget_bytes() > largest + fixed ? (budget.budget_bytes() - largest - fixed) / per_sample : 0;
    if (window_capacity < least) {
      const std::uint64_t need = largest + fixed + least * per_sample;
      ThrowResourceLimit("device budget " + FormatBytes(budget.budget_bytes()) + " (" +
                         std::to_string(budget.budget_bytes()) + " B) holds the largest vertex (" +
                         FormatBytes(largest) + ") but not a window of " + std::to_string(least) +
                         " samples beside it: raise --device-budget to at least " + std::to_string(need));
    }
    windows = MakeWindows(view, passes, travel, window_capacity, recompute, slack, split_submatrices);
    std::uint64_t most_pixels = 0, scratch = 0;
    for (const SampleWindow& w : windows) {
      most_pixels = std::max<std::uint64_t>(most_pixels, w.pixels.size());
      scratch = std::max(scratch, w.passes.cut_scratch_bytes);
    }
    resident = AllocateResidentBuffers(context, budget, window_capacity, most_pixels, opened.materials,
                                       recompute, scratch, effects.textures);
  }
  if (compensation_may_run)
    compensation = std::make_unique<ClampCompensationKernel>(context, budget, view.width, view.height);
  // + the backend's two small buffers (the unbound binding, the work counters)
  reserve_bytes = budget.current_bytes() + kShadeFixedDeviceBytes;
  strategy_params = o.strategy_params;
  strategy_params.buffer = {budget.budget_bytes(), reserve_bytes, kMaxPrefetchVertices, o.eviction};
  ValidateStrategyParams(strategy_params);
}

VertexInvocations InvocationsAt(const PreparedView& p, const TravelVertex& v, const ShadingPass& pass,
                                std::uint64_t samples, bool first, bool recompute) {
  VertexInvocations n;
  if (first || recompute) n.lightcuts = samples;
  if (first) n.integrate = samples;
  if (v.mesh_block != kNoMeshBlock && !p.opened.mesh_block_entries[v.mesh_block].empty())
    n.visibility = samples * pass.cut_capacity;
  return n;
}

}  // namespace ooc::shade::detail
