// The view's camera: the flags applied over the scene's camera, and their parsers (camera.h).
#include "ooc/prep/import/camera.h"

#include <charconv>
#include <cmath>
#include <string>

#include "ooc/format/error.h"

namespace ooc::prep {

Camera ResolveCamera(const std::optional<Camera>& scene_camera, const CameraOverride& flags) {
  Camera c = scene_camera.value_or(Camera{});
  if (flags.eye) c.eye = *flags.eye;
  if (flags.target) c.target = *flags.target;
  if (flags.up) c.up = *flags.up;
  if (flags.fov_deg) c.fov_deg = *flags.fov_deg;
  if (flags.fov_axis) c.fov_axis = *flags.fov_axis;
  if (flags.near_clip) c.near_clip = *flags.near_clip;
  if (flags.far_clip) c.far_clip = *flags.far_clip;
  const glm::vec3 f = c.target - c.eye;
  if (!(std::isfinite(f.x) && std::isfinite(f.y) && std::isfinite(f.z)) || (f.x == 0 && f.y == 0 && f.z == 0))
    ThrowBadArguments("camera: --eye and --target must be distinct finite points");
  const glm::vec3 u = c.up;
  const glm::vec3 side{f.y * u.z - f.z * u.y, f.z * u.x - f.x * u.z, f.x * u.y - f.y * u.x};
  if (side.x == 0 && side.y == 0 && side.z == 0)
    ThrowBadArguments("camera: --up must not be parallel to the viewing direction");
  if (!(c.fov_deg > 0 && c.fov_deg < 180)) ThrowBadArguments("camera: --fov must be in (0, 180) degrees");
  if (!(c.near_clip >= 0 && std::isfinite(c.near_clip)))
    ThrowBadArguments("camera: --near-clip must be a finite distance >= 0");
  if (!(c.far_clip > c.near_clip))
    ThrowBadArguments("camera: --far-clip (" + std::to_string(c.far_clip) + ") must be beyond --near-clip (" +
                      std::to_string(c.near_clip) + ")");
  return c;
}

glm::vec3 ParseVec3(std::string_view text, std::string_view flag) {
  glm::vec3 v;
  std::size_t pos = 0;
  for (int k = 0; k < 3; ++k) {
    const std::size_t end = k < 2 ? text.find(',', pos) : text.size();
    if (end == std::string_view::npos) break;
    const std::string part(text.substr(pos, end - pos));
    char* stop = nullptr;
    const float x = std::strtof(part.c_str(), &stop);
    if (part.empty() || stop != part.c_str() + part.size() || !std::isfinite(x)) break;
    v[k] = x;
    pos = end + 1;
    if (k == 2) return v;
  }
  ThrowBadArguments(std::string(flag) + ": '" + std::string(text) + "' is not X,Y,Z");
}

FovAxis ParseFovAxis(std::string_view text) {
  if (text == "x") return FovAxis::kX;
  if (text == "y") return FovAxis::kY;
  if (text == "smaller") return FovAxis::kSmaller;
  ThrowBadArguments("--fov-axis: '" + std::string(text) + "' is not x, y or smaller");
}

float ParseClipDistance(std::string_view text, std::string_view flag, bool allow_infinity) {
  const std::string s(text);
  if (allow_infinity && s == "inf") return std::numeric_limits<float>::infinity();
  char* stop = nullptr;
  const float x = std::strtof(s.c_str(), &stop);
  if (s.empty() || stop != s.c_str() + s.size() || !std::isfinite(x) || x < 0)
    ThrowBadArguments(std::string(flag) + ": '" + s + "' is not a finite distance >= 0" +
                      (allow_infinity ? " (or inf)" : ""));
  return x;
}

const char* FovAxisName(FovAxis axis) {
  switch (axis) {
    case FovAxis::kX:
      return "x";
    case FovAxis::kY:
      return "y";
    case FovAxis::kSmaller:
      return "smaller";
  }
  return "smaller";
}

}  // namespace ooc::prep
