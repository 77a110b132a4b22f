// Graph traversal strategies end to end: every --strategy renders the same image of the Cornell box
// (within float summation tolerance: the order of the submatrices' contributions changes), and the
// stats say which strategy ran, what the buffer simulator predicted and what was measured.
//
// The archive is small on purpose: 64x64, 2,000 VPLs, chunks of 2 triangles and 64 VPLs and a
// prep --device-budget of 384 KiB (with the paper's split rule) give a graph of about 2,000
// vertices; the tight render budget is the reserve plus 1/8 of the graph's block bytes, so
// blocks are evicted and reloaded.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>

#include "ooc/shade/output/image_metrics.h"
#include "ooc/shade/output/image_output.h"

namespace {

namespace fs = std::filesystem;

const fs::path& Dir() {
  static const fs::path dir =
      fs::temp_directory_path() / ("ooc_strategies_test_" + std::to_string(::getpid()));
  return dir;
}

int RunCommand(const std::string& command) {
  const int rc = std::system((command + " > " + (Dir() / "log.txt").string() + " 2>&1").c_str());
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}

nlohmann::json ReadJson(const fs::path& p) {
  std::ifstream f(p);
  return nlohmann::json::parse(f);
}

class Strategies : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    fs::create_directories(Dir());
    const std::string scene = std::string(OOC_SHARED_DIR) + "/scenes/cornell-box/scene.obj";
    if (!fs::exists(scene)) return;
    const std::string prep = std::string(OOC_PREP_EXE) + " build " + scene + " -o " + Archive() +
                             " --eye 0,0,3.9 --target 0,0,2.9 --up 0,1,0 --fov 39.3077 --fov-axis smaller"
                             " --resolution 64x64 --vpls 2000 --bounces 1 --chunk-triangles 2 --chunk-vpls 64"
                             " --device-budget 384KiB";
    // The paper's PARTITIONMATRIX rule (many small submatrices) where prep has the option.
    int rc = RunCommand(prep + " --min-split-samples 1 --min-split-vpls 1");
    if (rc == 1) rc = RunCommand(prep);
    prepped_ = rc == 0;
  }
  static void TearDownTestSuite() {
    std::error_code ec;
    fs::remove_all(Dir(), ec);
  }
  void SetUp() override {
    if (!fs::exists(std::string(OOC_SHARED_DIR) + "/scenes/cornell-box/scene.obj"))
      GTEST_SKIP() << "no ../shared";
    ASSERT_TRUE(prepped_) << "ooc-prep build failed";
  }
  static std::string Archive() { return (Dir() / "cb.ooc").string(); }
  // Renders with `strategy` at `budget` (0: the device's) into Dir()/NAME.exr and NAME.json;
  // returns the exit code.
  static int Render(const std::string& name, const std::string& strategy, std::uint64_t budget,
                    const std::string& extra = "") {
    std::string cmd = std::string(OOC_SHADE_EXE) + " render " + Archive() + " -o " +
                      (Dir() / (name + ".exr")).string() + " --stats " + (Dir() / (name + ".json")).string() +
                      " --strategy " + strategy + extra;
    if (budget) cmd += " --device-budget " + std::to_string(budget);
    return RunCommand(cmd);
  }
  static inline bool prepped_ = false;
};

