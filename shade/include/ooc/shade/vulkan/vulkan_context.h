// The Vulkan foundation of ooc-shade: instance, physical-device selection, the
// compute queue, a transfer queue (a dedicated family where the device has one, else the same
// queue, ordered with timeline semaphores) and the optional validation layer.
//
// The same code runs on lavapipe (one graphics|compute|transfer family with one queue, all
// memory host-visible) and on a discrete GPU (a DMA-only transfer family, device-local VRAM).
#pragma once

#include <vulkan/vulkan.h>

#include <atomic>
#include <cstdint>
#include <memory>
#include <mutex>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace ooc::shade {

// Throws ooc::Error when `result` is not VK_SUCCESS: kResourceLimit for out-of-memory results,
// kUnsupported otherwise (missing driver, feature, extension, layer; device lost). `what` names
// the call and the object ("vkAllocateMemory for 'nodes' (12 MiB)").
void CheckVk(VkResult result, std::string_view what);

// Name of a VkResult ("VK_ERROR_OUT_OF_DEVICE_MEMORY"), for messages.
const char* VkResultName(VkResult result);

// What `--device` chose: the best device (kAuto), a device by its index in the enumeration
// order, a device whose name contains a substring (case-insensitive), or a request to list them.
struct DeviceSelector {
  enum class Kind { kAuto, kIndex, kName, kList };
  Kind kind = Kind::kAuto;
  std::uint32_t index = 0;
  std::string name;

  // "" or "auto" -> kAuto, "list" -> kList, all digits -> kIndex, anything else -> kName.
  // Safe on any input (throws Error(kBadArguments) only for an index that overflows 32 bits).
  static DeviceSelector Parse(std::string_view text);
};

// One physical device as `--device list` shows it.
struct DeviceInfo {
  std::uint32_t index = 0;  // enumeration order: what DeviceSelector::kIndex refers to
  std::string name;
  VkPhysicalDeviceType type = VK_PHYSICAL_DEVICE_TYPE_OTHER;
  std::uint32_t api_version = 0;
  std::uint64_t device_local_bytes = 0;  // sum of the DEVICE_LOCAL heaps
  bool has_dedicated_transfer = false;   // a TRANSFER family without GRAPHICS/COMPUTE
  bool usable = false;                   // meets our requirements (Vulkan 1.2, compute, timelines)
  std::string unusable_reason;           // why not, when !usable
};

// "discrete GPU", "integrated GPU", "virtual GPU", "CPU", "other".
const char* DeviceTypeName(VkPhysicalDeviceType type);

// A human-readable table of `devices` (one line each: index, name, type, API, memory, usable).
std::string FormatDeviceList(const std::vector<DeviceInfo>& devices);

struct VulkanContextOptions {
  DeviceSelector device;
  // Enable VK_LAYER_KHRONOS_validation (with synchronization validation) and a debug-utils
  // messenger that prints every message to stderr and counts errors. Defaults to the
  // environment: on when OOC_VALIDATION=1.
  bool validation = ValidationRequestedByEnvironment();
  static bool ValidationRequestedByEnvironment();
};

enum class QueueRole { kCompute, kTransfer };

// A wait on a timeline semaphore value before a submission's `stages` run.
struct SemaphoreWait {
  VkSemaphore semaphore = VK_NULL_HANDLE;
  std::uint64_t value = 0;
  VkPipelineStageFlags stages = VK_PIPELINE_STAGE_ALL_COMMANDS_BIT;
};
// A timeline semaphore value a submission signals when it completes.
struct SemaphoreSignal {
  VkSemaphore semaphore = VK_NULL_HANDLE;
  std::uint64_t value = 0;
};

// The instance, device and queues. Thread-safe for Submit (each VkQueue has its own mutex);
// everything else is read-only after construction. Not copyable or movable: pipelines,
// buffers and batches keep a reference to it and must be destroyed before it.
class VulkanContext {
 public:
  // Creates the instance (Vulkan 1.2+), picks the device (discrete > integrated > virtual > CPU
  // among usable devices, or what `options.device` names) and creates the logical device with
  // timelineSemaphore (required) and shaderFloat64 (when supported). Throws Error(kUnsupported)
  // with the reason when there is no Vulkan driver, no usable device, the selected device lacks
  // a required feature, or validation was requested and the layer is not installed;
  // Error(kBadArguments) when the selector names no device.
  explicit VulkanContext(const VulkanContextOptions& options = {});
  ~VulkanContext();
  VulkanContext(const VulkanContext&) = delete;
  VulkanContext& operator=(const VulkanContext&) = delete;

  // Enumerates the devices of a temporary instance (for `--device list`). Throws
  // Error(kUnsupported) when no Vulkan driver is present.
  static std::vector<DeviceInfo> ListDevices();

  VkInstance instance() const { return instance_; }
  VkPhysicalDevice physical_device() const { return physical_device_; }
  VkDevice device() const { return device_; }
  const DeviceInfo& device_info() const { return info_; }
  const VkPhysicalDeviceProperties& properties() const { return properties_; }
  const VkPhysicalDeviceMemoryProperties& memory_properties() const { return memory_properties_; }
  VkDeviceSize max_memory_allocation_size() const { return max_memory_allocation_size_; }
  bool shader_float64() const { return shader_float64_; }

