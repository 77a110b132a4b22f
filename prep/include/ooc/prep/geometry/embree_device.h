// An owning RTCDevice whose errors become ooc::Error.
#pragma once

#include <embree3/rtcore.h>

#include <mutex>
#include <string>

namespace ooc::prep {

class EmbreeDevice {
 public:
  // Creates a device with the given Embree configuration string (e.g. "threads=2"). Throws
  // Error(kUnsupported) when Embree cannot create it (unsupported CPU, bad configuration).
  explicit EmbreeDevice(const std::string& config = "");
  ~EmbreeDevice();
  EmbreeDevice(const EmbreeDevice&) = delete;
  EmbreeDevice& operator=(const EmbreeDevice&) = delete;

  RTCDevice get() const { return device_; }
  operator RTCDevice() const { return device_; }

  // Throws the first Embree error reported since the last call (through the device's error
  // callback or rtcGetDeviceError) as ooc::Error, with `where` in front of Embree's message:
  // out of memory → kResourceLimit, unsupported CPU → kUnsupported, others → kBadInput.
  // Embree calls the callback from inside its API, where throwing is not safe; so errors are
  // recorded there and thrown here.
  void ThrowIfError(const std::string& where);

 private:
  static void OnError(void* user, RTCError code, const char* message);
  RTCDevice device_ = nullptr;
  std::mutex mutex_;
  RTCError code_ = RTC_ERROR_NONE;
  std::string message_;
};

// Throws the pending error of `device` (one not wrapped by EmbreeDevice) as ooc::Error,
// classified as ThrowIfError does.
void ThrowIfEmbreeError(RTCDevice device, const std::string& where);

// Embree's name of an error code ("RTC_ERROR_OUT_OF_MEMORY", ...).
const char* EmbreeErrorName(RTCError code);

}  // namespace ooc::prep
