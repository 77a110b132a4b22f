// The committed golden archive (tests/data/golden.ooc) and graph (tests/data/golden.oocg) still
// read, with the contents they were written with; docs/format.md walks through their bytes.
//
// To regenerate after an intentional format change (keep the old files under a versioned name
// so old archives stay tested):
//   ooc_format_tests --gtest_also_run_disabled_tests --gtest_filter='Golden.DISABLED_Regenerate'
#include <gtest/gtest.h>

#include <cstring>
#include <sstream>

#include "ooc/format/archive.h"
#include "ooc/format/chunks.h"
#include "ooc/format/graph.h"
#include "ooc/format/inspect.h"
#include "ooc/format/manifest.h"
#include "test_data.h"

namespace ooc {
namespace {

const std::filesystem::path kDataDir = std::filesystem::path(OOC_SOURCE_DIR) / "tests" / "data";
const std::filesystem::path kGoldenArchive = kDataDir / "golden.ooc";
const std::filesystem::path kGoldenGraph = kDataDir / "golden.oocg";
// The same archive as format 1.0 wrote it (kept when 1.1 added the view's omitted_fields and
// required feature bit 0), as 1.1 wrote it (kept when 1.2 added the light trees' optional
// leaf_bounce array) and as 1.2 wrote it (kept when 1.3 added the texture chunks and the view's
// texture colours): this reader still reads all three.
const std::filesystem::path kGoldenArchive10 = kDataDir / "golden-1.0.ooc";
const std::filesystem::path kGoldenArchive11 = kDataDir / "golden-1.1.ooc";
const std::filesystem::path kGoldenArchive12 = kDataDir / "golden-1.2.ooc";
// ... and as 1.3 wrote it (kept when 1.4 added shading chunks and appended views).
const std::filesystem::path kGoldenArchive13 = kDataDir / "golden-1.3.ooc";
// ... and as 1.4 wrote it (kept when 1.5 added the compact light blocks).
const std::filesystem::path kGoldenArchive14 = kDataDir / "golden-1.4.ooc";

TEST(Golden, DISABLED_Regenerate) {
  std::filesystem::create_directories(kDataDir);
  test::WriteSmallArchive(kGoldenArchive);
  WriteGraphFile(test::MakeGoldenGraph(), kGoldenGraph);
  SUCCEED() << "wrote " << kGoldenArchive << " and " << kGoldenGraph;
}

TEST(Golden, ArchiveHeaderBytes) {
  ASSERT_TRUE(std::filesystem::exists(kGoldenArchive)) << kGoldenArchive;
  const std::vector<std::byte> b = test::ReadBytes(kGoldenArchive);
  ASSERT_EQ(b.size(), 24936u);  // 5 chunks: index at 24576, 5 x 72 bytes
  EXPECT_EQ(std::memcmp(b.data(), "OOCARCH\0\x01\x00\x05\x00\x05\x00\x00\x00", 16), 0);  // version 1.5
  // Offsets 32 and 40: file size 24936 = 0x6168, index offset 24576 = 0x6000.
  EXPECT_EQ(
      std::memcmp(b.data() + 32, "\x68\x61\x00\x00\x00\x00\x00\x00\x00\x60\x00\x00\x00\x00\x00\x00", 16), 0);
  EXPECT_EQ(std::memcmp(b.data() + 4032, "CHNK\x02\x00\x00\x00", 8), 0);  // first chunk header: materials
}

void ExpectGoldenContents(const std::filesystem::path& path, std::uint16_t minor) {
  ASSERT_TRUE(std::filesystem::exists(path)) << path;
  const ArchiveReader r = ArchiveReader::Open(path);
  EXPECT_EQ(r.header().version_major, 1);
  EXPECT_EQ(r.header().version_minor, minor);
  EXPECT_EQ(r.header().required_features, 0u);
  ASSERT_EQ(r.chunk_count(), 5u);
  struct Want {
    ChunkKind kind;
    std::uint64_t header_offset, payload_bytes, item_count;
  };
  const Want want[] = {{ChunkKind::kMaterials, 4032, 96, 2},
                       {ChunkKind::kGeometry, 8128, 864, 2},
                       {ChunkKind::kLights, 12224, 2344, 3},
                       {ChunkKind::kView, 16320, 19, 16},
                       {ChunkKind::kManifest, 20416, r.entry(4).payload_bytes, 0}};
  for (std::size_t i = 0; i < 5; ++i) {
    EXPECT_EQ(r.entry(i).kind, want[i].kind) << i;
    EXPECT_EQ(r.entry(i).id, 0u) << i;
    EXPECT_EQ(r.entry(i).header_offset(), want[i].header_offset) << i;
    EXPECT_EQ(r.entry(i).payload_bytes, want[i].payload_bytes) << i;
    EXPECT_EQ(r.entry(i).item_count, want[i].item_count) << i;
  }

  const std::vector<layout::Material> mats = DecodeMaterials(r.ReadChunk(0), r.Where(0));
  ASSERT_EQ(mats.size(), 2u);
  EXPECT_EQ(mats[0].diffuse[0], 0.8f);
  EXPECT_EQ(mats[1].flags, layout::kMaterialEmissive);
  EXPECT_EQ(mats[1].emission[0], 17.0f);

  const GeometryChunk g = DecodeGeometryChunk(r.ReadChunk(1), r.Where(1));
  ASSERT_EQ(g.triangles.size(), 2u);
  EXPECT_EQ(g.nodes.size(), 1u);
  EXPECT_EQ(g.refs, (std::vector<std::uint32_t>{0, 1, 0}));
  EXPECT_EQ(g.nodes[0].count[0], 3u);
  EXPECT_EQ(g.nodes[0].child[1], layout::kInvalidIndex);
  EXPECT_EQ(g.triangles[1].v1[0], 2.0f);
  EXPECT_EQ(g.triangles[1].v2[2], 0.5f);
  EXPECT_EQ(g.triangles[1].prim_id, 1001u);
  EXPECT_EQ(g.triangles[0].flags, layout::kTriangleEmissive);
  EXPECT_EQ(g.bounds.hi[0], 2.0f);
  EXPECT_EQ(r.entry(1).bounds, g.bounds);

  const LightTree t = DecodeLightTree(r.ReadChunk(2), r.Where(2));
  EXPECT_EQ(t.leaf_count(), 3u);
  EXPECT_FALSE(t.has_leaf_bounce());  // the golden tree has none: its bytes are 1.1's
  EXPECT_EQ(t.internal_count(), 2u);
  EXPECT_EQ(t.root, 0u);
  EXPECT_EQ(t.node_children,
            (std::vector<std::uint32_t>{LightLeafRef(0), 1, LightLeafRef(1), LightLeafRef(2)}));
  EXPECT_EQ(t.node_energy[0], 1.0f + 2.0f + 3.0f);
  EXPECT_EQ(t.leaf_position[3 * 2], 2.0f);

  const std::vector<std::byte> view = r.ReadChunk(3);
  EXPECT_EQ(std::string(reinterpret_cast<const char*>(view.data()), view.size()), "opaque view payload");

  const nlohmann::json m = ReadManifest(r);
  EXPECT_EQ(m["views"][0]["name"], "main");
  EXPECT_EQ(m["views"][0]["resolution"], nlohmann::json({4, 4}));
  EXPECT_EQ(m["scene"]["triangles"], 2);
  // The typed reader: the golden view has no "empty_mesh_block" (and no camera).
  const std::vector<ManifestView> views = ManifestViews(m);
  ASSERT_EQ(views.size(), 1u);
  EXPECT_EQ(views[0].name, "main");
  EXPECT_EQ(views[0].width, 4u);
  EXPECT_EQ(views[0].spp, 1u);
  EXPECT_EQ(views[0].light_blocks, 2u);
  EXPECT_EQ(views[0].view_chunk, 0u);
  EXPECT_EQ(views[0].graph_file, "golden.oocg");
  EXPECT_FALSE(views[0].empty_mesh_block);
  EXPECT_FALSE(views[0].camera);
}

TEST(Golden, ArchiveReadsWithExpectedContents) { ExpectGoldenContents(kGoldenArchive, 5); }

// An older file differs from the current one only in the version and the header checksum.
void ExpectOnlyVersionDiffers(const std::filesystem::path& older) {
  std::vector<std::byte> old_bytes = test::ReadBytes(older), new_bytes = test::ReadBytes(kGoldenArchive);
  ASSERT_EQ(old_bytes.size(), new_bytes.size());
  EXPECT_NE(old_bytes[10], new_bytes[10]);  // version_minor
  for (std::size_t i = 56; i < 64; ++i) old_bytes[i] = new_bytes[i];
  old_bytes[10] = new_bytes[10];
  EXPECT_EQ(old_bytes, new_bytes);
}

TEST(Golden, FormatOnePointZeroArchiveStillReads) {
  ExpectGoldenContents(kGoldenArchive10, 0);
  ExpectOnlyVersionDiffers(kGoldenArchive10);
}

TEST(Golden, FormatOnePointOneArchiveStillReads) {
  ExpectGoldenContents(kGoldenArchive11, 1);
  ExpectOnlyVersionDiffers(kGoldenArchive11);
}

TEST(Golden, FormatOnePointTwoArchiveStillReads) {
  ExpectGoldenContents(kGoldenArchive12, 2);
  ExpectOnlyVersionDiffers(kGoldenArchive12);
}

TEST(Golden, FormatOnePointThreeArchiveStillReads) {
  ExpectGoldenContents(kGoldenArchive13, 3);
  ExpectOnlyVersionDiffers(kGoldenArchive13);
}

TEST(Golden, FormatOnePointFourArchiveStillReads) {
  ExpectGoldenContents(kGoldenArchive14, 4);
  ExpectOnlyVersionDiffers(kGoldenArchive14);
}

TEST(Golden, WriterStillProducesTheSameBytes) {
  test::TempDir dir;
  test::WriteSmallArchive(dir / "again.ooc");
  EXPECT_EQ(test::ReadBytes(dir / "again.ooc"), test::ReadBytes(kGoldenArchive))
      << "the archive writer's output changed: if intended, bump the format version and regenerate";
  EXPECT_EQ(EncodeGraphFile(test::MakeGoldenGraph()), test::ReadBytes(kGoldenGraph));
}

TEST(Golden, GraphReadsWithExpectedContents) {
  const Graph g = ReadGraphFile(kGoldenGraph);
  EXPECT_EQ(g.submatrix_count, 2u);
  EXPECT_EQ(g.mesh_block_count, 1u);
  EXPECT_EQ(g.submatrix_data, (std::vector<std::uint32_t>{0, 8192}));
  EXPECT_EQ(g.submatrix_index, (std::vector<std::uint64_t>{0, 1, 2}));
  EXPECT_EQ(g.mesh_data, (std::vector<std::uint32_t>{0, 8192}));
  EXPECT_EQ(g.mesh_index, (std::vector<std::uint64_t>{0, 2}));
  EXPECT_EQ(std::filesystem::file_size(kGoldenGraph), 64u + 24 + 8 + 16 + 8);
}

TEST(Golden, EveryTruncatedPrefixOfTheGoldenFilesIsRejected) {
  const std::vector<std::byte> a = test::ReadBytes(kGoldenArchive);
  for (std::size_t n = 0; n < a.size(); n += 1)
    EXPECT_THROW(ArchiveReader::FromMemory(std::span(a.data(), n)), Error) << n;
  const std::vector<std::byte> g = test::ReadBytes(kGoldenGraph);
  for (std::size_t n = 0; n < g.size(); ++n)
    EXPECT_THROW(GraphFromMemory(std::span(g.data(), n)), Error) << n;
}

TEST(Inspect, GoldenArchive) {
  const nlohmann::json info = InspectArchive(kGoldenArchive);
  EXPECT_EQ(info["archive_bytes"], 24936);
  EXPECT_EQ(info["format_version"], "1.5");
  EXPECT_EQ(info["chunks"], 5);
  EXPECT_EQ(info["geometry"]["triangles"], 2);
  EXPECT_EQ(info["geometry"]["chunks"], 1);
  EXPECT_EQ(info["geometry"]["bounds"]["lo"], nlohmann::json({0.0, 0.0, 0.0}));
  EXPECT_EQ(info["geometry"]["bounds"]["hi"], nlohmann::json({2.0, 1.0, 0.5}));
  EXPECT_EQ(info["lights"]["vpls"], 3);
  EXPECT_EQ(info["lights"]["chunks"], 1);
  EXPECT_EQ(info["materials"], 2);
  ASSERT_EQ(info["views"].size(), 1u);
  const nlohmann::json& v = info["views"][0];
  EXPECT_EQ(v["name"], "main");
  EXPECT_EQ(v["resolution"], nlohmann::json({4, 4}));
  EXPECT_EQ(v["samples"], 16);
  EXPECT_EQ(v["submatrices"], 2);
  EXPECT_EQ(v["mesh_blocks"], 1);
  EXPECT_EQ(v["light_blocks"], 2);
  EXPECT_EQ(v["vertices"], 2);
  // The golden view payload is opaque bytes (it tests the container only): no sample fields.
  EXPECT_TRUE(v["sample_fields"].is_null());
  EXPECT_NE(v["sample_fields_error"].get<std::string>().find("view"), std::string::npos);
  EXPECT_EQ(info["chunks_by_kind"]["lights"]["payload_bytes"], 2344);
  EXPECT_EQ(info["chunks_by_kind"]["view"]["items"], 16);
  EXPECT_EQ(info["scene"]["source"], "golden");

  std::ostringstream text;
  PrintInspect(info, text);
  const std::string s = text.str();
  for (const char* part :
       {"2 triangles in 1 chunk", "3 VPLs in 1 chunk", "main: 4x4, 16 samples, 2 submatrices", "format 1.5",
        "geometry", "manifest", "sample fields unknown"})
    EXPECT_NE(s.find(part), std::string::npos) << part << "\n" << s;
}

TEST(Inspect, MissingArchiveIsBadInput) {
  test::ExpectError([] { InspectArchive("/nonexistent/a.ooc"); }, ExitCode::kBadInput,
                    {"/nonexistent/a.ooc"});
}

}  // namespace
}  // namespace ooc
