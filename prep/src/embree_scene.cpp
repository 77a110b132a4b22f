#include "ooc/prep/embree_scene.h"

#include <string>

#include "ooc/format/error.h"

namespace ooc::prep {

EmbreeScene::EmbreeScene(RTCDevice device, const Scene& scene) {
  scene_ = rtcNewScene(device);
  if (!scene_) ThrowUnsupported("Embree: rtcNewScene failed (error " + std::to_string(rtcGetDeviceError(device)) + ")");
  rtcSetSceneBuildQuality(scene_, RTC_BUILD_QUALITY_MEDIUM);
  rtcSetSceneFlags(scene_, RTC_SCENE_FLAG_ROBUST);
  const std::size_t n = scene.triangles.size();
  if (n > 0) {
    RTCGeometry geom = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_TRIANGLE);
    auto* v = static_cast<float*>(
        rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 3 * sizeof(float), 3 * n));
    auto* idx = static_cast<unsigned*>(
        rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 3 * sizeof(unsigned), n));
    if (!v || !idx) {
      rtcReleaseGeometry(geom);
      throw std::bad_alloc();
    }
    for (std::size_t t = 0; t < n; ++t) {
      for (int k = 0; k < 3; ++k) {
        const glm::vec3& p = scene.triangles[t].p[k];
        v[9 * t + 3 * k + 0] = p.x;
        v[9 * t + 3 * k + 1] = p.y;
        v[9 * t + 3 * k + 2] = p.z;
        idx[3 * t + k] = unsigned(3 * t + k);
      }
    }
    rtcCommitGeometry(geom);
    rtcAttachGeometry(scene_, geom);
    rtcReleaseGeometry(geom);
  }
  rtcCommitScene(scene_);
  if (rtcGetDeviceError(device) != RTC_ERROR_NONE) ThrowUnsupported("Embree: scene build failed");
}

EmbreeScene::~EmbreeScene() {
  if (scene_) rtcReleaseScene(scene_);
}

}  // namespace ooc::prep
