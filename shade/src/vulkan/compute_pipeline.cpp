// Compute pipelines from the build's SPIR-V, and dispatch batches (see compute_pipeline.h).
#include "ooc/shade/vulkan/compute_pipeline.h"

#include <algorithm>
#include <chrono>

#include "ooc/format/error.h"

namespace ooc::shade {

namespace {
constexpr std::uint32_t kSpirvMagic = 0x07230203u;
constexpr std::uint32_t kSetsPerPool = 64;
using Clock = std::chrono::steady_clock;
double Since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }
}  // namespace

ComputePipeline::ComputePipeline(const VulkanContext& context, const ComputePipelineDesc& desc)
    : context_(context),
      name_(desc.name),
      storage_buffer_count_(desc.storage_buffer_count),
      push_constant_bytes_(desc.push_constant_bytes),
      texel_buffer_mask_(desc.texel_buffer_mask) {
  OOC_CHECK(desc.spirv.size() >= 5 && desc.spirv[0] == kSpirvMagic);
  OOC_CHECK(desc.storage_buffer_count <= kMaxStorageBuffers);
  OOC_CHECK(desc.push_constant_bytes % 4 == 0);
  OOC_CHECK((desc.texel_buffer_mask >> desc.storage_buffer_count) == 0);
  const auto& limits = context.properties().limits;
  if (desc.push_constant_bytes > limits.maxPushConstantsSize)
    ThrowUnsupported("pipeline '" + name_ + "' needs " + std::to_string(desc.push_constant_bytes) +
                     " bytes of push constants; the device allows " +
                     std::to_string(limits.maxPushConstantsSize));
  if (desc.storage_buffer_count > limits.maxPerStageDescriptorStorageBuffers)
    ThrowUnsupported("pipeline '" + name_ + "' binds " + std::to_string(desc.storage_buffer_count) +
                     " storage buffers; the device allows " +
                     std::to_string(limits.maxPerStageDescriptorStorageBuffers));
  VkDevice device = context.device();
  try {
    VkShaderModuleCreateInfo module{VK_STRUCTURE_TYPE_SHADER_MODULE_CREATE_INFO};
    module.codeSize = desc.spirv.size_bytes();
    module.pCode = desc.spirv.data();
    CheckVk(vkCreateShaderModule(device, &module, nullptr, &module_),
            "vkCreateShaderModule for '" + name_ + "'");

    std::vector<VkDescriptorSetLayoutBinding> bindings(desc.storage_buffer_count);
    for (std::uint32_t i = 0; i < desc.storage_buffer_count; ++i) {
      bindings[i].binding = i;
      bindings[i].descriptorType =
          is_texel_binding(i) ? VK_DESCRIPTOR_TYPE_UNIFORM_TEXEL_BUFFER : VK_DESCRIPTOR_TYPE_STORAGE_BUFFER;
      bindings[i].descriptorCount = 1;
      bindings[i].stageFlags = VK_SHADER_STAGE_COMPUTE_BIT;
    }
    VkDescriptorSetLayoutCreateInfo set{VK_STRUCTURE_TYPE_DESCRIPTOR_SET_LAYOUT_CREATE_INFO};
    set.bindingCount = desc.storage_buffer_count;
    set.pBindings = bindings.data();
    CheckVk(vkCreateDescriptorSetLayout(device, &set, nullptr, &set_layout_),
            "vkCreateDescriptorSetLayout for '" + name_ + "'");

    VkPushConstantRange push{VK_SHADER_STAGE_COMPUTE_BIT, 0, desc.push_constant_bytes};
    VkPipelineLayoutCreateInfo layout{VK_STRUCTURE_TYPE_PIPELINE_LAYOUT_CREATE_INFO};
    layout.setLayoutCount = 1;
    layout.pSetLayouts = &set_layout_;
    layout.pushConstantRangeCount = desc.push_constant_bytes ? 1 : 0;
    layout.pPushConstantRanges = &push;
    CheckVk(vkCreatePipelineLayout(device, &layout, nullptr, &layout_),
            "vkCreatePipelineLayout for '" + name_ + "'");

    std::vector<VkSpecializationMapEntry> entries;
    std::vector<std::uint32_t> values;
    for (const auto& [id, value] : desc.specialization) {
      entries.push_back({id, std::uint32_t(values.size() * 4), 4});
      values.push_back(value);
    }
    VkSpecializationInfo spec{std::uint32_t(entries.size()), entries.data(), values.size() * 4,
                              values.data()};
    VkComputePipelineCreateInfo info{VK_STRUCTURE_TYPE_COMPUTE_PIPELINE_CREATE_INFO};
    info.stage.sType = VK_STRUCTURE_TYPE_PIPELINE_SHADER_STAGE_CREATE_INFO;
    info.stage.stage = VK_SHADER_STAGE_COMPUTE_BIT;
    info.stage.module = module_;
    info.stage.pName = "main";
    info.stage.pSpecializationInfo = entries.empty() ? nullptr : &spec;
    info.layout = layout_;
    CheckVk(vkCreateComputePipelines(device, VK_NULL_HANDLE, 1, &info, nullptr, &pipeline_),
            "vkCreateComputePipelines for '" + name_ + "'");
  } catch (...) {
    if (pipeline_) vkDestroyPipeline(device, pipeline_, nullptr);
    if (layout_) vkDestroyPipelineLayout(device, layout_, nullptr);
    if (set_layout_) vkDestroyDescriptorSetLayout(device, set_layout_, nullptr);
    if (module_) vkDestroyShaderModule(device, module_, nullptr);
    throw;
  }
}

