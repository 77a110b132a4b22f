// Timestamp queries around compute dispatches (see kernel_timer.h).
#include "ooc/shade/vulkan/kernel_timer.h"

#include "ooc/format/error.h"

namespace ooc::shade {

KernelTimer::KernelTimer(const VulkanContext& context, std::uint32_t max_dispatches_per_batch)
    : context_(context), capacity_(max_dispatches_per_batch) {
  OOC_CHECK(capacity_ > 0);
  std::uint32_t families = 0;
  vkGetPhysicalDeviceQueueFamilyProperties(context.physical_device(), &families, nullptr);
  std::vector<VkQueueFamilyProperties> props(families);
  vkGetPhysicalDeviceQueueFamilyProperties(context.physical_device(), &families, props.data());
  const std::uint32_t family = context.queue_family(QueueRole::kCompute);
  const std::uint32_t bits = family < families ? props[family].timestampValidBits : 0;
  const float period = context.properties().limits.timestampPeriod;
  if (bits == 0 || !(period > 0)) return;  // no timestamps on this queue: nothing measured
  period_ns_ = period;
  valid_mask_ = bits >= 64 ? ~std::uint64_t{0} : (std::uint64_t{1} << bits) - 1;
  VkQueryPoolCreateInfo info{VK_STRUCTURE_TYPE_QUERY_POOL_CREATE_INFO};
  info.queryType = VK_QUERY_TYPE_TIMESTAMP;
  info.queryCount = 2 * capacity_;
  CheckVk(vkCreateQueryPool(context.device(), &info, nullptr, &pool_), "vkCreateQueryPool (timestamps)");
}

KernelTimer::~KernelTimer() {
  if (pool_) vkDestroyQueryPool(context_.device(), pool_, nullptr);
}

void KernelTimer::BeginBatch(VkCommandBuffer cb) {
  OOC_CHECK(batch_kernels_.empty() && !open_);
  if (pool_) vkCmdResetQueryPool(cb, pool_, 0, 2 * capacity_);
}

void KernelTimer::BeforeDispatch(VkCommandBuffer cb, const std::string& kernel) {
  OOC_CHECK(!open_);
  if (!pool_ || batch_kernels_.size() == capacity_) {
    ++untimed_;
    return;
  }
  // The first query waits for nothing, the second for the dispatch to have completed: their
  // difference is the dispatch's time on the device, queueing included.
  vkCmdWriteTimestamp(cb, VK_PIPELINE_STAGE_TOP_OF_PIPE_BIT, pool_, std::uint32_t(2 * batch_kernels_.size()));
  batch_kernels_.push_back(kernel);
  open_ = true;
}

void KernelTimer::AfterDispatch(VkCommandBuffer cb) {
  if (!open_) return;
  vkCmdWriteTimestamp(cb, VK_PIPELINE_STAGE_BOTTOM_OF_PIPE_BIT, pool_,
                      std::uint32_t(2 * batch_kernels_.size() - 1));
  open_ = false;
}

void KernelTimer::Collect() {
  OOC_CHECK(!open_);
  if (batch_kernels_.empty()) return;
  std::vector<std::uint64_t> stamps(2 * batch_kernels_.size());
  CheckVk(vkGetQueryPoolResults(context_.device(), pool_, 0, std::uint32_t(stamps.size()),
                                stamps.size() * sizeof(std::uint64_t), stamps.data(), sizeof(std::uint64_t),
                                VK_QUERY_RESULT_64_BIT | VK_QUERY_RESULT_WAIT_BIT),
          "vkGetQueryPoolResults (timestamps)");
  for (std::size_t k = 0; k < batch_kernels_.size(); ++k) {
    const std::uint64_t t0 = stamps[2 * k] & valid_mask_, t1 = stamps[2 * k + 1] & valid_mask_;
    KernelTime& t = totals_[batch_kernels_[k]];
    ++t.dispatches;
    // Counters of fewer than 64 bits wrap; the difference modulo their width is the interval.
    t.seconds += double((t1 - t0) & valid_mask_) * period_ns_ * 1e-9;
  }
  batch_kernels_.clear();
}

}  // namespace ooc::shade