TEST_F(Strategies, EveryStrategyRendersTheSameImage) {
  ASSERT_EQ(Render("reference", "naive1", 0), 0);
  const nlohmann::json ref_stats = ReadJson(Dir() / "reference.json");
  const std::uint64_t unique = ref_stats["io"]["unique_bytes"];
  const std::uint64_t reserve = ref_stats["device"]["reserve_bytes"];
  ASSERT_GT(ref_stats["graph"]["scheduled_vertices"].get<std::uint64_t>(), 1000u)
      << "the test needs many vertices";
  EXPECT_EQ(ref_stats["io"]["evictions"], 0u) << "all in core";
  EXPECT_EQ(ref_stats["io"]["predicted_bytes"], unique);
  const ooc::shade::ExrImage ref = ooc::shade::ReadExr((Dir() / "reference.exr").string());

  // 1/8 of the compulsory I/O, or the least budget the view renders at if that is more (the
  // light blocks are shared by many submatrices, so 1/8 of their bytes can be below one
  // vertex's blocks and state).
  const std::uint64_t min_budget = ref_stats["device"]["min_budget_bytes"];
  const std::uint64_t tight = std::max(reserve + unique / 8, min_budget + min_budget / 8);
  int evicting = 0;
  for (const char* strategy : {"naive1", "naive2", "mst", "local", "ant", "sweep", "random", "auto"}) {
    SCOPED_TRACE(strategy);
    std::uint64_t budget = tight;
    int rc = Render(strategy, strategy, budget);
    if (rc == 5) {
      // naive2 and mst keep many submatrix states alive; at 1/8 the scheduler rejects them up
      // front (kResourceLimit). They must still render the same image where they fit.
      EXPECT_TRUE(std::string(strategy) == "naive2" || std::string(strategy) == "mst");
      budget = 0;
      rc = Render(strategy, strategy, budget);
    }
    ASSERT_EQ(rc, 0);
    const nlohmann::json stats = ReadJson(Dir() / (std::string(strategy) + ".json"));
    if (std::string(strategy) != "auto") {
      EXPECT_EQ(stats["strategy"], strategy);
    } else {
      EXPECT_NE(stats["strategy"], "auto") << "auto reports the strategy it chose";
    }
    // The simulator replays the scheduler exactly; bytes_uploaded is measured (without the
    // per-buffer slack of the device sizes the graph counts).
    EXPECT_EQ(stats["io"]["predicted_bytes"], stats["io"]["scheduled_bytes"]);
    EXPECT_GE(stats["io"]["scheduled_bytes"].get<std::uint64_t>(), unique);
    EXPECT_GT(stats["io"]["bytes_uploaded"].get<std::uint64_t>(), 0u);
    EXPECT_LE(stats["device"]["peak_bytes"].get<std::uint64_t>(),
              stats["device"]["budget_bytes"].get<std::uint64_t>());
    if (budget == tight) evicting += stats["io"]["evictions"].get<std::uint64_t>() > 0;
    EXPECT_TRUE(stats["time_s"].contains("search"));

    const ooc::shade::ExrImage img = ooc::shade::ReadExr((Dir() / (std::string(strategy) + ".exr")).string());
    ASSERT_EQ(img.rgb.size(), ref.rgb.size());
    const ooc::shade::ImageMetrics m = ooc::shade::CompareImages(img.rgb, ref.rgb);
    EXPECT_EQ(m.nonfinite, 0u);
    EXPECT_LT(m.relmse, 1e-8) << "same image up to float summation order";
    EXPECT_LT(std::abs(m.mean_rel_bias), 1e-5);
  }
  EXPECT_GE(evicting, 4) << "the tight budget must make the strategies evict";

  // --eviction lru (the paper's) on naive1's path, which does not depend on the eviction: the
  // same image, and the bytes the default (min) run predicted for LRU are what LRU loads.
  ASSERT_EQ(Render("naive1-lru", "naive1", tight, " --eviction lru"), 0);
  const nlohmann::json lru = ReadJson(Dir() / "naive1-lru.json");
  const nlohmann::json min = ReadJson(Dir() / "naive1.json");
  EXPECT_EQ(lru["eviction"], "lru");
  EXPECT_EQ(min["eviction"], "min");
  EXPECT_EQ(lru["io"]["predicted_bytes"], lru["io"]["scheduled_bytes"]);
  EXPECT_EQ(min["io"]["predicted_bytes_by_eviction"]["lru"], lru["io"]["scheduled_bytes"]);
  EXPECT_EQ(lru["io"]["predicted_bytes_by_eviction"]["min"], min["io"]["scheduled_bytes"]);
  EXPECT_GT(lru["io"]["evictions"].get<std::uint64_t>(), 0u);
  const ooc::shade::ExrImage img = ooc::shade::ReadExr((Dir() / "naive1-lru.exr").string());
  const ooc::shade::ImageMetrics m = ooc::shade::CompareImages(img.rgb, ref.rgb);
  EXPECT_LT(m.relmse, 1e-8);
}

}  // namespace
