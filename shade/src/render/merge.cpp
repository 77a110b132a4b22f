// `ooc-shade merge` (merge.h): shards' partial images checked against each other and summed.
#include "ooc/shade/render/merge.h"

#include <algorithm>
#include <map>
#include <optional>
#include <string>

#include "ooc/format/archive.h"
#include "ooc/format/error.h"
#include "ooc/format/log.h"
#include "ooc/format/open_beneath.h"
#include "ooc/shade/core/travel_graph.h"
#include "ooc/shade/output/image_output.h"
#include "ooc/shade/render/shard.h"
#include "shard_image.h"
#include "stats.h"

namespace ooc::shade {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

// Per-pixel layers, not sums over submatrices: the shard that adds the visible emitters (shard
// 1) carries them and the others hold zeros.
bool IsPerPixelChannel(const std::string& name) { return name.rfind("emission.", 0) == 0; }

// One part as read and checked on its own.
struct Part {
  std::string path;
  ExrChannels exr;
  json record;
  ShardSpec spec;
  std::vector<std::uint32_t> submatrices;
};

const json& Field(const json& record, const char* pointer, const std::string& path) {
  const json::json_pointer p(pointer);
  if (!record.contains(p))
    ThrowBadInput(path + ": its ooc.shard record has no " + pointer + " (the file is corrupt)");
  return record[p];
}

template <typename T>
T FieldAs(const json& record, const char* pointer, const std::string& path) {
  const json& v = Field(record, pointer, path);
  try {
    return v.get<T>();
  } catch (const json::exception&) {
    ThrowBadInput(path + ": its ooc.shard record's " + pointer + " is " + v.dump() +
                  " (the file is corrupt)");
  }
}

const std::string* Attribute(const ExrChannels& exr, const char* name) {
  for (const ExrAttribute& a : exr.attributes)
    if (a.name == name) return &a.value;
  return nullptr;
}

// Reads one part and checks what it can alone: the record is there and intact, and so is
// every channel it lists.
Part ReadPart(const fs::path& file) {
  Part part{file.string(), ReadExrChannels(file.string()), {}, {}, {}};
  const std::string& path = part.path;
  const std::string* text = Attribute(part.exr, detail::kShardAttribute);
  if (!text)
    ThrowBadInput(
        path + ": no ooc.shard record in its EXR header: not a partial image of `ooc-shade render --shard`");
  const std::string* checksum = Attribute(part.exr, detail::kShardChecksumAttribute);
  if (!checksum || *checksum != detail::Hex64(Checksum64(std::as_bytes(std::span<const char>(*text)))))
    ThrowBadInput(path + ": its ooc.shard record does not match its checksum (the file is corrupt)");
  part.record = json::parse(*text, nullptr, false);
  if (part.record.is_discarded() || !part.record.is_object())
    ThrowBadInput(path + ": its ooc.shard record is not a JSON object (the file is corrupt)");
  const int version = FieldAs<int>(part.record, "/version", path);
  if (version != detail::kShardRecordVersion)
    ThrowUnsupported(path + ": ooc.shard record version " + std::to_string(version) + ", this build reads " +
                     std::to_string(detail::kShardRecordVersion));
  part.spec.index = FieldAs<std::uint32_t>(part.record, "/shard/index", path);
  part.spec.count = FieldAs<std::uint32_t>(part.record, "/shard/count", path);
  if (part.spec.index < 1 || part.spec.index > part.spec.count || part.spec.count > kMaxShards)
    ThrowBadInput(path + ": shard " + std::to_string(part.spec.index) + "/" +
                  std::to_string(part.spec.count) + " is no shard (the file is corrupt)");
  const std::uint32_t submatrix_count = FieldAs<std::uint32_t>(part.record, "/submatrix_count", path);
  if (submatrix_count > kMaxNodeSubmatrices)
    ThrowBadInput(path + ": " + std::to_string(submatrix_count) +
                  " submatrices, more than a graph holds (the file is corrupt)");
  part.submatrices =
      FromRuns(Field(part.record, "/submatrices", path), submatrix_count, path + ": /submatrices");
  const json& channels = Field(part.record, "/channels", path);
  if (!channels.is_object() || channels.size() != part.exr.names.size())
    ThrowBadInput(path + ": its channels are not the ones its ooc.shard record lists (the file is corrupt)");
  for (std::size_t c = 0; c < part.exr.names.size(); ++c) {
    const std::string& name = part.exr.names[c];
    if (!channels.contains(name) || channels[name] != detail::ChannelChecksum(part.exr.planes[c]))
      ThrowBadInput(path + ": channel " + name + " does not match its checksum (the file is corrupt)");
  }
  if (FieldAs<std::uint32_t>(part.record, "/settings/width", path) != std::uint32_t(part.exr.width) ||
      FieldAs<std::uint32_t>(part.record, "/settings/height", path) != std::uint32_t(part.exr.height))
    ThrowBadInput(path + ": " + std::to_string(part.exr.width) + "x" + std::to_string(part.exr.height) +
                  " pixels, not the size its ooc.shard record says (the file is corrupt)");
  return part;
}

std::string ShardName(const ShardSpec& s) { return std::to_string(s.index) + "/" + std::to_string(s.count); }

std::string ArchiveName(const json& r) {
  return r["archive"].value("name", std::string("?")) + " (index checksum " +
         r["archive"].value("index_checksum", std::string("?")) + ")";
}

// The first key under `a` and `b` whose values differ, as a pointer ("/effects/glossy").
std::string FirstDifference(const json& a, const json& b, const std::string& at = "") {
  if (a.is_object() && b.is_object()) {
    for (const auto& [key, value] : a.items()) {
      if (!b.contains(key)) return at + "/" + key;
      if (value != b[key]) return FirstDifference(value, b[key], at + "/" + key);
    }
    for (const auto& [key, value] : b.items())
      if (!a.contains(key)) return at + "/" + key;
  }
  return at;
}

// Checks `part` belongs to the frame `first` belongs to.
void CheckSameFrame(const Part& first, const Part& part) {
  const json &r = part.record, &f = first.record;
  const std::string& path = part.path;
  if (r["archive"]["index_checksum"] != f["archive"]["index_checksum"] ||
      r["archive"]["file_bytes"] != f["archive"]["file_bytes"])
    ThrowBadInput(path + ": a shard of archive " + ArchiveName(r) + ", but " + first.path + " is of " +
                  ArchiveName(f));
  if (r["view"] != f["view"])
    ThrowBadInput(path + ": a shard of view " + r["view"].dump() + ", but " + first.path + " is of view " +
                  f["view"].dump());
  if (r["graph_checksum"] != f["graph_checksum"])
    ThrowBadInput(path + ": a shard of another graph file of view " + r["view"].dump() + " than " +
                  first.path);
  if (r["submatrix_count"] != f["submatrix_count"])
    ThrowBadInput(path + ": a shard of a view of " + r["submatrix_count"].dump() + " submatrices, but " +
                  first.path + " is of one of " + f["submatrix_count"].dump());
  if (part.spec.count != first.spec.count)
    ThrowBadInput(path + ": shard " + ShardName(part.spec) + ", but " + first.path + " is shard " +
                  ShardName(first.spec));
  if (r["settings"] != f["settings"]) {
    const std::string key = FirstDifference(r["settings"], f["settings"]);
    const json::json_pointer p(key);
    ThrowBadInput(path + ": rendered with " + key.substr(1) + " " +
                  (r["settings"].contains(p) ? r["settings"][p].dump() : "unset") + ", but " + first.path +
                  " with " + (f["settings"].contains(p) ? f["settings"][p].dump() : "unset") +
                  ": the shards of a frame must share their settings");
  }
  if (part.exr.names != first.exr.names)
    ThrowBadInput(path + ": its channels are not those of " + first.path);
}

// ---- The stats ----

const json* At(const json& j, const json::json_pointer& p) { return j.contains(p) ? &j[p] : nullptr; }

// A sum over the shards: integers stay integers; null where any shard has null (a prediction
// the scheduler rejected, no timestamps); absent where the first shard has no such key.
void Sum(json& out, const std::vector<json>& stats, const char* pointer) {
  const json::json_pointer p(pointer);
  if (!At(stats[0], p)) return;
  bool integers = true;
  std::uint64_t whole = 0;
  double real = 0;
  for (const json& s : stats) {
    const json* v = At(s, p);
    if (!v || !v->is_number()) {
      out[p] = nullptr;
      return;
    }
    integers = integers && v->is_number_unsigned();
    if (v->is_number_unsigned()) whole += v->get<std::uint64_t>();
    real += v->get<double>();
  }
  out[p] = integers ? json(whole) : json(real);
}

void Max(json& out, const std::vector<json>& stats, const char* pointer) {
  const json::json_pointer p(pointer);
  if (!At(stats[0], p)) return;
  std::optional<json> best;
  for (const json& s : stats) {
    const json* v = At(s, p);
    if (v && v->is_number() && (!best || v->get<double>() > best->get<double>())) best = *v;
  }
  out[p] = best ? *best : json();
}

// The mean of a per-shard mean weighted by `weight_pointer` (a summed count): null where any
// shard has null.
void WeightedMean(json& out, const std::vector<json>& stats, const char* pointer,
                  const char* weight_pointer) {
  const json::json_pointer p(pointer), w(weight_pointer);
  if (!At(stats[0], p)) return;
  double sum = 0, weights = 0;
  for (const json& s : stats) {
    const json *v = At(s, p), *wt = At(s, w);
    if (!v || !v->is_number()) {
      out[p] = nullptr;
      return;
    }
    const double weight = wt && wt->is_number() ? wt->get<double>() : 0.0;
    sum += v->get<double>() * weight;
    weights += weight;
  }
  out[p] = weights > 0 ? sum / weights : 0.0;
}

double Number(const json& j, const char* pointer) {
  const json* v = At(j, json::json_pointer(pointer));
  return v && v->is_number() ? v->get<double>() : 0.0;
}

}  // namespace

