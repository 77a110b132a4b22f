// `ooc-shade plan --gpu-profile`: what a render of the view would take on another device, from
// the buffer simulator's per-vertex loads at that device's memory and the kernels' measured cost
// on this machine scaled by the device's speed-up over it.
//
// The model, per sample window in order (each starting from the blocks the last one left, as the
// render's scheduler does), per vertex v_k of the window's travel path (the one the render's
// --strategy searches at the profile's memory):
//   upload_k  = bytes the simulator loads for v_k / upload bandwidth
//               (+ the same bytes / disk bandwidth the first time a block is read from disk),
//   kernel_k  = v_k's kernel invocations (as `plan` counts them) x this machine's seconds per
//               invocation / kernel speed-up, + the per-vertex host overhead,
//   the copy engine runs the uploads in path order, each no earlier than the end of v_{k-P-1}'s
//   kernels (P = the scheduler's prefetch depth: NEXTIO loads at most P vertices ahead, so a
//   load waits for the room an earlier vertex frees), and v_k's kernels start when both its
//   upload and v_{k-1}'s kernels are done.
// The total adds the per-render fixed time. It is a model: kernel time is assumed proportional
// to the invocations, and the speed-up is a parameter (the presets state where theirs come from).
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <string_view>

#include "ooc/shade/render/shard.h"

namespace ooc::shade {

struct GpuProfile {
  std::string name = "custom";
  std::uint64_t device_bytes = 0;  // memory=SIZE: the device budget the plan simulates (0: --device-budget's)
  double upload_bytes_per_s = 12e9;  // pcie=GB/s: host -> device
  double read_bytes_per_s = 0;       // disk=GB/s: disk -> host for a block's first read (0: in host memory)
  double kernel_speedup = 1;         // speedup=X: the kernels' speed over this machine's measured cost
  double vertex_s = 50e-6;           // vertex_us=N: host time per scheduled vertex beyond the kernels
  double fixed_s = 0.5;              // fixed_s=S: a render's set-up that shades nothing
  // This machine's seconds per kernel invocation: shard.h's defaults, lightcuts_us=,
  // visibility_us=, integrate_us=, or a render's stats (CalibrateFromStats, plan --kernel-stats).
  ShardCostModel here;
  std::string here_from = "ShardCostModel defaults";
  std::string kernel_stats;  // plan --kernel-stats: a render's stats file to calibrate `here` by
};

// "PRESET[,key=value...]" or "key=value,...": presets `gtx680` (the paper's 2 GB card) and
// `h100` (80 GB); keys memory (a size, as --device-budget), pcie, disk (GB/s), speedup,
// vertex_us, fixed_s, lightcuts_us, visibility_us, integrate_us. Throws kBadArguments naming
// the item (`what` is the flag).
GpuProfile ParseGpuProfile(std::string_view spec, std::string_view what);

// Sets profile.here's per-invocation costs from a render's stats on this machine (`render
// --stats`, time_s.kernels) and the plan's invocation counts of the same view (`planned`: the
// plan record's "kernels"), for a prediction calibrated on the very view. Throws kBadInput naming
// `what` (the file) and the JSON pointer when a time is missing.
nlohmann::json ReadKernelStats(const std::string& path);  // the file's JSON; kBadInput if none
void CalibrateFromStats(GpuProfile& profile, const nlohmann::json& stats, const nlohmann::json& planned,
                        std::string_view what);

// The profile as JSON (every parameter, for the plan record).
nlohmann::json ToJson(const GpuProfile& profile);

namespace detail {
struct PreparedView;
}
struct RenderOptions;

// The prediction for `p` (prepared at the profile's memory) on `profile`: {"profile",
// "uploaded_bytes", "read_bytes", "vertices", "kernel_s", "upload_s", "read_s", "stall_s" (time
// the kernels wait for uploads), "predicted_s", "bound" ("transfers" where the uploads and reads
// take longer than the kernels, else "kernels")}. Runs the
// strategy's search once per window.
nlohmann::json PredictOnGpuProfile(const detail::PreparedView& p, const RenderOptions& options,
                                   const GpuProfile& profile);

}  // namespace ooc::shade
