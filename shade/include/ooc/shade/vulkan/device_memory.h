// Device memory under `--device-budget`: the budget that every device allocation is
// counted against, RAII buffers, uploads through the transfer queue and readbacks.
//
// What counts against the budget: every VkDeviceMemory allocated from a memory type whose heap
// is DEVICE_LOCAL, with the size the driver asks for (VkMemoryRequirements::size, alignment
// padding included). On a discrete GPU, host-visible staging and readback buffers live in
// system memory (a heap without DEVICE_LOCAL) and do not use device memory, so they are not
// counted; they are tracked separately as host bytes for the stats. On lavapipe (and on
// integrated GPUs) the only heap is DEVICE_LOCAL, so staging would count too — but there all
// device-local memory is host-visible, uploads map the destination directly and no staging
// buffer is ever allocated.
#pragma once

#include <cstdint>
#include <memory>
#include <mutex>
#include <span>
#include <string>
#include <string_view>

#include "ooc/shade/vulkan/vulkan_context.h"

namespace ooc::shade {

// A byte budget with current and peak use. Thread-safe (the I/O thread allocates block
// buffers while the compute thread allocates per-submatrix state).
class DeviceBudget {
 public:
  static constexpr std::uint64_t kUnlimited = ~std::uint64_t{0};
  explicit DeviceBudget(std::uint64_t budget_bytes = kUnlimited) : budget_(budget_bytes) {}
  DeviceBudget(const DeviceBudget&) = delete;
  DeviceBudget& operator=(const DeviceBudget&) = delete;

  // Counts `bytes` against the budget. Throws Error(kResourceLimit) naming `what`, the request,
  // the bytes in use and the budget when it would be exceeded (nothing is counted then).
  void Reserve(std::uint64_t bytes, std::string_view what);
  // Like Reserve, but returns false instead of throwing (HASENOUGHBUFFER).
  bool TryReserve(std::uint64_t bytes);
  // Returns bytes earlier reserved. Precondition: bytes <= current_bytes().
  void Release(std::uint64_t bytes);
  // Host-visible memory outside the device heaps (staging on a discrete GPU): not limited,
  // tracked for the stats.
  void NoteHostBytes(std::int64_t delta);

  std::uint64_t budget_bytes() const { return budget_; }
  std::uint64_t current_bytes() const;
  std::uint64_t peak_bytes() const;
  std::uint64_t available_bytes() const;
  std::uint64_t host_current_bytes() const;
  std::uint64_t host_peak_bytes() const;
  std::uint64_t allocation_count() const;  // successful Reserve/TryReserve calls so far

 private:
  mutable std::mutex mutex_;
  std::uint64_t budget_;
  std::uint64_t current_ = 0, peak_ = 0, allocations_ = 0;
  std::uint64_t host_current_ = 0, host_peak_ = 0;
};

enum class BufferKind {
  kStorage,   // device-local storage buffer, also a transfer source and destination
  kStaging,   // host-visible, coherent; transfer source (uploads)
  kReadback,  // host-visible, cached where possible; transfer destination (readbacks)
};

// One VkBuffer with its own VkDeviceMemory, counted against a DeviceBudget for its lifetime.
// Host-visible memory stays mapped. Move-only; destroy before the context and the budget.
class Buffer {
 public:
  Buffer() = default;
  // Creates a buffer of `size` bytes (sizes below 16 are rounded up so empty arrays can still
  // be bound). Throws Error(kResourceLimit) when the budget or maxMemoryAllocationSize would be
  // exceeded or the driver is out of memory, naming `name` and the sizes.
  Buffer(const VulkanContext& context, DeviceBudget& budget, VkDeviceSize size, BufferKind kind,
         std::string name);
  ~Buffer();
  Buffer(Buffer&& other) noexcept;
  Buffer& operator=(Buffer&& other) noexcept;
  Buffer(const Buffer&) = delete;
  Buffer& operator=(const Buffer&) = delete;

  explicit operator bool() const { return buffer_ != VK_NULL_HANDLE; }
  VkBuffer handle() const { return buffer_; }
  VkDeviceSize size() const { return size_; }                  // as requested (after rounding up)
  VkDeviceSize allocated_bytes() const { return allocated_; }  // what the allocation occupies
  bool counted_on_device() const { return counted_; }
  BufferKind kind() const { return kind_; }
  const std::string& name() const { return name_; }
  // Mapped pointer (nullptr unless the memory is host-visible).
  std::byte* mapped() const { return mapped_; }
  bool host_visible() const { return mapped_ != nullptr; }
  // Makes host writes to [offset, offset+size) visible to the device, and device writes (after
  // a barrier to HOST_READ and a host wait) visible to the host. No-ops on coherent memory.
  void FlushHostWrites(VkDeviceSize offset, VkDeviceSize size) const;
  void InvalidateForHostReads(VkDeviceSize offset, VkDeviceSize size) const;

