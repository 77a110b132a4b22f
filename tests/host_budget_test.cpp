// Shade within a host budget (issue 19, part 3), on the Cornell box with many small blocks at a
// device budget that walks the view in several sample windows (every window loads its blocks
// again, and the device evicts within a window):
//  - a render with no --host-budget, one with a host cache that holds every block and one at a
//    small host budget give the same image (metric: max |a - b| <= 1e-6: the same blocks reach
//    the kernels, prepared alike, whether read or cached);
//  - the small cache misses more than the large one, which reads every block from disk once
//    (compulsory) and hits the rest; without a budget every load is a miss; bytes from disk
//    are at least the compulsory bytes; the cache's peak stays within its pool;
//  - `plan --host-budget` predicts the render's hits, misses and bytes from disk exactly;
//  - a budget below the least fails with exit 5 and a message naming the least, which renders.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <string>

#include "cornell_test_scenes.h"
#include "ooc/prep/build/build.h"
#include "ooc/shade/output/image_output.h"
#include "test_commands.h"

namespace ooc {
namespace {

namespace fs = std::filesystem;
using ooc::testing::ReadFile;
using ooc::testing::RunCommand;

constexpr std::uint64_t kDeviceBudget = 480 * 1024;

class HostBudgetTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new fs::path(fs::temp_directory_path() / ("ooc_host_budget_test_" + std::to_string(::getpid())));
    fs::remove_all(*dir_);
    fs::create_directories(*dir_);
    prep::BuildOptions o =
        ooc::testing::CornellOptions(ooc::testing::CornellBoxScene(), *dir_ / "cb.ooc", 64, 6000, 1);
    o.chunk_triangles = 4;
    o.block_bytes = 4096;
    o.device_budget = kDeviceBudget;
    prep::Build(o);
    // The same scene partitioned for prep's default device budget: fewer, larger submatrices,
    // whose prefetched loads overlap in the host pool (LoadsWaitForRoomSameImage).
    o.output = *dir_ / "wide.ooc";
    o.device_budget = prep::BuildOptions{}.device_budget;
    prep::Build(o);
  }
  static void TearDownTestSuite() {
    std::error_code ec;
    fs::remove_all(*dir_, ec);
    delete dir_;
  }
  static int Shade(const std::string& what, const std::string& name, const std::string& flags,
                   const std::string& device = "--device-budget " + std::to_string(kDeviceBudget),
                   const std::string& archive = "cb.ooc") {
    return RunCommand(std::string("XDG_RUNTIME_DIR=${XDG_RUNTIME_DIR:-/tmp} '") + OOC_SHADE_EXE + "' " +
                      what + " '" + (*dir_ / archive).string() + "' " +
                      (what == "render" ? "-o '" + (*dir_ / (name + ".exr")).string() + "' --stats '" +
                                              (*dir_ / (name + ".json")).string() + "' "
                                        : std::string()) +
                      device + " " + flags +
                      (what == "plan" ? " > '" + (*dir_ / (name + ".json")).string() + "'" : "") + " 2> '" +
                      (*dir_ / (name + ".err")).string() + "'");
  }
  static nlohmann::json Json(const std::string& name) {
    return nlohmann::json::parse(ReadFile(*dir_ / (name + ".json")));
  }
  static std::string Err(const std::string& name) { return ReadFile(*dir_ / (name + ".err")); }
  static std::vector<float> Image(const std::string& name) {
    return shade::ReadExr((*dir_ / (name + ".exr")).string()).rgb;
  }
  static inline fs::path* dir_ = nullptr;
};

double MaxDiff(const std::vector<float>& a, const std::vector<float>& b) {
  EXPECT_EQ(a.size(), b.size());
  double d = 0;
  for (std::size_t i = 0; i < a.size() && i < b.size(); ++i) d = std::max(d, double(std::abs(a[i] - b[i])));
  return d;
}

