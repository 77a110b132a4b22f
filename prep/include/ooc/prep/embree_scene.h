// An Embree scene over the imported triangles, for the tracing prep does on the CPU
// (primary visibility of the views). One triangle geometry; primID = index in scene.triangles.
#pragma once

#include <embree3/rtcore.h>

#include "ooc/prep/scene.h"

namespace ooc::prep {

class EmbreeScene {
 public:
  // Builds and commits the scene (RTC_BUILD_QUALITY_MEDIUM: traced once per view, so build
  // speed matters more than trace speed). Throws Error on an Embree failure.
  EmbreeScene(RTCDevice device, const Scene& scene);
  ~EmbreeScene();
  EmbreeScene(const EmbreeScene&) = delete;
  EmbreeScene& operator=(const EmbreeScene&) = delete;
  RTCScene get() const { return scene_; }

 private:
  RTCScene scene_ = nullptr;
};

}  // namespace ooc::prep
