// A device budget that prep promises and shade keeps (issue 19, part 0), on the Cornell box:
//  - prep with --device-budget B succeeds => `ooc-shade render --device-budget B` succeeds
//    (exit 0), its device peak stays under B, and at a B below what the whole view's samples
//    and framebuffer need beside the largest vertex it walks the view in several sample
//    windows; its image equals the single-window render at the device's own memory (metric:
//    max |a - b| <= 1e-6 + 1e-5 |b| per value, and relMSE <= 1e-10: the windows shade the same
//    samples with the same kernels, only RESOLVE's sums of a pixel split between windows differ
//    in order);
//  - `plan` at B predicts the bytes the render's stats predict (the windows chained and summed
//    alike);
//  - the windows hand their resident blocks on: the render loads less than the same paths would
//    with every window starting from an empty device (plan's predicted_bytes_from_empty);
//  - a budget prep cannot meet fails up front with exit 5 and names the least budget.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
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

class DeviceBudgetTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::temp_directory_path() / ("ooc_budget_test_" + std::to_string(::getpid()) + "_" + info->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  // The scenario, small: many small mesh chunks and blocks, a view whose samples and
  // framebuffer (64x64, ~0.5 MB resident) are large next to one vertex.
  prep::BuildOptions Options(std::uint64_t budget) const {
    prep::BuildOptions o =
        ooc::testing::CornellOptions(ooc::testing::CornellBoxScene(), dir_ / "cb.ooc", 64, 6000, 1);
    o.chunk_triangles = 4;
    o.block_bytes = 4096;
    o.device_budget = budget;
    return o;
  }
  int Prep(std::uint64_t budget, const std::string& err) const {
    const prep::BuildOptions o = Options(budget);
    return RunCommand(std::string("'") + OOC_PREP_EXE + "' build '" + o.input.string() + "' -o '" +
                      o.output.string() + "' --resolution 64x64 --vpls 6000 --bounces 1 --eye 0,0,3.9 " +
                      "--target 0,0,2.9 --up 0,1,0 --fov 39.3077 --chunk-triangles 4 --block-bytes 4096 " +
                      "--device-budget " + std::to_string(budget) + " 2> '" + (dir_ / err).string() + "'");
  }
  int Shade(const std::string& what, const std::string& name, const std::string& flags) const {
    return RunCommand(std::string("XDG_RUNTIME_DIR=${XDG_RUNTIME_DIR:-/tmp} '") + OOC_SHADE_EXE + "' " +
                      what + " '" + (dir_ / "cb.ooc").string() + "' " +
                      (what == "render" ? "-o '" + (dir_ / (name + ".exr")).string() + "' --stats '" +
                                              (dir_ / (name + ".json")).string() + "' "
                                        : std::string()) +
                      flags + (what == "plan" ? " > '" + (dir_ / (name + ".json")).string() + "'" : "") +
                      " 2> '" + (dir_ / (name + ".err")).string() + "'");
  }
  nlohmann::json Json(const std::string& name) const {
    return nlohmann::json::parse(ReadFile(dir_ / (name + ".json")));
  }

  fs::path dir_;
};

TEST_F(DeviceBudgetTest, PromisedBudgetRendersInWindowsAsOneWindow) {
  constexpr std::uint64_t kBudget = 480 * 1024;
  ASSERT_EQ(Prep(kBudget, "prep.err"), 0) << ReadFile(dir_ / "prep.err");
  ASSERT_EQ(Shade("render", "small", "--device-budget " + std::to_string(kBudget)), 0)
      << ReadFile(dir_ / "small.err");
  ASSERT_EQ(Shade("render", "whole", ""), 0) << ReadFile(dir_ / "whole.err");
  const nlohmann::json small = Json("small"), whole = Json("whole");
  ooc::testing::ExpectNoValidationErrors(small, "small");
  EXPECT_GT(small["device"]["windows"].get<std::uint64_t>(), 1u) << small["device"].dump();
  EXPECT_EQ(whole["device"]["windows"].get<std::uint64_t>(), 1u);
  EXPECT_LE(small["device"]["peak_bytes"].get<std::uint64_t>(), kBudget);
  EXPECT_LT(small["device"]["reserve_bytes"].get<std::uint64_t>(),
            whole["device"]["reserve_bytes"].get<std::uint64_t>());

  const std::vector<float> a = shade::ReadExr((dir_ / "small.exr").string()).rgb;
  const std::vector<float> b = shade::ReadExr((dir_ / "whole.exr").string()).rgb;
  ASSERT_EQ(a.size(), b.size());
  double max_diff = 0, err = 0, ref = 0, sum = 0;
  std::size_t bad = 0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    ASSERT_TRUE(std::isfinite(a[i])) << "value " << i;
    const double d = std::abs(double(a[i]) - b[i]);
    max_diff = std::max(max_diff, d);
    bad += d > 1e-6 + 1e-5 * std::abs(b[i]);
    err += d * d;
    ref += double(b[i]) * b[i];
    sum += b[i];
  }
  EXPECT_GT(sum / double(b.size()), 0.01) << "the image is black";
  EXPECT_EQ(bad, 0u) << "values differ by up to " << max_diff;
  EXPECT_LE(ref > 0 ? err / ref : 0.0, 1e-10);

  // plan at the same budget: the same windows, the render's prediction.
  ASSERT_EQ(Shade("plan", "plan", "--device-budget " + std::to_string(kBudget) + " --strategies auto --json"),
            0)
      << ReadFile(dir_ / "plan.err");
  const nlohmann::json plan = Json("plan");
  EXPECT_EQ(plan["windows"]["count"], small["device"]["windows"]);
  EXPECT_EQ(plan["reserve_bytes"], small["device"]["reserve_bytes"]);
  EXPECT_EQ(plan["unique_bytes"], small["io"]["unique_bytes"]);
  EXPECT_EQ(plan["strategies"][0]["predicted_bytes"], small["io"]["predicted_bytes_by_eviction"]);
  EXPECT_EQ(plan["windows"]["split_submatrices"], small["device"]["split_submatrices"]);
  EXPECT_EQ(plan["windows_unique_bytes"], small["io"]["windows_unique_bytes"]);

  // The windows hand their blocks on (render.cpp): the render loads what the chained prediction
  // says, less than the same paths would with every window starting from an empty device.
  const std::string eviction = small["eviction"];
  EXPECT_EQ(small["io"]["scheduled_bytes"], plan["strategies"][0]["predicted_bytes"][eviction]);
  EXPECT_LT(small["io"]["scheduled_bytes"].get<std::uint64_t>(),
            plan["strategies"][0]["predicted_bytes_from_empty"][eviction].get<std::uint64_t>());
  EXPECT_EQ(small["io"]["unique_bytes"], whole["io"]["unique_bytes"]) << "every block of the view once";
}

TEST_F(DeviceBudgetTest, BudgetPrepCannotMeetFailsWithTheLeast) {
  ASSERT_EQ(Prep(64 * 1024, "prep.err"), 5);
  const std::string message = ReadFile(dir_ / "prep.err");
  const std::size_t at = message.find("at least ");
  ASSERT_NE(at, std::string::npos) << message;
  const std::uint64_t least = std::stoull(message.substr(at + 9));
  EXPECT_GT(least, 64u * 1024) << message;
}

}  // namespace
}  // namespace ooc
