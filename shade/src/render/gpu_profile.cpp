// `plan --gpu-profile` (gpu_profile.h): the per-vertex timeline of a render on another device.
#include "ooc/shade/render/gpu_profile.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <fstream>
#include <string>
#include <vector>

#include "ooc/format/error.h"
#include "ooc/format/units.h"
#include "ooc/shade/core/buffer_simulator.h"
#include "prepared_view.h"

namespace ooc::shade {
namespace {

// The presets. Speed-ups are the ratio of peak FP32 throughput to this machine's 2 AVX2 cores
// (2 x 2.45 GHz x 32 flop/cycle = 157 Gflop/s): GTX 680 3.09 Tflop/s (20x), H100 SXM 67 Tflop/s
// (400x, taken as 300x for its lower share on divergent traversal). Upload rates are what a
// pinned copy reaches on the bus (PCIe 3.0 x16 for the GTX 680, 5.0 x16 for the H100), not the
// bus's peak. Only a measurement on the device can check them (docs/bench-render.md).
GpuProfile Preset(std::string_view name, std::string_view what) {
  GpuProfile p;
  p.name = std::string(name);
  if (name == "gtx680") {
    p.device_bytes = 2ull << 30;
    p.upload_bytes_per_s = 11e9;
    p.kernel_speedup = 20;
  } else if (name == "h100") {
    p.device_bytes = 80ull << 30;
    p.upload_bytes_per_s = 50e9;
    p.kernel_speedup = 300;
  } else {
    ThrowBadArguments(std::string(what) + ": '" + std::string(name) +
                      "' is not a profile (gtx680, h100) or a key=value item");
  }
  return p;
}

double ParsePositive(std::string_view text, std::string_view item, std::string_view what, bool zero_ok) {
  double v = 0;
  const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), v);
  if (ec != std::errc() || end != text.data() + text.size() || !std::isfinite(v) || v < 0 ||
      (!zero_ok && v == 0))
    ThrowBadArguments(std::string(what) + ": '" + std::string(item) +
                      "': " + (zero_ok ? "not a number >= 0" : "not a number > 0"));
  return v;
}

}  // namespace

nlohmann::json ReadKernelStats(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) ThrowBadInput(path + ": cannot open the stats file");
  nlohmann::json j = nlohmann::json::parse(f, nullptr, false);
  if (j.is_discarded()) ThrowBadInput(path + ": not JSON");
  return j;
}

GpuProfile ParseGpuProfile(std::string_view spec, std::string_view what) {
  GpuProfile p;
  bool first = true;
  std::size_t at = 0;
  while (at <= spec.size()) {
    const std::size_t comma = std::min(spec.find(',', at), spec.size());
    const std::string_view item = spec.substr(at, comma - at);
    at = comma + 1;
    const std::size_t eq = item.find('=');
    if (eq == std::string_view::npos) {
      if (!first)
        ThrowBadArguments(std::string(what) + ": '" + std::string(item) + "': a preset comes first");
      p = Preset(item, what);
      first = false;
      continue;
    }
    first = false;
    const std::string_view key = item.substr(0, eq), value = item.substr(eq + 1);
    if (key == "memory") {
      p.device_bytes = ParseSize(value, std::string(what) + " memory");
    } else if (key == "pcie") {
      p.upload_bytes_per_s = 1e9 * ParsePositive(value, item, what, false);
    } else if (key == "disk") {
      p.read_bytes_per_s = 1e9 * ParsePositive(value, item, what, true);
    } else if (key == "speedup") {
      p.kernel_speedup = ParsePositive(value, item, what, false);
    } else if (key == "vertex_us") {
      p.vertex_s = 1e-6 * ParsePositive(value, item, what, true);
    } else if (key == "fixed_s") {
      p.fixed_s = ParsePositive(value, item, what, true);
    } else if (key == "lightcuts_us") {
      p.here.lightcuts_s = 1e-6 * ParsePositive(value, item, what, true);
      p.here_from = "given";
    } else if (key == "visibility_us") {
      p.here.visibility_s = 1e-6 * ParsePositive(value, item, what, true);
      p.here_from = "given";
    } else if (key == "integrate_us") {
      p.here.integrate_s = 1e-6 * ParsePositive(value, item, what, true);
      p.here_from = "given";
    } else {
      ThrowBadArguments(std::string(what) + ": '" + std::string(key) +
                        "' is not a key (memory, pcie, disk, speedup, vertex_us, fixed_s, lightcuts_us, "
                        "visibility_us, integrate_us)");
    }
  }
  return p;
}

void CalibrateFromStats(GpuProfile& profile, const nlohmann::json& stats, const nlohmann::json& planned,
                        std::string_view what) {
  if (!stats.is_object()) ThrowBadInput(std::string(what) + ": not a JSON object (a render's --stats file?)");
  double* costs[] = {&profile.here.lightcuts_s, &profile.here.visibility_s, &profile.here.integrate_s};
  const char* kernels[] = {"SAMPLELIGHTCUTS", "VISIBILITYTEST", "INTEGRATE"};
  for (int k = 0; k < 3; ++k) {
    const nlohmann::json::json_pointer at("/time_s/kernels/" + std::string(kernels[k]));
    if (!stats.contains(at) || !stats[at].is_number())
      ThrowBadInput(std::string(what) + ": " + at.to_string() +
                    ": no kernel time (a render's --stats file?)");
    const double invocations = planned[kernels[k]]["invocations"].get<double>();
    *costs[k] = invocations > 0 ? stats[at].get<double>() / invocations : 0.0;
  }
  profile.here_from = std::string(what);
}

