// The record a shard's partial image carries in its EXR header (shard_image.h).
#include "shard_image.h"

#include <unistd.h>

#include <charconv>
#include <cstdio>
#include <cstdlib>
#include <filesystem>

#include "clamp_compensation.h"
#include "ooc/format/archive.h"

namespace ooc::shade::detail {

std::string Hex64(std::uint64_t value) {
  char text[17];
  std::snprintf(text, sizeof text, "%016llx", static_cast<unsigned long long>(value));
  return text;
}

namespace {

// The float as the shortest decimal that reads back as it (0.05f as 0.05), for messages.
double ShortestDecimal(float x) {
  char text[32];
  const auto end = std::to_chars(text, text + sizeof text - 1, x).ptr;
  *end = '\0';
  return std::strtod(text, nullptr);
}

}  // namespace

std::string ChannelChecksum(std::span<const float> values) {
  return Hex64(Checksum64(std::as_bytes(values)));
}

nlohmann::json ShardRecord(const RenderOptions& o, const PreparedView& p, const nlohmann::json& stats) {
  const ShardSelection& s = *p.shard;
  const ArchiveHeader& header = p.opened.archive.header();
  const std::span<const std::uint32_t> graph_nodes(p.opened.graph.submatrix_data);
  char host[256] = {};
  if (::gethostname(host, sizeof host - 1) != 0) host[0] = '\0';
  const nlohmann::json settings = {{"width", p.opened.view.width},
                                   {"height", p.opened.view.height},
                                   {"error", o.exact ? 0.0 : ShortestDecimal(o.error)},
                                   {"exact", o.exact},
                                   {"min_distance", ShortestDecimal(o.min_distance)},
                                   {"clamp_compensation", ClampCompensationName(o.clamp_compensation)},
                                   {"aovs", o.aovs},
                                   {"effects",
                                    {{"glossy", p.effects.glossy},
                                     {"occlusion", p.effects.occlusion},
                                     {"visible_emitters", p.effects.visible_emitters},
                                     {"textures", p.effects.textures}}},
                                   {"model", ToJson(s.model)}};
  return {{"version", kShardRecordVersion},
          {"archive",
           {{"name", std::filesystem::path(o.archive).filename().string()},
            {"index_checksum", Hex64(header.index_checksum)},
            {"file_bytes", header.file_bytes}}},
          {"graph_checksum", Hex64(Checksum64(std::as_bytes(graph_nodes)))},
          {"view", o.view},
          {"shard", {{"index", s.spec.index}, {"count", s.spec.count}}},
          {"submatrix_count", p.opened.view.submatrices.size()},
          {"submatrices", ToRuns(s.load.submatrices)},
          {"adds_visible_emitters", p.adds_visible_emitters},
          {"settings", settings},
          {"host", std::string(host)},
          {"predicted", ToJson(s.load, s.model)},
          {"stats", stats}};
}

}  // namespace ooc::shade::detail
