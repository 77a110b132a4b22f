// `ooc-prep inspect ARCHIVE [--json]`: an archive's contents for people and for scripts.
#pragma once

#include <filesystem>
#include <nlohmann/json.hpp>
#include <ostream>

namespace ooc {

// Opens and validates the archive (header, index, every chunk header; the manifest's checksum
// and shape) and summarizes it with these keys (`ooc-prep inspect --json` prints them):
//   {"archive", "archive_bytes", "format_version": "1.2", "required_features",
//    "optional_features", "chunks",
//    "geometry": {"triangles", "chunks", "bounds": {"lo": [x,y,z], "hi": [x,y,z]} | null},
//    "lights": {"vpls", "chunks"}, "materials",
//    "views": [{"name", "resolution": [w, h], "samples", "submatrices", "mesh_blocks",
//               "light_blocks", "vertices",
//               "sample_fields": [names stored per sample] | null, "sample_bytes": 48 | 36 | null,
//               "eye": [x,y,z] (when wo is not stored), "sample_fields_error" (when null)}],
//    "scene": the manifest's "scene" object (when present),
//    "chunks_by_kind": {KIND: {"chunks", "payload_bytes", "items"}}}
// triangles / vpls / materials are the summed item counts of the kGeometry / kLights /
// kMaterials chunks; views come from the manifest (empty without one). Of the other chunk
// payloads only each view chunk's 48-byte header is read (not checksum-verified: the payload
// is not read whole). Throws ooc::Error like ArchiveReader. Safe on untrusted input.
nlohmann::json InspectArchive(const std::filesystem::path& archive);

// Prints the result of InspectArchive as aligned text.
void PrintInspect(const nlohmann::json& info, std::ostream& out);

}  // namespace ooc
