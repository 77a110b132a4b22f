// Device budget, buffers, uploads and readbacks (see device_memory.h).
#include "ooc/shade/vulkan/device_memory.h"

#include <algorithm>
#include <cstring>
#include <optional>

#include "ooc/format/error.h"
#include "ooc/format/units.h"

namespace ooc::shade {

// Device buffers are bound as storage buffers and, for the kernels' read-only arrays, as
// uniform texel buffers (BufferView); they are also copied to and from.
constexpr VkBufferUsageFlags kStorageBufferUsage =
    VK_BUFFER_USAGE_STORAGE_BUFFER_BIT | VK_BUFFER_USAGE_UNIFORM_TEXEL_BUFFER_BIT |
    VK_BUFFER_USAGE_TRANSFER_SRC_BIT | VK_BUFFER_USAGE_TRANSFER_DST_BIT;

// --- DeviceBudget ------------------------------------------------------------------------

void DeviceBudget::Reserve(std::uint64_t bytes, std::string_view what) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (bytes > budget_ || current_ > budget_ - bytes)
    ThrowResourceLimit("device budget exceeded allocating '" + std::string(what) +
                       "': " + FormatBytes(bytes) + " (" + std::to_string(bytes) + " bytes) requested, " +
                       FormatBytes(current_) + " in use of a budget of " + FormatBytes(budget_) +
                       " (raise --device-budget)");
  current_ += bytes;
  peak_ = std::max(peak_, current_);
  ++allocations_;
}

bool DeviceBudget::TryReserve(std::uint64_t bytes) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (bytes > budget_ || current_ > budget_ - bytes) return false;
  current_ += bytes;
  peak_ = std::max(peak_, current_);
  ++allocations_;
  return true;
}

void DeviceBudget::Release(std::uint64_t bytes) {
  std::lock_guard<std::mutex> lock(mutex_);
  OOC_CHECK(bytes <= current_);
  current_ -= bytes;
}

void DeviceBudget::NoteHostBytes(std::int64_t delta) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (delta < 0) {
    OOC_CHECK(std::uint64_t(-delta) <= host_current_);
    host_current_ -= std::uint64_t(-delta);
  } else {
    host_current_ += std::uint64_t(delta);
    host_peak_ = std::max(host_peak_, host_current_);
  }
}

std::uint64_t DeviceBudget::current_bytes() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return current_;
}
std::uint64_t DeviceBudget::peak_bytes() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return peak_;
}
std::uint64_t DeviceBudget::available_bytes() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return budget_ - current_;
}
std::uint64_t DeviceBudget::host_current_bytes() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return host_current_;
}
std::uint64_t DeviceBudget::host_peak_bytes() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return host_peak_;
}
std::uint64_t DeviceBudget::allocation_count() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return allocations_;
}

// --- Buffer ------------------------------------------------------------------------------

namespace {

// Picks a memory type allowed by `type_bits`. Storage: the first DEVICE_LOCAL type (drivers
// list the fastest types first, so on a discrete GPU this is plain VRAM, not the BAR window).
// Staging/readback: HOST_VISIBLE|HOST_COHERENT (readback prefers HOST_CACHED), preferring
// system-memory heaps so staging never takes device memory when the device has its own.
std::optional<std::uint32_t> PickMemoryType(const VkPhysicalDeviceMemoryProperties& mem,
                                            std::uint32_t type_bits, BufferKind kind) {
  auto heap_local = [&](std::uint32_t t) {
    return (mem.memoryHeaps[mem.memoryTypes[t].heapIndex].flags & VK_MEMORY_HEAP_DEVICE_LOCAL_BIT) != 0;
  };
  std::optional<std::uint32_t> best;
  int best_score = -1;
  for (std::uint32_t t = 0; t < mem.memoryTypeCount; ++t) {
    if (!(type_bits & (1u << t))) continue;
    VkMemoryPropertyFlags f = mem.memoryTypes[t].propertyFlags;
    int score = 0;
    if (kind == BufferKind::kStorage) {
      score = (f & VK_MEMORY_PROPERTY_DEVICE_LOCAL_BIT) ? 2 : 1;
    } else {
      constexpr VkMemoryPropertyFlags kNeed =
          VK_MEMORY_PROPERTY_HOST_VISIBLE_BIT | VK_MEMORY_PROPERTY_HOST_COHERENT_BIT;
      if ((f & kNeed) != kNeed) continue;
      score = 1 + (heap_local(t) ? 0 : 2);
      if (kind == BufferKind::kReadback && (f & VK_MEMORY_PROPERTY_HOST_CACHED_BIT)) score += 4;
    }
    if (score > best_score) {  // strict: the first type wins ties, keeping the driver's order
      best = t;
      best_score = score;
    }
  }
  return best;
}

const char* KindName(BufferKind kind) {
  switch (kind) {
    case BufferKind::kStorage:
      return "storage";
    case BufferKind::kStaging:
      return "staging";
    case BufferKind::kReadback:
      return "readback";
  }
  return "?";
}

}  // namespace