  std::uint32_t queue_family(QueueRole role) const {
    return role == QueueRole::kCompute ? compute_family_ : transfer_family_;
  }
  VkQueue queue(QueueRole role) const {
    return role == QueueRole::kCompute ? compute_queue_ : transfer_queue_;
  }
  // True when uploads run on a queue of their own (a different family, or a second queue of
  // the compute family); false on lavapipe, where both roles share one queue.
  bool has_separate_transfer_queue() const { return compute_queue_ != transfer_queue_; }
  // True when the transfer queue belongs to another family: buffers are then created with
  // VK_SHARING_MODE_CONCURRENT over both families (no ownership transfers needed).
  bool transfer_family_differs() const { return compute_family_ != transfer_family_; }

  // Submits `command_buffers` to the queue of `role`, waiting on and signalling timeline
  // semaphore values, and signalling `fence` if given. Thread-safe. Throws on a Vulkan error.
  void Submit(QueueRole role, std::span<const VkCommandBuffer> command_buffers,
              std::span<const SemaphoreWait> waits = {}, std::span<const SemaphoreSignal> signals = {},
              VkFence fence = VK_NULL_HANDLE) const;

  // Waits until the device is idle (all queues). For teardown and tests.
  void WaitIdle() const;

  bool validation_enabled() const { return validation_; }
  // Messages of severity ERROR reported by the validation layer so far (0 without validation).
  std::uint64_t validation_error_count() const { return validation_errors_.load(); }
  // Messages of severity WARNING so far (printed, not treated as failures).
  std::uint64_t validation_warning_count() const { return validation_warnings_.load(); }

  // Called by the debug-utils messenger; public only for the C callback.
  void OnValidationMessage(VkDebugUtilsMessageSeverityFlagBitsEXT severity, const char* message);

 private:
  VkInstance instance_ = VK_NULL_HANDLE;
  VkDebugUtilsMessengerEXT messenger_ = VK_NULL_HANDLE;
  VkPhysicalDevice physical_device_ = VK_NULL_HANDLE;
  VkDevice device_ = VK_NULL_HANDLE;
  DeviceInfo info_;
  VkPhysicalDeviceProperties properties_{};
  VkPhysicalDeviceMemoryProperties memory_properties_{};
  VkDeviceSize max_memory_allocation_size_ = 0;
  bool shader_float64_ = false;
  std::uint32_t compute_family_ = 0, transfer_family_ = 0;
  VkQueue compute_queue_ = VK_NULL_HANDLE, transfer_queue_ = VK_NULL_HANDLE;
  // VkQueue access must be externally synchronised; one mutex per distinct queue.
  std::unique_ptr<std::mutex> compute_mutex_, transfer_mutex_own_;
  std::mutex* transfer_mutex_ = nullptr;
  bool validation_ = false;
  std::atomic<std::uint64_t> validation_errors_{0}, validation_warnings_{0};
};

// A Vulkan 1.2 timeline semaphore: a 64-bit counter the device (or host) raises, which
// orders uploads on the transfer queue before the dispatches that read them.
class TimelineSemaphore {
 public:
  explicit TimelineSemaphore(const VulkanContext& context, std::uint64_t initial_value = 0);
  ~TimelineSemaphore();
  TimelineSemaphore(const TimelineSemaphore&) = delete;
  TimelineSemaphore& operator=(const TimelineSemaphore&) = delete;

  VkSemaphore handle() const { return semaphore_; }
  // The counter's current value.
  std::uint64_t Value() const;
  // Blocks until the counter reaches `value`. Throws on device loss.
  void Wait(std::uint64_t value) const;
  // Raises the counter from the host (value must exceed the current one).
  void Signal(std::uint64_t value) const;

 private:
  const VulkanContext& context_;
  VkSemaphore semaphore_ = VK_NULL_HANDLE;
};

// A command pool with one primary command buffer, for one queue role. Each user owns its own,
// so recording never needs a lock (command pools are externally synchronised).
class CommandBuffer {
 public:
  CommandBuffer(const VulkanContext& context, QueueRole role);
  ~CommandBuffer();
  CommandBuffer(const CommandBuffer&) = delete;
  CommandBuffer& operator=(const CommandBuffer&) = delete;

  VkCommandBuffer handle() const { return buffer_; }
  QueueRole role() const { return role_; }
  // Resets the buffer and begins recording (one-time submit).
  void Begin();
  void End();

 private:
  const VulkanContext& context_;
  QueueRole role_;
  VkCommandPool pool_ = VK_NULL_HANDLE;
  VkCommandBuffer buffer_ = VK_NULL_HANDLE;
};

// A fence, for host waits on one submission.
class Fence {
 public:
  explicit Fence(const VulkanContext& context);
  ~Fence();
  Fence(const Fence&) = delete;
  Fence& operator=(const Fence&) = delete;
  VkFence handle() const { return fence_; }
  // Blocks until signalled, then resets it. Throws on device loss.
  void WaitAndReset();

 private:
  const VulkanContext& context_;
  VkFence fence_ = VK_NULL_HANDLE;
};

}  // namespace ooc::shade
