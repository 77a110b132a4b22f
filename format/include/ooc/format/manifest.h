// The manifest chunk (ChunkKind::kManifest, id 0): UTF-8 JSON text that summarizes the archive
// (scene, counts, views). Its shape is specified in docs/format.md "Manifest"; keys beyond the
// required ones are allowed and preserved, so newer writers can add to it.
#pragma once

#include <cstddef>
#include <span>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace ooc {

class ArchiveReader;

inline constexpr const char* kManifestFormat = "ooc-manifest";
inline constexpr int kManifestVersion = 1;

// Checks the required shape: an object with "format" == "ooc-manifest", an integer "version"
// (a newer one → Error(kUnsupported)), an optional "scene" object, and a "views" array whose
// entries have "name" (non-empty string, unique), "resolution" ([width, height], positive
// integers), and non-negative integers "samples", "submatrices", "mesh_blocks",
// "light_blocks", "vertices". Throws Error(kBadInput) naming `where` and the key.
void ValidateManifest(const nlohmann::json& manifest, const std::string& where);

// Compact JSON text of `manifest` (sorted keys, so the bytes are deterministic).
// Precondition: ValidateManifest passes (it is called and its Error propagates).
std::vector<std::byte> EncodeManifest(const nlohmann::json& manifest);

// Parses and validates a manifest payload. Safe on untrusted input (malformed JSON, deep
// nesting and wrong types all throw Error(kBadInput) naming `where`).
nlohmann::json ParseManifest(std::span<const std::byte> payload, const std::string& where);

// Reads, checksum-verifies and parses the archive's manifest chunk (kManifest, id 0).
// Throws Error(kBadInput) when the archive has none.
nlohmann::json ReadManifest(const ArchiveReader& archive);

}  // namespace ooc
