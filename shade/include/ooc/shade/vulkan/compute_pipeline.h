// Compute pipelines from the SPIR-V the build embedded (cmake/OocShaders.cmake), and batches of
// dispatches recorded into one command buffer and submitted to the compute queue.
#pragma once

#include <cstddef>
#include <cstdint>
#include <map>
#include <span>
#include <string>
#include <vector>

#include "ooc/shade/vulkan/device_memory.h"
#include "ooc/shade/vulkan/kernel_timer.h"
#include "ooc/shade/vulkan/vulkan_context.h"

namespace ooc::shade {

struct ComputePipelineDesc {
  std::string name;                                       // for messages ("visibility")
  std::span<const std::uint32_t> spirv;                   // e.g. ooc::shaders::visibility_spirv
  std::uint32_t storage_buffer_count = 0;                 // bindings 0..N-1 of set 0
  std::uint32_t push_constant_bytes = 0;                  // one range at offset 0, multiple of 4
  std::map<std::uint32_t, std::uint32_t> specialization;  // constant_id -> 32-bit value
  std::uint32_t texel_buffer_mask = 0;                    // bit i: binding i is a uniform texel buffer
};

// One compute pipeline with its descriptor-set layout (set 0: N storage buffers, or uniform
// texel buffers where texel_buffer_mask says) and pipeline
// layout. The driver's real compile happens here on most drivers and, as measured on lavapipe,
// at the first dispatch there. Destroy before the context.
class ComputePipeline {
 public:
  // Preconditions (bugs, checked): valid SPIR-V words (magic number), at most
  // kMaxStorageBuffers bindings, push_constant_bytes a multiple of 4. Throws Error(kUnsupported)
  // when push constants exceed the device limit or the driver rejects the module.
  ComputePipeline(const VulkanContext& context, const ComputePipelineDesc& desc);
  ~ComputePipeline();
  ComputePipeline(const ComputePipeline&) = delete;
  ComputePipeline& operator=(const ComputePipeline&) = delete;

  static constexpr std::uint32_t kMaxStorageBuffers = 16;

  VkPipeline pipeline() const { return pipeline_; }
  VkPipelineLayout layout() const { return layout_; }
  VkDescriptorSetLayout set_layout() const { return set_layout_; }
  std::uint32_t storage_buffer_count() const { return storage_buffer_count_; }
  bool is_texel_binding(std::uint32_t i) const { return (texel_buffer_mask_ >> i) & 1u; }
  std::uint32_t push_constant_bytes() const { return push_constant_bytes_; }
  const std::string& name() const { return name_; }

 private:
  const VulkanContext& context_;
  std::string name_;
  std::uint32_t storage_buffer_count_, push_constant_bytes_, texel_buffer_mask_;
  VkShaderModule module_ = VK_NULL_HANDLE;
  VkDescriptorSetLayout set_layout_ = VK_NULL_HANDLE;
  VkPipelineLayout layout_ = VK_NULL_HANDLE;
  VkPipeline pipeline_ = VK_NULL_HANDLE;
};

// A range of a buffer bound to one storage-buffer binding, or a view of it bound to a uniform
// texel buffer binding.
struct BufferBinding {
  VkBuffer buffer = VK_NULL_HANDLE;
  VkDeviceSize offset = 0;
  VkDeviceSize range = VK_WHOLE_SIZE;
  VkBufferView view = VK_NULL_HANDLE;
  BufferBinding() = default;
  BufferBinding(const Buffer& b, VkDeviceSize off = 0, VkDeviceSize r = VK_WHOLE_SIZE)
      : buffer(b.handle()), offset(off), range(r == VK_WHOLE_SIZE ? b.size() - off : r) {}
  BufferBinding(const Buffer& b, const BufferView& v) : BufferBinding(b) { view = v.handle(); }
};

// How a 1-D range of threads maps onto workgroups: gl_WorkGroupID.x + y * gl_NumWorkGroups.x
// is the linear group id (2-D when the count exceeds maxComputeWorkGroupCount[0]); shaders
// remap it as (linear * multiplier) % group_count (workgroup.glsl). lavapipe hands each CPU
// thread a contiguous range of workgroups; the multiplier, coprime to the group count, spreads
// every thread's range over the whole problem, which balanced the cores by +36% on
// coherent shadow rays (lavapipe, 2 cores). A multiplier of 1 is the identity.
struct WorkgroupGrid {
  std::uint32_t x = 0, y = 1;
  std::uint32_t group_count = 0;  // x * y >= ceil(threads / local_size); extra groups exit
  std::uint32_t multiplier = 1;   // coprime to group_count; group_count * multiplier < 2^32
};
// Preconditions: local_size > 0. `remap` false gives multiplier 1. Throws Error(kResourceLimit)
// when the threads exceed what one dispatch can hold.
WorkgroupGrid MakeWorkgroupGrid(const VulkanContext& context, std::uint64_t threads, std::uint32_t local_size,
                                bool remap = true);

// The host's side of a batch's life, summed over batches: recording its commands (descriptor
// writes included), vkQueueSubmit, and the wait for its fence.
struct BatchHostTimes {
  std::uint64_t batches = 0;
  double record_s = 0, submit_s = 0, wait_s = 0;
};

// Dispatches recorded into one command buffer for the compute queue, with the descriptor sets
// they need (allocated per dispatch from the batch's own pools, freed when the batch is reset
// after completion). Not thread-safe; one batch per recording thread. Destroy before the
// context; the destructor waits for a submitted batch.
class ComputeBatch {
 public:
  explicit ComputeBatch(const VulkanContext& context);
  ~ComputeBatch();
  ComputeBatch(const ComputeBatch&) = delete;
  ComputeBatch& operator=(const ComputeBatch&) = delete;

