// The AOV outputs: `ooc-shade render --aovs` writes the RGB layers direct (light from bounce-0
// VPLs: on emitters, punctual lights), indirect (bounce >= 1 VPLs) and emission (the emitters the
// camera sees), beside cut_size. direct + indirect + emission is the beauty image; the split
// comes from the light trees' leaf_bounce (format 1.2), and an archive without it renders the
// same image with no split layers. Cornell box (examples/cornell-box) on lavapipe, 48x48.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "cornell_test_scenes.h"
#include "ooc/format/archive.h"
#include "ooc/format/chunks.h"
#include "ooc/format/manifest.h"
#include "ooc/format/view_chunk.h"
#include "ooc/prep/build/build.h"
#include "ooc/shade/output/image_output.h"
#include "ooc/shade/render/render.h"

namespace ooc {
namespace {

namespace fs = std::filesystem;

constexpr std::uint32_t kSize = 48;
constexpr std::size_t kPixels = std::size_t(kSize) * kSize;

struct Layers {
  std::vector<std::string> names;
  std::vector<float> rgb;
  // direct, indirect, emission: 3 planes each (R, G, B), empty when the file has none.
  std::vector<float> plane[3][3];
  bool has_split() const { return !plane[0][0].empty(); }
  float at(int layer, int c, std::size_t p) const { return plane[layer][c][p]; }
};

class AovTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new fs::path(fs::temp_directory_path() / ("ooc_aovs_test_" + std::to_string(::getpid())));
    fs::remove_all(*dir_);
    fs::create_directories(*dir_);
  }
  static void TearDownTestSuite() {
    std::error_code ec;
    fs::remove_all(*dir_, ec);
    delete dir_;
  }

  // Preps `input` once per name (the suite shares the archives).
  static fs::path Prep(const std::string& name, std::uint32_t bounces, const fs::path& input = kCornellBox(),
                       std::uint64_t vpls = 4000) {
    const fs::path out = *dir_ / name / (name + ".ooc");
    if (fs::exists(out)) return out;
    fs::create_directories(out.parent_path());
    prep::Build(ooc::testing::CornellOptions(input, out, kSize, vpls, bounces));
    return out;
  }
  static fs::path kCornellBox() { return ooc::testing::CornellBoxScene(); }

  static nlohmann::json Render(const fs::path& archive, const std::string& name, bool exact = false,
                               const std::string& effects = "") {
    shade::RenderOptions o;
    o.archive = archive;
    o.output = *dir_ / (name + ".exr");
    o.aovs = true;
    o.exact = exact;
    o.effects = effects;
    return shade::Render(o);
  }
  static Layers Read(const std::string& name) {
    const std::string path = (*dir_ / (name + ".exr")).string();
    const shade::ExrImage image = shade::ReadExr(path);
    Layers l;
    l.names = image.channel_names;
    l.rgb = image.rgb;
    const char* layer[3] = {"direct", "indirect", "emission"};
    if (std::find(l.names.begin(), l.names.end(), "direct.R") == l.names.end()) return l;
    for (int k = 0; k < 3; ++k)
      for (int c = 0; c < 3; ++c)
        l.plane[k][c] = shade::ReadExrChannel(path, std::string(layer[k]) + "." + "RGB"[c]);
    return l;
  }

  // direct + indirect + emission == R, G, B within float summation tolerance (1e-4 relative).
  static void ExpectLayersSumToBeauty(const Layers& l) {
    ASSERT_TRUE(l.has_split());
    std::size_t checked = 0;
    for (std::size_t p = 0; p < kPixels; ++p)
      for (int c = 0; c < 3; ++c) {
        const float sum = l.at(0, c, p) + l.at(1, c, p) + l.at(2, c, p), beauty = l.rgb[3 * p + c];
        ASSERT_NEAR(sum, beauty, 1e-4f * std::fabs(beauty) + 1e-7f) << "pixel " << p << " channel " << c;
        ++checked;
      }
    EXPECT_EQ(checked, 3 * kPixels);
  }

