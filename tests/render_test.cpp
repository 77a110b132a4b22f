// Render end to end on lavapipe: `ooc-prep build` then `ooc-shade render` of the Cornell box.
//  - out-of-core equals in-core: the image at --device-budget 1/8 of the archive's block bytes
//    is the in-core image, with evictions and the peak under the budget;
//  - a budget below the largest block fails up front (exit code 5, the size needed named);
//  - lightcuts against --exact: mean relative luminance error at most --error;
//  - the stats' kernel times and work counts agree with what the render did, and count the cuts
//    their capacity ended;
//  - --bounces 0 / 1 against the path-traced max_depth 2 / 3 references of ../shared.
// Every render also asserts the stats' validation_errors is 0, so the CTest entries that run
// this binary with OOC_VALIDATION=1 (tests/CMakeLists.txt, validation.*) fail on any error.
#include "ooc/shade/render/render.h"

#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

#include "cornell_test_scenes.h"
#include "ooc/format/archive.h"
#include "ooc/format/error.h"
#include "ooc/format/footprint.h"
#include "ooc/format/manifest.h"
#include "ooc/prep/build/build.h"
#include "ooc/shade/output/image_metrics.h"
#include "ooc/shade/output/image_output.h"
#include "ooc/shade/shading/vulkan_shading_backend.h"
#include "test_commands.h"

