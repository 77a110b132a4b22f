// Tests of the Vulkan foundation on lavapipe: device selection, queues, timeline semaphores,
// the device budget, buffers, uploads (direct and staged) and readbacks.
#include "ooc/shade/vulkan/vulkan_context.h"

#include <gtest/gtest.h>

#include <cctype>
#include <cstdio>
#include <cstring>
#include <numeric>
#include <vector>

#include "ooc/format/error.h"
#include "ooc/shade/vulkan/compute_pipeline.h"
#include "ooc/shade/vulkan/device_memory.h"

namespace ooc::shade {
namespace {

TEST(DeviceSelectorTest, ParsesAutoIndexNameAndList) {
  EXPECT_EQ(DeviceSelector::Parse("").kind, DeviceSelector::Kind::kAuto);
  EXPECT_EQ(DeviceSelector::Parse("AUTO").kind, DeviceSelector::Kind::kAuto);
  EXPECT_EQ(DeviceSelector::Parse("list").kind, DeviceSelector::Kind::kList);
  DeviceSelector index = DeviceSelector::Parse("12");
  EXPECT_EQ(index.kind, DeviceSelector::Kind::kIndex);
  EXPECT_EQ(index.index, 12u);
  DeviceSelector name = DeviceSelector::Parse("llvm");
  EXPECT_EQ(name.kind, DeviceSelector::Kind::kName);
  EXPECT_EQ(name.name, "llvm");
  try {
    DeviceSelector::Parse("99999999999");
    FAIL() << "an index beyond 32 bits must be refused";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ExitCode::kBadArguments);
  }
}

TEST(VulkanContextTest, ListsDevicesIncludingLavapipe) {
  auto devices = VulkanContext::ListDevices();
  ASSERT_FALSE(devices.empty());
  bool usable = false;
  for (const auto& d : devices) usable = usable || d.usable;
  EXPECT_TRUE(usable);
  std::string table = FormatDeviceList(devices);
  EXPECT_NE(table.find(devices[0].name), std::string::npos);
  EXPECT_NE(table.find("0: "), std::string::npos);
}

TEST(VulkanContextTest, PicksAUsableDeviceWithTimelinesAndQueues) {
  VulkanContext ctx;
  EXPECT_TRUE(ctx.device_info().usable);
  EXPECT_GE(ctx.properties().apiVersion, std::uint32_t(VK_API_VERSION_1_2));
  EXPECT_NE(ctx.queue(QueueRole::kCompute), VK_NULL_HANDLE);
  EXPECT_NE(ctx.queue(QueueRole::kTransfer), VK_NULL_HANDLE);
  // The best-ranked usable device wins (discrete > integrated > virtual > CPU).
  auto devices = VulkanContext::ListDevices();
  auto rank = [](VkPhysicalDeviceType t) {
    return t == VK_PHYSICAL_DEVICE_TYPE_DISCRETE_GPU     ? 0
           : t == VK_PHYSICAL_DEVICE_TYPE_INTEGRATED_GPU ? 1
           : t == VK_PHYSICAL_DEVICE_TYPE_VIRTUAL_GPU    ? 2
           : t == VK_PHYSICAL_DEVICE_TYPE_CPU            ? 3
                                                         : 4;
  };
  for (const auto& d : devices) {
    if (d.usable) {
      EXPECT_LE(rank(ctx.device_info().type), rank(d.type)) << d.name;
    }
  }
  if (ctx.device_info().type == VK_PHYSICAL_DEVICE_TYPE_CPU) {
    // lavapipe: one graphics|compute|transfer family with one queue, shared by both roles.
    EXPECT_FALSE(ctx.has_separate_transfer_queue());
    EXPECT_EQ(ctx.queue_family(QueueRole::kCompute), ctx.queue_family(QueueRole::kTransfer));
  }
  EXPECT_EQ(ctx.validation_error_count(), 0u);
}

TEST(VulkanContextTest, SelectsByIndexAndByNameAndRefusesUnknown) {
  auto devices = VulkanContext::ListDevices();
  std::uint32_t usable = 0;
  while (usable < devices.size() && !devices[usable].usable) ++usable;
  ASSERT_LT(usable, devices.size());
  VulkanContextOptions by_index;
  by_index.device = DeviceSelector::Parse(std::to_string(usable));
  VulkanContext a(by_index);
  EXPECT_EQ(a.device_info().index, usable);

  VulkanContextOptions by_name;
  std::string lowered = devices[usable].name.substr(0, 4);
  for (char& c : lowered) c = char(std::tolower(static_cast<unsigned char>(c)));
  by_name.device = DeviceSelector::Parse(lowered);  // case-insensitive substring
  VulkanContext b(by_name);
  EXPECT_NE(b.device_info().name.find(devices[usable].name.substr(0, 4)), std::string::npos);

  for (const char* bad : {"no-such-gpu-anywhere", "4000000000"}) {
    VulkanContextOptions o;
    o.device = DeviceSelector::Parse(bad);
    try {
      VulkanContext c(o);
      FAIL() << bad << " must not select a device";
    } catch (const Error& e) {
      EXPECT_EQ(e.code(), ExitCode::kBadArguments) << e.what();
      EXPECT_NE(std::string(e.what()).find(devices[0].name), std::string::npos) << "lists the devices";
    }
  }
}

// The zero-error assertions elsewhere mean something only if errors are counted: record an
// invalid command (vkCmdFillBuffer's offset must be a multiple of 4) and see the count rise.
TEST(VulkanContextTest, ValidationLayerCountsErrors) {
  VulkanContextOptions options;
  options.validation = true;
  VulkanContext ctx(options);
  ASSERT_TRUE(ctx.validation_enabled());
  EXPECT_EQ(ctx.validation_error_count(), 0u);
  DeviceBudget budget;
  Buffer b(ctx, budget, 64, BufferKind::kStorage, "misused");
  CommandBuffer commands(ctx, QueueRole::kCompute);
  commands.Begin();
  std::fprintf(stderr, "(the next validation error is expected)\n");
  vkCmdFillBuffer(commands.handle(), b.handle(), 2, 4, 0u);  // never submitted
  commands.End();
  const std::uint64_t after_invalid = ctx.validation_error_count();
  EXPECT_GE(after_invalid, 1u);
  // Synchronization validation is on: two writes to one buffer without a barrier are a hazard.
  commands.Begin();
  std::fprintf(stderr, "(the next synchronization hazard is expected)\n");
  vkCmdFillBuffer(commands.handle(), b.handle(), 0, 64, 1u);
  vkCmdFillBuffer(commands.handle(), b.handle(), 0, 64, 2u);
  commands.End();
  EXPECT_GT(ctx.validation_error_count(), after_invalid);
}

TEST(TimelineSemaphoreTest, HostSignalAndWait) {
  VulkanContext ctx;
  TimelineSemaphore t(ctx, 5);
  EXPECT_EQ(t.Value(), 5u);
  t.Signal(9);
  EXPECT_EQ(t.Value(), 9u);
  t.Wait(7);  // already reached: returns at once
  EXPECT_EQ(ctx.validation_error_count(), 0u);
}

TEST(DeviceBudgetTest, RefusesOverBudgetAndTracksPeak) {
  DeviceBudget budget(1000);
  budget.Reserve(600, "a");
  EXPECT_EQ(budget.current_bytes(), 600u);
  try {
    budget.Reserve(500, "block 7");
    FAIL() << "over budget";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ExitCode::kResourceLimit);
    EXPECT_NE(std::string(e.what()).find("block 7"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("500 bytes"), std::string::npos);
  }
  EXPECT_EQ(budget.current_bytes(), 600u) << "a refused request counts nothing";
  EXPECT_FALSE(budget.TryReserve(401));
  EXPECT_TRUE(budget.TryReserve(400));
  EXPECT_EQ(budget.available_bytes(), 0u);
  budget.Release(1000);
  budget.Reserve(100, "b");
  EXPECT_EQ(budget.current_bytes(), 100u);
  EXPECT_EQ(budget.peak_bytes(), 1000u);
  EXPECT_EQ(budget.allocation_count(), 3u);
  // Overflow-safe: a request near 2^64 is refused, not wrapped.
  EXPECT_FALSE(budget.TryReserve(~std::uint64_t{0} - 50));
}

TEST(DeviceBudgetTest, BuffersCountTheirMemoryAndRefuseOverBudget) {
  VulkanContext ctx;
  DeviceBudget budget(1u << 20);
  {
    Buffer a(ctx, budget, 256u << 10, BufferKind::kStorage, "a");
    EXPECT_TRUE(a.counted_on_device()) << "device-local storage always counts";
    EXPECT_GE(a.allocated_bytes(), a.size());
    EXPECT_EQ(budget.current_bytes(), a.allocated_bytes());
    Buffer b(ctx, budget, 512u << 10, BufferKind::kStorage, "b");
    const std::uint64_t in_use = budget.current_bytes();
    try {
      Buffer c(ctx, budget, 512u << 10, BufferKind::kStorage, "block 3 nodes");
      FAIL() << "over budget";
    } catch (const Error& e) {
      EXPECT_EQ(e.code(), ExitCode::kResourceLimit);
      EXPECT_NE(std::string(e.what()).find("block 3 nodes"), std::string::npos) << e.what();
    }
    EXPECT_EQ(budget.current_bytes(), in_use);
    Buffer moved = std::move(b);  // moving keeps one count
    EXPECT_EQ(budget.current_bytes(), in_use);
  }
  EXPECT_EQ(budget.current_bytes(), 0u);
  EXPECT_GE(budget.peak_bytes(), (256u + 512u) << 10);
  EXPECT_LE(budget.peak_bytes(), 1u << 20);
  EXPECT_EQ(ctx.validation_error_count(), 0u);
}

void CheckUploadRoundTrip(bool force_staging) {
  VulkanContext ctx;
  DeviceBudget budget;
  // 1 MiB through 64 KiB of staging: 32 copies alternating between the two halves.
  std::vector<std::uint32_t> values(1u << 18);
  std::iota(values.begin(), values.end(), 12345u);
  Buffer dst(ctx, budget, values.size() * 4 + 64, BufferKind::kStorage, "dst");
  Uploader up(ctx, budget, 64u << 10, force_staging);
  std::uint64_t ticket = up.Upload(dst, 64, std::span<const std::uint32_t>(values));
  if (force_staging || !dst.host_visible()) {
    EXPECT_GT(ticket, 0u);
    EXPECT_EQ(up.bytes_staged(), values.size() * 4);
  } else {
    EXPECT_EQ(ticket, 0u) << "host-visible device memory is written directly";
  }
  EXPECT_EQ(up.bytes_uploaded(), values.size() * 4);
  // A compute submission ordered after the upload by the timeline (an empty batch suffices
  // to exercise the wait), then the readback.
  ComputeBatch batch(ctx);
  SemaphoreWait wait = up.WaitFor(ticket);
  batch.SubmitAndWait({&wait, 1});
  std::vector<std::uint32_t> back(values.size());
  ReadBuffer(ctx, budget, dst, 64, std::span<std::uint32_t>(back), force_staging);
  EXPECT_EQ(back, values);
  EXPECT_EQ(ctx.validation_error_count(), 0u);
}

TEST(UploaderTest, DirectOrDeviceRoundTrip) { CheckUploadRoundTrip(false); }
TEST(UploaderTest, StagedRoundTripThroughTransferQueueAndTimeline) { CheckUploadRoundTrip(true); }

TEST(ComputeBatchTest, FillAndWorkgroupGrid) {
  VulkanContext ctx;
  DeviceBudget budget;
  Buffer b(ctx, budget, 4096, BufferKind::kStorage, "fill");
  ComputeBatch batch(ctx);
  batch.Fill(b, 0xABCDEF01u);
  batch.SubmitAndWait();
  std::vector<std::uint32_t> back(1024);
  ReadBuffer(ctx, budget, b, 0, std::span<std::uint32_t>(back));
  for (std::uint32_t v : back) ASSERT_EQ(v, 0xABCDEF01u);

  WorkgroupGrid g = MakeWorkgroupGrid(ctx, 4001, 64);
  EXPECT_EQ(g.group_count, 63u);
  EXPECT_EQ(std::gcd(g.multiplier, g.group_count), 1u);
  EXPECT_GT(g.multiplier, 1u);
  // 7 divides 63, so the multiplier must be another prime.
  EXPECT_NE(g.multiplier, 7u);
  WorkgroupGrid big = MakeWorkgroupGrid(
      ctx, std::uint64_t(ctx.properties().limits.maxComputeWorkGroupCount[0]) * 64 * 3 + 1, 64);
  EXPECT_GT(big.y, 1u);
  EXPECT_GE(std::uint64_t(big.group_count),
            std::uint64_t(ctx.properties().limits.maxComputeWorkGroupCount[0]) * 3 + 1);
  EXPECT_EQ(std::gcd(big.multiplier, big.group_count), 1u);
  EXPECT_EQ(MakeWorkgroupGrid(ctx, 100, 64, false).multiplier, 1u);
  EXPECT_EQ(ctx.validation_error_count(), 0u);
}

}  // namespace
}  // namespace ooc::shade
