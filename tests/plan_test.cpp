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
