// The manifest chunk: JSON text summarizing the archive (docs/format.md "Manifest").
#include "ooc/format/manifest.h"

#include <cstring>
#include <limits>
#include <set>

#include "ooc/format/archive.h"
#include "ooc/format/error.h"

namespace ooc {

namespace {

constexpr int kMaxManifestDepth = 64;  // nlohmann's dump and copy recurse; keep them shallow

// Parsed text gives unsigned numbers, json built in C++ signed ones: accept both.
bool IsNonNegativeInteger(const nlohmann::json& j) {
  return j.is_number_unsigned() || (j.is_number_integer() && j.get<std::int64_t>() >= 0);
}

void RequireUnsigned(const nlohmann::json& obj, const char* key, const std::string& at) {
  const auto it = obj.find(key);
  if (it == obj.end()) ThrowBadInput(at + ": missing \"" + key + "\"");
  if (!IsNonNegativeInteger(*it)) ThrowBadInput(at + ": \"" + key + "\" must be a non-negative integer");
}

}  // namespace

void ValidateManifest(const nlohmann::json& m, const std::string& where) {
  const std::string at = where + ": manifest";
  if (!m.is_object()) ThrowBadInput(at + " is not a JSON object");
  const auto format = m.find("format");
  if (format == m.end() || !format->is_string() || format->get<std::string>() != kManifestFormat)
    ThrowBadInput(at + ": \"format\" must be \"" + std::string(kManifestFormat) + "\"");
  const auto version = m.find("version");
  if (version == m.end() || !version->is_number_integer() || version->get<std::int64_t>() < 1)
    ThrowBadInput(at + ": \"version\" must be a positive integer");
  if (version->get<std::int64_t>() > kManifestVersion)
    ThrowUnsupported(at + ": version " + std::to_string(version->get<std::int64_t>()) +
                     " is newer than this build (max " + std::to_string(kManifestVersion) + ")");
  if (const auto scene = m.find("scene"); scene != m.end() && !scene->is_object())
    ThrowBadInput(at + ": \"scene\" must be an object");
  const auto views = m.find("views");
  if (views == m.end() || !views->is_array()) ThrowBadInput(at + ": \"views\" must be an array");
  std::set<std::string> names;
  for (std::size_t i = 0; i < views->size(); ++i) {
    const nlohmann::json& v = (*views)[i];
    const std::string vat = at + ": views[" + std::to_string(i) + "]";
    if (!v.is_object()) ThrowBadInput(vat + " is not an object");
    const auto name = v.find("name");
    if (name == v.end() || !name->is_string() || name->get<std::string>().empty())
      ThrowBadInput(vat + ": \"name\" must be a non-empty string");
    if (!names.insert(name->get<std::string>()).second)
      ThrowBadInput(vat + ": view name \"" + name->get<std::string>() + "\" is used twice");
    const auto res = v.find("resolution");
    if (res == v.end() || !res->is_array() || res->size() != 2 || !IsNonNegativeInteger((*res)[0]) ||
        !IsNonNegativeInteger((*res)[1]) || (*res)[0].get<std::uint64_t>() == 0 ||
        (*res)[1].get<std::uint64_t>() == 0)
      ThrowBadInput(vat + ": \"resolution\" must be [width, height] with positive integers");
    for (const char* key : {"samples", "submatrices", "mesh_blocks", "light_blocks", "vertices"})
      RequireUnsigned(v, key, vat);
    if (const auto spp = v.find("spp");
        spp != v.end() && (!IsNonNegativeInteger(*spp) || spp->get<std::uint64_t>() == 0))
      ThrowBadInput(vat + ": \"spp\" must be a positive integer");
    if (const auto chunk = v.find("view_chunk"); chunk != v.end() && !IsNonNegativeInteger(*chunk))
      ThrowBadInput(vat + ": \"view_chunk\" must be a non-negative integer (the id of a view chunk)");
    if (const auto graph = v.find("graph_file");
        graph != v.end() && (!graph->is_string() || graph->get_ref<const std::string&>().empty()))
      ThrowBadInput(vat + ": \"graph_file\" must be a non-empty string");
    if (const auto empty = v.find("empty_mesh_block"); empty != v.end() && !empty->is_null()) {
      const std::uint64_t blocks = v["mesh_blocks"].get<std::uint64_t>();
      if (!IsNonNegativeInteger(*empty) || empty->get<std::uint64_t>() >= blocks ||
          empty->get<std::uint64_t>() > std::numeric_limits<std::uint32_t>::max())
        ThrowBadInput(vat + ": \"empty_mesh_block\" must be null or a mesh block id below \"mesh_blocks\" (" +
                      std::to_string(blocks) + ")");
    }
  }
}

nlohmann::json ManifestViewJson(const ManifestView& view) {
  nlohmann::json v;
  v["name"] = view.name;
  v["resolution"] = {view.width, view.height};
  if (view.spp) v["spp"] = *view.spp;
  v["samples"] = view.samples;
  v["submatrices"] = view.submatrices;
  v["mesh_blocks"] = view.mesh_blocks;
  v["light_blocks"] = view.light_blocks;
  v["vertices"] = view.vertices;
  v["view_chunk"] = view.view_chunk;
  if (!view.graph_file.empty()) v["graph_file"] = view.graph_file;
  v["empty_mesh_block"] = nullptr;
  if (view.empty_mesh_block) v["empty_mesh_block"] = *view.empty_mesh_block;
  if (const auto& c = view.camera)
    v["camera"] = {{"eye", c->eye},
                   {"target", c->target},
                   {"up", c->up},
                   {"fov_deg", c->fov_deg},
                   {"fov_axis", c->fov_axis}};
  return v;
}

nlohmann::json ManifestJson(const Manifest& manifest) {
  const ManifestScene& s = manifest.scene;
  nlohmann::json m;
  m["format"] = kManifestFormat;
  m["version"] = kManifestVersion;
  m["generator"] = manifest.generator;
  m["scene"] = {{"source", s.source},       {"triangles", s.triangles},
                {"materials", s.materials}, {"punctual_lights", s.punctual_lights},
                {"vpls", s.vpls},           {"bounces", s.bounces},
                {"seed", s.seed},           {"dropped_triangles", s.dropped_triangles}};
  m["views"] = nlohmann::json::array();
  for (const ManifestView& view : manifest.views) m["views"].push_back(ManifestViewJson(view));
  if (!manifest.effects.is_null()) m["effects"] = manifest.effects;
  return m;
}

std::vector<std::byte> EncodeManifest(const nlohmann::json& manifest) {
  ValidateManifest(manifest, "EncodeManifest");
  const std::string text = manifest.dump();
  std::vector<std::byte> out(text.size());
  std::memcpy(out.data(), text.data(), text.size());
  return out;
}

std::vector<std::byte> EncodeManifest(const Manifest& manifest) {
  return EncodeManifest(ManifestJson(manifest));
}

nlohmann::json ParseManifest(std::span<const std::byte> payload, const std::string& where) {
  const char* begin = reinterpret_cast<const char*>(payload.data());
  bool too_deep = false;
  const nlohmann::json::parser_callback_t limit_depth = [&](int depth, nlohmann::json::parse_event_t,
                                                            nlohmann::json&) {
    if (depth > kMaxManifestDepth) too_deep = true;
    return !too_deep;
  };
  nlohmann::json m;
  try {
    m = nlohmann::json::parse(begin, begin + payload.size(), limit_depth);
  } catch (const nlohmann::json::exception& e) {
    ThrowBadInput(where + ": manifest is not valid JSON: " + e.what());
  }
  if (too_deep)
    ThrowBadInput(where + ": manifest nests deeper than " + std::to_string(kMaxManifestDepth) + " levels");
  ValidateManifest(m, where);
  return m;
}

nlohmann::json ReadManifest(const ArchiveReader& archive) {
  const auto i = archive.Find(ChunkKind::kManifest, 0);
  if (!i) ThrowBadInput(archive.name() + ": archive has no manifest chunk (kind manifest, id 0)");
  return ParseManifest(archive.ReadChunk(*i), archive.Where(*i));
}

namespace {

// One entry of a validated manifest's "views".
ManifestView ReadView(const nlohmann::json& v) {
  ManifestView view;
  view.name = v["name"].get<std::string>();
  view.width = v["resolution"][0].get<std::uint64_t>();
  view.height = v["resolution"][1].get<std::uint64_t>();
  if (v.contains("spp")) view.spp = v["spp"].get<std::uint64_t>();
  view.samples = v["samples"].get<std::uint64_t>();
  view.submatrices = v["submatrices"].get<std::uint64_t>();
  view.mesh_blocks = v["mesh_blocks"].get<std::uint64_t>();
  view.light_blocks = v["light_blocks"].get<std::uint64_t>();
  view.vertices = v["vertices"].get<std::uint64_t>();
  if (v.contains("view_chunk")) view.view_chunk = v["view_chunk"].get<std::uint64_t>();
  if (v.contains("graph_file")) view.graph_file = v["graph_file"].get<std::string>();
  if (v.contains("empty_mesh_block") && !v["empty_mesh_block"].is_null())
    view.empty_mesh_block = v["empty_mesh_block"].get<std::uint32_t>();
  return view;
}

}  // namespace

std::vector<ManifestView> ManifestViews(const nlohmann::json& manifest) {
  std::vector<ManifestView> views;
  for (const nlohmann::json& v : manifest["views"]) views.push_back(ReadView(v));
  return views;
}

std::optional<ManifestView> FindManifestView(const nlohmann::json& manifest, std::string_view name) {
  for (const nlohmann::json& v : manifest["views"])
    if (v["name"].get_ref<const std::string&>() == name) return ReadView(v);
  return std::nullopt;
}

}  // namespace ooc
