// The manifest chunk: JSON text summarizing the archive (docs/format.md "Manifest").
#include "ooc/format/manifest.h"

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
    ThrowUnsupported(at + ": version " + std::to_string(version->get<std::int64_t>()) + " is newer than this build (max " +
                     std::to_string(kManifestVersion) + ")");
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
        !IsNonNegativeInteger((*res)[1]) || (*res)[0].get<std::uint64_t>() == 0 || (*res)[1].get<std::uint64_t>() == 0)
      ThrowBadInput(vat + ": \"resolution\" must be [width, height] with positive integers");
    for (const char* key : {"samples", "submatrices", "mesh_blocks", "light_blocks", "vertices"})
      RequireUnsigned(v, key, vat);
  }
}

std::vector<std::byte> EncodeManifest(const nlohmann::json& manifest) {
  ValidateManifest(manifest, "EncodeManifest");
  const std::string text = manifest.dump();
  std::vector<std::byte> out(text.size());
  std::memcpy(out.data(), text.data(), text.size());
  return out;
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
  if (too_deep) ThrowBadInput(where + ": manifest nests deeper than " + std::to_string(kMaxManifestDepth) + " levels");
  ValidateManifest(m, where);
  return m;
}

nlohmann::json ReadManifest(const ArchiveReader& archive) {
  const auto i = archive.Find(ChunkKind::kManifest, 0);
  if (!i) ThrowBadInput(archive.name() + ": archive has no manifest chunk (kind manifest, id 0)");
  return ParseManifest(archive.ReadChunk(*i), archive.Where(*i));
}

}  // namespace ooc
