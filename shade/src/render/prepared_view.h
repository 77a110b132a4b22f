// What Render and Plan share: a view opened on the device with its travel graph built (BUILDGRAPH).
#pragma once

#include <cstdint>
#include <optional>
#include <vector>

#include "clamp_compensation.h"
#include "ooc/shade/core/travel_graph.h"
#include "ooc/shade/render/render_options.h"
#include "ooc/shade/render/shard.h"
#include "ooc/shade/shading/effects.h"
#include "ooc/shade/shading/vulkan_shading_backend.h"
#include "ooc/shade/strategies/strategy.h"
#include "ooc/shade/vulkan/device_memory.h"
#include "ooc/shade/vulkan/vulkan_context.h"
#include "resident_buffers.h"
#include "view_setup.h"

namespace ooc::shade::detail {

// The scheduler's submatrices: one pass per view submatrix, or with --exact each submatrix's
// VPLs split into passes of max_cut leaves (ShadingPass). Each pass has a state of its own.
struct ShadingPasses {
  std::vector<ShadingPass> list;
  std::vector<std::vector<std::uint32_t>> passes_of;  // per view submatrix: its passes
  std::vector<std::uint32_t> light_block;             // per pass: its light block (shared)
  std::vector<std::uint64_t> state_bytes;             // per pass: its state on the device
  // With recomputed cuts: the largest pass's cut entries, the one scratch a cut is rebuilt in.
  std::uint64_t cut_scratch_bytes = 0;
};

// A sample window: a contiguous range of the view's samples (sample-tree order) whose samples,
// accumulators, pixel index and framebuffer part are resident while its passes run. Each pass
// is clipped to the window (a submatrix's samples are shaded independently of each other), so a
// window has its own passes, states and travel graph. A view the budget holds whole is one
// window, today's render exactly: its passes and graph are the view's.
struct SampleWindow {
  std::uint32_t sample_first = 0, sample_count = 0;
  // Several windows: the distinct pixels of the window's samples, ascending (RESOLVE's grid).
  // Empty for a single window: every pixel of the view.
  std::vector<std::uint32_t> pixels;
  ShadingPasses passes;
  TravelGraph travel;
};

// The shard a render shades (--shard): its place in the partition and what the model predicts.
struct ShardSelection {
  ShardSpec spec;
  ShardLoad load;
  ShardCostModel model;
};

// The stages up to SEARCHTRAVELPATH, run by the constructor in this order: open the view, open
// the device, check the budget against the largest block, resolve the effects, size the passes
// and their states, keep a shard's (--shard), upload the resident buffers (which fixes the
// reserve) and BUILDGRAPH.
// Render and Plan both start here, so a plan sees the very graph, budget and reserve a render
// would. Built in place and never moved: the buffers point at the context and the budget.
struct PreparedView {
  explicit PreparedView(const RenderOptions& options);
  PreparedView(const PreparedView&) = delete;
  PreparedView& operator=(const PreparedView&) = delete;

  OpenedView opened;
  VulkanContext context;
  DeviceBudget budget;        // --device-budget, or the device's own memory
  std::uint32_t max_cut = 0;  // the cut size the view's states were budgeted for, capped
  // Every view submatrix's work and the device-independent block bytes (payloads, no slack):
  // what the shards are cut by, the same on every node.
  std::vector<SubmatrixWork> work;
  std::vector<std::uint64_t> light_read_bytes, mesh_read_bytes;
  std::optional<ShardSelection> shard;  // set with --shard: then passes hold its submatrices only
  ShadingPasses passes;
  // The sample windows, in sample order (one when the budget holds the whole view); the
  // resident buffers are sized for the largest and hold one window at a time.
  std::vector<SampleWindow> windows;
  std::uint64_t window_capacity = 0;    // samples per window at most
  std::uint64_t split_submatrices = 0;  // submatrices whose samples lie in more than one window
  ResidentBuffers resident;
  // CLAMPCOMPENSATION's per-pixel arrays, where it may run (ClampCompensationMayRun): part of
  // the reserve, beside the windows' buffers.
  std::unique_ptr<ClampCompensationKernel> compensation;
  // What the scheduler holds back from the budget: all allocated so far, and the backend's own.
  std::uint64_t reserve_bytes = 0;
  // The view's travel graph (all passes, whole submatrices): what plan's kernels and the shards
  // count. The scheduler walks each window's own (windows[w].travel).
  Effects effects;
  // RESOLVE adds the emitters the camera sees: where that effect is on, in a whole frame or in
  // shard 1 only, so that the merged frame counts them once.
  bool adds_visible_emitters = true;
  TravelGraph travel;
  // The strategy flags with the device the buffer simulator emulates: the same budget, reserve
  // and prefetch depth as the scheduler, so the search judges paths by what the render will do.
  StrategyParams strategy_params;
};

// The kernel invocations a render launches at vertex v (of a graph whose passes `pass` belongs
// to, `samples` of them shaded there): SAMPLELIGHTCUTS at the pass's first vertex (at every vertex
// with recomputed cuts) and INTEGRATE at its first, one sample per invocation; VISIBILITYTEST at
// a vertex with a non-empty mesh block, one (sample, cut entry) per invocation. What `plan`
// counts and `plan --gpu-profile` charges; 0 for a kernel that does not run there.
struct VertexInvocations {
  std::uint64_t lightcuts = 0, visibility = 0, integrate = 0;
};
VertexInvocations InvocationsAt(const PreparedView& p, const TravelVertex& v, const ShadingPass& pass,
                                std::uint64_t samples, bool first, bool recompute);

}  // namespace ooc::shade::detail