Buffer::Buffer(const VulkanContext& context, DeviceBudget& budget, VkDeviceSize size, BufferKind kind,
               std::string name)
    : context_(&context),
      budget_(&budget),
      size_(std::max<VkDeviceSize>(size, 16)),
      kind_(kind),
      name_(std::move(name)) {
  const std::string what =
      std::string(KindName(kind)) + " buffer '" + name_ + "' (" + FormatBytes(size_) + ")";
  if (size_ > context.max_memory_allocation_size())
    ThrowResourceLimit(what + " exceeds the device's maxMemoryAllocationSize of " +
                       FormatBytes(context.max_memory_allocation_size()));
  VkBufferCreateInfo info{VK_STRUCTURE_TYPE_BUFFER_CREATE_INFO};
  info.size = size_;
  switch (kind) {
    case BufferKind::kStorage:
      info.usage = kStorageBufferUsage;
      break;
    case BufferKind::kStaging:
      info.usage = VK_BUFFER_USAGE_TRANSFER_SRC_BIT;
      break;
    case BufferKind::kReadback:
      info.usage = VK_BUFFER_USAGE_TRANSFER_DST_BIT;
      break;
  }
  // With a transfer family of its own, share buffers between the two families instead of
  // recording queue-family ownership transfers around every upload.
  std::uint32_t families[2] = {context.queue_family(QueueRole::kCompute),
                               context.queue_family(QueueRole::kTransfer)};
  if (context.transfer_family_differs()) {
    info.sharingMode = VK_SHARING_MODE_CONCURRENT;
    info.queueFamilyIndexCount = 2;
    info.pQueueFamilyIndices = families;
  } else {
    info.sharingMode = VK_SHARING_MODE_EXCLUSIVE;
  }
  VkDevice device = context.device();
  CheckVk(vkCreateBuffer(device, &info, nullptr, &buffer_), "vkCreateBuffer for " + what);

  VkMemoryRequirements req;
  vkGetBufferMemoryRequirements(device, buffer_, &req);
  auto type = PickMemoryType(context.memory_properties(), req.memoryTypeBits, kind);
  if (!type) {
    vkDestroyBuffer(device, buffer_, nullptr);
    buffer_ = VK_NULL_HANDLE;
    ThrowUnsupported("no suitable memory type for " + what);
  }
  const auto& mem = context.memory_properties();
  const VkMemoryPropertyFlags flags = mem.memoryTypes[*type].propertyFlags;
  counted_ = (mem.memoryHeaps[mem.memoryTypes[*type].heapIndex].flags & VK_MEMORY_HEAP_DEVICE_LOCAL_BIT) != 0;
  allocated_ = req.size;
  try {
    if (counted_)
      budget.Reserve(allocated_, name_);
    else
      budget.NoteHostBytes(std::int64_t(allocated_));
  } catch (...) {
    vkDestroyBuffer(device, buffer_, nullptr);
    buffer_ = VK_NULL_HANDLE;
    throw;
  }
  VkMemoryAllocateInfo alloc{VK_STRUCTURE_TYPE_MEMORY_ALLOCATE_INFO};
  alloc.allocationSize = req.size;
  alloc.memoryTypeIndex = *type;
  VkResult r = vkAllocateMemory(device, &alloc, nullptr, &memory_);
  if (r == VK_SUCCESS) r = vkBindBufferMemory(device, buffer_, memory_, 0);
  if (r == VK_SUCCESS && (flags & VK_MEMORY_PROPERTY_HOST_VISIBLE_BIT)) {
    void* p = nullptr;
    r = vkMapMemory(device, memory_, 0, VK_WHOLE_SIZE, 0, &p);
    mapped_ = static_cast<std::byte*>(p);
  }
  coherent_ = (flags & VK_MEMORY_PROPERTY_HOST_COHERENT_BIT) != 0;
  if (r != VK_SUCCESS) {
    Destroy();
    CheckVk(r, "vkAllocateMemory for " + what);
  }
}