namespace ooc {
namespace {

namespace fs = std::filesystem;

using ooc::testing::CornellOptions;
const fs::path kCornellBox = ooc::testing::CornellBoxScene();
const fs::path kSharedCornell = fs::path(OOC_SHARED_DIR) / "scenes/cornell-box";

// The archive's block bytes: the payloads of its light blocks and geometry chunks (what a
// render streams; mesh block chunks only list geometry chunks).
std::uint64_t ArchiveBlockBytes(const fs::path& archive) {
  const ArchiveReader r = ArchiveReader::Open(archive);
  std::uint64_t bytes = 0;
  for (std::size_t e : r.FindAll(ChunkKind::kLightBlock)) bytes += r.PayloadBytes(e);
  for (std::size_t e : r.FindAll(ChunkKind::kGeometry)) bytes += r.PayloadBytes(e);
  return bytes;
}

// The largest light block as the renderer allocates it on the device (vulkan_shading_backend.h).
std::uint64_t LargestLightBlockDeviceBytes(const fs::path& archive) {
  const ArchiveReader r = ArchiveReader::Open(archive);
  const shade::VulkanContext ctx(shade::VulkanContextOptions{});
  const std::uint64_t slack = shade::StorageBufferSlack(ctx);
  std::uint64_t largest = 0;
  for (std::size_t e : r.FindAll(ChunkKind::kLightBlock))
    largest = std::max(largest, shade::LightBlockDeviceBytes(r, e, slack));
  return largest;
}

using ooc::testing::ReadFile;
using ooc::testing::RunCommand;

class RenderTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::temp_directory_path() / ("ooc_render_test_" + std::to_string(::getpid()) + "_" + info->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  // Renders `archive` to dir_/name.exr; returns the stats, checked for validation errors.
  nlohmann::json Render(const fs::path& archive, const std::string& name, std::uint64_t budget,
                        bool exact = false, float error = 0.01f) {
    shade::RenderOptions o;
    o.archive = archive;
    o.output = dir_ / (name + ".exr");
    o.device_budget = budget;
    o.exact = exact;
    o.error = error;
    nlohmann::json stats = shade::Render(o);
    ooc::testing::ExpectNoValidationErrors(stats, name);
    return stats;
  }
  std::vector<float> Image(const std::string& name) const {
    return shade::ReadExr((dir_ / (name + ".exr")).string()).rgb;
  }

  fs::path dir_;
};

// The prep parameters of the out-of-core tests. 32x32 keeps the per-view buffers that stay on
// the device (the scheduler's reserve: samples, accumulators, framebuffer, ~100 KiB) small next
// to the archive; 48k VPLs with a 1 MiB prep budget give 48 submatrices whose largest light
// block + submatrix state + mesh block + reserve (~0.95 MB) fits 1/8 of the ~9.8 MB of blocks.
// At 64x64 the reserve alone (~400 KiB) exceeded 1/8 of a few-thousand-VPL archive, which is
// why the resolution is small and the VPL count large here. 4 triangles per chunk and 4 KiB
// mesh blocks cut the box's 36 triangles into several chunks and mesh blocks.
prep::BuildOptions OutOfCoreOptions(const fs::path& output) {
  prep::BuildOptions o = CornellOptions(kCornellBox, output, 32, 48000, 1);
  o.chunk_triangles = 4;
  o.block_bytes = 4096;
  o.device_budget = 1ull << 20;
  return o;
}

// Float tolerance of "equal": both runs accumulate the same submatrices in the same path
// order, so the images are expected bit-identical; allow 1e-5 relative (+1e-6 absolute) for a
// kernel that might one day reorder its float sums.
constexpr double kEqualRel = 1e-5, kEqualAbs = 1e-6;

// At the default initial light depth and at 0 (the accuracy rule's one part, whose 256-node cuts
// make each vertex's state four times larger: the partition's budget splits must still give
// vertices that fit 1/8).
class OutOfCoreRenderTest : public RenderTest, public ::testing::WithParamInterface<std::uint32_t> {};
INSTANTIATE_TEST_SUITE_P(InitialLightDepth, OutOfCoreRenderTest, ::testing::Values(2u, 0u));

TEST_P(OutOfCoreRenderTest, OutOfCoreAtOneEighthEqualsInCore) {
  prep::BuildOptions po = OutOfCoreOptions(dir_ / "cb.ooc");
  po.initial_light_depth = GetParam();
  po.max_cut_size = DefaultMaxCutSize(GetParam());
  prep::Build(po);
  const std::uint64_t block_bytes = ArchiveBlockBytes(po.output);
  ASSERT_GT(block_bytes, 0u);

  // In core: 1 GiB is far above the archive (and above what the per-submatrix loads add up to).
  const nlohmann::json in = Render(po.output, "in_core", 1ull << 30);
  EXPECT_GT(in["graph"]["submatrices"].get<std::uint64_t>(), 1u);
  EXPECT_GT(in["graph"]["mesh_blocks"].get<std::uint64_t>(), 1u);
  EXPECT_EQ(in["io"]["evictions"].get<std::uint64_t>(), 0u);

  const std::uint64_t budget = block_bytes / 8;
  nlohmann::json ooc;
  try {
    ooc = Render(po.output, "one_eighth", budget);
  } catch (const Error& e) {
    // The scheduler names what the largest vertex needs: the prep parameters above must be
    // retuned so that it fits 1/8 of the archive again.
    FAIL() << "1/8 of the archive's " << block_bytes << " block bytes does not fit one vertex: " << e.what();
  }
  // Blocks are evicted; a good enough order (auto's) may still load each block only once, as
  // in core, but never less.
  EXPECT_GT(ooc["io"]["evictions"].get<std::uint64_t>(), 0u);
  EXPECT_GE(ooc["io"]["block_loads"].get<std::uint64_t>(), in["io"]["block_loads"].get<std::uint64_t>());
  EXPECT_EQ(ooc["device"]["budget_bytes"].get<std::uint64_t>(), budget);
  EXPECT_LE(ooc["device"]["peak_bytes"].get<std::uint64_t>(), budget);
  EXPECT_GT(ooc["device"]["peak_bytes"].get<std::uint64_t>(), 0u);

  const std::vector<float> a = Image("one_eighth"), b = Image("in_core");
  ASSERT_EQ(a.size(), b.size());
  ASSERT_EQ(a.size(), 32u * 32u * 3u);
  double max_diff = 0, sum = 0;
  std::size_t bad = 0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    ASSERT_TRUE(std::isfinite(a[i])) << "value " << i;
    const double d = std::abs(double(a[i]) - b[i]);
    max_diff = std::max(max_diff, d);
    bad += d > kEqualAbs + kEqualRel * std::abs(b[i]);
    sum += b[i];
  }
  EXPECT_GT(sum / double(b.size()), 0.01) << "the in-core image is black";
  EXPECT_EQ(bad, 0u) << "values differ by up to " << max_diff;
}

// A budget below the largest block fails before any work with exit code 5 (kResourceLimit)
// and names the block's size. Checked through the executable (the exit code) and the library.
TEST_F(RenderTest, BudgetBelowLargestBlockFailsUpFront) {
  prep::BuildOptions po = OutOfCoreOptions(dir_ / "cb.ooc");
  po.vpls = 8000;  // the failure comes before any shading: a small archive is enough
  prep::Build(po);
  const std::uint64_t largest = LargestLightBlockDeviceBytes(po.output);
  ASSERT_GT(largest, 1u);
  // Just below the largest block, and far below it (below even the per-view buffers).
  for (const std::uint64_t budget : {largest - 1, std::uint64_t{4096}}) {
    SCOPED_TRACE("budget " + std::to_string(budget));
    const fs::path err = dir_ / "stderr.txt";
    const std::string cmd = std::string("XDG_RUNTIME_DIR=${XDG_RUNTIME_DIR:-/tmp} '") + OOC_SHADE_EXE +
                            "' render '" + po.output.string() + "' -o '" + (dir_ / "fail.exr").string() +
                            "' --device-budget " + std::to_string(budget) + " 2> '" + err.string() + "'";
    EXPECT_EQ(RunCommand(cmd), 5);
    const std::string message = ReadFile(err);
    EXPECT_NE(message.find("below the largest block"), std::string::npos) << message;
    EXPECT_NE(message.find(std::to_string(largest) + " B"), std::string::npos)
        << "size needed not named: " << message;
    EXPECT_FALSE(fs::exists(dir_ / "fail.exr"));

    shade::RenderOptions o;
    o.archive = po.output;
    o.output = dir_ / "fail_lib.exr";
    o.device_budget = budget;
    try {
      shade::Render(o);
      ADD_FAILURE() << "Render succeeded under a budget below the largest block";
    } catch (const Error& e) {
      EXPECT_EQ(e.code(), ExitCode::kResourceLimit);
      EXPECT_NE(std::string(e.what()).find(std::to_string(largest)), std::string::npos) << e.what();
    }
  }
}

// Lightcuts (--error 0.01, the default) against --exact on the same VPLs. Metric: mean over
// pixels of |L_cut - L_exact| / (L_exact + 0.01) on luminance (lum_mape of the scenes README).
// Threshold: the cut criterion stops refining when every cut node's error bound (its
// contribution with visibility bounded by 1) is below --error times the estimate; the errors
// of the nodes have both signs and lie far below their bounds, so the mean pixel error should
// not exceed --error itself. Measured 0.0067 at 64x64 with 1000 VPLs (mean cut 59 of the max
// 64). The max cut of 64 is what limits this: at 2000 VPLs the cut stops at 64 before the
// criterion holds and the error is 0.0116 whatever --error is, so this test uses 1000 VPLs.
TEST_F(RenderTest, LightcutsWithinErrorOfExact) {
  const prep::BuildOptions po = CornellOptions(kCornellBox, dir_ / "cb.ooc", 64, 1000, 1);
  prep::Build(po);
  const nlohmann::json cut = Render(po.output, "cut", 0);
  const nlohmann::json exact = Render(po.output, "exact", 0, true);
  const double error = cut["lightcuts"]["error"].get<double>();
  EXPECT_NEAR(error, 0.01, 1e-6);
  EXPECT_TRUE(exact["lightcuts"]["exact"].get<bool>());
  // The cut really is a cut: far fewer shadow rays than one per VPL.
  EXPECT_LT(cut["rays"]["shadow"].get<double>(), 0.5 * exact["rays"]["shadow"].get<double>());

  const shade::ImageMetrics m = shade::CompareImages(Image("cut"), Image("exact"));
  EXPECT_EQ(m.nonfinite, 0u);
  EXPECT_LE(m.lum_mape, error) << "mean relative luminance error of the lightcuts";
  EXPECT_LE(std::abs(m.mean_rel_bias), error) << "lightcuts bias the image brightness";
}

// --initial-light-depth 0: Algorithm 2 starts at the light tree's root, so where visibility does
// not split the lights (1000 VPLs, below --min-split-vpls) each sample's light is one part and
// one cut, refined against the sample's whole light instead of four parts each against its own
// (docs/accuracy.md). At the default --error, the metric and threshold of the test above against
// --exact on the same archive: the one cut's 256 nodes hold what the four parts' 4 x 64 held.
// And the reason for the option: at a coarse --error (0.3, where the default's parts are rarely
// capped) the one cut needs fewer shadow rays than the four (measured 0.42x here).
TEST_F(RenderTest, OneLightPartMeetsTheCriterionWithFewerShadowRays) {
  prep::BuildOptions four = CornellOptions(kCornellBox, dir_ / "four.ooc", 64, 1000, 1);
  prep::BuildOptions one = four;
  one.output = dir_ / "one.ooc";
  one.initial_light_depth = 0;
  one.max_cut_size = DefaultMaxCutSize(0);
  prep::Build(four);
  prep::Build(one);
  const nlohmann::json cut = Render(one.output, "one", 0);
  const nlohmann::json exact = Render(one.output, "exact", 0, true);
  EXPECT_EQ(cut["graph"]["light_blocks"].get<std::uint64_t>(), 1u);
  EXPECT_EQ(cut["lightcuts"]["max_cut_size"].get<std::uint64_t>(), 256u);
  const nlohmann::json coarse_four = Render(four.output, "coarse_four", 0, false, 0.3f);
  const nlohmann::json coarse_one = Render(one.output, "coarse_one", 0, false, 0.3f);
  EXPECT_EQ(coarse_four["graph"]["light_blocks"].get<std::uint64_t>(), 4u);
  EXPECT_LT(coarse_one["rays"]["shadow"].get<double>(), 0.8 * coarse_four["rays"]["shadow"].get<double>());
  std::cout << "shadow rays: " << cut["rays"]["shadow"] << " one part at 0.01, "
            << coarse_one["rays"]["shadow"] << " one part / " << coarse_four["rays"]["shadow"]
            << " four at 0.3\n";

  const double error = cut["lightcuts"]["error"].get<double>();
  const shade::ImageMetrics m = shade::CompareImages(Image("one"), Image("exact"));
  EXPECT_EQ(m.nonfinite, 0u);
  EXPECT_LE(m.lum_mape, error) << "mean relative luminance error of the one-part lightcuts";
  EXPECT_LE(std::abs(m.mean_rel_bias), error);
}

// Where the time went: every kernel has its device time (lavapipe has timestamps) and its
// dispatches, the work counters agree with the rays the samples counted, and the host's
// per-vertex times are there. The out-of-core archive has several mesh blocks, so segments are
// tested against more than one block and VISIBILITYTEST's tests exceed the shadow rays.
TEST_F(RenderTest, StatsSayWhereTheTimeWent) {
  const prep::BuildOptions po = OutOfCoreOptions(dir_ / "cb.ooc");
  prep::Build(po);
  const nlohmann::json s = Render(po.output, "cb", 0);
  const nlohmann::json& kernels = s["time_s"]["kernels"];
  ASSERT_TRUE(kernels.is_object()) << "lavapipe has timestamps on its queue";
  double device = 0;
  for (const char* k : {"SAMPLELIGHTCUTS", "VISIBILITYTEST", "INTEGRATE", "RESOLVE"}) {
    EXPECT_GT(kernels[k].get<double>(), 0.0) << k;
    device += kernels[k].get<double>();
  }
  // The kernels ran inside the render: their device time cannot exceed its wall time.
  EXPECT_LT(device, s["time_s"]["total"].get<double>());
  const std::uint64_t submatrices = s["graph"]["submatrices"].get<std::uint64_t>();
  const nlohmann::json& dispatches = s["kernels"]["dispatches"];
  EXPECT_EQ(dispatches["SAMPLELIGHTCUTS"].get<std::uint64_t>(), submatrices);  // stored cuts
  EXPECT_EQ(dispatches["INTEGRATE"].get<std::uint64_t>(), submatrices);
  EXPECT_EQ(dispatches["RESOLVE"].get<std::uint64_t>(), 1u);
  EXPECT_EQ(s["kernels"]["batches"].get<std::uint64_t>(),
            s["graph"]["scheduled_vertices"].get<std::uint64_t>());

  const nlohmann::json& w = s["work"];
  const std::uint64_t rays = s["rays"]["shadow"].get<std::uint64_t>();
  EXPECT_GT(rays, 0u);
  EXPECT_GT(w["visibility_tests"].get<std::uint64_t>(), rays);
  EXPECT_LE(w["chunk_traversals"].get<std::uint64_t>(), w["bvh_nodes_visited"].get<std::uint64_t>());
  EXPECT_GT(w["triangles_tested"].get<std::uint64_t>(), 0u);
  // Each sample's cut grows by one node per refinement from its root, per submatrix.
  const double mean_cut = s["lightcuts"]["mean_cut_size"].get<double>();
  EXPECT_GT(w["cut_refinements"].get<double>(), 0.0);
  EXPECT_LT(w["cut_refinements"].get<double>(), mean_cut * 32 * 32 * double(submatrices));
  for (const char* k : {"record", "submit", "wait"})
    EXPECT_GE(s["time_s"]["host_per_vertex"][k].get<double>(), 0.0) << k;
}

// A cut ends on the error criterion or on its capacity (max_cut_size). The stats count the cuts
// the capacity ended with a node still above the criterion, and the largest bound one kept: at
// the default --error 0.01 on the Cornell box with 20k VPLs most cuts are capped, with a bound
// above 0.01; a loose --error 0.5 caps fewer; --exact has no cuts to cap.
TEST_F(RenderTest, CappedCutsAreCountedWithTheBoundTheyKept) {
  const prep::BuildOptions po = CornellOptions(kCornellBox, dir_ / "cb.ooc", 32, 20000, 1);
  prep::Build(po);
  auto render = [&](const std::string& name, float error, bool exact) {
    shade::RenderOptions o;
    o.archive = po.output;
    o.output = dir_ / (name + ".exr");
    o.error = error;
    o.exact = exact;
    return shade::Render(o)["lightcuts"];
  };
  const nlohmann::json tight = render("tight", 0.01f, false), loose = render("loose", 0.5f, false),
                       exact = render("exact", 0.01f, true);
  EXPECT_GT(tight["capped_fraction"].get<double>(), 0.5);
  EXPECT_LE(tight["capped_fraction"].get<double>(), 1.0);
  EXPECT_LT(loose["capped_cuts"].get<std::uint64_t>(), tight["capped_cuts"].get<std::uint64_t>());
  ASSERT_TRUE(tight["max_capped_bound"].is_number());
  EXPECT_GT(tight["max_capped_bound"].get<double>(), 0.01) << "a capped cut keeps a bound above --error";
  EXPECT_EQ(exact["capped_cuts"].get<std::uint64_t>(), 0u);
  EXPECT_TRUE(exact["max_capped_bound"].is_null());
}

// A cancellable render (a service job: RenderOptions::cancelled set) runs each vertex's
// VISIBILITYTEST in slices of about 0.1 s and asks between them, so a cancel need not wait for a
// whole vertex: the hook is asked more often than once per vertex, the image is the one a render
// without the hook gives, bit for bit, and a cancel inside the first vertex stops the render
// before any vertex completes.
TEST_F(RenderTest, CancellableRenderAsksBetweenSlicesAndRendersTheSameImage) {
  const prep::BuildOptions po = CornellOptions(kCornellBox, dir_ / "slices.ooc", 128, 4000, 1);
  prep::Build(po);
  shade::RenderOptions o;
  o.archive = po.output;
  o.output = dir_ / "unsliced.exr";
  const std::uint64_t vertices = shade::Render(o)["graph"]["vertices"].get<std::uint64_t>();
  std::uint64_t asked = 0;
  o.output = dir_ / "sliced.exr";
  o.cancelled = [&] {
    ++asked;
    return false;
  };
  shade::Render(o);
  EXPECT_GT(asked, vertices) << "asked between slices, not only after each vertex";
  EXPECT_EQ(Image("sliced"), Image("unsliced"));
  std::uint64_t done = 0;
  o.output = dir_ / "cancelled.exr";
  o.progress = [&](double) { ++done; };
  o.cancelled = [] { return true; };
  EXPECT_THROW(shade::Render(o), shade::RenderCancelled);
  EXPECT_EQ(done, 0u) << "the cancel stopped the first vertex";
}

// `ooc-prep build --max-cut` raises the cap where --error wants bigger cuts: on the Cornell box
// (32x32, 8k VPLs) at --error 0.01, 256 nodes instead of 64 leave fewer cuts capped (measured:
// 95 % -> 57 %), larger ones (mean 61 -> 225), a smaller largest bound (60 -> 2.7), and an image
// nearer to --exact (relMSE 1.1e-4 -> 3.0e-6); the stats say the size it ran with, and prep
// refuses 0 and more than the kernels take.
TEST_F(RenderTest, LargerMaxCutLetsTheErrorCriterionEndTheCuts) {
  nlohmann::json lc[2];
  double relmse[2];
  const std::uint32_t sizes[2] = {64, 256};
  prep::BuildOptions po = CornellOptions(kCornellBox, dir_ / "mc.ooc", 32, 8000, 1);
  for (int k = 0; k < 2; ++k) {
    po.output = dir_ / ("mc" + std::to_string(sizes[k]) + ".ooc");
    po.max_cut_size = sizes[k];
    prep::Build(po);
    const std::string name = "mc" + std::to_string(sizes[k]);
    shade::RenderOptions o;
    o.archive = po.output;
    o.output = dir_ / (name + ".exr");
    lc[k] = shade::Render(o)["lightcuts"];
    o.output = dir_ / (name + "_exact.exr");
    o.exact = true;
    shade::Render(o);
    relmse[k] = shade::CompareImages(Image(name), Image(name + "_exact")).relmse;
    EXPECT_EQ(lc[k]["max_cut_size"].get<std::uint32_t>(), sizes[k]);
  }
  for (int k = 0; k < 2; ++k)
    std::printf("--max-cut %u: capped %.3f, mean cut %.1f, max capped bound %.3g, relmse vs exact %.3g\n",
                sizes[k], lc[k]["capped_fraction"].get<double>(), lc[k]["mean_cut_size"].get<double>(),
                lc[k]["max_capped_bound"].get<double>(), relmse[k]);
  EXPECT_LT(lc[1]["capped_fraction"].get<double>(), lc[0]["capped_fraction"].get<double>());
  EXPECT_GT(lc[1]["mean_cut_size"].get<double>(), 1.5 * lc[0]["mean_cut_size"].get<double>());
  EXPECT_GT(lc[1]["mean_cut_size"].get<double>(), 64.0);
  EXPECT_LT(lc[1]["max_capped_bound"].get<double>(), lc[0]["max_capped_bound"].get<double>());
  EXPECT_LT(relmse[1], 0.5 * relmse[0]);
  for (std::uint32_t bad : {0u, kMaxCutSizeLimit + 1}) {
    po.max_cut_size = bad;
    po.output = dir_ / "mc_bad.ooc";
    try {
      prep::Build(po);
      ADD_FAILURE() << "--max-cut " << bad << " was accepted";
    } catch (const Error& e) {
      EXPECT_EQ(e.code(), ExitCode::kBadArguments);
      EXPECT_NE(std::string(e.what()).find("--max-cut"), std::string::npos) << e.what();
    }
    EXPECT_FALSE(fs::exists(po.output));
  }
}

// The path-traced references of ../shared/scenes/cornell-box (256x256, box filter, unclamped):
// --bounces K is max_depth K + 2. Rendered at the references' 256x256 with few VPLs: the cost
// is samples x cut size, and with the cut capped at 64 per submatrix more VPLs cost little
// more time but are not needed. Thresholds from renders over seeds (docs/bench-render.md):
//  - md2 (direct only), 256 VPLs: relmse 0.001748 / 0.001748 / 0.001755 (seeds 1-3), 0.00174 at 600
//    VPLs, 0.0017 at 20k (README): a floor that neither the random seed nor the VPL count moves. It
//    is the 1-spp sampling of each pixel against the reference's box filter at the edges of the
//    emitter (radiance 18) and of the walls; the 256 VPLs on the light converge the direct term.
//    Threshold 0.0022: 25% above the floor, well beyond the spread over seeds.
//  - md3 (one bounce), 2000 VPLs: relmse 0.00290 / 0.00302 / 0.00261 / 0.00319 (seeds 1, 2, 3,
//    5); converged, 0.0020 at 50k VPLs (README). The excess over that floor is VPL noise and
//    falls like 1/VPLs (0.0020 excess at 1000 VPLs, 0.0009 at 2000); threshold 0.0040 is 25%
//    above the worst seed.
// Clamping (d² >= (0.01 x scene size)²) removed <= 0.2% of the energy in these runs (stats).
// relmse barely sees a global energy error (x0.95 adds 0.0002 here), so the mean brightness
// is checked too: measured bias +0.6% (md2) and -0.1..+1.0% (md3); 3% catches a 5% loss.
constexpr std::uint64_t kMd2Vpls = 256;
constexpr double kMd2Threshold = 0.0022;
constexpr std::uint64_t kMd3Vpls = 2000;
constexpr double kMd3Threshold = 0.0040;
constexpr double kMaxMeanBias = 0.03;

void ExpectMatchesReference(const std::vector<float>& image, const fs::path& ref_path, double threshold,
                            const nlohmann::json& stats) {
  const shade::ExrImage ref = shade::ReadExr(ref_path.string());
  ASSERT_EQ(std::size_t(ref.width) * ref.height * 3, image.size());
  const shade::ImageMetrics m = shade::CompareImages(image, ref.rgb);
  EXPECT_EQ(m.nonfinite, 0u);
  EXPECT_LT(m.relmse, threshold) << ref_path.filename() << ": relmse " << m.relmse << ", mean_rel_bias "
                                 << m.mean_rel_bias;
  EXPECT_LT(std::abs(m.mean_rel_bias), kMaxMeanBias) << ref_path.filename();
  // Clamping must not hide a large share of the energy behind a passing relmse.
  EXPECT_LT(stats["clamping"]["removed_fraction"].get<double>(), 0.01);
}

TEST_F(RenderTest, DirectLightingMatchesMaxDepth2Reference) {
  if (!fs::exists(kSharedCornell / "ref_md2.exr")) GTEST_SKIP() << kSharedCornell << " is absent";
  const prep::BuildOptions po =
      CornellOptions(kSharedCornell / "scene.obj", dir_ / "cb.ooc", 256, kMd2Vpls, 0);
  prep::Build(po);
  const nlohmann::json stats = Render(po.output, "b0", 0);
  EXPECT_FALSE(stats["effects"]["indirect"]["simulated"].get<bool>());
  ExpectMatchesReference(Image("b0"), kSharedCornell / "ref_md2.exr", kMd2Threshold, stats);
}

TEST_F(RenderTest, OneBounceMatchesMaxDepth3Reference) {
  if (!fs::exists(kSharedCornell / "ref_md3.exr")) GTEST_SKIP() << kSharedCornell << " is absent";
  const prep::BuildOptions po =
      CornellOptions(kSharedCornell / "scene.obj", dir_ / "cb.ooc", 256, kMd3Vpls, 1);
  prep::Build(po);
  const nlohmann::json stats = Render(po.output, "b1", 0);
  EXPECT_TRUE(stats["effects"]["indirect"]["simulated"].get<bool>());
  ExpectMatchesReference(Image("b1"), kSharedCornell / "ref_md3.exr", kMd3Threshold, stats);
}

// Antialiased surface samples remove the floor the 1-spp renders above sit on: at 128x128 (the
// reference reduced 2x2, exact for its box filter), direct light with 1000 VPLs, one centre
// sample per pixel leaves the visible emitter's edge pixels all or nothing; --spp 16
// --adaptive-spp samples those pixels 16 times and the rest once. Measured: relMSE 3.0e-3 ->
// 1.6e-4, mean bias +8.2 % -> +0.02 %, 15,276 -> 32,157 samples. Asserted: relMSE below 0.2x
// the centre render's, |bias| under the 0.5 % goal, fewer than 3x its samples.
TEST_F(RenderTest, AdaptiveAntialiasingRemovesTheEmitterEdgeFloor) {
  if (!fs::exists(kSharedCornell / "ref_md2.exr")) GTEST_SKIP() << kSharedCornell << " is absent";
  const shade::ExrImage full = shade::ReadExr((kSharedCornell / "ref_md2.exr").string());
  ASSERT_EQ(full.width, 256);
  std::vector<float> ref(128 * 128 * 3, 0.0f);
  for (int y = 0; y < 256; ++y)
    for (int x = 0; x < 256; ++x)
      for (int c = 0; c < 3; ++c)
        ref[3 * ((y / 2) * 128 + x / 2) + c] += 0.25f * full.rgb[3 * (y * 256 + x) + c];
  shade::ImageMetrics m[2];
  std::uint64_t samples[2];
  for (int adaptive = 0; adaptive < 2; ++adaptive) {
    const std::string name = adaptive ? "aa16" : "centre";
    prep::BuildOptions po =
        CornellOptions(kSharedCornell / "scene.obj", dir_ / (name + ".ooc"), 128, 1000, 0);
    po.spp = adaptive ? 16 : 1;
    po.adaptive_spp = adaptive == 1;
    prep::Build(po);
    Render(po.output, name, 0);
    m[adaptive] = shade::CompareImages(Image(name), ref);
    samples[adaptive] =
        ReadManifest(ArchiveReader::Open(po.output))["views"][0]["samples"].get<std::uint64_t>();
    std::printf("%s: %llu samples, relmse %.4g, mean_rel_bias %+.4f\n", name.c_str(),
                static_cast<unsigned long long>(samples[adaptive]), m[adaptive].relmse,
                m[adaptive].mean_rel_bias);
  }
  EXPECT_LT(m[1].relmse, 0.2 * m[0].relmse);
  EXPECT_LT(std::abs(m[1].mean_rel_bias), 0.005);
  EXPECT_LT(samples[1], 3 * samples[0]);
}

}  // namespace
}  // namespace ooc