ComputePipeline::~ComputePipeline() {
  VkDevice device = context_.device();
  vkDestroyPipeline(device, pipeline_, nullptr);
  vkDestroyPipelineLayout(device, layout_, nullptr);
  vkDestroyDescriptorSetLayout(device, set_layout_, nullptr);
  vkDestroyShaderModule(device, module_, nullptr);
}

WorkgroupGrid MakeWorkgroupGrid(const VulkanContext& context, std::uint64_t threads, std::uint32_t local_size,
                                bool remap) {
  OOC_CHECK(local_size > 0);
  const auto& limits = context.properties().limits;
  const std::uint64_t groups = (threads + local_size - 1) / local_size;
  const std::uint64_t max_x = limits.maxComputeWorkGroupCount[0], max_y = limits.maxComputeWorkGroupCount[1];
  WorkgroupGrid grid;
  if (groups <= max_x) {
    grid.x = std::uint32_t(groups);
    grid.y = 1;
  } else {
    const std::uint64_t y = (groups + max_x - 1) / max_x;
    const std::uint64_t x = (groups + y - 1) / y;  // balanced rows, fewest idle groups
    if (y > max_y || x * y >= (std::uint64_t{1} << 32))
      ThrowResourceLimit(std::to_string(threads) + " threads exceed one dispatch's workgroup limits");
    grid.x = std::uint32_t(x);
    grid.y = std::uint32_t(y);
  }
  grid.group_count = grid.x * grid.y;
  grid.multiplier = 1;
  if (remap && grid.group_count > 1) {
    // A small prime that does not divide the count is coprime to it; keep count * p < 2^32
    // so the shader's 32-bit product cannot wrap.
    static constexpr std::uint32_t kPrimes[] = {7, 11, 13, 17, 19, 23, 29, 31, 37, 41, 43, 47, 53, 59, 61};
    for (std::uint32_t p : kPrimes) {
      if (grid.group_count % p != 0 && std::uint64_t(grid.group_count) * p < (std::uint64_t{1} << 32)) {
        grid.multiplier = p;
        break;
      }
    }
  }
  return grid;
}

// --- ComputeBatch ------------------------------------------------------------------------

ComputeBatch::ComputeBatch(const VulkanContext& context)
    : context_(context), commands_(context, QueueRole::kCompute), fence_(context) {}

ComputeBatch::~ComputeBatch() {
  if (submitted_) {
    try {
      fence_.WaitAndReset();
    } catch (...) {
      context_.WaitIdle();
    }
  } else if (recording_) {
    vkEndCommandBuffer(commands_.handle());
  }
  for (VkDescriptorPool p : pools_) vkDestroyDescriptorPool(context_.device(), p, nullptr);
}

void ComputeBatch::EnsureRecording() {
  OOC_CHECK(!submitted_);
  if (recording_) return;
  commands_.Begin();
  recording_ = true;
  if (timer_) timer_->BeginBatch(commands_.handle());
}