  // Pixels whose (single) sample lies on the ceiling (y = 1, facing down, not the light) and
  // on the floor (y = -1): the ceiling sees no direct light (the light is in its plane, facing
  // away), only bounce light; the floor sees the light.
  static void CeilingAndFloorPixels(const fs::path& archive, std::vector<std::uint32_t>* ceiling,
                                    std::vector<std::uint32_t>* floor) {
    const ArchiveReader r = ArchiveReader::Open(archive);
    const std::size_t vi = *r.Find(ChunkKind::kView, 0);
    const ViewChunk view = DecodeViewChunk(r.ReadChunk(vi), r.Where(vi));
    const std::vector<layout::Material> mats =
        DecodeMaterials(r.ReadChunk(ChunkKind::kMaterials, 0), "materials");
    for (const layout::SurfaceSample& s : view.samples) {
      if (mats[s.material & layout::kSampleMaterialMask].flags & layout::kMaterialEmissive) continue;
      if (s.position[1] > 0.999f && s.normal[1] < -0.99f) ceiling->push_back(s.pixel);
      if (s.position[1] < -0.999f && s.normal[1] > 0.99f) floor->push_back(s.pixel);
    }
  }

  // The ceiling/floor checks of the brief: indirect > 0 where a surface sees only bounce light,
  // direct == 0 where the light cannot reach (exactly: every such estimate is 0).
  static void ExpectCeilingIndirectOnlyFloorDirect(const fs::path& archive, const Layers& l) {
    std::vector<std::uint32_t> ceiling, floor;
    CeilingAndFloorPixels(archive, &ceiling, &floor);
    ASSERT_GT(ceiling.size(), 50u);
    ASSERT_GT(floor.size(), 50u);
    double ceiling_indirect = 0;
    for (std::uint32_t p : ceiling) {
      for (int c = 0; c < 3; ++c)
        ASSERT_EQ(l.at(0, c, p), 0.0f) << "ceiling pixel " << p << " has direct light";
      ceiling_indirect += l.at(1, 1, p);
    }
    EXPECT_GT(ceiling_indirect / double(ceiling.size()), 1e-3) << "the ceiling is lit by bounce light";
    std::size_t lit = 0;
    for (std::uint32_t p : floor) lit += l.at(0, 1, p) > 0.0f;
    EXPECT_GT(lit, floor.size() * 3 / 4) << "most of the floor sees the light";
  }

  static fs::path* dir_;
};
fs::path* AovTest::dir_ = nullptr;

TEST_F(AovTest, LightcutsLayersSplitTheBeautyImage) {
  const fs::path archive = Prep("b1", 1);
  Render(archive, "b1");
  const Layers l = Read("b1");
  for (const char* name : {"R", "G", "B", "cut_size", "direct.R", "direct.G", "direct.B", "indirect.R",
                           "indirect.G", "indirect.B", "emission.R", "emission.G", "emission.B"})
    EXPECT_NE(std::find(l.names.begin(), l.names.end(), name), l.names.end()) << name;
  ExpectLayersSumToBeauty(l);
  ExpectCeilingIndirectOnlyFloorDirect(archive, l);
  // The camera sees the light: emission there, and only there (every other pixel has none).
  std::size_t emitting = 0;
  for (std::size_t p = 0; p < kPixels; ++p) emitting += l.at(2, 0, p) > 0.0f;
  EXPECT_GT(emitting, 5u);
  EXPECT_LT(emitting, kPixels / 10);
  // Both parts matter in the Cornell box: direct carries most, indirect a real share.
  double direct = 0, indirect = 0;
  for (std::size_t p = 0; p < kPixels; ++p) direct += l.at(0, 1, p), indirect += l.at(1, 1, p);
  EXPECT_GT(indirect, 0.1 * direct);
  EXPECT_LT(indirect, direct);
}

TEST_F(AovTest, ExactSplitIsPerVpl) {
  const fs::path archive = Prep("b1_small", 1, kCornellBox(), 1500);  // --exact shades every VPL
  Render(archive, "b1_exact", /*exact=*/true);
  const Layers l = Read("b1_exact");
  ExpectLayersSumToBeauty(l);
  ExpectCeilingIndirectOnlyFloorDirect(archive, l);
  // Lightcuts attribute a cluster by its representative VPL's bounce: over the image the split
  // stays close to the exact one (measured: see the README's AOV section).
  Render(archive, "b1_cuts");
  const Layers cuts = Read("b1_cuts");
  for (int layer = 0; layer < 2; ++layer) {
    double exact_sum = 0, cuts_sum = 0;
    for (std::size_t p = 0; p < kPixels; ++p)
      for (int c = 0; c < 3; ++c) exact_sum += l.at(layer, c, p), cuts_sum += cuts.at(layer, c, p);
    const double rel = cuts_sum / exact_sum - 1.0;
    std::printf("AOV %s: exact %.6g, lightcuts %.6g, relative difference %+.4f\n",
                layer ? "indirect" : "direct", exact_sum, cuts_sum, rel);
    EXPECT_LT(std::fabs(rel), 0.05) << (layer ? "indirect" : "direct");
  }
}

