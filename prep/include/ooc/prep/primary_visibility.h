// Surface samples of a view (DESIGN §4.5): primary visibility from the view's pinhole camera.
#pragma once

#include <cstdint>
#include <vector>

#include <embree3/rtcore.h>

#include "ooc/format/layout.h"
#include "ooc/prep/camera.h"
#include "ooc/prep/scene.h"

namespace ooc::prep {

struct PrimaryStats {
  std::uint64_t rays = 0;
  std::uint64_t hits = 0;
  std::uint64_t emitter_hits = 0;  // samples on the front of an emitter (visible emitters)
};

// The direction of the camera ray through image point (x, y), in pixels from the top-left
// corner (not normalised). Shared by prep and the tests so both agree on the projection.
glm::vec3 CameraRayDirection(const Camera& camera, std::uint32_t width, std::uint32_t height, float x, float y);

// Traces spp rays per pixel (one through the centre when spp == 1, else stratified jitter
// from `seed`: a box pixel filter) and returns one SurfaceSample per hit, in pixel order.
// The shading normal is flipped to the side the camera sees (reflection is two-sided);
// kSampleBackFace marks samples on the back of their triangle. Deterministic.
std::vector<layout::SurfaceSample> TracePrimaryVisibility(const Scene& scene, RTCScene rtc_scene, const Camera& camera,
                                                          std::uint32_t width, std::uint32_t height, std::uint32_t spp,
                                                          std::uint64_t seed, PrimaryStats* stats);

}  // namespace ooc::prep