VkDescriptorSet ComputeBatch::AllocateSet(VkDescriptorSetLayout layout) {
  if (pools_.empty() || sets_in_pool_ == kSetsPerPool) {
    if (!pools_.empty()) ++pool_index_;
    sets_in_pool_ = 0;
    if (pool_index_ == pools_.size()) {
      const VkDescriptorPoolSize sizes[2] = {
          {VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, kSetsPerPool * ComputePipeline::kMaxStorageBuffers},
          {VK_DESCRIPTOR_TYPE_UNIFORM_TEXEL_BUFFER, kSetsPerPool * ComputePipeline::kMaxStorageBuffers}};
      VkDescriptorPoolCreateInfo info{VK_STRUCTURE_TYPE_DESCRIPTOR_POOL_CREATE_INFO};
      info.maxSets = kSetsPerPool;
      info.poolSizeCount = 2;
      info.pPoolSizes = sizes;
      VkDescriptorPool pool = VK_NULL_HANDLE;
      CheckVk(vkCreateDescriptorPool(context_.device(), &info, nullptr, &pool), "vkCreateDescriptorPool");
      pools_.push_back(pool);
    }
  }
  VkDescriptorSetAllocateInfo alloc{VK_STRUCTURE_TYPE_DESCRIPTOR_SET_ALLOCATE_INFO};
  alloc.descriptorPool = pools_[pool_index_];
  alloc.descriptorSetCount = 1;
  alloc.pSetLayouts = &layout;
  VkDescriptorSet set = VK_NULL_HANDLE;
  CheckVk(vkAllocateDescriptorSets(context_.device(), &alloc, &set), "vkAllocateDescriptorSets");
  ++sets_in_pool_;
  return set;
}

void ComputeBatch::Dispatch(const ComputePipeline& pipeline, std::span<const BufferBinding> buffers,
                            std::span<const std::byte> push, std::uint32_t groups_x, std::uint32_t groups_y,
                            std::uint32_t groups_z) {
  OOC_CHECK(buffers.size() == pipeline.storage_buffer_count());
  OOC_CHECK(push.size() == pipeline.push_constant_bytes());
  const auto start = Clock::now();
  const auto& limits = context_.properties().limits;
  std::vector<VkDescriptorBufferInfo> infos(buffers.size());
  for (std::size_t i = 0; i < buffers.size(); ++i) {
    const BufferBinding& b = buffers[i];
    OOC_CHECK(b.buffer != VK_NULL_HANDLE && b.range != VK_WHOLE_SIZE && b.range > 0);
    if (pipeline.is_texel_binding(std::uint32_t(i))) {
      OOC_CHECK(b.view != VK_NULL_HANDLE);
      continue;
    }
    OOC_CHECK(b.offset % limits.minStorageBufferOffsetAlignment == 0);
    if (b.range > limits.maxStorageBufferRange)
      ThrowResourceLimit("pipeline '" + pipeline.name() + "' binding " + std::to_string(i) + " spans " +
                         std::to_string(b.range) + " bytes; the device's maxStorageBufferRange is " +
                         std::to_string(limits.maxStorageBufferRange) + " (use smaller chunks/blocks)");
    infos[i] = {b.buffer, b.offset, b.range};
  }
  if (groups_x == 0 || groups_y == 0 || groups_z == 0) return;
  EnsureRecording();
  VkDescriptorSet set = AllocateSet(pipeline.set_layout());
  std::vector<VkWriteDescriptorSet> writes(buffers.size());
  for (std::size_t i = 0; i < buffers.size(); ++i) {
    writes[i] = {VK_STRUCTURE_TYPE_WRITE_DESCRIPTOR_SET};
    writes[i].dstSet = set;
    writes[i].dstBinding = std::uint32_t(i);
    writes[i].descriptorCount = 1;
    if (pipeline.is_texel_binding(std::uint32_t(i))) {
      writes[i].descriptorType = VK_DESCRIPTOR_TYPE_UNIFORM_TEXEL_BUFFER;
      writes[i].pTexelBufferView = &buffers[i].view;
    } else {
      writes[i].descriptorType = VK_DESCRIPTOR_TYPE_STORAGE_BUFFER;
      writes[i].pBufferInfo = &infos[i];
    }
  }
  vkUpdateDescriptorSets(context_.device(), std::uint32_t(writes.size()), writes.data(), 0, nullptr);
  VkCommandBuffer cb = commands_.handle();
  vkCmdBindPipeline(cb, VK_PIPELINE_BIND_POINT_COMPUTE, pipeline.pipeline());
  vkCmdBindDescriptorSets(cb, VK_PIPELINE_BIND_POINT_COMPUTE, pipeline.layout(), 0, 1, &set, 0, nullptr);
  if (!push.empty())
    vkCmdPushConstants(cb, pipeline.layout(), VK_SHADER_STAGE_COMPUTE_BIT, 0, std::uint32_t(push.size()),
                       push.data());
  if (timer_) timer_->BeforeDispatch(cb, pipeline.name());
  vkCmdDispatch(cb, groups_x, groups_y, groups_z);
  if (timer_) timer_->AfterDispatch(cb);
  ++dispatches_;
  host_.record_s += Since(start);
}

