// A view stores only the sample fields the scene's kernels read. The diffuse Cornell box stores no
// wo (36-byte samples, format 1.1's required feature bit 0) and renders the same image as the same
// view stored with wo; the glossy Cornell box still stores wo, and the wo the decoder rebuilds from
// the eye renders the same glossy image as prep's.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

#include "cornell_test_scenes.h"
#include "ooc/format/archive.h"
#include "ooc/format/inspect.h"
#include "ooc/format/manifest.h"
#include "ooc/format/view_chunk.h"
#include "ooc/prep/build/build.h"
#include "ooc/shade/output/image_metrics.h"
#include "ooc/shade/output/image_output.h"
#include "ooc/shade/render/render.h"

namespace ooc {
namespace {

namespace fs = std::filesystem;

const glm::vec3 kEye(0, 0, 3.9f);

class SampleFieldsTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("ooc_sample_fields_test_" +
            std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()) + "_" +
            std::to_string(::getpid()));
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  fs::path Prep(const fs::path& input, const std::string& name) {
    const prep::BuildOptions o = ooc::testing::CornellOptions(input, dir_ / (name + ".ooc"), 48, 1500, 1);
    prep::Build(o);
    return o.output;
  }
  // The glossy variant of the Cornell box: a specular lobe on the white walls.
  fs::path GlossyScene() { return ooc::testing::WriteGlossyCornellBox(dir_ / "glossy_scene"); }
  std::vector<float> Render(const fs::path& archive, const std::string& name,
                            const std::string& effects = "") {
    shade::RenderOptions o;
    o.archive = archive;
    o.output = dir_ / (name + ".exr");
    o.effects = effects;
    shade::Render(o);
    return shade::ReadExr(o.output.string()).rgb;
  }
  // A copy of `src` (in directory `sub`, with its graph file) whose view chunk is re-encoded
  // with `omitted_fields` (and the eye, when wo is left out): the same view, the other encoding.
  fs::path Reencode(const fs::path& src, const std::string& sub, std::uint32_t omitted_fields) {
    fs::create_directories(dir_ / sub);
    const fs::path dst = dir_ / sub / src.filename();
    const ArchiveReader r = ArchiveReader::Open(src);
    ArchiveWriter w = ArchiveWriter::Create(dst);
    for (std::size_t i = 0; i < r.chunk_count(); ++i) {
      const ChunkEntry& e = r.entry(i);
      std::vector<std::byte> payload = r.ReadChunk(i);
      if (e.kind == ChunkKind::kView) {
        ViewChunk v = DecodeViewChunk(payload, r.Where(i));
        v.omitted_fields = omitted_fields;
        v.eye = {kEye.x, kEye.y, kEye.z};
        payload = EncodeViewChunk(v);
      }
      w.AddChunk(e.kind, e.id, payload, e.item_count, e.bounds);
    }
    if (omitted_fields) w.RequireFeatures(kFeatureViewOmittedFields);
    // The light blocks are copied as they are: their layout's bit goes with them.
    w.RequireFeatures(r.header().required_features & kFeatureCompactLightBlocks);
    w.Finish();
    const std::string graph = ReadManifest(r)["views"][0]["graph_file"].get<std::string>();
    fs::copy_file(src.parent_path() / graph, dst.parent_path() / graph);
    return dst;
  }
  static std::uint64_t ViewPayloadBytes(const fs::path& archive) {
    const ArchiveReader r = ArchiveReader::Open(archive);
    return r.entry(*r.Find(ChunkKind::kView, 0)).payload_bytes;
  }
  fs::path dir_;
};

