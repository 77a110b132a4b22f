// The manifest chunk: JSON text summarizing the archive (docs/format.md "Manifest").
#include "ooc/format/manifest.h"

#include <cmath>
#include <cstring>
#include <limits>
#include <set>

#include "ooc/format/archive.h"
#include "ooc/format/error.h"
#include "ooc/format/json_reader.h"

namespace ooc {

namespace {

constexpr int kMaxManifestDepth = 64;  // nlohmann's dump and copy recurse; keep them shallow

// The scene analysis: an object of effects, each an object whose optional "simulated" is a bool
// and "why" a string (shade and inspect read both).
void ValidateEffects(const JsonReader& effects) {
  for (const auto& [name, value] : effects.Object().items()) {
    const JsonReader e = *effects.Find(name);
    e.Object();
    if (const auto simulated = e.Find("simulated")) simulated->Bool();
    if (const auto why = e.Find("why")) why->String();
  }
}

std::array<float, 3> ReadVec3(const JsonReader& v) {
  if (v.Size() != 3) v.Fail("must be an array of 3 numbers");
  std::array<float, 3> out{};
  for (std::size_t k = 0; k < 3; ++k) {
    const double x = v.Element(k).Number();
    if (!std::isfinite(float(x))) v.Element(k).Fail("must be a finite number");
    out[k] = float(x);
  }
  return out;
}

// A view's "camera": what prep traced its primary rays from.
ManifestCamera ValidateCamera(const JsonReader& c) {
  c.Object();
  ManifestCamera camera;
  camera.eye = ReadVec3(c.Member("eye"));
  camera.target = ReadVec3(c.Member("target"));
  camera.up = ReadVec3(c.Member("up"));
  const JsonReader fov = c.Member("fov_deg");
  camera.fov_deg = float(fov.Number());
  if (!(camera.fov_deg > 0 && camera.fov_deg < 180)) fov.Fail("must be a number in (0, 180)");
  const JsonReader axis = c.Member("fov_axis");
  camera.fov_axis = axis.String();
  if (camera.fov_axis != "x" && camera.fov_axis != "y" && camera.fov_axis != "smaller")
    axis.Fail("must be \"x\", \"y\" or \"smaller\"");
  if (const auto near = c.Find("near_clip")) {
    const double d = near->Number();
    if (!(d >= 0) || !std::isfinite(float(d))) near->Fail("must be a finite number >= 0");
    camera.near_clip = float(d);
  }
  if (const auto far = c.Find("far_clip")) {
    const double d = far->Number();
    if (!(d > camera.near_clip.value_or(0.0f)) || !std::isfinite(float(d)))
      far->Fail("must be a finite number beyond near_clip (or 0)");
    camera.far_clip = float(d);
  }
  return camera;
}

void ValidateView(const JsonReader& v, std::set<std::string>& names) {
  v.Object();
  const JsonReader name = v.Member("name");
  if (name.String().empty()) name.Fail("must be a non-empty string");
  if (!names.insert(name.String()).second)
    name.Fail("names view \"" + name.String() + "\", which is used twice");
  const JsonReader res = v.Member("resolution");
  if (res.Size() != 2 || res.Element(0).Unsigned() == 0 || res.Element(1).Unsigned() == 0)
    res.Fail("must be [width, height] with positive integers");
  for (const char* key : {"samples", "submatrices", "mesh_blocks", "light_blocks", "vertices"})
    v.Member(key).Unsigned();
  if (const auto spp = v.Find("spp"); spp && spp->Unsigned() == 0) spp->Fail("must be a positive integer");
  if (const auto chunk = v.Find("view_chunk")) chunk->Unsigned();  // the id of a view chunk
  if (const auto graph = v.Find("graph_file"); graph && graph->String().empty())
    graph->Fail("must be a non-empty string");
  if (const auto empty = v.Find("empty_mesh_block"); empty && !empty->IsNull()) {
    const std::uint64_t blocks = v.Member("mesh_blocks").Unsigned();
    if (empty->Unsigned() >= blocks || empty->Unsigned() > std::numeric_limits<std::uint32_t>::max())
      empty->Fail("must be null or a mesh block id below \"mesh_blocks\" (" + std::to_string(blocks) + ")");
  }
  for (const char* key : {"light_block_first", "mesh_block_first"})
    if (const auto first = v.Find(key)) first->Unsigned();
  if (const auto camera = v.Find("camera")) ValidateCamera(*camera);
  if (const auto effects = v.Find("effects")) ValidateEffects(*effects);
  if (const auto prep = v.Find("prep")) {
    prep->Object();
    prep->Member("adaptive_spp").Bool();
    for (const char* key :
         {"max_cut", "device_budget", "block_bytes", "min_split_samples", "min_split_vpls"}) {
      const JsonReader n = prep->Member(key);
      if (n.Unsigned() == 0 || (std::string(key) != "device_budget" && std::string(key) != "block_bytes" &&
                                n.Unsigned() > std::numeric_limits<std::uint32_t>::max()))
        n.Fail("must be a positive integer");
    }
    if (const auto depth = prep->Find("initial_light_depth");
        depth && depth->Unsigned() > kMaxInitialLightDepth)
      depth->Fail("must be an integer from 0 to " + std::to_string(kMaxInitialLightDepth));
  }
}

}  // namespace

void ValidateManifest(const nlohmann::json& m, const std::string& where) {
  const JsonReader root(m, where + ": manifest");
  if (!m.is_object()) root.Fail("must be a JSON object");
  const JsonReader format = root.Member("format");
  if (!format.json().is_string() || format.String() != kManifestFormat)
    format.Fail("must be \"" + std::string(kManifestFormat) + "\"");
  const JsonReader version = root.Member("version");
  if (!version.json().is_number_integer() || version.Integer() < 1)
    version.Fail("must be a positive integer");
  if (version.Integer() > kManifestVersion)
    ThrowUnsupported(where + ": manifest version " + std::to_string(version.Integer()) +
                     " is newer than this build (max " + std::to_string(kManifestVersion) + ")");
  if (const auto generator = root.Find("generator")) generator->String();
  if (const auto scene = root.Find("scene")) scene->Object();
  if (const auto effects = root.Find("effects")) ValidateEffects(*effects);
  const JsonReader views = root.Member("views");
  std::set<std::string> names;
  for (std::size_t i = 0; i < views.Size(); ++i) ValidateView(views.Element(i), names);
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
  if (view.light_block_first) v["light_block_first"] = view.light_block_first;
  if (view.mesh_block_first) v["mesh_block_first"] = view.mesh_block_first;
  if (const auto& c = view.camera) {
    v["camera"] = {{"eye", c->eye},
                   {"target", c->target},
                   {"up", c->up},
                   {"fov_deg", c->fov_deg},
                   {"fov_axis", c->fov_axis}};
    if (c->near_clip) v["camera"]["near_clip"] = *c->near_clip;
    if (c->far_clip) v["camera"]["far_clip"] = *c->far_clip;
  }
  if (!view.effects.is_null()) v["effects"] = view.effects;
  if (const auto& p = view.prep)
    v["prep"] = {{"adaptive_spp", p->adaptive_spp},           {"max_cut", p->max_cut},
                 {"device_budget", p->device_budget},         {"block_bytes", p->block_bytes},
                 {"min_split_samples", p->min_split_samples}, {"min_split_vpls", p->min_split_vpls}};
  // Written only where it is not the default, so views made at the default keep the bytes of before.
  if (const auto& p = view.prep; p && p->initial_light_depth != 2)
    v["prep"]["initial_light_depth"] = p->initial_light_depth;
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
  if (!s.source_path.empty()) m["scene"]["source_path"] = s.source_path;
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
  // nlohmann's lexer ends the input at a NUL byte, so "{...}\0garbage" would parse; JSON text
  // holds no raw NUL.
  for (std::size_t i = 0; i < payload.size(); ++i)
    if (payload[i] == std::byte{0})
      ThrowBadInput(where + ": manifest has a NUL byte at offset " + std::to_string(i) +
                    " (JSON text has none)");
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

// One entry of a validated manifest's "views" (the reads are checked all the same).
ManifestView ReadView(const JsonReader& v) {
  ManifestView view;
  view.name = v.Member("name").String();
  view.width = v.Member("resolution").Element(0).Unsigned();
  view.height = v.Member("resolution").Element(1).Unsigned();
  if (const auto spp = v.Find("spp")) view.spp = spp->Unsigned();
  view.samples = v.Member("samples").Unsigned();
  view.submatrices = v.Member("submatrices").Unsigned();
  view.mesh_blocks = v.Member("mesh_blocks").Unsigned();
  view.light_blocks = v.Member("light_blocks").Unsigned();
  view.vertices = v.Member("vertices").Unsigned();
  if (const auto chunk = v.Find("view_chunk")) view.view_chunk = chunk->Unsigned();
  if (const auto graph = v.Find("graph_file")) view.graph_file = graph->String();
  if (const auto empty = v.Find("empty_mesh_block"); empty && !empty->IsNull())
    view.empty_mesh_block = std::uint32_t(empty->Unsigned());
  if (const auto first = v.Find("light_block_first")) view.light_block_first = first->Unsigned();
  if (const auto first = v.Find("mesh_block_first")) view.mesh_block_first = first->Unsigned();
  if (const auto camera = v.Find("camera")) view.camera = ValidateCamera(*camera);
  if (const auto effects = v.Find("effects")) view.effects = effects->json();
  if (const auto prep = v.Find("prep")) {
    ManifestViewPrep p;
    p.adaptive_spp = prep->Member("adaptive_spp").Bool();
    p.max_cut = std::uint32_t(prep->Member("max_cut").Unsigned());
    p.device_budget = prep->Member("device_budget").Unsigned();
    p.block_bytes = prep->Member("block_bytes").Unsigned();
    p.min_split_samples = std::uint32_t(prep->Member("min_split_samples").Unsigned());
    p.min_split_vpls = std::uint32_t(prep->Member("min_split_vpls").Unsigned());
    if (const auto depth = prep->Find("initial_light_depth"))
      p.initial_light_depth = std::uint32_t(depth->Unsigned());
    view.prep = p;
  }
  return view;
}

}  // namespace

std::vector<ManifestView> ManifestViews(const nlohmann::json& manifest) {
  const JsonReader views = JsonReader(manifest, "manifest").Member("views");
  std::vector<ManifestView> out;
  for (std::size_t i = 0; i < views.Size(); ++i) out.push_back(ReadView(views.Element(i)));
  return out;
}

const nlohmann::json& ViewEffects(const nlohmann::json& manifest, const ManifestView& view) {
  static const nlohmann::json kNone;
  if (!view.effects.is_null()) return view.effects;
  const auto it = manifest.find("effects");
  return it != manifest.end() ? *it : kNone;
}

std::optional<ManifestView> FindManifestView(const nlohmann::json& manifest, std::string_view name) {
  for (ManifestView& v : ManifestViews(manifest))
    if (v.name == name) return std::move(v);
  return std::nullopt;
}

}  // namespace ooc