TEST_F(AovTest, NoBouncesMeansNoIndirectLight) {
  const fs::path archive = Prep("b0", 0);
  Render(archive, "b0");
  const Layers l = Read("b0");
  ExpectLayersSumToBeauty(l);
  double direct = 0;
  for (std::size_t p = 0; p < kPixels; ++p)
    for (int c = 0; c < 3; ++c) {
      ASSERT_EQ(l.at(1, c, p), 0.0f) << "pixel " << p;
      direct += l.at(0, c, p);
    }
  EXPECT_GT(direct, 1.0);
}

// The glossy kernel variant splits the same way (a specular lobe on the white walls).
TEST_F(AovTest, GlossyVariantSplitsToo) {
  const fs::path archive = Prep("glossy", 1, ooc::testing::WriteGlossyCornellBox(*dir_ / "glossy_scene"));
  const nlohmann::json stats = Render(archive, "glossy");
  EXPECT_EQ(stats["kernels"]["variant"], "glossy");
  const Layers l = Read("glossy");
  ExpectLayersSumToBeauty(l);
  ExpectCeilingIndirectOnlyFloorDirect(archive, l);
}

// The error_bound layer bounds each pixel's lightcut error: |luminance - its --exact luminance|
// (the same VPLs) is at most the layer's value, up to float rounding (1e-4 relative), on every
// pixel, at a coarse --error (0.2, so the bounds are far from zero) and the default. Scenes: the
// Cornell box with one bounce, its glossy variant, and ../shared's measured Cornell box (skipped
// where absent), 1500 VPLs each so --exact stays cheap.
struct ErrorBoundCase {
  const char* name;
  bool glossy = false, measured = false;
};
class ErrorBoundTest : public AovTest, public ::testing::WithParamInterface<ErrorBoundCase> {};

TEST_P(ErrorBoundTest, DifferenceToExactIsBelowTheBoundOnEveryPixel) {
  const ErrorBoundCase& c = GetParam();
  fs::path archive;
  if (c.measured) {
    const fs::path scene = fs::path(OOC_SHARED_DIR) / "scenes/cornell-box-measured/scene.obj";
    if (!fs::exists(scene)) GTEST_SKIP() << scene << " is absent";
    archive = *dir_ / c.name / (std::string(c.name) + ".ooc");
    fs::create_directories(archive.parent_path());
    prep::BuildOptions o = ooc::testing::CornellOptions(scene, archive, kSize, 1500, 0);
    o.camera.eye = glm::vec3(278, 273, -800);
    o.camera.target = glm::vec3(278, 273, -799);
    o.camera.fov_axis = prep::FovAxis::kY;
    prep::Build(o);
  } else {
    archive = c.glossy
                  ? Prep("glossy_small", 1, ooc::testing::WriteGlossyCornellBox(*dir_ / "glossy_scene"), 1500)
                  : Prep("b1_small", 1, kCornellBox(), 1500);
  }
  const std::string base = std::string("bound_") + c.name;
  const nlohmann::json exact_stats = Render(archive, base + "_exact", /*exact=*/true);
  const std::string exact_path = (*dir_ / (base + "_exact.exr")).string();
  const std::vector<float> exact = shade::ReadExr(exact_path).rgb;
  for (float v : shade::ReadExrChannel(exact_path, "error_bound"))
    ASSERT_EQ(v, 0.0f) << "--exact has no error";
  auto luminance = [](const std::vector<float>& rgb, std::size_t p) {
    return 0.2126 * rgb[3 * p] + 0.7152 * rgb[3 * p + 1] + 0.0722 * rgb[3 * p + 2];
  };
  for (const double error : {0.2, 0.01}) {
    shade::RenderOptions o;
    o.archive = archive;
    o.output = *dir_ / (base + "_cuts.exr");
    o.aovs = true;
    o.error = float(error);
    const nlohmann::json stats = shade::Render(o);
    const std::vector<float> cuts = shade::ReadExr(o.output.string()).rgb;
    const std::vector<float> bound = shade::ReadExrChannel(o.output.string(), "error_bound");
    std::vector<float> emission[3];
    for (int k = 0; k < 3; ++k)
      emission[k] = shade::ReadExrChannel(o.output.string(), std::string("emission.") + "RGB"[k]);
    double bound_sum = 0, lum_sum = 0, worst = 0, diff_sum = 0;
    for (std::size_t p = 0; p < kPixels; ++p) {
      const double le = luminance(exact, p), diff = std::fabs(luminance(cuts, p) - le);
      ASSERT_LE(diff, bound[p] + 1e-4 * le + 1e-7)
          << c.name << " --error " << error << ": pixel " << p << " exact " << le << " bound " << bound[p];
      bound_sum += bound[p];
      // The stats' fraction is over the shaded luminance: the image less the emitters seen.
      lum_sum +=
          luminance(cuts, p) - (0.2126 * emission[0][p] + 0.7152 * emission[1][p] + 0.0722 * emission[2][p]);
      diff_sum += diff;
      if (bound[p] > 0) worst = std::max(worst, diff / bound[p]);
    }
    std::printf("%s --error %.2f: mean |lightcut - exact| %.3g, mean bound %.3g, worst ratio %.3f\n", c.name,
                error, diff_sum / kPixels, bound_sum / kPixels, worst);
    EXPECT_GT(diff_sum, 0.0) << "the lightcut differs from --exact somewhere";
    EXPECT_GT(bound_sum, diff_sum) << "the bound is not trivially met";
    ASSERT_TRUE(stats["lightcuts"]["error_bound_fraction"].is_number());
    EXPECT_NEAR(stats["lightcuts"]["error_bound_fraction"].get<double>(), bound_sum / lum_sum,
                1e-3 * bound_sum / lum_sum);
  }
  EXPECT_TRUE(exact_stats["lightcuts"]["error_bound_fraction"].get<double>() == 0.0);
}