BufferView::BufferView(const VulkanContext& context, const Buffer& buffer, VkFormat format,
                       VkDeviceSize texel_bytes)
    : context_(&context) {
  OOC_CHECK(buffer && buffer.kind() == BufferKind::kStorage && texel_bytes > 0);
  const VkDeviceSize texels = buffer.size() / texel_bytes;
  const std::uint32_t limit = context.properties().limits.maxTexelBufferElements;
  if (texels > limit)
    ThrowResourceLimit(
        buffer.name() + ": " + std::to_string(texels) + " texels exceed the device's " +
        "maxTexelBufferElements of " + std::to_string(limit) +
        " (prep with smaller blocks, --block-bytes, or a smaller view, --resolution and --spp)");
  VkBufferViewCreateInfo info{VK_STRUCTURE_TYPE_BUFFER_VIEW_CREATE_INFO};
  info.buffer = buffer.handle();
  info.format = format;
  info.offset = 0;
  info.range = std::max<VkDeviceSize>(texels, 1) * texel_bytes;
  CheckVk(vkCreateBufferView(context.device(), &info, nullptr, &view_),
          "vkCreateBufferView for " + buffer.name());
}

BufferView::~BufferView() {
  if (view_) vkDestroyBufferView(context_->device(), view_, nullptr);
}

BufferView::BufferView(BufferView&& o) noexcept { *this = std::move(o); }

BufferView& BufferView::operator=(BufferView&& o) noexcept {
  if (this != &o) {
    if (view_) vkDestroyBufferView(context_->device(), view_, nullptr);
    context_ = o.context_;
    view_ = o.view_;
    o.view_ = VK_NULL_HANDLE;
  }
  return *this;
}

std::uint64_t StorageBufferSlack(const VulkanContext& context) {
  VkBufferCreateInfo info{VK_STRUCTURE_TYPE_BUFFER_CREATE_INFO};
  info.size = 1;
  info.usage = kStorageBufferUsage;
  std::uint32_t families[2] = {context.queue_family(QueueRole::kCompute),
                               context.queue_family(QueueRole::kTransfer)};
  if (context.transfer_family_differs()) {
    info.sharingMode = VK_SHARING_MODE_CONCURRENT;
    info.queueFamilyIndexCount = 2;
    info.pQueueFamilyIndices = families;
  }
  VkBuffer buffer = VK_NULL_HANDLE;
  CheckVk(vkCreateBuffer(context.device(), &info, nullptr, &buffer),
          "vkCreateBuffer for the alignment probe");
  VkMemoryRequirements req;
  vkGetBufferMemoryRequirements(context.device(), buffer, &req);
  vkDestroyBuffer(context.device(), buffer, nullptr);
  return std::max<std::uint64_t>(req.alignment, req.size);
}

void Buffer::Destroy() {
  if (!context_) return;
  VkDevice device = context_->device();
  if (mapped_) vkUnmapMemory(device, memory_);
  if (memory_) vkFreeMemory(device, memory_, nullptr);
  if (buffer_) {
    vkDestroyBuffer(device, buffer_, nullptr);
    if (counted_)
      budget_->Release(allocated_);
    else
      budget_->NoteHostBytes(-std::int64_t(allocated_));
  }
  buffer_ = VK_NULL_HANDLE;
  memory_ = VK_NULL_HANDLE;
  mapped_ = nullptr;
  context_ = nullptr;
}

