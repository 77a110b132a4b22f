// `ooc-shade render` and `ooc-shade plan`: the paper's Algorithm 3 (OUTOFCORESHADING) for one view.
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <span>

#include "ooc/shade/render/gpu_profile.h"
#include "ooc/shade/render/render_options.h"

namespace ooc::shade {

// Renders options.view of options.archive through the out-of-core scheduler and writes the
// EXR (and PNG/stats when asked); with options.shard only that shard's submatrices, into a
// partial EXR that `merge` (merge.h) sums with the others. Returns the stats record (schemas/stats.json).
// Throws ooc::Error: kBadInput for a bad archive or graph, kResourceLimit when the budget cannot hold the
// largest block, kUnsupported when no usable Vulkan device exists, kWriteFailure for outputs.
nlohmann::json Render(const RenderOptions& options);

// `ooc-shade plan`: Render's steps up to SEARCHTRAVELPATH (the same archive checks, device
// sizes, reserve and BUILDGRAPH; options.output unused), then each of `strategies` searched and
// predicted under both evictions, nothing shaded. Returns PlanRecord's record (plan.h) with the
// device name, view, exact flag and cut state added, and with `shard_counts` the partition into
// each count of shards with its predicted speed-up ("shards": ShardPlanJson, shard.h). Throws as
// Render does. With `gpu`, also the render's predicted time on that device ("gpu_profile":
// PredictOnGpuProfile, gpu_profile.h); options.device_budget should then be its memory.
nlohmann::json Plan(const RenderOptions& options, std::span<const Strategy> strategies,
                    std::span<const std::uint32_t> shard_counts = {}, const GpuProfile* gpu = nullptr);

}  // namespace ooc::shade