INSTANTIATE_TEST_SUITE_P(Scenes, ErrorBoundTest,
                         ::testing::Values(ErrorBoundCase{"cornell"}, ErrorBoundCase{"glossy", true},
                                           ErrorBoundCase{"measured", false, true}),
                         [](const auto& info) { return std::string(info.param.name); });

// An archive whose light blocks carry no leaf_bounce (as before format 1.2) renders the same
// image, with cut_size but no direct / indirect / emission layers.
TEST_F(AovTest, ArchiveWithoutBouncesRendersTheSameImageWithoutSplitLayers) {
  const fs::path src = Prep("b1", 1);
  const fs::path dst = *dir_ / "old" / "old.ooc";
  fs::create_directories(dst.parent_path());
  {
    const ArchiveReader r = ArchiveReader::Open(src);
    ArchiveWriter w = ArchiveWriter::Create(dst);
    std::size_t stripped = 0;
    for (std::size_t i = 0; i < r.chunk_count(); ++i) {
      const ChunkEntry& e = r.entry(i);
      std::vector<std::byte> payload = r.ReadChunk(i);
      if (e.kind == ChunkKind::kLightBlock || e.kind == ChunkKind::kLights) {
        LightTree t = DecodeLightTree(payload, r.Where(i));
        ASSERT_TRUE(t.has_leaf_bounce());
        layout::LightTreeHeader h = DecodeLightTreeHeader(payload, r.Where(i));
        if (h.flags & layout::kLightTreeCompact) {
          // A compact block (format 1.5) without its indirect bits: the flag and offset cleared,
          // every other byte as it was (a re-encoding would round the decoded values again).
          h.flags &= ~layout::kLightTreeLeafBounce;
          h.leaf_bounce_offset = 0;
          std::memcpy(payload.data(), &h, sizeof h);
        } else {
          t.leaf_bounce.clear();
          payload = EncodeLightTree(t);
        }
        ++stripped;
      }
      w.AddChunk(e.kind, e.id, payload, e.item_count, e.bounds);
    }
    ASSERT_GT(stripped, 1u);
    w.RequireFeatures(r.header().required_features);
    w.Finish();
    const std::string graph = ReadManifest(r)["views"][0]["graph_file"].get<std::string>();
    fs::copy_file(src.parent_path() / graph, dst.parent_path() / graph);
  }
  Render(src, "with_bounces");
  Render(dst, "without_bounces");
  const Layers with = Read("with_bounces"), without = Read("without_bounces");
  EXPECT_FALSE(without.has_split());
  EXPECT_NE(std::find(without.names.begin(), without.names.end(), "cut_size"), without.names.end());
  EXPECT_EQ(std::count_if(without.names.begin(), without.names.end(),
                          [](const std::string& n) { return n.find('.') != std::string::npos; }),
            0);
  EXPECT_EQ(without.rgb, with.rgb);
}

}  // namespace
}  // namespace ooc
