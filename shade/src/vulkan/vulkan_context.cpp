// Vulkan instance, device selection, queues and validation (see vulkan_context.h).
#include "ooc/shade/vulkan/vulkan_context.h"

#include <algorithm>
#include <cctype>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <sstream>

#include "ooc/format/error.h"
#include "ooc/format/log.h"
#include "ooc/format/units.h"

namespace ooc::shade {
namespace {

constexpr const char* kValidationLayer = "VK_LAYER_KHRONOS_validation";
constexpr std::uint32_t kRequiredApi = VK_API_VERSION_1_2;

std::string ApiString(std::uint32_t v) {
  return std::to_string(VK_API_VERSION_MAJOR(v)) + "." + std::to_string(VK_API_VERSION_MINOR(v)) + "." +
         std::to_string(VK_API_VERSION_PATCH(v));
}

std::string Lower(std::string_view s) {
  std::string out(s);
  for (char& c : out) c = char(std::tolower(static_cast<unsigned char>(c)));
  return out;
}

// Lower is better: discrete > integrated > virtual > CPU > other.
int TypeRank(VkPhysicalDeviceType type) {
  switch (type) {
    case VK_PHYSICAL_DEVICE_TYPE_DISCRETE_GPU:
      return 0;
    case VK_PHYSICAL_DEVICE_TYPE_INTEGRATED_GPU:
      return 1;
    case VK_PHYSICAL_DEVICE_TYPE_VIRTUAL_GPU:
      return 2;
    case VK_PHYSICAL_DEVICE_TYPE_CPU:
      return 3;
    default:
      return 4;
  }
}

bool LayerAvailable(const char* name) {
  std::uint32_t count = 0;
  vkEnumerateInstanceLayerProperties(&count, nullptr);
  std::vector<VkLayerProperties> layers(count);
  vkEnumerateInstanceLayerProperties(&count, layers.data());
  for (const auto& l : layers)
    if (std::strcmp(l.layerName, name) == 0) return true;
  return false;
}

VKAPI_ATTR VkBool32 VKAPI_CALL DebugCallback(VkDebugUtilsMessageSeverityFlagBitsEXT severity,
                                             VkDebugUtilsMessageTypeFlagsEXT /*types*/,
                                             const VkDebugUtilsMessengerCallbackDataEXT* data, void* user) {
  static_cast<VulkanContext*>(user)->OnValidationMessage(severity,
                                                         data && data->pMessage ? data->pMessage : "");
  return VK_FALSE;
}

VkDebugUtilsMessengerCreateInfoEXT MessengerInfo(VulkanContext* self) {
  VkDebugUtilsMessengerCreateInfoEXT info{VK_STRUCTURE_TYPE_DEBUG_UTILS_MESSENGER_CREATE_INFO_EXT};
  info.messageSeverity =
      VK_DEBUG_UTILS_MESSAGE_SEVERITY_WARNING_BIT_EXT | VK_DEBUG_UTILS_MESSAGE_SEVERITY_ERROR_BIT_EXT;
  info.messageType = VK_DEBUG_UTILS_MESSAGE_TYPE_GENERAL_BIT_EXT |
                     VK_DEBUG_UTILS_MESSAGE_TYPE_VALIDATION_BIT_EXT |
                     VK_DEBUG_UTILS_MESSAGE_TYPE_PERFORMANCE_BIT_EXT;
  info.pfnUserCallback = DebugCallback;
  info.pUserData = self;
  return info;
}

VkInstance CreateInstance(bool validation, VulkanContext* self) {
  std::uint32_t loader_api = VK_API_VERSION_1_0;
  auto enumerate_version = reinterpret_cast<PFN_vkEnumerateInstanceVersion>(
      vkGetInstanceProcAddr(VK_NULL_HANDLE, "vkEnumerateInstanceVersion"));
  if (enumerate_version) enumerate_version(&loader_api);
  if (loader_api < kRequiredApi)
    ThrowUnsupported("the Vulkan loader supports only API " + ApiString(loader_api) +
                     "; ooc-shade needs 1.2");

  VkApplicationInfo app{VK_STRUCTURE_TYPE_APPLICATION_INFO};
  app.pApplicationName = "ooc-shade";
  app.pEngineName = "ooc";
  app.apiVersion = kRequiredApi;

  std::vector<const char*> layers, extensions;
  VkDebugUtilsMessengerCreateInfoEXT messenger = MessengerInfo(self);
  // Synchronization validation catches missing barriers between uploads, dispatches and
  // readbacks, which is exactly what the transfer/compute split can get wrong.
  VkValidationFeatureEnableEXT enables[] = {VK_VALIDATION_FEATURE_ENABLE_SYNCHRONIZATION_VALIDATION_EXT};
  VkValidationFeaturesEXT features{VK_STRUCTURE_TYPE_VALIDATION_FEATURES_EXT};
  features.enabledValidationFeatureCount = 1;
  features.pEnabledValidationFeatures = enables;
  if (validation) {
    if (!LayerAvailable(kValidationLayer))
      ThrowUnsupported(std::string("OOC_VALIDATION=1 but ") + kValidationLayer +
                       " is not installed (Debian: apt-get install vulkan-validationlayers)");
    layers.push_back(kValidationLayer);
    extensions.push_back(VK_EXT_DEBUG_UTILS_EXTENSION_NAME);
    extensions.push_back(VK_EXT_VALIDATION_FEATURES_EXTENSION_NAME);
    features.pNext = &messenger;  // also report messages of vkCreateInstance/vkDestroyInstance
  }
  VkInstanceCreateInfo info{VK_STRUCTURE_TYPE_INSTANCE_CREATE_INFO};
  info.pApplicationInfo = &app;
  info.enabledLayerCount = std::uint32_t(layers.size());
  info.ppEnabledLayerNames = layers.data();
  info.enabledExtensionCount = std::uint32_t(extensions.size());
  info.ppEnabledExtensionNames = extensions.data();
  if (validation) info.pNext = &features;
  VkInstance instance = VK_NULL_HANDLE;
  VkResult r = vkCreateInstance(&info, nullptr, &instance);
  if (r == VK_ERROR_INCOMPATIBLE_DRIVER)
    ThrowUnsupported(
        "no Vulkan driver found (vkCreateInstance: VK_ERROR_INCOMPATIBLE_DRIVER); "
        "on Debian install mesa-vulkan-drivers for lavapipe");
  CheckVk(r, "vkCreateInstance");
  return instance;
}

std::vector<VkPhysicalDevice> EnumerateDevices(VkInstance instance) {
  std::uint32_t count = 0;
  CheckVk(vkEnumeratePhysicalDevices(instance, &count, nullptr), "vkEnumeratePhysicalDevices");
  std::vector<VkPhysicalDevice> devices(count);
  CheckVk(vkEnumeratePhysicalDevices(instance, &count, devices.data()), "vkEnumeratePhysicalDevices");
  devices.resize(count);
  return devices;
}

std::vector<VkQueueFamilyProperties> QueueFamilies(VkPhysicalDevice device) {
  std::uint32_t count = 0;
  vkGetPhysicalDeviceQueueFamilyProperties(device, &count, nullptr);
  std::vector<VkQueueFamilyProperties> families(count);
  vkGetPhysicalDeviceQueueFamilyProperties(device, &count, families.data());
  return families;
}

std::optional<std::uint32_t> ComputeFamily(const std::vector<VkQueueFamilyProperties>& families) {
  for (std::uint32_t i = 0; i < families.size(); ++i)
    if ((families[i].queueFlags & VK_QUEUE_COMPUTE_BIT) && families[i].queueCount > 0) return i;
  return std::nullopt;
}

// A family with TRANSFER but neither GRAPHICS nor COMPUTE (a DMA engine), else any other family
// that can transfer (GRAPHICS and COMPUTE imply transfer), else the compute family itself.
std::uint32_t TransferFamily(const std::vector<VkQueueFamilyProperties>& families, std::uint32_t compute) {
  constexpr VkQueueFlags kGc = VK_QUEUE_GRAPHICS_BIT | VK_QUEUE_COMPUTE_BIT;
  for (std::uint32_t i = 0; i < families.size(); ++i)
    if ((families[i].queueFlags & VK_QUEUE_TRANSFER_BIT) && !(families[i].queueFlags & kGc) &&
        families[i].queueCount > 0)
      return i;
  for (std::uint32_t i = 0; i < families.size(); ++i)
    if (i != compute && (families[i].queueFlags & (VK_QUEUE_TRANSFER_BIT | kGc)) &&
        families[i].queueCount > 0)
      return i;
  return compute;
}

DeviceInfo Describe(VkPhysicalDevice device, std::uint32_t index) {
  DeviceInfo info;
  info.index = index;
  VkPhysicalDeviceProperties props;
  vkGetPhysicalDeviceProperties(device, &props);
  info.name = props.deviceName;
  info.type = props.deviceType;
  info.api_version = props.apiVersion;
  VkPhysicalDeviceMemoryProperties mem;
  vkGetPhysicalDeviceMemoryProperties(device, &mem);
  for (std::uint32_t h = 0; h < mem.memoryHeapCount; ++h)
    if (mem.memoryHeaps[h].flags & VK_MEMORY_HEAP_DEVICE_LOCAL_BIT)
      info.device_local_bytes += mem.memoryHeaps[h].size;
  auto families = QueueFamilies(device);
  auto compute = ComputeFamily(families);
  if (compute) {
    std::uint32_t transfer = TransferFamily(families, *compute);
    info.has_dedicated_transfer =
        !(families[transfer].queueFlags & (VK_QUEUE_GRAPHICS_BIT | VK_QUEUE_COMPUTE_BIT));
  }
  if (props.apiVersion < kRequiredApi) {
    info.unusable_reason = "supports Vulkan " + ApiString(props.apiVersion) + ", needs 1.2";
  } else if (!compute) {
    info.unusable_reason = "has no compute queue family";
  } else {
    VkPhysicalDeviceVulkan12Features f12{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_VULKAN_1_2_FEATURES};
    VkPhysicalDeviceFeatures2 f2{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_FEATURES_2};
    f2.pNext = &f12;
    vkGetPhysicalDeviceFeatures2(device, &f2);
    if (!f12.timelineSemaphore) info.unusable_reason = "lacks the Vulkan 1.2 feature timelineSemaphore";
  }
  info.usable = info.unusable_reason.empty();
  return info;
}

}  // namespace

const char* VkResultName(VkResult r) {
  switch (r) {
#define OOC_CASE(x) \
  case x:           \
    return #x;
    OOC_CASE(VK_SUCCESS)
    OOC_CASE(VK_NOT_READY)
    OOC_CASE(VK_TIMEOUT)
    OOC_CASE(VK_EVENT_SET)
    OOC_CASE(VK_EVENT_RESET)
    OOC_CASE(VK_INCOMPLETE)
    OOC_CASE(VK_ERROR_OUT_OF_HOST_MEMORY)
    OOC_CASE(VK_ERROR_OUT_OF_DEVICE_MEMORY)
    OOC_CASE(VK_ERROR_INITIALIZATION_FAILED)
    OOC_CASE(VK_ERROR_DEVICE_LOST)
    OOC_CASE(VK_ERROR_MEMORY_MAP_FAILED)
    OOC_CASE(VK_ERROR_LAYER_NOT_PRESENT)
    OOC_CASE(VK_ERROR_EXTENSION_NOT_PRESENT)
    OOC_CASE(VK_ERROR_FEATURE_NOT_PRESENT)
    OOC_CASE(VK_ERROR_INCOMPATIBLE_DRIVER)
    OOC_CASE(VK_ERROR_TOO_MANY_OBJECTS)
    OOC_CASE(VK_ERROR_FORMAT_NOT_SUPPORTED)
    OOC_CASE(VK_ERROR_FRAGMENTED_POOL)
    OOC_CASE(VK_ERROR_OUT_OF_POOL_MEMORY)
    OOC_CASE(VK_ERROR_INVALID_EXTERNAL_HANDLE)
    OOC_CASE(VK_ERROR_FRAGMENTATION)
    OOC_CASE(VK_ERROR_INVALID_OPAQUE_CAPTURE_ADDRESS)
    OOC_CASE(VK_ERROR_UNKNOWN)
#undef OOC_CASE
    default:
      return "VkResult(unknown)";
  }
}

void CheckVk(VkResult result, std::string_view what) {
  if (result == VK_SUCCESS) return;
  std::string message = std::string(what) + " failed: " + VkResultName(result);
  if (result == VK_ERROR_OUT_OF_HOST_MEMORY || result == VK_ERROR_OUT_OF_DEVICE_MEMORY ||
      result == VK_ERROR_OUT_OF_POOL_MEMORY || result == VK_ERROR_TOO_MANY_OBJECTS ||
      result == VK_ERROR_FRAGMENTATION || result == VK_ERROR_FRAGMENTED_POOL)
    ThrowResourceLimit(message);
  ThrowUnsupported(message);
}

DeviceSelector DeviceSelector::Parse(std::string_view text) {
  DeviceSelector s;
  std::string lower = Lower(text);
  if (lower.empty() || lower == "auto") return s;
  if (lower == "list") {
    s.kind = Kind::kList;
    return s;
  }
  if (std::all_of(lower.begin(), lower.end(), [](char c) { return c >= '0' && c <= '9'; })) {
    std::uint64_t v = 0;
    for (char c : lower) {
      v = v * 10 + std::uint64_t(c - '0');
      if (v > 0xFFFFFFFFull) ThrowBadArguments("--device index '" + std::string(text) + "' is out of range");
    }
    s.kind = Kind::kIndex;
    s.index = std::uint32_t(v);
    return s;
  }
  s.kind = Kind::kName;
  s.name = std::string(text);
  return s;
}

const char* DeviceTypeName(VkPhysicalDeviceType type) {
  switch (type) {
    case VK_PHYSICAL_DEVICE_TYPE_DISCRETE_GPU:
      return "discrete GPU";
    case VK_PHYSICAL_DEVICE_TYPE_INTEGRATED_GPU:
      return "integrated GPU";
    case VK_PHYSICAL_DEVICE_TYPE_VIRTUAL_GPU:
      return "virtual GPU";
    case VK_PHYSICAL_DEVICE_TYPE_CPU:
      return "CPU";
    default:
      return "other";
  }
}

std::string FormatDeviceList(const std::vector<DeviceInfo>& devices) {
  std::ostringstream out;
  if (devices.empty()) out << "no Vulkan devices\n";
  for (const auto& d : devices) {
    out << d.index << ": " << d.name << " (" << DeviceTypeName(d.type) << ", Vulkan "
        << ApiString(d.api_version) << ", " << FormatBytes(d.device_local_bytes) << " device-local"
        << (d.has_dedicated_transfer ? ", dedicated transfer queue" : "") << ")";
    if (!d.usable) out << " unusable: " << d.unusable_reason;
    out << "\n";
  }
  return out.str();
}

bool VulkanContextOptions::ValidationRequestedByEnvironment() {
  const char* v = std::getenv("OOC_VALIDATION");
  return v != nullptr && std::strcmp(v, "1") == 0;
}

std::vector<DeviceInfo> VulkanContext::ListDevices() {
  VkInstance instance = CreateInstance(false, nullptr);
  std::vector<DeviceInfo> out;
  try {
    auto devices = EnumerateDevices(instance);
    for (std::uint32_t i = 0; i < devices.size(); ++i) out.push_back(Describe(devices[i], i));
  } catch (...) {
    vkDestroyInstance(instance, nullptr);
    throw;
  }
  vkDestroyInstance(instance, nullptr);
  return out;
}

VulkanContext::VulkanContext(const VulkanContextOptions& options) : validation_(options.validation) {
  if (options.device.kind == DeviceSelector::Kind::kList)
    ThrowBadArguments("--device list lists the devices; it does not select one");
  instance_ = CreateInstance(validation_, this);
  // From here on, a throw must undo what was created: the destructor does not run.
  try {
    if (validation_) {
      auto create = reinterpret_cast<PFN_vkCreateDebugUtilsMessengerEXT>(
          vkGetInstanceProcAddr(instance_, "vkCreateDebugUtilsMessengerEXT"));
      if (!create) ThrowUnsupported("vkCreateDebugUtilsMessengerEXT is unavailable with validation on");
      VkDebugUtilsMessengerCreateInfoEXT info = MessengerInfo(this);
      CheckVk(create(instance_, &info, nullptr, &messenger_), "vkCreateDebugUtilsMessengerEXT");
    }

    auto devices = EnumerateDevices(instance_);
    if (devices.empty())
      ThrowUnsupported("no Vulkan physical device found (install mesa-vulkan-drivers for lavapipe)");
    std::vector<DeviceInfo> infos;
    for (std::uint32_t i = 0; i < devices.size(); ++i) infos.push_back(Describe(devices[i], i));

    std::optional<std::uint32_t> chosen;
    const DeviceSelector& sel = options.device;
    if (sel.kind == DeviceSelector::Kind::kIndex) {
      if (sel.index >= infos.size())
        ThrowBadArguments("--device " + std::to_string(sel.index) + ": there are only " +
                          std::to_string(infos.size()) + " Vulkan devices:\n" + FormatDeviceList(infos));
      chosen = sel.index;
    } else if (sel.kind == DeviceSelector::Kind::kName) {
      std::string needle = Lower(sel.name);
      for (const auto& d : infos)
        if (Lower(d.name).find(needle) != std::string::npos &&
            (!chosen || (d.usable && !infos[*chosen].usable)))
          chosen = d.index;
      if (!chosen)
        ThrowBadArguments("--device '" + sel.name + "' matches no Vulkan device:\n" +
                          FormatDeviceList(infos));
    } else {
      for (const auto& d : infos)
        if (d.usable && (!chosen || TypeRank(d.type) < TypeRank(infos[*chosen].type))) chosen = d.index;
      if (!chosen) ThrowUnsupported("no usable Vulkan device:\n" + FormatDeviceList(infos));
    }
    info_ = infos[*chosen];
    if (!info_.usable) ThrowUnsupported("Vulkan device '" + info_.name + "' " + info_.unusable_reason);
    physical_device_ = devices[*chosen];

    vkGetPhysicalDeviceProperties(physical_device_, &properties_);
    vkGetPhysicalDeviceMemoryProperties(physical_device_, &memory_properties_);
    VkPhysicalDeviceMaintenance3Properties m3{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_MAINTENANCE_3_PROPERTIES};
    VkPhysicalDeviceProperties2 p2{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_PROPERTIES_2};
    p2.pNext = &m3;
    vkGetPhysicalDeviceProperties2(physical_device_, &p2);
    max_memory_allocation_size_ = m3.maxMemoryAllocationSize;

    VkPhysicalDeviceVulkan12Features supported12{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_VULKAN_1_2_FEATURES};
    VkPhysicalDeviceFeatures2 supported{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_FEATURES_2};
    supported.pNext = &supported12;
    vkGetPhysicalDeviceFeatures2(physical_device_, &supported);
    shader_float64_ = supported.features.shaderFloat64 == VK_TRUE;

    auto families = QueueFamilies(physical_device_);
    compute_family_ = *ComputeFamily(families);
    transfer_family_ = TransferFamily(families, compute_family_);
    // Same family: use a second queue of it when there is one, else share the compute queue.
    std::uint32_t transfer_index = 0;
    float priorities[2] = {1.0f, 1.0f};
    std::vector<VkDeviceQueueCreateInfo> queues;
    VkDeviceQueueCreateInfo q{VK_STRUCTURE_TYPE_DEVICE_QUEUE_CREATE_INFO};
    q.queueFamilyIndex = compute_family_;
    q.queueCount = 1;
    q.pQueuePriorities = priorities;
    if (transfer_family_ == compute_family_ && families[compute_family_].queueCount >= 2) {
      q.queueCount = 2;
      transfer_index = 1;
    }
    queues.push_back(q);
    if (transfer_family_ != compute_family_) {
      q.queueFamilyIndex = transfer_family_;
      q.queueCount = 1;
      queues.push_back(q);
    }

    VkPhysicalDeviceVulkan12Features enable12{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_VULKAN_1_2_FEATURES};
    enable12.timelineSemaphore = VK_TRUE;
    VkPhysicalDeviceFeatures2 enable{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_FEATURES_2};
    enable.pNext = &enable12;
    enable.features.shaderFloat64 = shader_float64_ ? VK_TRUE : VK_FALSE;
    enable.features.shaderInt64 = supported.features.shaderInt64;

    VkDeviceCreateInfo dinfo{VK_STRUCTURE_TYPE_DEVICE_CREATE_INFO};
    dinfo.pNext = &enable;
    dinfo.queueCreateInfoCount = std::uint32_t(queues.size());
    dinfo.pQueueCreateInfos = queues.data();
    CheckVk(vkCreateDevice(physical_device_, &dinfo, nullptr, &device_),
            "vkCreateDevice for '" + info_.name + "'");

    vkGetDeviceQueue(device_, compute_family_, 0, &compute_queue_);
    vkGetDeviceQueue(device_, transfer_family_, transfer_index, &transfer_queue_);
    compute_mutex_ = std::make_unique<std::mutex>();
    if (transfer_queue_ != compute_queue_) {
      transfer_mutex_own_ = std::make_unique<std::mutex>();
      transfer_mutex_ = transfer_mutex_own_.get();
    } else {
      transfer_mutex_ = compute_mutex_.get();
    }
    LogDebug("Vulkan device " + std::to_string(info_.index) + ": " + info_.name + " (" +
             DeviceTypeName(info_.type) + "), compute family " + std::to_string(compute_family_) +
             ", transfer family " + std::to_string(transfer_family_) +
             (has_separate_transfer_queue() ? " (own queue)" : " (shared queue)") +
             (validation_ ? ", validation on" : ""));
  } catch (...) {
    if (device_) vkDestroyDevice(device_, nullptr);
    if (messenger_) {
      auto destroy = reinterpret_cast<PFN_vkDestroyDebugUtilsMessengerEXT>(
          vkGetInstanceProcAddr(instance_, "vkDestroyDebugUtilsMessengerEXT"));
      if (destroy) destroy(instance_, messenger_, nullptr);
    }
    vkDestroyInstance(instance_, nullptr);
    throw;
  }
}

VulkanContext::~VulkanContext() {
  if (device_) {
    vkDeviceWaitIdle(device_);
    vkDestroyDevice(device_, nullptr);
  }
  if (messenger_) {
    auto destroy = reinterpret_cast<PFN_vkDestroyDebugUtilsMessengerEXT>(
        vkGetInstanceProcAddr(instance_, "vkDestroyDebugUtilsMessengerEXT"));
    if (destroy) destroy(instance_, messenger_, nullptr);
  }
  if (instance_) vkDestroyInstance(instance_, nullptr);
}

void VulkanContext::OnValidationMessage(VkDebugUtilsMessageSeverityFlagBitsEXT severity,
                                        const char* message) {
  const bool error = severity & VK_DEBUG_UTILS_MESSAGE_SEVERITY_ERROR_BIT_EXT;
  if (error)
    ++validation_errors_;
  else
    ++validation_warnings_;
  std::fprintf(stderr, "vulkan validation %s: %s\n", error ? "error" : "warning", message);
}

void VulkanContext::Submit(QueueRole role, std::span<const VkCommandBuffer> command_buffers,
                           std::span<const SemaphoreWait> waits, std::span<const SemaphoreSignal> signals,
                           VkFence fence) const {
  std::vector<VkSemaphore> wait_semaphores, signal_semaphores;
  std::vector<std::uint64_t> wait_values, signal_values;
  std::vector<VkPipelineStageFlags> wait_stages;
  for (const auto& w : waits) {
    wait_semaphores.push_back(w.semaphore);
    wait_values.push_back(w.value);
    wait_stages.push_back(w.stages);
  }
  for (const auto& s : signals) {
    signal_semaphores.push_back(s.semaphore);
    signal_values.push_back(s.value);
  }
  VkTimelineSemaphoreSubmitInfo timeline{VK_STRUCTURE_TYPE_TIMELINE_SEMAPHORE_SUBMIT_INFO};
  timeline.waitSemaphoreValueCount = std::uint32_t(wait_values.size());
  timeline.pWaitSemaphoreValues = wait_values.data();
  timeline.signalSemaphoreValueCount = std::uint32_t(signal_values.size());
  timeline.pSignalSemaphoreValues = signal_values.data();
  VkSubmitInfo submit{VK_STRUCTURE_TYPE_SUBMIT_INFO};
  submit.pNext = &timeline;
  submit.waitSemaphoreCount = std::uint32_t(wait_semaphores.size());
  submit.pWaitSemaphores = wait_semaphores.data();
  submit.pWaitDstStageMask = wait_stages.data();
  submit.commandBufferCount = std::uint32_t(command_buffers.size());
  submit.pCommandBuffers = command_buffers.data();
  submit.signalSemaphoreCount = std::uint32_t(signal_semaphores.size());
  submit.pSignalSemaphores = signal_semaphores.data();
  std::mutex& m = role == QueueRole::kCompute ? *compute_mutex_ : *transfer_mutex_;
  std::lock_guard<std::mutex> lock(m);
  CheckVk(vkQueueSubmit(queue(role), 1, &submit, fence),
          role == QueueRole::kCompute ? "vkQueueSubmit (compute queue)" : "vkQueueSubmit (transfer queue)");
}

void VulkanContext::WaitIdle() const {
  // vkDeviceWaitIdle needs every queue of the device externally synchronised. Lock order:
  // compute, then transfer (Submit takes only one of them).
  std::unique_lock<std::mutex> compute_lock(*compute_mutex_);
  std::unique_lock<std::mutex> transfer_lock;
  if (transfer_mutex_ != compute_mutex_.get()) transfer_lock = std::unique_lock<std::mutex>(*transfer_mutex_);
  CheckVk(vkDeviceWaitIdle(device_), "vkDeviceWaitIdle");
}

// --- TimelineSemaphore -------------------------------------------------------------------

TimelineSemaphore::TimelineSemaphore(const VulkanContext& context, std::uint64_t initial_value)
    : context_(context) {
  VkSemaphoreTypeCreateInfo type{VK_STRUCTURE_TYPE_SEMAPHORE_TYPE_CREATE_INFO};
  type.semaphoreType = VK_SEMAPHORE_TYPE_TIMELINE;
  type.initialValue = initial_value;
  VkSemaphoreCreateInfo info{VK_STRUCTURE_TYPE_SEMAPHORE_CREATE_INFO};
  info.pNext = &type;
  CheckVk(vkCreateSemaphore(context_.device(), &info, nullptr, &semaphore_), "vkCreateSemaphore (timeline)");
}

TimelineSemaphore::~TimelineSemaphore() { vkDestroySemaphore(context_.device(), semaphore_, nullptr); }

std::uint64_t TimelineSemaphore::Value() const {
  std::uint64_t value = 0;
  CheckVk(vkGetSemaphoreCounterValue(context_.device(), semaphore_, &value), "vkGetSemaphoreCounterValue");
  return value;
}

void TimelineSemaphore::Wait(std::uint64_t value) const {
  VkSemaphoreWaitInfo info{VK_STRUCTURE_TYPE_SEMAPHORE_WAIT_INFO};
  info.semaphoreCount = 1;
  info.pSemaphores = &semaphore_;
  info.pValues = &value;
  CheckVk(vkWaitSemaphores(context_.device(), &info, UINT64_MAX), "vkWaitSemaphores");
}

void TimelineSemaphore::Signal(std::uint64_t value) const {
  VkSemaphoreSignalInfo info{VK_STRUCTURE_TYPE_SEMAPHORE_SIGNAL_INFO};
  info.semaphore = semaphore_;
  info.value = value;
  CheckVk(vkSignalSemaphore(context_.device(), &info), "vkSignalSemaphore");
}

// --- CommandBuffer -----------------------------------------------------------------------

CommandBuffer::CommandBuffer(const VulkanContext& context, QueueRole role) : context_(context), role_(role) {
  VkCommandPoolCreateInfo pool{VK_STRUCTURE_TYPE_COMMAND_POOL_CREATE_INFO};
  pool.flags = VK_COMMAND_POOL_CREATE_TRANSIENT_BIT;
  pool.queueFamilyIndex = context_.queue_family(role);
  CheckVk(vkCreateCommandPool(context_.device(), &pool, nullptr, &pool_), "vkCreateCommandPool");
  VkCommandBufferAllocateInfo alloc{VK_STRUCTURE_TYPE_COMMAND_BUFFER_ALLOCATE_INFO};
  alloc.commandPool = pool_;
  alloc.level = VK_COMMAND_BUFFER_LEVEL_PRIMARY;
  alloc.commandBufferCount = 1;
  VkResult r = vkAllocateCommandBuffers(context_.device(), &alloc, &buffer_);
  if (r != VK_SUCCESS) {
    vkDestroyCommandPool(context_.device(), pool_, nullptr);
    CheckVk(r, "vkAllocateCommandBuffers");
  }
}

CommandBuffer::~CommandBuffer() { vkDestroyCommandPool(context_.device(), pool_, nullptr); }

void CommandBuffer::Begin() {
  // Resetting the whole pool is the cheapest reset and the buffer is the pool's only one.
  CheckVk(vkResetCommandPool(context_.device(), pool_, 0), "vkResetCommandPool");
  VkCommandBufferBeginInfo begin{VK_STRUCTURE_TYPE_COMMAND_BUFFER_BEGIN_INFO};
  begin.flags = VK_COMMAND_BUFFER_USAGE_ONE_TIME_SUBMIT_BIT;
  CheckVk(vkBeginCommandBuffer(buffer_, &begin), "vkBeginCommandBuffer");
}

void CommandBuffer::End() { CheckVk(vkEndCommandBuffer(buffer_), "vkEndCommandBuffer"); }

// --- Fence -------------------------------------------------------------------------------

Fence::Fence(const VulkanContext& context) : context_(context) {
  VkFenceCreateInfo info{VK_STRUCTURE_TYPE_FENCE_CREATE_INFO};
  CheckVk(vkCreateFence(context_.device(), &info, nullptr, &fence_), "vkCreateFence");
}

Fence::~Fence() { vkDestroyFence(context_.device(), fence_, nullptr); }

void Fence::WaitAndReset() {
  CheckVk(vkWaitForFences(context_.device(), 1, &fence_, VK_TRUE, UINT64_MAX), "vkWaitForFences");
  CheckVk(vkResetFences(context_.device(), 1, &fence_), "vkResetFences");
}

}  // namespace ooc::shade
