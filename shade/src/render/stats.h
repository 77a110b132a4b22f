// The stats record of one render (schemas/stats.json): its values, typed, and the one JSON writer.
#pragma once

#include <cstdint>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

#include "ooc/shade/core/cut_state.h"
#include "ooc/shade/core/eviction.h"
#include "ooc/shade/shading/vulkan_shading_backend.h"
#include "ooc/shade/strategies/plan.h"
#include "ooc/shade/strategies/strategy.h"

namespace ooc::shade::detail {

// Each member is one key of the record, grouped by its JSON section. The C++ types decide the
// JSON text (a count prints as an integer, a sum as a double, min_distance as the float it is),
// so they stay those of the values measured.
struct RenderStats {
  Strategy strategy = Strategy::kAuto;  // the one that ran, auto resolved
  Eviction eviction = Eviction::kMin;
  std::string device_name;
  struct {
    double total = 0, io_wait = 0, compute = 0, search = 0, io_busy = 0, io_hidden_fraction = 0;
    // Creating the shading backend: on lavapipe nearly all of it is the three kernels' pipelines
    // (the driver's SPIR-V compile), about 0.25 s of every render.
    double setup = 0;
  } time_s;
  // Device time by kernel (timestamp queries; empty where the queue has none), keyed by the
  // pipeline names "lightcuts", "cut_visibility", "integrate", "resolve".
  std::map<std::string, KernelTime> kernel_times;
  bool timestamps = false;
  BatchHostTimes host;  // the shading batches: one per scheduled vertex
  std::uint32_t vertices_visited = 0;
  WorkCounts work;
  struct {
    std::uint64_t bytes_read = 0, bytes_uploaded = 0, block_loads = 0, evictions = 0;
    // Vertices whose loads NEXTIO began while an earlier vertex ran, and those loaded in their
    // turn (CHECKBLOCK), which waited for their I/O.
    std::uint32_t prefetched_vertices = 0, synchronous_vertices = 0;
    // The simulator's prediction for the path under each eviction: predicted_bytes is the one
    // of `eviction`, predicted_bytes_by_eviction both (null where the path is rejected).
    PredictionByEviction predicted;
    std::uint64_t scheduled_bytes = 0;  // what the scheduler loaded, in predicted_bytes' units
    std::uint64_t unique_bytes = 0;     // every block once: the compulsory I/O
    // The sample windows' compulsory I/O summed (each window's blocks once): what windows that
    // each started from an empty device would read at the least. unique_bytes for one window.
    std::uint64_t windows_unique_bytes = 0;
    HostCacheStats host_cache;  // the host level (--host-budget)
    double prepare_s = 0;       // the I/O thread preparing the blocks it read
  } io;
  nlohmann::json host_memory;  // "host": HostFootprintJson and peak_rss_bytes
  struct {
    std::uint64_t budget_bytes = 0, peak_bytes = 0, reserve_bytes = 0, min_budget_bytes = 0;
    // The sample windows (prepared_view.h): how many, the samples each holds at most, and the
    // reserve's bytes, which are those windows' resident buffers.
    std::uint64_t windows = 1, window_samples = 0;
    std::uint64_t split_submatrices = 0;  // submatrices whose samples lie in more than one window
  } device;
  // Errors the validation layer reported so far (OOC_VALIDATION=1; 0 without it). Messages at
  // teardown come later: they go to stderr, which the validation CTest entries also scan.
  bool validation_enabled = false;
  std::uint64_t validation_errors = 0;
  struct {
    std::uint64_t vertices = 0;  // the view graph's
    std::uint32_t submatrices = 0, mesh_blocks = 0;
    std::uint64_t light_blocks = 0;
    std::uint32_t scheduled_vertices = 0;  // the travel graph's: one per pass and mesh block
    // Every pass's state (its samples' cut entries) summed: what all open at once would hold.
    std::uint64_t state_bytes = 0;
    CutState cut_state = CutState::kStored;
  } graph;
  struct {
    double error = 0;  // 0 with --exact
    bool exact = false;
    std::uint32_t max_cut_size = 0;
    double mean_cut_size = 0;
    // Cuts (a sample's in one pass) that max_cut_size ended with a node still above the error
    // criterion, out of `cuts`; the largest error bound one kept, relative to its estimate.
    std::uint64_t capped_cuts = 0, cuts = 0;
    float max_capped_bound = 0;
    // With --aovs: the samples' lightcut error bounds (the error_bound layer) summed, over the
    // luminance the kernels summed (the image less the emitters the camera sees).
    std::optional<double> error_bound_fraction;
  } lightcuts;
  std::uint64_t shadow_rays = 0;
  // The geometry term bound (d² clamped from below) and the luminance it removed and kept;
  // removed_fraction is derived from the two.
  struct {
    float min_distance = 0;
    float min_distance_fraction = 0;  // min_distance over the samples' extent (min_distance.h)
    double removed_luminance = 0, kept_luminance = 0;
    // --clamp-compensation's mode, whether it ran and why, and the luminance it gave back
    // (clamp_compensation.h); compensated_fraction is derived like removed_fraction.
    std::string compensation = "auto";
    bool compensated = false;
    std::string compensation_why;
    double compensated_luminance = 0;
  } clamping;
  nlohmann::json effects;  // ResolveEffects' report
  std::string kernel_variant;
  std::string visibility_invocations;  // "sample" or "entry" (ShadingSetup::visibility_per_sample)
};

// The record as JSON: the keys of schemas/stats.json, "io.predicted_bytes" null where the path
// is rejected.
nlohmann::json StatsJson(const RenderStats& stats);

// Writes `stats` as indented JSON to `path` through a temporary file and a rename, so a reader
// never sees half a record. Throws kWriteFailure.
void WriteStatsFile(const std::filesystem::path& path, const nlohmann::json& stats);

}  // namespace ooc::shade::detail
