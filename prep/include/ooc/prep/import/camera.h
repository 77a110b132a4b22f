// The pinhole camera of a view, and the command-line flags that set one.
#pragma once

#include <glm/vec3.hpp>
#include <limits>
#include <optional>
#include <string>
#include <string_view>

namespace ooc::prep {

enum class FovAxis { kX, kY, kSmaller };

struct Camera {
  glm::vec3 eye{0, 0, 1};
  glm::vec3 target{0, 0, 0};
  glm::vec3 up{0, 1, 0};
  float fov_deg = 45.0f;  // full opening angle along fov_axis
  FovAxis fov_axis = FovAxis::kSmaller;
  // Clip planes, as distances along the viewing direction (Mitsuba's near_clip / far_clip): a
  // primary ray through direction d starts at t = near_clip / cos(d, forward) and ends at
  // far_clip / cos(d, forward). 0 and +infinity (the defaults): no clipping.
  float near_clip = 0.0f;
  float far_clip = std::numeric_limits<float>::infinity();
};

// What the flags set; each field unset means "take it from the scene (or the default)".
struct CameraOverride {
  std::optional<glm::vec3> eye, target, up;
  std::optional<float> fov_deg;
  std::optional<FovAxis> fov_axis;
  std::optional<float> near_clip, far_clip;
  bool any() const { return eye || target || up || fov_deg || fov_axis || near_clip || far_clip; }
};

// Applies the flags on top of the scene's camera (or the default when it has none).
Camera ResolveCamera(const std::optional<Camera>& scene_camera, const CameraOverride& flags);

// Parses "X,Y,Z" (throws Error kBadArguments naming `flag`).
glm::vec3 ParseVec3(std::string_view text, std::string_view flag);
// Parses "x", "y" or "smaller".
FovAxis ParseFovAxis(std::string_view text);
// Parses a clip distance (--near-clip, --far-clip): a finite number >= 0, or "inf" (no far
// plane) where `allow_infinity`; throws Error kBadArguments naming `flag`.
float ParseClipDistance(std::string_view text, std::string_view flag, bool allow_infinity = false);
const char* FovAxisName(FovAxis axis);

}  // namespace ooc::prep
