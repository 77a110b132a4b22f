// The partial image of a shard (`render --shard I/N`): the record its EXR header carries, by
// which `merge` checks that the shards it is given make one frame, and sums them.
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <span>
#include <string>

#include "ooc/shade/render/render_options.h"
#include "prepared_view.h"

namespace ooc::shade::detail {

// The EXR string attributes: the record (JSON), and its XXH3-64 (hex), so that a damaged record
// is told from a shard of something else.
inline constexpr const char* kShardAttribute = "ooc.shard";
inline constexpr const char* kShardChecksumAttribute = "ooc.shard.checksum";
inline constexpr int kShardRecordVersion = 1;

// The record of the shard p renders (p.shard set), docs/cluster.md "The partial image":
//   "version", "archive": {"name", "index_checksum", "file_bytes"} (the archive's identity: its
//   index checksum covers every chunk's), "graph_checksum" (the view's graph file), "view",
//   "shard": {"index", "count"}, "submatrix_count", "submatrices" (ascending [first, last] runs),
//   "adds_visible_emitters", "settings" (what every shard must share: size, error, exact, aovs,
//   effects, the cost model; not the strategy, budget, eviction or cut state, which change how
//   a shard is shaded, not what), "host", "predicted" (the model's figures for the shard)
//   and "stats" (its stats record). WriteImages adds "channels": the XXH3-64 of each channel.
nlohmann::json ShardRecord(const RenderOptions& options, const PreparedView& p, const nlohmann::json& stats);

// "%016x" of a 64-bit value, as the record writes checksums.
std::string Hex64(std::uint64_t value);
// The XXH3-64 of a channel's float values (their bytes, row-major), as Hex64.
std::string ChannelChecksum(std::span<const float> values);

}  // namespace ooc::shade::detail