void ComputeBatch::ComputeBarrier() {
  EnsureRecording();
  VkMemoryBarrier barrier{VK_STRUCTURE_TYPE_MEMORY_BARRIER};
  barrier.srcAccessMask = VK_ACCESS_SHADER_WRITE_BIT;
  barrier.dstAccessMask = VK_ACCESS_SHADER_READ_BIT | VK_ACCESS_SHADER_WRITE_BIT;
  vkCmdPipelineBarrier(commands_.handle(), VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT,
                       VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, 0, 1, &barrier, 0, nullptr, 0, nullptr);
}

void ComputeBatch::Fill(const Buffer& buffer, std::uint32_t value, VkDeviceSize offset, VkDeviceSize size) {
  OOC_CHECK(buffer && offset % 4 == 0 && (size == VK_WHOLE_SIZE || size % 4 == 0));
  EnsureRecording();
  VkCommandBuffer cb = commands_.handle();
  // Earlier shader accesses of the range must finish before the fill overwrites it.
  VkMemoryBarrier before{VK_STRUCTURE_TYPE_MEMORY_BARRIER};
  before.srcAccessMask = VK_ACCESS_SHADER_READ_BIT | VK_ACCESS_SHADER_WRITE_BIT;
  before.dstAccessMask = VK_ACCESS_TRANSFER_WRITE_BIT;
  vkCmdPipelineBarrier(cb, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, VK_PIPELINE_STAGE_TRANSFER_BIT, 0, 1,
                       &before, 0, nullptr, 0, nullptr);
  vkCmdFillBuffer(cb, buffer.handle(), offset, size, value);
  VkMemoryBarrier after{VK_STRUCTURE_TYPE_MEMORY_BARRIER};
  after.srcAccessMask = VK_ACCESS_TRANSFER_WRITE_BIT;
  after.dstAccessMask = VK_ACCESS_SHADER_READ_BIT | VK_ACCESS_SHADER_WRITE_BIT;
  vkCmdPipelineBarrier(cb, VK_PIPELINE_STAGE_TRANSFER_BIT, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, 0, 1, &after,
                       0, nullptr, 0, nullptr);
}

void ComputeBatch::Submit(std::span<const SemaphoreWait> waits, std::span<const SemaphoreSignal> signals) {
  EnsureRecording();
  VkCommandBuffer cb = commands_.handle();
  // Results are read by the host (mapped memory) or copied out by transfers afterwards.
  VkMemoryBarrier barrier{VK_STRUCTURE_TYPE_MEMORY_BARRIER};
  barrier.srcAccessMask = VK_ACCESS_SHADER_WRITE_BIT | VK_ACCESS_TRANSFER_WRITE_BIT;
  barrier.dstAccessMask = VK_ACCESS_HOST_READ_BIT | VK_ACCESS_TRANSFER_READ_BIT;
  vkCmdPipelineBarrier(cb, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT | VK_PIPELINE_STAGE_TRANSFER_BIT,
                       VK_PIPELINE_STAGE_HOST_BIT | VK_PIPELINE_STAGE_TRANSFER_BIT, 0, 1, &barrier, 0,
                       nullptr, 0, nullptr);
  commands_.End();
  recording_ = false;
  const auto start = Clock::now();
  context_.Submit(QueueRole::kCompute, {&cb, 1}, waits, signals, fence_.handle());
  host_.submit_s += Since(start);
  ++host_.batches;
  submitted_ = true;
}

void ComputeBatch::Wait() {
  if (submitted_) {
    const auto start = Clock::now();
    fence_.WaitAndReset();
    host_.wait_s += Since(start);
    submitted_ = false;
    if (timer_) timer_->Collect();
  }
  Reset();
}

void ComputeBatch::SubmitAndWait(std::span<const SemaphoreWait> waits,
                                 std::span<const SemaphoreSignal> signals) {
  Submit(waits, signals);
  Wait();
}

void ComputeBatch::Reset() {
  for (VkDescriptorPool p : pools_) vkResetDescriptorPool(context_.device(), p, 0);
  pool_index_ = 0;
  sets_in_pool_ = 0;
  dispatches_ = 0;
}

}  // namespace ooc::shade