  // Records `pipeline` over buffers[i] -> binding i with `push` as push constants. Checks
  // (bugs): buffers.size() == storage_buffer_count, push.size() == push_constant_bytes,
  // offsets aligned to minStorageBufferOffsetAlignment. Throws Error(kResourceLimit) when a
  // range exceeds maxStorageBufferRange (128 MiB on lavapipe).
  void Dispatch(const ComputePipeline& pipeline, std::span<const BufferBinding> buffers,
                std::span<const std::byte> push, std::uint32_t groups_x, std::uint32_t groups_y = 1,
                std::uint32_t groups_z = 1);
  template <class Push>
  void Dispatch(const ComputePipeline& pipeline, std::span<const BufferBinding> buffers, const Push& push,
                const WorkgroupGrid& grid) {
    Dispatch(pipeline, buffers, std::as_bytes(std::span<const Push>(&push, 1)), grid.x, grid.y, 1);
  }
  // Orders earlier dispatches' shader writes before later dispatches' shader reads/writes.
  void ComputeBarrier();
  // Fills [offset, offset+size) of `buffer` (size a multiple of 4 or VK_WHOLE_SIZE) with
  // `value`, ordered before later dispatches.
  void Fill(const Buffer& buffer, std::uint32_t value, VkDeviceSize offset = 0,
            VkDeviceSize size = VK_WHOLE_SIZE);

  // Ends the batch with a barrier making shader writes visible to the host and to transfers,
  // submits it after `waits` (e.g. Uploader::WaitFor), signalling `signals`, and returns at
  // once. Call Wait before recording again.
  void Submit(std::span<const SemaphoreWait> waits = {}, std::span<const SemaphoreSignal> signals = {});
  // Blocks until the submitted batch has completed, then resets it for recording.
  void Wait();
  // Submit + Wait.
  void SubmitAndWait(std::span<const SemaphoreWait> waits = {},
                     std::span<const SemaphoreSignal> signals = {});

  // Times every later dispatch on the device with `timer` (null: none). The timer must outlive
  // the batch's use of it and serve one batch at a time.
  void SetTimer(KernelTimer* timer) { timer_ = timer; }
  const BatchHostTimes& host_times() const { return host_; }

  bool recording() const { return recording_; }
  std::uint32_t dispatch_count() const { return dispatches_; }
  VkCommandBuffer command_buffer() const { return commands_.handle(); }

 private:
  void EnsureRecording();
  VkDescriptorSet AllocateSet(VkDescriptorSetLayout layout);
  void Reset();
  const VulkanContext& context_;
  CommandBuffer commands_;
  Fence fence_;
  std::vector<VkDescriptorPool> pools_;
  std::size_t pool_index_ = 0;      // pool being allocated from
  std::uint32_t sets_in_pool_ = 0;  // sets taken from pools_[pool_index_]
  std::uint32_t dispatches_ = 0;
  bool recording_ = false, submitted_ = false;
  KernelTimer* timer_ = nullptr;
  BatchHostTimes host_;
};

}  // namespace ooc::shade