TEST_F(SampleFieldsTest, DiffuseSceneStoresNoWoAndRendersTheSameImage) {
  const fs::path archive = Prep(fs::path(OOC_SOURCE_DIR) / "examples/cornell-box/scene.obj", "diffuse");
  const ArchiveReader r = ArchiveReader::Open(archive);
  EXPECT_EQ(r.header().version_minor, kArchiveVersionMinor);  // 1.1 or later
  EXPECT_EQ(r.header().required_features, kFeatureViewOmittedFields | kFeatureCompactLightBlocks);
  const std::size_t vi = *r.Find(ChunkKind::kView, 0);
  const ViewChunk view = DecodeViewChunk(r.ReadChunk(vi), r.Where(vi));
  EXPECT_EQ(view.omitted_fields, kViewOmitsWo);
  EXPECT_EQ(view.eye, (std::array<float, 3>{kEye.x, kEye.y, kEye.z}));
  const std::uint64_t n = view.samples.size(), m = view.submatrices.size();
  ASSERT_GT(n, 1000u);
  EXPECT_EQ(r.entry(vi).payload_bytes, (256 + 36 * n + 255) / 256 * 256 + 16 * m);
  // Decoded samples carry a unit wo toward the eye (what the 48-byte GPU struct expects).
  for (const auto& s : view.samples) {
    const double l =
        std::sqrt(double(s.wo[0]) * s.wo[0] + double(s.wo[1]) * s.wo[1] + double(s.wo[2]) * s.wo[2]);
    ASSERT_NEAR(l, 1.0, 1e-6);
    ASSERT_GT(s.wo[2], 0.0f);  // the eye is in front of (z above) every wall point
  }

  const nlohmann::json info = InspectArchive(archive);
  EXPECT_EQ(info["views"][0]["sample_fields"],
            nlohmann::json({"position", "material", "normal", "pixel", "weight"}));
  EXPECT_EQ(info["views"][0]["sample_bytes"], 36);
  EXPECT_EQ(info["format_version"], "1." + std::to_string(kArchiveVersionMinor));

  // The same view with wo stored: 12 B per sample more, and the same image (the diffuse
  // kernels never read wo), as also with the glossy kernels forced on over the rebuilt wo.
  const fs::path full = Reencode(archive, "full", 0);
  const std::uint64_t full_bytes = ViewPayloadBytes(full);
  EXPECT_EQ(full_bytes, (256 + 48 * n + 255) / 256 * 256 + 16 * m);
  EXPECT_GE(full_bytes - r.entry(vi).payload_bytes + 256, 12 * n);
  EXPECT_EQ(ArchiveReader::Open(full).header().required_features, kFeatureCompactLightBlocks);
  const std::vector<float> compact_image = Render(archive, "compact");
  const std::vector<float> full_image = Render(full, "full");
  const shade::ImageMetrics same = shade::CompareImages(compact_image, full_image);
  EXPECT_LE(same.max_abs, 1e-6) << shade::ToJson(same).dump();
  const shade::ImageMetrics forced = shade::CompareImages(Render(archive, "forced", "glossy=on"), full_image);
  EXPECT_LE(forced.max_abs, 1e-6) << shade::ToJson(forced).dump();
  EXPECT_EQ(forced.nonfinite, 0u);
}

TEST_F(SampleFieldsTest, GlossySceneStoresWoAndTheRebuiltWoRendersTheSameImage) {
  const fs::path archive = Prep(GlossyScene(), "glossy");
  const ArchiveReader r = ArchiveReader::Open(archive);
  EXPECT_EQ(r.header().required_features, kFeatureCompactLightBlocks);
  const std::size_t vi = *r.Find(ChunkKind::kView, 0);
  const ViewChunk view = DecodeViewChunk(r.ReadChunk(vi), r.Where(vi));
  EXPECT_EQ(view.omitted_fields, 0u);
  const nlohmann::json info = InspectArchive(archive);
  EXPECT_EQ(info["views"][0]["sample_fields"],
            nlohmann::json({"position", "material", "normal", "pixel", "wo", "weight"}));
  EXPECT_EQ(info["views"][0]["sample_bytes"], 48);
  EXPECT_FALSE(info["views"][0].contains("eye"));

  // prep's wo (the reversed primary ray) and normalize(eye - position) agree to rounding: the
  // reconstruction the encoding without wo relies on.
  const fs::path compact = Reencode(archive, "compact", kViewOmitsWo);
  const ArchiveReader rc = ArchiveReader::Open(compact);
  const ViewChunk rebuilt = DecodeViewChunk(rc.ReadChunk(*rc.Find(ChunkKind::kView, 0)), "compact");
  ASSERT_EQ(rebuilt.samples.size(), view.samples.size());
  double worst = 0;
  for (std::size_t i = 0; i < view.samples.size(); ++i)
    for (int k = 0; k < 3; ++k)
      worst = std::max(worst, double(std::abs(view.samples[i].wo[k] - rebuilt.samples[i].wo[k])));
  EXPECT_LE(worst, 1e-5);
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3g", worst);
  RecordProperty("max_wo_difference", buf);
  const shade::ImageMetrics m = shade::CompareImages(Render(compact, "compact"), Render(archive, "stored"));
  RecordProperty("glossy_metrics", shade::ToJson(m).dump());
  EXPECT_LE(m.relmse, 1e-8) << shade::ToJson(m).dump();
  EXPECT_LE(std::abs(m.mean_rel_bias), 1e-5) << shade::ToJson(m).dump();
  EXPECT_EQ(m.nonfinite, 0u);
}

}  // namespace
}  // namespace ooc
