// The owning Embree device, whose errors become ooc::Error (embree_device.h).
#include "ooc/prep/geometry/embree_device.h"

#include "ooc/format/error.h"
#include "ooc/format/log.h"

namespace ooc::prep {
namespace {

[[noreturn]] void ThrowEmbree(RTCError code, const std::string& where, const std::string& message) {
  const std::string text =
      where + ": Embree " + EmbreeErrorName(code) + (message.empty() ? "" : ": " + message);
  switch (code) {
    case RTC_ERROR_OUT_OF_MEMORY:
      ThrowResourceLimit(text);
    case RTC_ERROR_UNSUPPORTED_CPU:
      ThrowUnsupported(text);
    default:
      ThrowBadInput(text);
  }
}

}  // namespace

const char* EmbreeErrorName(RTCError code) {
  switch (code) {
    case RTC_ERROR_NONE:
      return "RTC_ERROR_NONE";
    case RTC_ERROR_UNKNOWN:
      return "RTC_ERROR_UNKNOWN";
    case RTC_ERROR_INVALID_ARGUMENT:
      return "RTC_ERROR_INVALID_ARGUMENT";
    case RTC_ERROR_INVALID_OPERATION:
      return "RTC_ERROR_INVALID_OPERATION";
    case RTC_ERROR_OUT_OF_MEMORY:
      return "RTC_ERROR_OUT_OF_MEMORY";
    case RTC_ERROR_UNSUPPORTED_CPU:
      return "RTC_ERROR_UNSUPPORTED_CPU";
    case RTC_ERROR_CANCELLED:
      return "RTC_ERROR_CANCELLED";
  }
  return "RTC_ERROR_(unknown code)";
}

EmbreeDevice::EmbreeDevice(const std::string& config) {
  device_ = rtcNewDevice(config.empty() ? nullptr : config.c_str());
  if (!device_) {
    const RTCError code = rtcGetDeviceError(nullptr);
    ThrowUnsupported(std::string("Embree: cannot create a device with configuration \"") + config +
                     "\": " + EmbreeErrorName(code));
  }
  rtcSetDeviceErrorFunction(device_, &EmbreeDevice::OnError, this);
}

EmbreeDevice::~EmbreeDevice() {
  if (device_) rtcReleaseDevice(device_);
}

void EmbreeDevice::OnError(void* user, RTCError code, const char* message) {
  auto* self = static_cast<EmbreeDevice*>(user);
  LogWarn(std::string("Embree: ") + EmbreeErrorName(code) +
          (message ? std::string(": ") + message : std::string()));
  std::lock_guard<std::mutex> lock(self->mutex_);
  if (self->code_ == RTC_ERROR_NONE) {  // the first error is the cause; later ones follow from it
    self->code_ = code;
    self->message_ = message ? message : "";
  }
}

void EmbreeDevice::ThrowIfError(const std::string& where) {
  RTCError code;
  std::string message;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    code = code_;
    message.swap(message_);
    code_ = RTC_ERROR_NONE;
  }
  const RTCError pending = rtcGetDeviceError(device_);  // also clears Embree's own record
  if (code == RTC_ERROR_NONE) code = pending;
  if (code != RTC_ERROR_NONE) ThrowEmbree(code, where, message);
}

void ThrowIfEmbreeError(RTCDevice device, const std::string& where) {
  const RTCError code = rtcGetDeviceError(device);
  if (code != RTC_ERROR_NONE) ThrowEmbree(code, where, "");
}

}  // namespace ooc::prep
