// Camera paths for `ooc-prep view --camera-path` (camera_path.h, schemas/camera_path.json).
#include "ooc/prep/view/camera_path.h"

#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstring>

#include "ooc/format/error.h"
#include "ooc/format/json_reader.h"
#include "ooc/format/open_beneath.h"

namespace ooc::prep {
namespace {

constexpr std::size_t kMaxCameraPathBytes = 64u << 20;
constexpr int kMaxCameraPathDepth = 16;

glm::vec3 Vec3(const JsonReader& v) {
  if (!v.json().is_array() || v.Size() != 3) v.Fail("must be an array of 3 numbers");
  glm::vec3 out;
  for (std::size_t k = 0; k < 3; ++k) {
    const JsonReader x = v.Element(k);
    const double d = x.Number();
    if (!std::isfinite(float(d))) x.Fail("must be a finite number");
    out[int(k)] = float(d);
  }
  return out;
}

CameraOverride ReadCamera(const JsonReader& c) {
  if (!c.json().is_object()) c.Fail("must be an object (a camera)");
  CameraOverride o;
  for (const auto& [key, value] : c.Object().items()) {
    const JsonReader m = c.Member(key);
    if (key == "eye") {
      o.eye = Vec3(m);
    } else if (key == "target") {
      o.target = Vec3(m);
    } else if (key == "up") {
      o.up = Vec3(m);
    } else if (key == "fov") {
      const double fov = m.Number();
      if (!(fov > 0 && fov < 180)) m.Fail("must be a number of degrees in (0, 180)");
      o.fov_deg = float(fov);
    } else if (key == "fov_axis") {
      const std::string& axis = m.String();
      if (axis != "x" && axis != "y" && axis != "smaller") m.Fail("must be \"x\", \"y\" or \"smaller\"");
      o.fov_axis = ParseFovAxis(axis);
    } else if (key == "near_clip" || key == "far_clip") {
      const double d = m.Number();
      if (!(d >= 0) || !std::isfinite(float(d))) m.Fail("must be a finite distance >= 0");
      (key == "near_clip" ? o.near_clip : o.far_clip) = float(d);
    } else {
      m.Fail("is not a camera member (eye, target, up, fov, fov_axis, near_clip, far_clip)");
    }
  }
  return o;
}

}  // namespace

std::vector<CameraOverride> ParseCameraPath(const nlohmann::json& document, const std::string& where) {
  const JsonReader root(document, where);
  if (!document.is_object()) root.Fail("must be a JSON object with \"cameras\"");
  for (const auto& [key, value] : document.items()) {
    const JsonReader m = root.Member(key);
    if (key == "format") {
      if (!value.is_string() || m.String() != kCameraPathFormat)
        m.Fail("must be \"" + std::string(kCameraPathFormat) + "\"");
    } else if (key == "version") {
      if (!value.is_number_integer() || m.Integer() < 1) m.Fail("must be a positive integer");
      if (m.Integer() > kCameraPathVersion)
        ThrowUnsupported(where + ": " + m.pointer() + ": camera path version " + std::to_string(m.Integer()) +
                         " is newer than this build (max " + std::to_string(kCameraPathVersion) + ")");
    } else if (key != "cameras") {
      m.Fail("is not a camera path member (format, version, cameras)");
    }
  }
  const JsonReader cameras = root.Member("cameras");
  if (!cameras.json().is_array() || cameras.Size() == 0 || cameras.Size() > kMaxCameraPathFrames)
    cameras.Fail("must be an array of 1 to " + std::to_string(kMaxCameraPathFrames) + " cameras");
  std::vector<CameraOverride> out;
  out.reserve(cameras.Size());
  for (std::size_t i = 0; i < cameras.Size(); ++i) out.push_back(ReadCamera(cameras.Element(i)));
  return out;
}

std::vector<CameraOverride> ReadCameraPath(const std::filesystem::path& file) {
  BeneathFile f = OpenRegular(file);
  if (!f.fd) ThrowBadInput(file.string() + ": cannot open the camera path: " + f.detail);
  std::string text;
  char buf[1 << 16];
  for (;;) {
    const ssize_t n = ::read(f.fd.get(), buf, sizeof buf);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) ThrowBadInput(file.string() + ": cannot read the camera path: " + std::strerror(errno));
    if (n == 0) break;
    text.append(buf, std::size_t(n));
    if (text.size() > kMaxCameraPathBytes)
      ThrowBadInput(file.string() + ": camera path is larger than " +
                    std::to_string(kMaxCameraPathBytes >> 20) + " MiB");
  }
  // A camera path nests three levels; refuse deep nesting before it is built (nlohmann's
  // destructor recurses).
  bool too_deep = false;
  const nlohmann::json::parser_callback_t limit_depth = [&](int depth, nlohmann::json::parse_event_t,
                                                            nlohmann::json&) {
    if (depth > kMaxCameraPathDepth) too_deep = true;
    return !too_deep;
  };
  nlohmann::json document;
  try {
    document = nlohmann::json::parse(text, limit_depth);
  } catch (const nlohmann::json::exception& e) {
    ThrowBadInput(file.string() + ": camera path is not valid JSON: " + e.what());
  }
  if (too_deep)
    ThrowBadInput(file.string() + ": camera path nests deeper than " + std::to_string(kMaxCameraPathDepth) +
                  " levels");
  return ParseCameraPath(document, file.string());
}

CameraOverride OverlayCamera(const CameraOverride& base, const CameraOverride& over) {
  CameraOverride o = base;
  if (over.eye) o.eye = over.eye;
  if (over.target) o.target = over.target;
  if (over.up) o.up = over.up;
  if (over.fov_deg) o.fov_deg = over.fov_deg;
  if (over.fov_axis) o.fov_axis = over.fov_axis;
  if (over.near_clip) o.near_clip = over.near_clip;
  if (over.far_clip) o.far_clip = over.far_clip;
  return o;
}

}  // namespace ooc::prep
