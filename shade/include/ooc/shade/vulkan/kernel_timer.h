// Device time of compute dispatches, from Vulkan timestamp queries written around each one.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "ooc/shade/vulkan/vulkan_context.h"

namespace ooc::shade {

// What the timer measured for one kernel (pipeline name): its dispatches and their summed
// device time.
struct KernelTime {
  std::uint64_t dispatches = 0;
  double seconds = 0;
};

// A timestamp query pool that ComputeBatch writes a pair of queries into around each dispatch
// of a batch (ComputeBatch::SetTimer), read back when the batch has completed. Where the
// compute queue has no timestamps (timestampValidBits 0) it measures nothing and supported()
// is false. A batch of more dispatches than the pool holds leaves the rest untimed (counted in
// untimed_dispatches). One batch at a time: Collect before the next batch records.
class KernelTimer {
 public:
  explicit KernelTimer(const VulkanContext& context, std::uint32_t max_dispatches_per_batch = 512);
  ~KernelTimer();
  KernelTimer(const KernelTimer&) = delete;
  KernelTimer& operator=(const KernelTimer&) = delete;

  bool supported() const { return pool_ != VK_NULL_HANDLE; }
  // Recorded into `cb` at the start of a batch: resets the queries it will use.
  void BeginBatch(VkCommandBuffer cb);
  // Recorded around a dispatch of `kernel`.
  void BeforeDispatch(VkCommandBuffer cb, const std::string& kernel);
  void AfterDispatch(VkCommandBuffer cb);
  // After the batch has completed: adds its dispatches' times to the totals.
  void Collect();

  const std::map<std::string, KernelTime>& totals() const { return totals_; }
  std::uint64_t untimed_dispatches() const { return untimed_; }

 private:
  const VulkanContext& context_;
  VkQueryPool pool_ = VK_NULL_HANDLE;
  std::uint32_t capacity_ = 0;  // dispatches per batch
  double period_ns_ = 1;
  std::uint64_t valid_mask_ = ~std::uint64_t{0};
  std::vector<std::string> batch_kernels_;  // the batch's timed dispatches, in order
  bool open_ = false;                       // BeforeDispatch written, AfterDispatch not yet
  std::map<std::string, KernelTime> totals_;
  std::uint64_t untimed_ = 0;
};

}  // namespace ooc::shade
