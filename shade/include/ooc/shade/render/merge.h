// `ooc-shade merge`: the partial images of `render --shard I/N` summed into the frame.
//
// Each shard's EXR holds the sums of its submatrices' contributions, so the frame is their sum
// channel by channel: R, G, B, direct, indirect, cut_size and error_bound (a sum of bounds
// bounds the sum of errors). The emission layer and the emitters the camera sees are a
// per-pixel value, not a sum over submatrices: shard 1 alone carries them. Before summing,
// merge checks that the parts make one frame: each readable and intact (its channels' and its
// record's checksums), all of one archive, graph file, view, shard count and settings, each
// shard once, and their submatrices covering the view once.
#pragma once

#include <filesystem>
#include <nlohmann/json.hpp>
#include <vector>

namespace ooc::shade {

struct MergeOptions {
  std::vector<std::filesystem::path> parts;  // the shards' EXRs, any order
  std::filesystem::path output;              // -o OUT.exr
  std::filesystem::path stats;               // --stats FILE (empty: none)
  std::filesystem::path png;                 // --png FILE (empty: none)
};

// Writes options.output (and the stats and PNG when asked) and returns the merged stats record:
// the shards' records with counts, bytes and seconds summed (the frame's node-seconds; the
// slowest shard's total in time_s.slowest_shard), peaks the largest, means and fractions
// recomputed over the sums, and "shards": one row per shard (host, time, bytes read, predicted
// time). Throws kBadInput naming the part (or the missing shard) that makes the set no frame,
// kUnsupported for a record of a newer version, kWriteFailure for the outputs, kBadArguments
// for no parts.
nlohmann::json MergeShards(const MergeOptions& options);

// The merged stats record of shard stats records given in shard order, and the rows of
// "shards" beside them (MergeShards' record without the image).
nlohmann::json MergeShardStats(const std::vector<nlohmann::json>& stats, nlohmann::json shard_rows);

}  // namespace ooc::shade
