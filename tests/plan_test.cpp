// `ooc-shade plan` (plan.h): the render's graph at a budget with every strategy predicted, nothing
// shaded. Its predictions must be what a render of the same strategy at the same budget then
// schedules (the simulator is exact), under both evictions; the CLI prints a table or JSON.
// Cornell box (examples/cornell-box) on lavapipe, 32x32.
#include "ooc/shade/strategies/plan.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

#include "ooc/format/error.h"
#include "ooc/shade/render/render.h"
#include "small_cornell_archive.h"

namespace ooc {
namespace {

namespace fs = std::filesystem;

class PlanTest : public testing::SmallCornellArchive {};

TEST_F(PlanTest, PredictsWhatTheRenderSchedules) {
  shade::RenderOptions o;
  o.archive = Archive();
  o.output = Dir() / "in-core.exr";
  const nlohmann::json in_core = shade::Render(o);
  const std::uint64_t reserve = in_core["device"]["reserve_bytes"], unique = in_core["io"]["unique_bytes"];
  const std::uint64_t least = in_core["device"]["min_budget_bytes"];
  o.device_budget = std::max(reserve + unique / 8, least + least / 4);

  const shade::Strategy strategies[] = {shade::Strategy::kNaive1, shade::Strategy::kSweep,
                                        shade::Strategy::kNaive2, shade::Strategy::kAuto};
  const nlohmann::json plan = shade::Plan(o, strategies);
  EXPECT_EQ(plan["budget_bytes"], o.device_budget);
  EXPECT_EQ(plan["reserve_bytes"], reserve) << "the same per-view buffers as the render";
  EXPECT_EQ(plan["unique_bytes"], unique);
  EXPECT_EQ(plan["min_budget_bytes"], least);
  EXPECT_EQ(plan["eviction"], "min");
  EXPECT_EQ(plan["graph"]["vertices"], in_core["graph"]["scheduled_vertices"]);
  EXPECT_EQ(plan["graph"]["state_bytes"], in_core["graph"]["state_bytes"]);
  ASSERT_EQ(plan["strategies"].size(), 4u);
  EXPECT_NE(plan["strategies"][3]["chosen"], "auto") << "auto reports what it resolved to";

  for (const char* eviction : {"min", "lru"}) {
    SCOPED_TRACE(eviction);
    o.eviction = shade::ParseEviction(eviction);
    for (int k : {0, 1}) {  // naive1 and sweep: their paths do not depend on the eviction
      o.strategy = shade::StrategyName(strategies[k]);
      o.output = Dir() / (o.strategy + "-" + eviction + ".exr");
      const nlohmann::json stats = shade::Render(o);
      EXPECT_EQ(plan["strategies"][k]["predicted_bytes"][eviction], stats["io"]["scheduled_bytes"])
          << o.strategy;
      EXPECT_GT(stats["io"]["evictions"].get<std::uint64_t>(), 0u);
    }
  }
  // naive2 keeps many states alive: rejected (null) or predicted, never an error.
  const nlohmann::json& naive2 = plan["strategies"][2]["predicted_bytes"]["min"];
  EXPECT_TRUE(naive2.is_null() || naive2.get<std::uint64_t>() >= unique);
}

TEST_F(PlanTest, CommandPrintsATableAndJson) {
  const std::string base =
      std::string(OOC_SHADE_EXE) + " plan " + Archive().string() + " --strategies naive1,sweep";
  const fs::path out = Dir() / "plan.txt", json_out = Dir() / "plan.json";
  ASSERT_EQ(std::system((base + " > " + out.string() + " 2>/dev/null").c_str()), 0);
  std::ifstream t(out);
  const std::string text((std::istreambuf_iterator<char>(t)), std::istreambuf_iterator<char>());
  EXPECT_NE(text.find("sweep"), std::string::npos) << text;
  EXPECT_NE(text.find("1.000x"), std::string::npos) << "in core every block loads once:\n" << text;
  ASSERT_EQ(std::system((base + " --json > " + json_out.string() + " 2>/dev/null").c_str()), 0);
  std::ifstream j(json_out);
  const nlohmann::json r = nlohmann::json::parse(j);
  EXPECT_EQ(r["strategies"][1]["strategy"], "sweep");
  // A bad strategy list is a usage error (kBadArguments) naming the entry.
  const int rc = std::system((base + ",fastest > /dev/null 2>&1").c_str());
  EXPECT_EQ(WEXITSTATUS(rc), int(ExitCode::kBadArguments));
}

// --gpu-profile: the timeline loads what the simulator predicts for the same path and budget,
// its kernel time follows the speed-up and the calibration, and a slow bus makes it transfer-bound.
TEST_F(PlanTest, PredictsTheRenderOnAGpuProfile) {
  shade::RenderOptions o;
  o.archive = Archive();
  o.output = Dir() / "gpu-in-core.exr";
  o.stats = Dir() / "gpu-in-core.json";
  const nlohmann::json in_core = shade::Render(o);
  const std::uint64_t reserve = in_core["device"]["reserve_bytes"], unique = in_core["io"]["unique_bytes"];
  const std::uint64_t least = in_core["device"]["min_budget_bytes"];
  const std::uint64_t budget = std::max(reserve + unique / 8, least + least / 4);
  o.device_budget = budget;
  o.strategy = "naive1";
  const shade::Strategy naive1[] = {shade::Strategy::kNaive1};

  shade::GpuProfile g =
      shade::ParseGpuProfile("memory=" + std::to_string(budget) + ",pcie=1,speedup=2", "test");
  EXPECT_EQ(g.device_bytes, budget);
  const nlohmann::json plan = shade::Plan(o, naive1, {}, &g);
  const nlohmann::json& p = plan["gpu_profile"];
  EXPECT_EQ(p["uploaded_bytes"], plan["strategies"][0]["predicted_bytes"]["min"]) << p.dump(1);
  EXPECT_GT(p["uploaded_bytes"].get<std::uint64_t>(), unique) << "the budget forces reloads";
  EXPECT_NEAR(p["upload_s"].get<double>(), p["uploaded_bytes"].get<double>() / 1e9, 1e-12);
  const double kernels = p["kernel_s"].get<double>() - g.vertex_s * p["vertices"].get<double>();
  EXPECT_GT(kernels, 0.0);
  EXPECT_GE(p["predicted_s"].get<double>(), g.fixed_s + p["kernel_s"].get<double>());

  // Twice the speed-up halves the kernels' share; a render's stats replace the default costs.
  shade::GpuProfile fast = g;
  fast.kernel_speedup = 4;
  const nlohmann::json q = shade::Plan(o, naive1, {}, &fast)["gpu_profile"];
  EXPECT_NEAR(q["kernel_s"].get<double>() - fast.vertex_s * q["vertices"].get<double>(), kernels / 2,
              1e-9 * kernels);
  shade::GpuProfile calibrated = g;
  calibrated.kernel_stats = o.stats.string();
  const nlohmann::json c = shade::Plan(o, naive1, {}, &calibrated)["gpu_profile"];
  EXPECT_EQ(c["profile"]["here_s_per_invocation"]["from"], o.stats.string());
  const double measured = in_core["time_s"]["kernels"]["SAMPLELIGHTCUTS"].get<double>() +
                          in_core["time_s"]["kernels"]["VISIBILITYTEST"].get<double>() +
                          in_core["time_s"]["kernels"]["INTEGRATE"].get<double>();
  EXPECT_NEAR(c["kernel_s"].get<double>() - g.vertex_s * c["vertices"].get<double>(), measured / 2,
              1e-6 * measured)
      << "calibrated on this view, the kernels take the measured time over the speed-up";

  // A bus a million times slower: the uploads dominate.
  shade::GpuProfile slow = g;
  slow.upload_bytes_per_s = 1e3;
  const nlohmann::json t = shade::Plan(o, naive1, {}, &slow)["gpu_profile"];
  EXPECT_EQ(t["bound"], "transfers");
  EXPECT_GE(t["predicted_s"].get<double>(), t["upload_s"].get<double>());
}

TEST(PlanGpuProfile, ParsesPresetsAndKeys) {
  const shade::GpuProfile g =
      shade::ParseGpuProfile("gtx680,speedup=30,pcie=6,vertex_us=10", "--gpu-profile");
  EXPECT_EQ(g.name, "gtx680");
  EXPECT_EQ(g.device_bytes, 2ull << 30);
  EXPECT_EQ(g.kernel_speedup, 30.0);
  EXPECT_EQ(g.upload_bytes_per_s, 6e9);
  EXPECT_DOUBLE_EQ(g.vertex_s, 10e-6);
  EXPECT_EQ(shade::ParseGpuProfile("h100", "x").device_bytes, 80ull << 30);
  EXPECT_EQ(shade::ParseGpuProfile("speedup=2", "x").device_bytes, 0u)
      << "the budget then comes from --device-budget";
  for (const char* bad :
       {"", "tpu", "gtx680,speedup=0", "gtx680,speedup=fast", "gtx680,colour=red", "memory=1GiB,h100"}) {
    try {
      shade::ParseGpuProfile(bad, "--gpu-profile");
      ADD_FAILURE() << "'" << bad << "' was accepted";
    } catch (const Error& e) {
      EXPECT_EQ(e.code(), ExitCode::kBadArguments) << bad;
      EXPECT_NE(std::string(e.what()).find("--gpu-profile"), std::string::npos) << e.what();
    }
  }
}

TEST(PlanStrategyList, ParsesNamesAndAll) {
  EXPECT_EQ(shade::ParseStrategyList("naive1,auto"),
            (std::vector<shade::Strategy>{shade::Strategy::kNaive1, shade::Strategy::kAuto}));
  EXPECT_EQ(shade::ParseStrategyList("all").size(), 8u);
  for (const char* bad : {"", "naive1,", "fastest", "naive1,,sweep"}) {
    try {
      shade::ParseStrategyList(bad);
      ADD_FAILURE() << "'" << bad << "' was accepted";
    } catch (const Error& e) {
      EXPECT_EQ(e.code(), ExitCode::kBadArguments);
      EXPECT_NE(std::string(e.what()).find("--strategies"), std::string::npos);
    }
  }
}

}  // namespace
}  // namespace ooc
