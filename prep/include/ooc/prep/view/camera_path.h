// A camera path: the cameras of `ooc-prep view --camera-path FILE.json`, one view per frame.
// The file's shape is schemas/camera_path.json (docs/format.md "Camera path"):
//
//   {"format": "ooc-camera-path", "version": 1,
//    "cameras": [{"eye": [x, y, z], "target": [x, y, z], "up": [x, y, z], "fov": 45,
//                 "fov_axis": "x" | "y" | "smaller", "near_clip": 0.5, "far_clip": 100}, ...]}
//
// Every member of a camera is optional: one left out is taken from the camera flags, or else
// from the archive's first view (so a path of eyes alone keeps the first view's target, up
// and field of view).
#pragma once

#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "ooc/prep/import/camera.h"

namespace ooc::prep {

inline constexpr const char* kCameraPathFormat = "ooc-camera-path";
inline constexpr int kCameraPathVersion = 1;
// The most cameras one path may hold (one view each; names NAME-0000 .. NAME-9999).
inline constexpr std::size_t kMaxCameraPathFrames = 10000;

// The cameras of a parsed camera path document, as overrides in frame order. Checks the shape
// schemas/camera_path.json gives: an object with "cameras" (1 to kMaxCameraPathFrames objects),
// optional "format" (exactly kCameraPathFormat) and "version" (an integer, at most
// kCameraPathVersion: a newer one is kUnsupported), no other members; each camera's members
// as above, vectors of 3 finite numbers, "fov" in (0, 180), nothing else. Throws
// Error(kBadInput) "WHERE: POINTER ..." naming the JSON pointer of the value at fault.
std::vector<CameraOverride> ParseCameraPath(const nlohmann::json& document, const std::string& where);

// Reads and parses FILE (a regular file, opened non-blocking; at most 64 MiB of JSON). Throws
// Error(kBadInput) naming the file for a missing file, bad JSON (with its byte offset) or a
// value ParseCameraPath refuses.
std::vector<CameraOverride> ReadCameraPath(const std::filesystem::path& file);

// `over` applied on top of `base`: each member `over` sets replaces base's.
CameraOverride OverlayCamera(const CameraOverride& base, const CameraOverride& over);

}  // namespace ooc::prep