json MergeShardStats(const std::vector<json>& stats, json shard_rows) {
  OOC_CHECK(!stats.empty());
  json out = stats[0];
  out.erase("shard");
  for (const char* p : {"/time_s/total",
                        "/time_s/io_wait",
                        "/time_s/compute",
                        "/time_s/search",
                        "/time_s/io_busy",
                        "/time_s/setup",
                        "/time_s/kernels/SAMPLELIGHTCUTS",
                        "/time_s/kernels/VISIBILITYTEST",
                        "/time_s/kernels/INTEGRATE",
                        "/time_s/kernels/RESOLVE",
                        "/io/bytes_read",
                        "/io/bytes_uploaded",
                        "/io/block_loads",
                        "/io/evictions",
                        "/io/prefetched_vertices",
                        "/io/synchronous_vertices",
                        "/io/predicted_bytes",
                        "/io/scheduled_bytes",
                        "/io/predicted_bytes_by_eviction/min",
                        "/io/predicted_bytes_by_eviction/lru",
                        "/io/unique_bytes",
                        "/io/windows_unique_bytes",
                        "/validation_errors",
                        "/graph/scheduled_vertices",
                        "/graph/state_bytes",
                        "/lightcuts/capped_cuts",
                        "/lightcuts/cuts",
                        "/rays/shadow",
                        "/work/cut_refinements",
                        "/work/visibility_tests",
                        "/work/chunk_traversals",
                        "/work/bvh_nodes_visited",
                        "/work/triangles_tested",
                        "/clamping/removed_luminance",
                        "/clamping/kept_luminance",
                        "/clamping/compensated_luminance",
                        "/kernels/dispatches/SAMPLELIGHTCUTS",
                        "/kernels/dispatches/VISIBILITYTEST",
                        "/kernels/dispatches/INTEGRATE",
                        "/kernels/dispatches/RESOLVE",
                        "/kernels/batches"})
    Sum(out, stats, p);
  if (stats[0].contains("time_s") && stats[0]["time_s"].contains("kernels") &&
      stats[0]["time_s"]["kernels"].is_null())
    out["time_s"]["kernels"] = nullptr;
  for (const char* p : {"/device/budget_bytes", "/device/peak_bytes", "/device/reserve_bytes",
                        "/device/min_budget_bytes", "/lightcuts/max_capped_bound"})
    Max(out, stats, p);
  WeightedMean(out, stats, "/time_s/io_hidden_fraction", "/time_s/io_busy");
  for (const char* p :
       {"/time_s/host_per_vertex/record", "/time_s/host_per_vertex/submit", "/time_s/host_per_vertex/wait"})
    WeightedMean(out, stats, p, "/graph/scheduled_vertices");
  WeightedMean(out, stats, "/lightcuts/mean_cut_size", "/lightcuts/cuts");
  WeightedMean(out, stats, "/lightcuts/error_bound_fraction", "/clamping/kept_luminance");
  const double cuts = Number(out, "/lightcuts/cuts");
  if (out.contains("lightcuts"))
    out["lightcuts"]["capped_fraction"] = cuts > 0 ? Number(out, "/lightcuts/capped_cuts") / cuts : 0.0;
  const double removed = Number(out, "/clamping/removed_luminance"),
               kept = Number(out, "/clamping/kept_luminance");
  if (out.contains("clamping"))
    out["clamping"]["removed_fraction"] = removed + kept > 0 ? removed / (removed + kept) : 0.0;
  if (out.contains("clamping") && out["clamping"].contains("compensated_luminance"))
    out["clamping"]["compensated_fraction"] =
        removed + kept > 0 ? Number(out, "/clamping/compensated_luminance") / (removed + kept) : 0.0;
  bool validation = true;
  double slowest = 0;
  for (const json& s : stats) {
    validation = validation && s.value("validation_enabled", false);
    slowest = std::max(slowest, Number(s, "/time_s/total"));
  }
  out["validation_enabled"] = validation;
  out["time_s"]["slowest_shard"] = slowest;
  out["shards"] = std::move(shard_rows);
  return out;
}