 private:
  void Destroy();
  const VulkanContext* context_ = nullptr;
  DeviceBudget* budget_ = nullptr;
  VkBuffer buffer_ = VK_NULL_HANDLE;
  VkDeviceMemory memory_ = VK_NULL_HANDLE;
  VkDeviceSize size_ = 0, allocated_ = 0;
  bool counted_ = false, coherent_ = true;
  BufferKind kind_ = BufferKind::kStorage;
  std::byte* mapped_ = nullptr;
  std::string name_;
};

// A uniform texel buffer view of a whole storage Buffer (the kernels fetch read-only arrays with
// texelFetch, which lavapipe serves 4-5x faster than storage-buffer loads). `texel_bytes` is
// the format's size; the view covers the whole texels of the buffer. Throws
// Error(kResourceLimit) when they exceed maxTexelBufferElements. Destroy before the buffer.
class BufferView {
 public:
  BufferView() = default;
  BufferView(const VulkanContext& context, const Buffer& buffer, VkFormat format, VkDeviceSize texel_bytes);
  ~BufferView();
  BufferView(BufferView&& other) noexcept;
  BufferView& operator=(BufferView&& other) noexcept;
  BufferView(const BufferView&) = delete;
  BufferView& operator=(const BufferView&) = delete;
  VkBufferView handle() const { return view_; }

 private:
  const VulkanContext* context_ = nullptr;
  VkBufferView view_ = VK_NULL_HANDLE;
};

// Uploads host data into device buffers. When the destination is host-visible (lavapipe,
// ReBAR, integrated GPUs) the bytes are written through the mapping; otherwise they go through
// a double-buffered staging buffer and vkCmdCopyBuffer on the transfer queue, each copy
// signalling the next value of a timeline semaphore. A dispatch that reads the data waits for
// the value Upload returns (see WaitFor). Not thread-safe: one Uploader per thread (the host
// I/O thread owns one).
class Uploader {
 public:
  // `staging_bytes`: total staging size (two halves); allocated on first use. `force_staging`
  // takes the staging path even for host-visible destinations (tests the transfer path on
  // lavapipe).
  Uploader(const VulkanContext& context, DeviceBudget& budget, VkDeviceSize staging_bytes = 16u << 20,
           bool force_staging = false);
  ~Uploader();
  Uploader(const Uploader&) = delete;
  Uploader& operator=(const Uploader&) = delete;

  // Copies `data` into `dst` at byte `offset`. Precondition: offset + data.size() <= dst.size()
  // and the device is not reading or writing that range. Returns the timeline value after
  // which the data is on the device (0 when it already is: the direct-map path).
  std::uint64_t Upload(const Buffer& dst, VkDeviceSize offset, std::span<const std::byte> data);
  template <class T>
  std::uint64_t Upload(const Buffer& dst, VkDeviceSize offset, std::span<const T> values) {
    return Upload(dst, offset, std::as_bytes(values));
  }
  // The wait a compute submission adds so its `stages` run after upload `value`. A value of 0
  // gives a wait that is already satisfied.
  SemaphoreWait WaitFor(std::uint64_t value,
                        VkPipelineStageFlags stages = VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT) const;
  // Blocks the host until every upload so far is on the device.
  void WaitIdle() const;
  const TimelineSemaphore& timeline() const { return timeline_; }
  std::uint64_t bytes_uploaded() const { return bytes_uploaded_; }
  std::uint64_t bytes_staged() const { return bytes_staged_; }  // those that went through staging

 private:
  struct Slot;
  const VulkanContext& context_;
  DeviceBudget& budget_;
  VkDeviceSize staging_bytes_;
  bool force_staging_;
  TimelineSemaphore timeline_;
  std::uint64_t last_value_ = 0;
  std::uint64_t bytes_uploaded_ = 0, bytes_staged_ = 0;
  std::unique_ptr<Buffer> staging_;  // created on first staged upload
  std::unique_ptr<Slot[]> slots_;    // two halves of staging_, each with its command buffer
  unsigned next_slot_ = 0;
};

// Copies [offset, offset + out.size()) of `src` to `out`, blocking until done. Preconditions:
// the commands that wrote `src` have completed (e.g. ComputeBatch::SubmitAndWait, which ends
// with a barrier that makes shader writes visible to the host and to transfers). A host-visible
// `src` is read through its mapping; otherwise through a temporary readback buffer (counted by
// `budget` when it lives in a device heap) and a copy on the compute queue.
// What a storage buffer may allocate beyond its size on this device: the larger of the memory
// requirements' alignment and size for a 1-byte buffer (drivers round a buffer's size up to its
// alignment). The scheduler adds it per buffer so its block sizes bound what the device really
// allocates; DeviceBudget::Reserve still refuses any allocation past the budget.
std::uint64_t StorageBufferSlack(const VulkanContext& context);

void ReadBuffer(const VulkanContext& context, DeviceBudget& budget, const Buffer& src, VkDeviceSize offset,
                std::span<std::byte> out, bool force_staging = false);
template <class T>
void ReadBuffer(const VulkanContext& context, DeviceBudget& budget, const Buffer& src, VkDeviceSize offset,
                std::span<T> out, bool force_staging = false) {
  ReadBuffer(context, budget, src, offset, std::as_writable_bytes(out), force_staging);
}

}  // namespace ooc::shade