TEST_F(HostBudgetTest, SameImageFewerReadsWithACache) {
  ASSERT_EQ(Shade("render", "none", ""), 0) << Err("none");
  const nlohmann::json none = Json("none");
  const nlohmann::json& hn = none["io"]["host_cache"];
  ASSERT_GT(none["device"]["windows"].get<std::uint64_t>(), 1u) << "the test needs blocks loaded again";
  const std::uint64_t loads = none["io"]["block_loads"].get<std::uint64_t>();
  EXPECT_EQ(hn["hits"], 0u);
  EXPECT_EQ(hn["misses"].get<std::uint64_t>(), loads);
  EXPECT_EQ(hn["bytes_from_disk"], none["io"]["bytes_read"]);
  EXPECT_GT(none["host"]["peak_rss_bytes"].get<std::uint64_t>(), 0u);
  const std::uint64_t least = none["host"]["min_budget_bytes"].get<std::uint64_t>();
  ASSERT_GT(least, none["host"]["fixed_bytes"].get<std::uint64_t>());

  ASSERT_EQ(Shade("render", "big", "--host-budget 1GiB"), 0) << Err("big");
  const nlohmann::json big = Json("big");
  const nlohmann::json& hb = big["io"]["host_cache"];
  EXPECT_EQ(hb["hits"].get<std::uint64_t>() + hb["misses"].get<std::uint64_t>(), loads);
  EXPECT_GT(hb["hits"].get<std::uint64_t>(), 0u);
  EXPECT_EQ(hb["evictions"], 0u);
  // Every block read once: the compulsory bytes, which no budget reads less than.
  const std::uint64_t compulsory = hb["bytes_from_disk"].get<std::uint64_t>();
  EXPECT_LT(compulsory, hn["bytes_from_disk"].get<std::uint64_t>());
  EXPECT_EQ(big["io"]["bytes_read"].get<std::uint64_t>(), compulsory);

  // A pool that holds the largest vertex in flight and a few blocks more.
  const std::uint64_t small_budget = least + 16 * 1024;
  ASSERT_EQ(Shade("render", "small", "--host-budget " + std::to_string(small_budget)), 0) << Err("small");
  const nlohmann::json small = Json("small");
  const nlohmann::json& hs = small["io"]["host_cache"];
  EXPECT_EQ(hs["hits"].get<std::uint64_t>() + hs["misses"].get<std::uint64_t>(), loads);
  EXPECT_GT(hs["misses"].get<std::uint64_t>(), hb["misses"].get<std::uint64_t>());
  EXPECT_GE(hs["bytes_from_disk"].get<std::uint64_t>(), compulsory);
  EXPECT_GT(hs["evictions"].get<std::uint64_t>(), 0u);
  EXPECT_LE(hs["peak_bytes"].get<std::uint64_t>(), small["host"]["cache_bytes"].get<std::uint64_t>());
  EXPECT_EQ(small["host"]["cache_bytes"].get<std::uint64_t>(),
            small_budget - small["host"]["fixed_bytes"].get<std::uint64_t>());

  const std::vector<float> a = Image("none");
  double sum = 0;
  for (float x : a) sum += x;
  EXPECT_GT(sum / double(a.size()), 0.01) << "the image is black";
  EXPECT_LE(MaxDiff(Image("big"), a), 1e-6);
  EXPECT_LE(MaxDiff(Image("small"), a), 1e-6);

  // plan at the small budget: the render's host cache, exactly.
  ASSERT_EQ(
      Shade("plan", "plan", "--host-budget " + std::to_string(small_budget) + " --strategies auto --json"), 0)
      << Err("plan");
  const nlohmann::json plan = Json("plan");
  for (const char* k : {"hits", "misses", "bytes_from_disk", "evictions", "peak_bytes"})
    EXPECT_EQ(plan["host_cache"][k], hs[k]) << k;
  EXPECT_EQ(plan["host"]["min_budget_bytes"], small["host"]["min_budget_bytes"]);
}

TEST_F(HostBudgetTest, BelowTheLeastFailsNamingIt) {
  ASSERT_EQ(Shade("render", "tiny", "--host-budget 64KiB"), 5) << Err("tiny");
  const std::string message = Err("tiny");
  const std::size_t at = message.find("at least ");
  ASSERT_NE(at, std::string::npos) << message;
  const std::uint64_t least = std::stoull(message.substr(message.find('(', at) + 1));
  EXPECT_GT(least, 64u * 1024) << message;
  EXPECT_NE(message.find("host budget"), std::string::npos) << message;
  // plan refuses it alike; the least itself renders.
  EXPECT_EQ(Shade("plan", "tiny-plan", "--host-budget 64KiB --strategies auto --json"), 5);
  ASSERT_EQ(Shade("render", "least", "--host-budget " + std::to_string(least)), 0) << Err("least");
  EXPECT_LE(Json("least")["io"]["host_cache"]["peak_bytes"].get<std::uint64_t>(),
            Json("least")["host"]["cache_bytes"].get<std::uint64_t>());
}

// At the device's own memory the scheduler prefetches far ahead; at the least host budget the
// loads wait for room (deferred), and the image is the one without a host budget, bitwise.
TEST_F(HostBudgetTest, LoadsWaitForRoomSameImage) {
  ASSERT_EQ(Shade("render", "wide-none", "--strategy naive2 --eviction lru", "", "wide.ooc"), 0)
      << Err("wide-none");
  const std::uint64_t least = Json("wide-none")["host"]["min_budget_bytes"].get<std::uint64_t>();
  ASSERT_EQ(Shade("render", "wide-least",
                  "--strategy naive2 --eviction lru --host-budget " + std::to_string(least), "", "wide.ooc"),
            0)
      << Err("wide-least");
  const nlohmann::json s = Json("wide-least");
  EXPECT_GT(s["io"]["host_cache"]["deferred"].get<std::uint64_t>(), 0u) << s["io"].dump();
  EXPECT_LE(s["io"]["host_cache"]["peak_bytes"].get<std::uint64_t>(),
            s["host"]["cache_bytes"].get<std::uint64_t>());
  EXPECT_EQ(MaxDiff(Image("wide-least"), Image("wide-none")), 0.0);
}

TEST_F(HostBudgetTest, FlagInHelp) {
  ASSERT_EQ(RunCommand(std::string("'") + OOC_SHADE_EXE + "' render --help > '" +
                       (*dir_ / "help.txt").string() + "' 2>&1"),
            0);
  EXPECT_NE(ReadFile(*dir_ / "help.txt").find("--host-budget"), std::string::npos);
}

}  // namespace
}  // namespace ooc