Buffer::~Buffer() { Destroy(); }

Buffer::Buffer(Buffer&& o) noexcept { *this = std::move(o); }

Buffer& Buffer::operator=(Buffer&& o) noexcept {
  if (this != &o) {
    Destroy();
    context_ = o.context_;
    budget_ = o.budget_;
    buffer_ = o.buffer_;
    memory_ = o.memory_;
    size_ = o.size_;
    allocated_ = o.allocated_;
    counted_ = o.counted_;
    coherent_ = o.coherent_;
    kind_ = o.kind_;
    mapped_ = o.mapped_;
    name_ = std::move(o.name_);
    o.context_ = nullptr;
    o.buffer_ = VK_NULL_HANDLE;
    o.memory_ = VK_NULL_HANDLE;
    o.mapped_ = nullptr;
  }
  return *this;
}

namespace {
VkMappedMemoryRange AtomRange(const VulkanContext& context, VkDeviceMemory memory, VkDeviceSize allocated,
                              VkDeviceSize offset, VkDeviceSize size) {
  const VkDeviceSize atom = std::max<VkDeviceSize>(context.properties().limits.nonCoherentAtomSize, 1);
  VkMappedMemoryRange range{VK_STRUCTURE_TYPE_MAPPED_MEMORY_RANGE};
  range.memory = memory;
  range.offset = offset / atom * atom;
  VkDeviceSize end = (offset + size + atom - 1) / atom * atom;
  range.size = end >= allocated ? VK_WHOLE_SIZE : end - range.offset;
  return range;
}
}  // namespace

void Buffer::FlushHostWrites(VkDeviceSize offset, VkDeviceSize size) const {
  if (coherent_ || !mapped_ || size == 0) return;
  VkMappedMemoryRange range = AtomRange(*context_, memory_, allocated_, offset, size);
  CheckVk(vkFlushMappedMemoryRanges(context_->device(), 1, &range),
          "vkFlushMappedMemoryRanges for '" + name_ + "'");
}

void Buffer::InvalidateForHostReads(VkDeviceSize offset, VkDeviceSize size) const {
  if (coherent_ || !mapped_ || size == 0) return;
  VkMappedMemoryRange range = AtomRange(*context_, memory_, allocated_, offset, size);
  CheckVk(vkInvalidateMappedMemoryRanges(context_->device(), 1, &range),
          "vkInvalidateMappedMemoryRanges for '" + name_ + "'");
}

// --- Uploader ----------------------------------------------------------------------------

struct Uploader::Slot {
  Slot(const VulkanContext& context) : commands(context, QueueRole::kTransfer) {}
  CommandBuffer commands;
  VkDeviceSize offset = 0;  // of this half in the staging buffer
  std::uint64_t value = 0;  // timeline value of the last copy out of this half
};

Uploader::Uploader(const VulkanContext& context, DeviceBudget& budget, VkDeviceSize staging_bytes,
                   bool force_staging)
    : context_(context),
      budget_(budget),
      staging_bytes_(std::max<VkDeviceSize>(staging_bytes, 4096) / 512 * 512),
      force_staging_(force_staging),
      timeline_(context) {}

Uploader::~Uploader() {
  // The staging memory and command buffers must outlive the copies still in flight.
  if (last_value_ > 0) {
    try {
      timeline_.Wait(last_value_);
    } catch (...) {
      context_.WaitIdle();
    }
  }
}