nlohmann::json ToJson(const GpuProfile& p) {
  return {{"name", p.name},
          {"device_bytes", p.device_bytes},
          {"upload_bytes_per_s", p.upload_bytes_per_s},
          {"read_bytes_per_s", p.read_bytes_per_s},
          {"kernel_speedup", p.kernel_speedup},
          {"vertex_s", p.vertex_s},
          {"fixed_s", p.fixed_s},
          {"here_s_per_invocation",
           {{"SAMPLELIGHTCUTS", p.here.lightcuts_s},
            {"VISIBILITYTEST", p.here.visibility_s},
            {"INTEGRATE", p.here.integrate_s},
            {"from", p.here_from}}}};
}

nlohmann::json PredictOnGpuProfile(const detail::PreparedView& p, const RenderOptions& o,
                                   const GpuProfile& g) {
  const bool recompute = o.cut_state == CutState::kRecomputed;
  const Strategy strategy = ParseStrategy(o.strategy);
  const std::uint32_t prefetch = p.strategy_params.buffer.max_prefetch_vertices;
  double now_kernels = 0;  // when the last vertex's kernels end
  double kernel_s = 0, upload_s = 0, read_s = 0, stall_s = 0;
  std::uint64_t uploaded = 0, read = 0, vertices = 0;
  std::vector<bool> read_once(p.travel.block_count(), false);  // the host holds a block once read
  std::vector<std::uint32_t> carried;  // the blocks a window leaves on the device for the next
  for (const detail::SampleWindow& w : p.windows) {
    const TravelGraph& graph = w.travel;
    if (graph.vertex_count() == 0) continue;
    const std::vector<std::uint32_t> path = SearchTravelPath(graph, strategy, p.strategy_params);
    BufferSimulator sim(graph, p.strategy_params.buffer, path);
    sim.Adopt(carried);
    std::vector<double> kernel_end(path.size(), 0);
    std::vector<bool> started(graph.submatrix_count(), false);
    double copy_free = now_kernels;  // the copy engine, from the window's start
    for (std::size_t k = 0; k < path.size(); ++k) {
      const std::uint32_t v = path[k];
      const TravelVertex& tv = graph.vertices[v];
      const std::uint64_t bytes = sim.SwapIn(v);
      // A block's first read comes from disk (the host keeps it after: the paper's two levels).
      std::uint64_t from_disk = 0;
      BlockId blocks[2];
      const int n = graph.BlocksOf(v, blocks);
      for (int b = 0; b < n; ++b) {
        const BlockId id = blocks[b];
        const std::uint32_t key = graph.BlockKey(id);
        if (key >= read_once.size()) read_once.resize(key + 1, false);
        if (!read_once[key]) {
          read_once[key] = true;
          from_disk += graph.BlockBytes(id);
        }
      }
      const double up = double(bytes) / g.upload_bytes_per_s;
      const double disk = g.read_bytes_per_s > 0 ? double(from_disk) / g.read_bytes_per_s : 0.0;
      // The kernels of v: its pass's samples in this window, as `plan` counts invocations.
      const ShadingPass& pass = w.passes.list[tv.submatrix];
      const detail::VertexInvocations calls =
          detail::InvocationsAt(p, tv, pass, pass.sample_count, !started[tv.submatrix], recompute);
      started[tv.submatrix] = true;
      const double here = double(calls.lightcuts) * g.here.lightcuts_s +
                          double(calls.visibility) * g.here.visibility_s +
                          double(calls.integrate) * g.here.integrate_s;
      const double kernels = here / g.kernel_speedup + g.vertex_s;
      // The timeline (gpu_profile.h): the upload waits for the copy engine and for the room that
      // vertex k - P - 1 frees; the kernels for the upload and the previous kernels.
      double ready = now_kernels;
      if (bytes > 0) {
        double start = copy_free;
        if (k > prefetch) start = std::max(start, kernel_end[k - prefetch - 1]);
        copy_free = start + disk + up;
        ready = copy_free;
      }
      const double begin = std::max(now_kernels, ready);
      stall_s += begin - now_kernels;
      now_kernels = begin + kernels;
      kernel_end[k] = now_kernels;
      kernel_s += kernels;
      upload_s += up;
      read_s += disk;
      uploaded += bytes;
      read += from_disk;
      ++vertices;
    }
    sim.Finish();
    carried = sim.ResidentKeys();
  }
  const double total = g.fixed_s + now_kernels;
  return {{"profile", ToJson(g)},
          {"strategy", o.strategy},
          {"windows", p.windows.size()},
          {"vertices", vertices},
          {"uploaded_bytes", uploaded},
          {"read_bytes", read},
          {"kernel_s", kernel_s},
          {"upload_s", upload_s},
          {"read_s", read_s},
          {"stall_s", stall_s},
          {"predicted_s", total},
          {"bound", upload_s + read_s > kernel_s ? "transfers" : "kernels"}};
}

}  // namespace ooc::shade
