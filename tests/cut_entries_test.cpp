// The state's cut entries (shading_layout.glsl): 16-bit entries, two to a word, where the light
// block has at most 16,384 VPLs, else 32-bit words. Both formats hold the same cuts and the same
// occluded flags and are summed in the same order, so they must render the same image exactly,
// with lightcuts and with --exact (whose odd pass sizes are rounded up to even when narrow), in
// core and at a budget tight enough to evict; the narrow states are about half the bytes. And
// --cut-state recomputed (occlusion bits only) renders the same image again, and so do
// VISIBILITYTEST's two invocation orders (a sample per invocation, or a cut entry).
// Cornell box (examples/cornell-box) on lavapipe, 32x32.
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <optional>
#include <string>

#include "ooc/shade/output/image_metrics.h"
#include "ooc/shade/output/image_output.h"
#include "ooc/shade/render/render.h"
#include "small_cornell_archive.h"

namespace ooc {
namespace {

class CutEntries : public testing::SmallCornellArchive {
 protected:
  static nlohmann::json Render(const std::string& name, bool wide, bool exact, std::uint64_t budget,
                               shade::CutState cut_state = shade::CutState::kStored,
                               const std::string& strategy = "auto",
                               std::optional<bool> visibility_per_sample = std::nullopt) {
    shade::RenderOptions o;
    o.visibility_per_sample = visibility_per_sample;
    o.strategy = strategy;
    o.archive = Archive();
    o.output = Dir() / (name + ".exr");
    o.wide_cut_entries = wide;
    o.cut_state = cut_state;
    o.exact = exact;
    o.device_budget = budget;
    return shade::Render(o);
  }
  // 1/8 of the block bytes beside `run`'s reserve, or a quarter above the least budget of
  // `least_of` if that is more: blocks are evicted and reloaded, states allocated and freed.
  static std::uint64_t TightBudget(const nlohmann::json& run, const nlohmann::json& least_of) {
    const std::uint64_t reserve = run["device"]["reserve_bytes"], unique = run["io"]["unique_bytes"];
    const std::uint64_t least = least_of["device"]["min_budget_bytes"];
    return std::max(reserve + unique / 8, least + least / 4);
  }
  static std::vector<float> Image(const std::string& name) {
    return shade::ReadExr((Dir() / (name + ".exr")).string()).rgb;
  }
};

TEST_F(CutEntries, NarrowAndWideRenderTheSameImage) {
  for (bool exact : {false, true}) {
    SCOPED_TRACE(exact ? "exact" : "lightcuts");
    const std::string tag = exact ? "exact" : "cuts";
    const nlohmann::json narrow = Render(tag + "-narrow", false, exact, 0);
    const nlohmann::json wide = Render(tag + "-wide", true, exact, 0);
    const std::uint64_t narrow_states = narrow["graph"]["state_bytes"],
                        wide_states = wide["graph"]["state_bytes"];
    EXPECT_LT(double(narrow_states), 0.6 * double(wide_states)) << "16-bit entries halve the states";
    EXPECT_GT(double(narrow_states), 0.4 * double(wide_states));
    const shade::ImageMetrics m = shade::CompareImages(Image(tag + "-narrow"), Image(tag + "-wide"));
    EXPECT_EQ(m.max_abs, 0.0) << "the same cuts, flags and summation order";
    EXPECT_EQ(m.nonfinite, 0u);

    const std::uint64_t tight = TightBudget(wide, wide);  // the wide states need the most
    const nlohmann::json narrow_tight = Render(tag + "-narrow-tight", false, exact, tight);
    const nlohmann::json wide_tight = Render(tag + "-wide-tight", true, exact, tight);
    EXPECT_GT(narrow_tight["io"]["evictions"].get<std::uint64_t>(), 0u);
    EXPECT_GT(wide_tight["io"]["evictions"].get<std::uint64_t>(), 0u);
    EXPECT_LE(narrow_tight["device"]["peak_bytes"].get<std::uint64_t>(), tight);
    const shade::ImageMetrics t =
        shade::CompareImages(Image(tag + "-narrow-tight"), Image(tag + "-wide-tight"));
    EXPECT_LT(t.relmse, 1e-8) << "the same image up to the submatrices' summation order";
    const shade::ImageMetrics n = shade::CompareImages(Image(tag + "-narrow-tight"), Image(tag + "-narrow"));
    EXPECT_LT(n.relmse, 1e-8);
  }
}

// --cut-state recomputed keeps only the occlusion bits and rebuilds each sample's cut at every
// vertex: the same cuts in the same order, so the same image exactly, with states several times
// smaller; at 1/8 it evicts and still matches.
TEST_F(CutEntries, RecomputedCutsRenderTheSameImage) {
  for (bool exact : {false, true}) {
    SCOPED_TRACE(exact ? "exact" : "lightcuts");
    const std::string tag = exact ? "exact" : "cuts";
    // naive1's order does not depend on the state sizes (auto's choice may), so the two add the
    // submatrices up in the same order.
    const nlohmann::json stored =
        Render(tag + "-stored", false, exact, 0, shade::CutState::kStored, "naive1");
    const nlohmann::json bits =
        Render(tag + "-bits", false, exact, 0, shade::CutState::kRecomputed, "naive1");
    EXPECT_EQ(bits["graph"]["cut_state"], "recomputed");
    const std::uint64_t stored_states = stored["graph"]["state_bytes"],
                        bit_states = bits["graph"]["state_bytes"];
    EXPECT_LT(double(bit_states), 0.5 * double(stored_states));
    const shade::ImageMetrics m = shade::CompareImages(Image(tag + "-bits"), Image(tag + "-stored"));
    EXPECT_EQ(m.max_abs, 0.0) << "every visit rebuilds the same cut";
    EXPECT_EQ(m.nonfinite, 0u);
    // The scratch (the largest pass's cut) is held throughout, in the reserve.
    EXPECT_GT(bits["device"]["reserve_bytes"].get<std::uint64_t>(),
              stored["device"]["reserve_bytes"].get<std::uint64_t>());
    const std::uint64_t tight = TightBudget(bits, stored);
    const nlohmann::json bits_tight =
        Render(tag + "-bits-tight", false, exact, tight, shade::CutState::kRecomputed);
    EXPECT_GT(bits_tight["io"]["evictions"].get<std::uint64_t>(), 0u);
    EXPECT_EQ(bits_tight["io"]["predicted_bytes"], bits_tight["io"]["scheduled_bytes"]);
    const shade::ImageMetrics t = shade::CompareImages(Image(tag + "-bits-tight"), Image(tag + "-stored"));
    EXPECT_LT(t.relmse, 1e-8) << "the same image up to the submatrices' summation order";
  }
}

// VISIBILITYTEST per sample (each invocation loops over its sample's entries; lavapipe's default)
// and per (sample, entry) (the GPUs' default) test the same segments, so the same image
// exactly, with lightcuts and --exact, stored and recomputed cuts.
TEST_F(CutEntries, VisibilityPerSampleAndPerEntryRenderTheSameImage) {
  for (bool exact : {false, true})
    for (shade::CutState state : {shade::CutState::kStored, shade::CutState::kRecomputed}) {
      const std::string tag = std::string(exact ? "exact" : "cuts") + "-" + shade::CutStateName(state);
      SCOPED_TRACE(tag);
      const nlohmann::json a = Render(tag + "-sample", false, exact, 0, state, "naive1", true);
      const nlohmann::json b = Render(tag + "-entry", false, exact, 0, state, "naive1", false);
      EXPECT_EQ(a["kernels"]["visibility_invocations"], "sample");
      EXPECT_EQ(b["kernels"]["visibility_invocations"], "entry");
      EXPECT_EQ(a["work"]["visibility_tests"], b["work"]["visibility_tests"]);
      EXPECT_EQ(a["work"]["bvh_nodes_visited"], b["work"]["bvh_nodes_visited"]);
      const shade::ImageMetrics m = shade::CompareImages(Image(tag + "-sample"), Image(tag + "-entry"));
      EXPECT_EQ(m.max_abs, 0.0) << "the same segments, answers and sums";
      EXPECT_EQ(m.nonfinite, 0u);
    }
}

}  // namespace
}  // namespace ooc