std::uint64_t Uploader::Upload(const Buffer& dst, VkDeviceSize offset, std::span<const std::byte> data) {
  OOC_CHECK(dst && offset <= dst.size() && data.size() <= dst.size() - offset);
  if (data.empty()) return 0;
  bytes_uploaded_ += data.size();
  if (dst.host_visible() && !force_staging_) {
    std::memcpy(dst.mapped() + offset, data.data(), data.size());
    dst.FlushHostWrites(offset, data.size());
    return 0;
  }
  OOC_CHECK(dst.kind() == BufferKind::kStorage);
  if (!staging_) {
    staging_ =
        std::make_unique<Buffer>(context_, budget_, staging_bytes_, BufferKind::kStaging, "upload staging");
    slots_ = std::unique_ptr<Slot[]>(new Slot[2]{Slot(context_), Slot(context_)});
    slots_[1].offset = staging_bytes_ / 2;
  }
  const VkDeviceSize half = staging_bytes_ / 2;
  VkDeviceSize done = 0;
  while (done < data.size()) {
    Slot& slot = slots_[next_slot_];
    next_slot_ ^= 1u;
    // Double buffering: fill one half while the transfer queue copies out of the other.
    if (slot.value) timeline_.Wait(slot.value);
    const VkDeviceSize n = std::min<VkDeviceSize>(half, data.size() - done);
    std::memcpy(staging_->mapped() + slot.offset, data.data() + done, n);
    staging_->FlushHostWrites(slot.offset, n);
    slot.commands.Begin();
    VkBufferCopy copy{slot.offset, offset + done, n};
    vkCmdCopyBuffer(slot.commands.handle(), staging_->handle(), dst.handle(), 1, &copy);
    slot.commands.End();
    SemaphoreSignal signal{timeline_.handle(), last_value_ + 1};
    VkCommandBuffer cb = slot.commands.handle();
    context_.Submit(QueueRole::kTransfer, {&cb, 1}, {}, {&signal, 1});
    slot.value = ++last_value_;
    done += n;
  }
  bytes_staged_ += data.size();
  return last_value_;
}

SemaphoreWait Uploader::WaitFor(std::uint64_t value, VkPipelineStageFlags stages) const {
  return SemaphoreWait{timeline_.handle(), value, stages};
}

void Uploader::WaitIdle() const {
  if (last_value_) timeline_.Wait(last_value_);
}

// --- ReadBuffer --------------------------------------------------------------------------

void ReadBuffer(const VulkanContext& context, DeviceBudget& budget, const Buffer& src, VkDeviceSize offset,
                std::span<std::byte> out, bool force_staging) {
  OOC_CHECK(src && offset <= src.size() && out.size() <= src.size() - offset);
  if (out.empty()) return;
  if (src.host_visible() && !force_staging) {
    src.InvalidateForHostReads(offset, out.size());
    std::memcpy(out.data(), src.mapped() + offset, out.size());
    return;
  }
  OOC_CHECK(src.kind() == BufferKind::kStorage);
  Buffer readback(context, budget, out.size(), BufferKind::kReadback, src.name() + " readback");
  CommandBuffer commands(context, QueueRole::kCompute);
  Fence fence(context);
  commands.Begin();
  VkCommandBuffer cb = commands.handle();
  VkMemoryBarrier before{VK_STRUCTURE_TYPE_MEMORY_BARRIER};
  before.srcAccessMask = VK_ACCESS_SHADER_WRITE_BIT | VK_ACCESS_TRANSFER_WRITE_BIT;
  before.dstAccessMask = VK_ACCESS_TRANSFER_READ_BIT;
  vkCmdPipelineBarrier(cb, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT | VK_PIPELINE_STAGE_TRANSFER_BIT,
                       VK_PIPELINE_STAGE_TRANSFER_BIT, 0, 1, &before, 0, nullptr, 0, nullptr);
  VkBufferCopy copy{offset, 0, out.size()};
  vkCmdCopyBuffer(cb, src.handle(), readback.handle(), 1, &copy);
  VkMemoryBarrier after{VK_STRUCTURE_TYPE_MEMORY_BARRIER};
  after.srcAccessMask = VK_ACCESS_TRANSFER_WRITE_BIT;
  after.dstAccessMask = VK_ACCESS_HOST_READ_BIT;
  vkCmdPipelineBarrier(cb, VK_PIPELINE_STAGE_TRANSFER_BIT, VK_PIPELINE_STAGE_HOST_BIT, 0, 1, &after, 0,
                       nullptr, 0, nullptr);
  commands.End();
  context.Submit(QueueRole::kCompute, {&cb, 1}, {}, {}, fence.handle());
  fence.WaitAndReset();
  readback.InvalidateForHostReads(0, out.size());
  std::memcpy(out.data(), readback.mapped(), out.size());
}

}  // namespace ooc::shade