json MergeShards(const MergeOptions& o) {
  if (o.parts.empty()) ThrowBadArguments("merge: no partial images given");
  if (o.output.empty()) ThrowBadArguments("-o: an output path is required");
  CheckRegularOutput(o.output, "image");
  if (!o.stats.empty()) CheckRegularOutput(o.stats, "stats file");
  if (!o.png.empty()) CheckRegularOutput(o.png, "PNG preview");
  std::vector<Part> parts;
  for (const fs::path& file : o.parts) {
    parts.push_back(ReadPart(file));
    CheckSameFrame(parts.front(), parts.back());
  }
  const Part& first = parts.front();
  const std::uint32_t count = first.spec.count;
  std::vector<const Part*> by_index(count + 1, nullptr);
  for (const Part& part : parts) {
    const Part*& slot = by_index[part.spec.index];
    if (slot)
      ThrowBadInput(part.path + ": shard " + ShardName(part.spec) + " again (" + slot->path + " is shard " +
                    ShardName(part.spec) + " too)");
    slot = &part;
  }
  std::string missing;
  for (std::uint32_t i = 1; i <= count; ++i)
    if (!by_index[i]) missing += (missing.empty() ? "" : ", ") + ShardName({i, count});
  if (!missing.empty())
    ThrowBadInput("shard " + missing + " of view " + first.record["view"].dump() + " of " +
                  ArchiveName(first.record) + (missing.find(',') == std::string::npos ? " is" : " are") +
                  " missing: merge needs all " + std::to_string(count));
  // Every submatrix in exactly one shard: shards cut by another partition (another model or
  // settings, another build) are refused, not summed into a wrong frame.
  const std::uint32_t submatrix_count = first.record["submatrix_count"].get<std::uint32_t>();
  std::vector<const Part*> owner(submatrix_count, nullptr);
  for (std::uint32_t i = 1; i <= count; ++i)
    for (std::uint32_t m : by_index[i]->submatrices) {
      if (owner[m])
        ThrowBadInput(by_index[i]->path + ": submatrix " + std::to_string(m) + " is in " + owner[m]->path +
                      " too: the shards were cut by different partitions");
      owner[m] = by_index[i];
    }
  const auto uncovered = std::find(owner.begin(), owner.end(), nullptr);
  if (uncovered != owner.end())
    ThrowBadInput("submatrix " + std::to_string(uncovered - owner.begin()) + " of " +
                  std::to_string(submatrix_count) +
                  " is in no shard: the shards were cut by different partitions");
  const bool emitters = first.record["settings"]["effects"]["visible_emitters"].get<bool>();
  for (std::uint32_t i = 1; i <= count; ++i)
    if (by_index[i]->record["adds_visible_emitters"] != (emitters && i == 1))
      ThrowBadInput(by_index[i]->path + ": shard " + ShardName(by_index[i]->spec) +
                    (i == 1 ? " lacks" : " carries") + " the emitters the camera sees (the file is corrupt)");

  // The sums, in shard order so that the result does not depend on the order of the arguments.
  const std::size_t pixels = std::size_t(first.exr.width) * std::size_t(first.exr.height);
  const std::vector<std::string>& names = first.exr.names;
  std::vector<std::vector<float>> planes(names.size(), std::vector<float>(pixels, 0.0f));
  for (std::size_t c = 0; c < names.size(); ++c) {
    if (IsPerPixelChannel(names[c])) {
      planes[c] = by_index[1]->exr.planes[c];
      continue;
    }
    for (std::uint32_t i = 1; i <= count; ++i) {
      const std::vector<float>& add = by_index[i]->exr.planes[c];
      for (std::size_t k = 0; k < pixels; ++k) planes[c][k] += add[k];
    }
  }
  std::vector<float> rgb(3 * pixels, 0.0f);
  std::vector<ExrChannel> extra;
  for (std::size_t c = 0; c < names.size(); ++c) {
    if (names[c] == "R" || names[c] == "G" || names[c] == "B") {
      const int k = names[c] == "R" ? 0 : names[c] == "G" ? 1 : 2;
      for (std::size_t i = 0; i < pixels; ++i) rgb[3 * i + k] = planes[c][i];
    } else {
      extra.push_back({names[c], planes[c]});
    }
  }
  WriteExr(o.output.string(), first.exr.width, first.exr.height, rgb, extra);
  if (!o.png.empty()) WritePng(o.png.string(), first.exr.width, first.exr.height, rgb);

  std::vector<json> stats;
  json rows = json::array();
  for (std::uint32_t i = 1; i <= count; ++i) {
    const json& r = by_index[i]->record;
    stats.push_back(r["stats"]);
    const json& s = r["stats"];
    rows.push_back({{"index", i},
                    {"file", by_index[i]->path},
                    {"host", r.value("host", std::string())},
                    {"device_name", s.value("device_name", std::string())},
                    {"strategy", s.value("strategy", std::string())},
                    {"submatrices", by_index[i]->submatrices.size()},
                    {"time_s", Number(s, "/time_s/total")},
                    {"bytes_read", s.contains("io") ? s["io"].value("bytes_read", std::uint64_t{0}) : 0},
                    {"predicted", r["predicted"]}});
  }
  json merged = MergeShardStats(stats, std::move(rows));
  merged["merge"] = {{"archive", first.record["archive"]}, {"view", first.record["view"]}, {"count", count}};
  if (!o.stats.empty()) detail::WriteStatsFile(o.stats, merged);
  LogInfo("merged " + std::to_string(count) + " shards into " + o.output.string());
  return merged;
}

}  // namespace ooc::shade
