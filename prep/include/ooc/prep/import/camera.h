// The pinhole camera of a view, and the command-line flags that set one.
#pragma once

#include <glm/vec3.hpp>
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
};

// What the flags set; each field unset means "take it from the scene (or the default)".
struct CameraOverride {
  std::optional<glm::vec3> eye, target, up;
  std::optional<float> fov_deg;
  std::optional<FovAxis> fov_axis;
  bool any() const { return eye || target || up || fov_deg || fov_axis; }
};

// Applies the flags on top of the scene's camera (or the default when it has none).
Camera ResolveCamera(const std::optional<Camera>& scene_camera, const CameraOverride& flags);

// Parses "X,Y,Z" (throws Error kBadArguments naming `flag`).
glm::vec3 ParseVec3(std::string_view text, std::string_view flag);
// Parses "x", "y" or "smaller".
FovAxis ParseFovAxis(std::string_view text);
const char* FovAxisName(FovAxis axis);

}  // namespace ooc::prep
