// `ooc-prep inspect`: a summary of an archive from its index and manifest.
#include "ooc/format/inspect.h"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <optional>

#include "ooc/format/archive.h"
#include "ooc/format/error.h"
#include "ooc/format/manifest.h"
#include "ooc/format/units.h"
#include "ooc/format/view_chunk.h"

namespace ooc {
namespace {

// The stored sample fields of a manifest view, from its view chunk's header alone (the samples
// are not read, so inspect stays fast on views of millions of samples): "sample_fields",
// "sample_bytes" and, where wo is rebuilt, "eye". A view chunk that is missing or whose header
// does not decode gets null fields and "sample_fields_error" (inspect summarizes; render and
// the full decoder reject such a view).
void AddSampleFields(const ArchiveReader& archive, const ManifestView& manifest_view, nlohmann::json& view) {
  view["sample_fields"] = nullptr;
  view["sample_bytes"] = nullptr;
  const auto e = archive.Find(ChunkKind::kView, manifest_view.view_chunk);
  if (!e) {
    view["sample_fields_error"] = "the archive has no view chunk " + std::to_string(manifest_view.view_chunk);
    return;
  }
  std::vector<std::byte> head(std::min<std::uint64_t>(kViewHeaderBytes, archive.PayloadBytes(*e)));
  // Through the reader's descriptor: the path may name something else (a FIFO) by now.
  const ssize_t n = ::pread(archive.fd(), head.data(), head.size(), off_t(archive.PayloadOffset(*e)));
  if (n != ssize_t(head.size())) ThrowBadInput(archive.Where(*e) + ": reading the view header failed");
  try {
    const ViewChunkHeader h = DecodeViewChunkHeader(head, archive.PayloadBytes(*e), archive.Where(*e));
    view["sample_fields"] = StoredSampleFields(h.omitted_fields);
    view["sample_bytes"] = StoredSampleBytes(h.omitted_fields);
    if (h.omitted_fields & kViewOmitsWo) view["eye"] = {h.eye[0], h.eye[1], h.eye[2]};
    view["sample_arrays"] = nlohmann::json::array();
    if (h.sample_arrays & kViewTextureColor) view["sample_arrays"].push_back("texture_color");
  } catch (const Error& err) {
    view["sample_fields_error"] = err.what();
  }
}

}  // namespace

nlohmann::json InspectArchive(const std::filesystem::path& path) {
  const ArchiveReader archive = ArchiveReader::Open(path);
  const ArchiveHeader& h = archive.header();
  nlohmann::json info;
  info["archive"] = path.string();
  info["archive_bytes"] = archive.file_bytes();
  info["format_version"] = std::to_string(h.version_major) + "." + std::to_string(h.version_minor);
  info["required_features"] = h.required_features;
  info["optional_features"] = h.optional_features;
  info["chunks"] = archive.chunk_count();

  std::uint64_t triangles = 0, geometry_chunks = 0, vpls = 0, light_chunks = 0, materials = 0;
  std::uint64_t textures = 0, texels = 0;
  Bounds3 bounds;
  std::map<std::string, nlohmann::json> by_kind;
  for (const ChunkEntry& e : archive.entries()) {
    nlohmann::json& k = by_kind[ChunkKindName(e.kind)];
    if (k.is_null()) k = {{"chunks", 0}, {"payload_bytes", 0}, {"items", 0}};
    k["chunks"] = k["chunks"].get<std::uint64_t>() + 1;
    k["payload_bytes"] = k["payload_bytes"].get<std::uint64_t>() + e.payload_bytes;
    k["items"] = k["items"].get<std::uint64_t>() + e.item_count;
    if (e.kind == ChunkKind::kGeometry) {
      triangles += e.item_count;
      ++geometry_chunks;
      bounds.Extend(e.bounds);
    } else if (e.kind == ChunkKind::kLights) {
      vpls += e.item_count;
      ++light_chunks;
    } else if (e.kind == ChunkKind::kMaterials) {
      materials += e.item_count;
    } else if (e.kind == ChunkKind::kTexture) {
      ++textures;
      texels += e.item_count;
    }
  }
  info["geometry"] = {{"triangles", triangles}, {"chunks", geometry_chunks}, {"bounds", nullptr}};
  if (!bounds.empty())
    info["geometry"]["bounds"] = {{"lo", {bounds.lo[0], bounds.lo[1], bounds.lo[2]}},
                                  {"hi", {bounds.hi[0], bounds.hi[1], bounds.hi[2]}}};
  info["lights"] = {{"vpls", vpls}, {"chunks", light_chunks}};
  info["materials"] = materials;
  info["textures"] = {{"images", textures}, {"texels", texels}};
  info["chunks_by_kind"] = nlohmann::json::object();
  for (auto& [name, k] : by_kind) info["chunks_by_kind"][name] = k;

  info["views"] = nlohmann::json::array();
  if (archive.Find(ChunkKind::kManifest, 0)) {
    const nlohmann::json manifest = ReadManifest(archive);
    for (const ManifestView& v : ManifestViews(manifest)) {
      nlohmann::json view = {{"name", v.name},
                             {"resolution", {v.width, v.height}},
                             {"samples", v.samples},
                             {"submatrices", v.submatrices},
                             {"mesh_blocks", v.mesh_blocks},
                             {"light_blocks", v.light_blocks},
                             {"vertices", v.vertices},
                             {"view_chunk", v.view_chunk}};
      if (!v.graph_file.empty()) view["graph_file"] = v.graph_file;
      if (const auto& c = v.camera) {
        view["camera"] = {{"eye", c->eye},
                          {"target", c->target},
                          {"up", c->up},
                          {"fov_deg", c->fov_deg},
                          {"fov_axis", c->fov_axis}};
        if (c->near_clip) view["camera"]["near_clip"] = *c->near_clip;
        if (c->far_clip) view["camera"]["far_clip"] = *c->far_clip;
      }
      AddSampleFields(archive, v, view);
      info["views"].push_back(view);
    }
    if (manifest.contains("scene")) info["scene"] = manifest["scene"];
    if (manifest.contains("effects")) info["effects"] = manifest["effects"];
  }
  return info;
}

void PrintInspect(const nlohmann::json& info, std::ostream& out) {
  auto u = [&](const nlohmann::json& j) { return std::to_string(j.get<std::uint64_t>()); };
  auto plural = [](std::uint64_t n, const char* one, const char* many) {
    return std::to_string(n) + " " + (n == 1 ? one : many);
  };
  out << "archive    " << info["archive"].get<std::string>() << "\n";
  out << "size       " << FormatBytes(info["archive_bytes"].get<std::uint64_t>()) << " ("
      << u(info["archive_bytes"]) << " bytes), format " << info["format_version"].get<std::string>() << ", "
      << plural(info["chunks"].get<std::uint64_t>(), "chunk", "chunks") << "\n";
  const nlohmann::json& g = info["geometry"];
  out << "geometry   " << plural(g["triangles"].get<std::uint64_t>(), "triangle", "triangles") << " in "
      << plural(g["chunks"].get<std::uint64_t>(), "chunk", "chunks");
  if (!g["bounds"].is_null()) {
    char buf[160];
    const auto& lo = g["bounds"]["lo"];
    const auto& hi = g["bounds"]["hi"];
    std::snprintf(buf, sizeof buf, ", bounds (%g, %g, %g) - (%g, %g, %g)", lo[0].get<double>(),
                  lo[1].get<double>(), lo[2].get<double>(), hi[0].get<double>(), hi[1].get<double>(),
                  hi[2].get<double>());
    out << buf;
  }
  out << "\n";
  out << "lights     " << plural(info["lights"]["vpls"].get<std::uint64_t>(), "VPL", "VPLs") << " in "
      << plural(info["lights"]["chunks"].get<std::uint64_t>(), "chunk", "chunks") << "\n";
  out << "materials  " << u(info["materials"]) << "\n";
  if (info["textures"]["images"].get<std::uint64_t>() > 0)
    out << "textures   " << plural(info["textures"]["images"].get<std::uint64_t>(), "image", "images") << ", "
        << u(info["textures"]["texels"]) << " texels\n";
  out << "views      " << info["views"].size() << "\n";
  for (const nlohmann::json& v : info["views"]) {
    out << "  " << v["name"].get<std::string>() << ": " << u(v["resolution"][0]) << "x"
        << u(v["resolution"][1]) << ", " << plural(v["samples"].get<std::uint64_t>(), "sample", "samples")
        << ", " << plural(v["submatrices"].get<std::uint64_t>(), "submatrix", "submatrices") << ", "
        << plural(v["mesh_blocks"].get<std::uint64_t>(), "mesh block", "mesh blocks") << ", "
        << plural(v["light_blocks"].get<std::uint64_t>(), "light block", "light blocks") << ", "
        << plural(v["vertices"].get<std::uint64_t>(), "graph vertex", "graph vertices") << "\n";
    if (v.contains("camera")) {
      const nlohmann::json& c = v["camera"];
      char buf[200];
      std::snprintf(buf, sizeof buf, "    camera eye (%g, %g, %g), target (%g, %g, %g), fov %g (%s)\n",
                    c["eye"][0].get<double>(), c["eye"][1].get<double>(), c["eye"][2].get<double>(),
                    c["target"][0].get<double>(), c["target"][1].get<double>(), c["target"][2].get<double>(),
                    c["fov_deg"].get<double>(), c["fov_axis"].get<std::string>().c_str());
      out << buf;
      if (c.contains("near_clip") || c.contains("far_clip")) {
        std::snprintf(buf, sizeof buf, "    clipped to %g .. %g along the view\n", c.value("near_clip", 0.0),
                      c.value("far_clip", HUGE_VAL));
        out << buf;
      }
    }
    if (v.contains("sample_fields") && v["sample_fields"].is_array()) {
      std::string fields;
      for (const auto& f : v["sample_fields"]) fields += (fields.empty() ? "" : " ") + f.get<std::string>();
      out << "    samples store " << fields << " (" << u(v["sample_bytes"]) << " B each)";
      if (v.contains("eye")) out << "; wo rebuilt from the eye";
      if (v.contains("sample_arrays") && !v["sample_arrays"].empty()) out << "; per-sample texture colours";
      out << "\n";
    } else if (v.contains("sample_fields_error")) {
      out << "    sample fields unknown: " << v["sample_fields_error"].get<std::string>() << "\n";
    }
  }
  if (info.contains("effects") && info["effects"].is_object()) {
    out << "effects\n";
    for (const auto& [name, e] : info["effects"].items()) {
      const bool on = e.is_object() && e.value("simulated", false);
      const std::string why = e.is_object() ? e.value("why", std::string()) : std::string();
      out << "  " << name << std::string(name.size() < 18 ? 18 - name.size() : 1, ' ')
          << (on ? "yes  " : "no   ") << why << "\n";
    }
  }
  out << "chunks by kind\n";
  for (const auto& [name, k] : info["chunks_by_kind"].items()) {
    char buf[128];
    std::snprintf(buf, sizeof buf, "  %-22s %8s %12s %12s items\n", name.c_str(),
                  plural(k["chunks"].get<std::uint64_t>(), "chunk", "chunks").c_str(),
                  FormatBytes(k["payload_bytes"].get<std::uint64_t>()).c_str(), u(k["items"]).c_str());
    out << buf;
  }
}

}  // namespace ooc
