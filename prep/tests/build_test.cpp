// Tests of `ooc-prep build` end to end (build.h, Algorithm 1 of the paper): the archive it writes
// for the Cornell box with chunk sizes small enough for more than one chunk of each kind and
// more than one submatrix, the consistency of every part (graph, light blocks, mesh blocks,
// view chunk, the submatrices tiling the light transport matrix), the failure paths (no file at
// the output path, no temporary files), the --json summary and determinism.
#include "ooc/prep/build/build.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
#include <set>
#include <string>
#include <vector>

#include "ooc/format/archive.h"
#include "ooc/format/chunks.h"
#include "ooc/format/error.h"
#include "ooc/format/graph.h"
#include "ooc/format/inspect.h"
#include "ooc/format/manifest.h"
#include "ooc/format/view_chunk.h"

namespace ooc::prep {
namespace {

namespace fs = std::filesystem;

const fs::path kCornellBox = fs::path(OOC_SOURCE_DIR) / "examples/cornell-box/scene.obj";

// File names in `dir`, to check that nothing but the expected files is left.
std::set<std::string> Listing(const fs::path& dir) {
  std::set<std::string> names;
  for (const auto& e : fs::directory_iterator(dir)) names.insert(e.path().filename().string());
  return names;
}

// A fresh directory per test, removed afterwards.
class BuildTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::path(::testing::TempDir()) /
           ("ooc_build_test_" + std::to_string(::getpid()) + "_" + info->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override {
    std::error_code ec;
    fs::remove_all(dir_, ec);
  }
  fs::path dir_;
};

// The README's camera for the Cornell box, small chunk sizes and a small device budget so that
// every kind of chunk comes out several times: 36 triangles in chunks of 4, ~4000 VPLs in chunks
// of 500, 64x64x2 samples (~2.3 MiB of sample state) against a 256 KiB budget.
BuildOptions CornellOptions(const fs::path& output) {
  BuildOptions o;
  o.input = kCornellBox;
  o.output = output;
  o.camera.eye = glm::vec3(0, 0, 3.9f);
  o.camera.target = glm::vec3(0, 0, 2.9f);
  o.camera.up = glm::vec3(0, 1, 0);
  o.camera.fov_deg = 39.3077f;
  o.camera.fov_axis = FovAxis::kSmaller;
  o.width = 64;
  o.height = 64;
  o.spp = 2;
  o.vpls = 4000;
  o.bounces = 1;
  o.chunk_triangles = 4;
  o.chunk_vpls = 500;
  o.device_budget = 256ull << 10;
  o.host_budget = 64ull << 20;
  return o;
}

fs::path GraphPath(const fs::path& archive, const std::string& view = "main") {
  fs::path p = archive;
  p += "." + view + ".oocg";
  return p;
}

std::vector<char> ReadBytes(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  return std::vector<char>(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

// A VPL's identity: its position, normal and energy, bit for bit (light blocks copy them).
// A VPL by its position: the one field a compact light block (format 1.5) stores exactly, its
// energy and normal rounded (docs/format.md §1.9.1).
using VplKey = std::array<float, 3>;
VplKey Vpl(const LightTree& t, std::uint32_t leaf) {
  VplKey k;
  for (int i = 0; i < 3; ++i) k[i] = t.leaf_position[3 * leaf + i];
  return k;
}

// Builds the Cornell box once for the whole suite (~1 s) and keeps the archive for the
// consistency tests below.
class CornellArchive : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new fs::path(fs::path(::testing::TempDir()) /
                        ("ooc_build_test_" + std::to_string(::getpid()) + "_cornell"));
    fs::remove_all(*dir_);
    fs::create_directories(*dir_);
    archive_ = new fs::path(*dir_ / "cb.ooc");
    summary_ = new nlohmann::json(Build(CornellOptions(*archive_)));
  }
  static void TearDownTestSuite() {
    std::error_code ec;
    fs::remove_all(*dir_, ec);
    delete dir_;
    delete archive_;
    delete summary_;
  }
  static fs::path* dir_;
  static fs::path* archive_;
  static nlohmann::json* summary_;
};
fs::path* CornellArchive::dir_ = nullptr;
fs::path* CornellArchive::archive_ = nullptr;
nlohmann::json* CornellArchive::summary_ = nullptr;

TEST_F(CornellArchive, InspectShowsSeveralChunksOfEachKindAndSeveralSubmatrices) {
  const nlohmann::json info = InspectArchive(*archive_);
  // A view without wo needs format 1.1; 1.2 adds leaf_bounce, 1.3 the texture chunks, 1.4 the
  // shading chunks.
  EXPECT_EQ(info["format_version"], "1." + std::to_string(kArchiveVersionMinor));
  EXPECT_EQ(info["textures"]["images"], 0);  // an untextured scene writes none
  EXPECT_EQ(info["geometry"]["triangles"].get<std::uint64_t>(), 36u);
  EXPECT_EQ(info["geometry"]["chunks"].get<std::uint64_t>(), 9u);  // ceil(36 / 4)
  EXPECT_GT(info["lights"]["chunks"].get<std::uint64_t>(), 1u);
  // --vpls is a target (paths are sized from a pilot run), not an exact count.
  EXPECT_NEAR(double(info["lights"]["vpls"].get<std::uint64_t>()), 4000.0, 200.0);
  EXPECT_EQ(info["lights"]["vpls"], (*summary_)["lights"]["vpls"]);
  ASSERT_EQ(info["views"].size(), 1u);
  const nlohmann::json& v = info["views"][0];
  EXPECT_EQ(v["name"], "main");
  EXPECT_EQ(v["resolution"], nlohmann::json::array({64, 64}));
  EXPECT_GT(v["submatrices"].get<std::uint64_t>(), 1u);
  EXPECT_GT(v["light_blocks"].get<std::uint64_t>(), 1u);
  EXPECT_GT(v["mesh_blocks"].get<std::uint64_t>(), 1u);
  EXPECT_GE(v["vertices"].get<std::uint64_t>(), v["submatrices"].get<std::uint64_t>());
  for (const char* kind : {"manifest", "materials", "geometry", "lights", "top_level_bvh",
                           "top_level_light_tree", "view", "mesh_block", "light_block"})
    EXPECT_TRUE(info["chunks_by_kind"].contains(kind)) << kind;
  EXPECT_EQ(info["chunks_by_kind"]["light_block"]["chunks"], v["light_blocks"]);
  EXPECT_EQ(info["chunks_by_kind"]["mesh_block"]["chunks"], v["mesh_blocks"]);
  EXPECT_EQ(info["archive_bytes"].get<std::uint64_t>(), fs::file_size(*archive_));
}

TEST_F(CornellArchive, NoTemporaryFilesAfterSuccess) {
  EXPECT_EQ(Listing(*dir_), (std::set<std::string>{"cb.ooc", "cb.ooc.main.oocg"}));
}

// The graph file round-trips and agrees with the view chunk and the mesh blocks; the light blocks
// decode and match their submatrices; the mesh blocks name existing geometry chunks.
TEST_F(CornellArchive, GraphLightBlocksAndMeshBlocksAreConsistent) {
  const ArchiveReader archive = ArchiveReader::Open(*archive_);
  const nlohmann::json manifest = ReadManifest(archive);
  const nlohmann::json& mv = manifest["views"][0];
  const ViewChunk view = DecodeViewChunk(archive.ReadChunk(ChunkKind::kView, 0), "view");
  const Graph graph = ReadGraphFile(GraphPath(*archive_));

  const auto geometry = archive.FindAll(ChunkKind::kGeometry);
  const auto mesh_blocks = archive.FindAll(ChunkKind::kMeshBlock);
  const auto light_blocks = archive.FindAll(ChunkKind::kLightBlock);
  ASSERT_EQ(view.submatrices.size(), mv["submatrices"].get<std::size_t>());
  ASSERT_EQ(graph.submatrix_count, view.submatrices.size());
  ASSERT_EQ(graph.mesh_block_count, mesh_blocks.size());
  ASSERT_EQ(graph.vertex_count(), mv["vertices"].get<std::uint64_t>());
  ASSERT_EQ(light_blocks.size(), mv["light_blocks"].get<std::size_t>());

  // Round trip: encoding what was read gives the file's bytes again.
  const std::vector<std::byte> encoded = EncodeGraphFile(graph);
  const std::vector<char> on_disk = ReadBytes(GraphPath(*archive_));
  ASSERT_EQ(encoded.size(), on_disk.size());
  EXPECT_EQ(std::memcmp(encoded.data(), on_disk.data(), on_disk.size()), 0);

  // Mesh blocks: decode (chunk ids < geometry chunk count), each id an existing geometry chunk,
  // no chunk in two blocks; only the one empty block (the manifest's) has no chunks.
  std::vector<MeshBlock> blocks(mesh_blocks.size());
  std::set<std::uint32_t> used_chunks;
  for (std::uint32_t b = 0; b < blocks.size(); ++b) {
    const auto i = archive.Find(ChunkKind::kMeshBlock, b);
    ASSERT_TRUE(i.has_value()) << "mesh block " << b;
    blocks[b] = DecodeMeshBlock(archive.ReadChunk(*i), std::uint32_t(geometry.size()), archive.Where(*i));
    EXPECT_EQ(archive.entry(*i).item_count, blocks[b].chunks.size());
    for (std::uint32_t c : blocks[b].chunks) {
      EXPECT_TRUE(archive.Find(ChunkKind::kGeometry, c).has_value()) << "mesh block " << b << " chunk " << c;
      EXPECT_TRUE(used_chunks.insert(c).second) << "chunk " << c << " in two mesh blocks";
    }
    if (blocks[b].chunks.empty()) {
      EXPECT_EQ(mv["empty_mesh_block"], b);
    }
  }

  // Both orderings: every vertex of submatrix s names s and appears in its mesh block's list.
  std::uint64_t from_submatrices = 0, from_mesh_blocks = 0;
  for (std::uint32_t s = 0; s < graph.submatrix_count; ++s) {
    const auto vs = graph.SubmatrixVertices(s);
    EXPECT_FALSE(vs.empty()) << "submatrix " << s << " has no vertex";
    from_submatrices += vs.size();
    for (std::uint32_t id : vs) {
      ASSERT_EQ(NodeIdSubmatrix(id), s);
      const std::uint32_t b = NodeIdMeshBlock(id);
      ASSERT_LT(b, graph.mesh_block_count);
      const auto ms = graph.MeshBlockVertices(b);
      EXPECT_TRUE(std::binary_search(ms.begin(), ms.end(), id))
          << "vertex " << id << " missing from mesh order";
      // The empty block stands alone: a submatrix with no potential occluder has one vertex.
      if (blocks[b].chunks.empty()) {
        EXPECT_EQ(vs.size(), 1u);
      }
    }
  }
  for (std::uint32_t b = 0; b < graph.mesh_block_count; ++b) {
    from_mesh_blocks += graph.MeshBlockVertices(b).size();
    for (std::uint32_t id : graph.MeshBlockVertices(b)) EXPECT_EQ(NodeIdMeshBlock(id), b);
  }
  EXPECT_EQ(from_submatrices, graph.vertex_count());
  EXPECT_EQ(from_mesh_blocks, graph.vertex_count());

  // Light blocks decode; the item count is the leaf count; each submatrix's light_root is the
  // block's whole tree (internal node 0, or leaf 0 for a single VPL).
  std::vector<LightTree> trees(light_blocks.size());
  for (std::uint32_t b = 0; b < trees.size(); ++b) {
    const auto i = archive.Find(ChunkKind::kLightBlock, b);
    ASSERT_TRUE(i.has_value()) << "light block " << b;
    trees[b] = DecodeLightTree(archive.ReadChunk(*i), archive.Where(*i));
    EXPECT_EQ(archive.entry(*i).item_count, trees[b].leaf_count());
    ASSERT_GT(trees[b].leaf_count(), 0u);
  }
  std::vector<int> block_used(trees.size(), 0);
  for (std::size_t s = 0; s < view.submatrices.size(); ++s) {
    const layout::SubmatrixRecord& m = view.submatrices[s];
    ASSERT_LT(m.light_block, trees.size());
    const LightTree& t = trees[m.light_block];
    ++block_used[m.light_block];
    if (t.leaf_count() == 1) {
      EXPECT_EQ(m.light_root, layout::kLightLeafBit) << "submatrix " << s;
    } else {
      EXPECT_EQ(m.light_root, 0u) << "submatrix " << s;
      EXPECT_EQ(t.root, 0u);
      EXPECT_EQ(t.node_leaf_count[0], t.leaf_count());
    }
  }
  for (std::size_t b = 0; b < trees.size(); ++b)
    EXPECT_GT(block_used[b], 0) << "light block " << b << " unused";
}

// The samples cover each pixel at most spp times; the submatrices tile the matrix: every
// (sample, VPL) pair exactly once.
TEST_F(CornellArchive, SubmatricesCoverEverySampleVplPairOnce) {
  const ArchiveReader archive = ArchiveReader::Open(*archive_);
  const ViewChunk view = DecodeViewChunk(archive.ReadChunk(ChunkKind::kView, 0), "view");
  ASSERT_EQ(view.width, 64u);
  ASSERT_EQ(view.spp, 2u);
  std::vector<std::uint32_t> per_pixel(view.width * view.height, 0);
  for (const auto& s : view.samples) {
    ASSERT_LT(s.pixel, per_pixel.size());
    ++per_pixel[s.pixel];
  }
  EXPECT_LE(*std::max_element(per_pixel.begin(), per_pixel.end()), view.spp);
  // The box fills most of the image: most pixels have all their samples.
  EXPECT_GT(std::count(per_pixel.begin(), per_pixel.end(), view.spp), std::ptrdiff_t(per_pixel.size() / 2));

  // All VPLs, from the light chunks, as a multiset of ids.
  std::map<VplKey, std::uint32_t> ids;
  std::vector<std::uint32_t> all;
  for (std::size_t i : archive.FindAll(ChunkKind::kLights)) {
    const LightTree t = DecodeLightTree(archive.ReadChunk(i), archive.Where(i));
    for (std::uint32_t l = 0; l < t.leaf_count(); ++l)
      all.push_back(ids.emplace(Vpl(t, l), std::uint32_t(ids.size())).first->second);
  }
  std::sort(all.begin(), all.end());
  const std::uint64_t vpls = all.size();
  ASSERT_EQ(vpls, (*summary_)["lights"]["vpls"].get<std::uint64_t>());

  std::vector<std::vector<std::uint32_t>> block_vpls;
  for (std::size_t i : archive.FindAll(ChunkKind::kLightBlock)) {
    const auto b = archive.entry(i).id;
    if (block_vpls.size() <= b) block_vpls.resize(b + 1);
    const LightTree t = DecodeLightTree(archive.ReadChunk(i), archive.Where(i));
    for (std::uint32_t l = 0; l < t.leaf_count(); ++l) {
      const auto it = ids.find(Vpl(t, l));
      ASSERT_NE(it, ids.end()) << "light block " << b << " leaf " << l << " is no VPL of the light chunks";
      block_vpls[b].push_back(it->second);
    }
  }

  // The submatrices tile the matrix: sum of sample_count x leaves == samples x VPLs, and the submatrices of
  // one light block have disjoint sample ranges.
  std::uint64_t pairs = 0;
  std::map<std::uint32_t, std::vector<std::pair<std::uint32_t, std::uint32_t>>> ranges_by_block;
  for (const auto& m : view.submatrices) {
    ASSERT_LE(std::uint64_t(m.sample_first) + m.sample_count, view.samples.size());
    ASSERT_GT(m.sample_count, 0u);
    pairs += std::uint64_t(m.sample_count) * block_vpls.at(m.light_block).size();
    ranges_by_block[m.light_block].push_back({m.sample_first, m.sample_first + m.sample_count});
  }
  EXPECT_EQ(pairs, view.samples.size() * vpls);
  for (auto& [block, ranges] : ranges_by_block) {
    std::sort(ranges.begin(), ranges.end());
    for (std::size_t i = 1; i < ranges.size(); ++i)
      EXPECT_LE(ranges[i - 1].second, ranges[i].first) << "light block " << block << " overlaps itself";
  }

  // Stronger: on every elementary interval of samples, the light blocks over it hold exactly
  // the VPLs of the scene (as a multiset), so no pair is covered twice through two blocks.
  std::vector<std::uint32_t> cuts{0, std::uint32_t(view.samples.size())};
  for (const auto& m : view.submatrices) {
    cuts.push_back(m.sample_first);
    cuts.push_back(m.sample_first + m.sample_count);
  }
  std::sort(cuts.begin(), cuts.end());
  cuts.erase(std::unique(cuts.begin(), cuts.end()), cuts.end());
  std::vector<std::vector<std::uint32_t>> over(cuts.size() - 1);
  for (const auto& m : view.submatrices) {
    const auto lo = std::lower_bound(cuts.begin(), cuts.end(), m.sample_first) - cuts.begin();
    const auto hi =
        std::lower_bound(cuts.begin(), cuts.end(), m.sample_first + m.sample_count) - cuts.begin();
    for (auto k = lo; k < hi; ++k) over[k].push_back(m.light_block);
  }
  for (std::size_t k = 0; k < over.size(); ++k) {
    std::vector<std::uint32_t> got;
    for (std::uint32_t b : over[k]) got.insert(got.end(), block_vpls[b].begin(), block_vpls[b].end());
    std::sort(got.begin(), got.end());
    ASSERT_EQ(got, all) << "samples [" << cuts[k] << ", " << cuts[k + 1]
                        << ") are not covered by every VPL exactly once";
  }
}

// --json: counts, bytes and seconds per step.
// Format 1.2: every light chunk and light block carries its VPLs' bounces; the light blocks
// copy them with the VPLs; the counts per bounce are the generation's.
TEST_F(CornellArchive, LightChunksAndBlocksCarryEachVplsBounce) {
  const ArchiveReader archive = ArchiveReader::Open(*archive_);
  EXPECT_EQ(archive.header().version_minor, kArchiveVersionMinor);
  std::map<VplKey, std::uint32_t> bounce_of;
  std::map<VplKey, std::array<float, 3>> energy_of;
  std::vector<std::uint64_t> per_bounce(2, 0);
  for (std::size_t i : archive.FindAll(ChunkKind::kLights)) {
    const LightTree t = DecodeLightTree(archive.ReadChunk(i), archive.Where(i));
    ASSERT_TRUE(t.has_leaf_bounce()) << archive.Where(i);
    for (std::uint32_t l = 0; l < t.leaf_count(); ++l) {
      ASSERT_LE(t.leaf_bounce[l], 1u);  // --bounces 1
      ++per_bounce[t.leaf_bounce[l]];
      bounce_of[Vpl(t, l)] = t.leaf_bounce[l];
      for (int k = 0; k < 3; ++k) energy_of[Vpl(t, l)][k] = t.leaf_energy[3 * l + k];
    }
  }
  EXPECT_EQ(nlohmann::json(per_bounce), (*summary_)["lights"]["vpls_per_bounce"]);
  EXPECT_GT(per_bounce[0], 0u);
  EXPECT_GT(per_bounce[1], 0u);
  const auto top = archive.FindAll(ChunkKind::kTopLevelLightTree);
  ASSERT_EQ(top.size(), 1u);
  EXPECT_FALSE(DecodeLightTree(archive.ReadChunk(top[0]), archive.Where(top[0])).has_leaf_bounce());
  std::size_t blocks = 0;
  for (std::size_t i : archive.FindAll(ChunkKind::kLightBlock)) {
    const LightTree t = DecodeLightTree(archive.ReadChunk(i), archive.Where(i));
    ASSERT_TRUE(t.has_leaf_bounce()) << archive.Where(i);
    for (std::uint32_t l = 0; l < t.leaf_count(); ++l) {
      const auto it = bounce_of.find(Vpl(t, l));
      ASSERT_NE(it, bounce_of.end());
      EXPECT_EQ(t.leaf_bounce[l], it->second) << archive.Where(i) << " leaf " << l;  // 0 or 1: --bounces 1
      // The compact block's energy: each channel within 2^-9 of the VPL's largest.
      const float* e = &energy_of[Vpl(t, l)][0];
      const float largest = std::max({e[0], e[1], e[2]});
      for (int k = 0; k < 3; ++k)
        EXPECT_LE(std::fabs(t.leaf_energy[3 * l + k] - e[k]), largest / 512.0f * 1.001f) << " leaf " << l;
    }
    ++blocks;
  }
  EXPECT_GT(blocks, 1u);
}

TEST_F(CornellArchive, JsonSummaryHasCountsBytesAndSecondsPerStep) {
  const nlohmann::json& s = *summary_;
  const nlohmann::json info = InspectArchive(*archive_);
  ASSERT_TRUE(s.contains("time_s"));
  const nlohmann::json& t = s["time_s"];
  double steps = 0;
  for (const char* step :
       {"import", "geometry", "lights", "samples", "cluster_samples", "partition", "pack", "write"}) {
    ASSERT_TRUE(t.contains(step)) << step;
    ASSERT_TRUE(t[step].is_number()) << step;
    EXPECT_GE(t[step].get<double>(), 0.0) << step;
    steps += t[step].get<double>();
  }
  // primary_rays is the part of "samples" spent tracing the view's rays against the chunks read
  // back from the archive.
  if (t.contains("primary_rays")) {
    EXPECT_GE(t["primary_rays"].get<double>(), 0.0);
    EXPECT_LE(t["primary_rays"].get<double>(), t["samples"].get<double>());
  }
  ASSERT_TRUE(t.contains("total"));
  EXPECT_GT(t["total"].get<double>(), 0.0);
  EXPECT_LE(steps, t["total"].get<double>() + 1e-3);
  EXPECT_LT(t["total"].get<double>(), 60.0);

  EXPECT_EQ(s["archive_bytes"].get<std::uint64_t>(), fs::file_size(*archive_));
  EXPECT_EQ(s["archive"], archive_->string());
  EXPECT_EQ(s["graph"], GraphPath(*archive_).string());
  EXPECT_EQ(s["geometry"]["triangles"], info["geometry"]["triangles"]);
  EXPECT_EQ(s["geometry"]["chunks"], info["geometry"]["chunks"]);
  EXPECT_GE(s["geometry"]["references"].get<std::uint64_t>(), 36u);  // spatial splits only add references
  EXPECT_EQ(s["geometry"]["sort_runs"].get<std::uint64_t>(), 0u);    // 36 triangles fit in memory
  EXPECT_EQ(s["lights"]["vpls"], info["lights"]["vpls"]);
  EXPECT_EQ(s["lights"]["chunks"], info["lights"]["chunks"]);
  EXPECT_GT(s["lights"]["paths"].get<std::uint64_t>(), 0u);
  EXPECT_EQ(s["lights"]["sort_runs"].get<std::uint64_t>(), 0u);
  ASSERT_TRUE(s["lights"]["vpls_per_bounce"].is_array());
  std::uint64_t per_bounce = 0;
  for (const auto& n : s["lights"]["vpls_per_bounce"]) per_bounce += n.get<std::uint64_t>();
  EXPECT_EQ(per_bounce, s["lights"]["vpls"].get<std::uint64_t>());
  const nlohmann::json& v = s["view"];
  EXPECT_EQ(v["primary_rays"].get<std::uint64_t>(), 64u * 64u * 2u);
  for (const char* key : {"samples", "submatrices", "mesh_blocks", "light_blocks", "vertices"})
    EXPECT_EQ(v[key], info["views"][0][key]) << key;
  EXPECT_GT(s["partition"]["pairs_processed"].get<std::uint64_t>(), 0u);
  EXPECT_GT(s["partition"]["batches"].get<std::uint64_t>(), 0u);
  EXPECT_GT(s["partition"]["max_footprint_bytes"].get<std::uint64_t>(), 0u);
  EXPECT_LE(s["partition"]["max_footprint_bytes"].get<std::uint64_t>(), 256u << 10);  // --device-budget
  EXPECT_GT(s["blocks"]["light_block_bytes"].get<std::uint64_t>(), 0u);
  EXPECT_GT(s["blocks"]["mesh_block_bytes"].get<std::uint64_t>(), 0u);
}

// Two builds with the same flags give the same bytes (archive and graph); another seed does not.
TEST_F(BuildTest, SameFlagsGiveByteIdenticalArchives) {
  fs::create_directories(dir_ / "a");
  fs::create_directories(dir_ / "b");
  fs::create_directories(dir_ / "c");
  // Same file name in each directory: the manifest records the graph file's name.
  Build(CornellOptions(dir_ / "a" / "cb.ooc"));
  Build(CornellOptions(dir_ / "b" / "cb.ooc"));
  BuildOptions other = CornellOptions(dir_ / "c" / "cb.ooc");
  other.seed = 2;
  Build(other);
  const auto a = ReadBytes(dir_ / "a" / "cb.ooc");
  ASSERT_GT(a.size(), 4096u);
  EXPECT_TRUE(a == ReadBytes(dir_ / "b" / "cb.ooc")) << "archives differ";
  EXPECT_TRUE(ReadBytes(GraphPath(dir_ / "a" / "cb.ooc")) == ReadBytes(GraphPath(dir_ / "b" / "cb.ooc")))
      << "graph files differ";
  EXPECT_FALSE(a == ReadBytes(dir_ / "c" / "cb.ooc")) << "--seed has no effect";
}

// The light chunk trees are read back from the archive through a bounded cache. Its
// size must never change the output: a cache far larger than all trees (no eviction) and one
// below a single tree (every access reloads) give the same archive and graph bytes.
TEST_F(BuildTest, LightChunkCacheSizeDoesNotChangeTheArchive) {
  fs::create_directories(dir_ / "large");
  fs::create_directories(dir_ / "tiny");
  BuildOptions large = CornellOptions(dir_ / "large" / "cb.ooc");
  large.chunk_vpls = 300;
  large.light_cache_bytes = 1ull << 30;
  BuildOptions tiny = large;
  tiny.output = dir_ / "tiny" / "cb.ooc";
  tiny.light_cache_bytes = 1;
  const nlohmann::json a = Build(large);
  const nlohmann::json b = Build(tiny);
  ASSERT_GT(a["lights"]["chunks"].get<std::uint64_t>(), 5u);
  // The large cache loads each chunk once (or twice when two partition threads miss it at the
  // same time) and never evicts; the tiny one evicts and reloads.
  EXPECT_GE(a["lights"]["cache"]["loads"].get<std::uint64_t>(), a["lights"]["chunks"].get<std::uint64_t>());
  EXPECT_EQ(a["lights"]["cache"]["evictions"], 0u);
  EXPECT_GT(b["lights"]["cache"]["loads"].get<std::uint64_t>(),
            a["lights"]["cache"]["loads"].get<std::uint64_t>());
  EXPECT_GT(b["lights"]["cache"]["evictions"].get<std::uint64_t>(), 0u);
  const auto bytes = ReadBytes(dir_ / "large" / "cb.ooc");
  ASSERT_GT(bytes.size(), 4096u);
  EXPECT_TRUE(bytes == ReadBytes(dir_ / "tiny" / "cb.ooc")) << "archives differ";
  EXPECT_TRUE(ReadBytes(GraphPath(dir_ / "large" / "cb.ooc")) ==
              ReadBytes(GraphPath(dir_ / "tiny" / "cb.ooc")))
      << "graph files differ";
}

// The streamed import (triangles to a file in the scratch directory, read back by the
// sort front to back and by index for the hits of primary visibility and the light paths) must
// give the same archive as the in-memory one. The Cornell box plus a tessellated panel (3236
// triangles) in chunks of 256 under a host budget that makes the triangle sort spill runs.
TEST_F(BuildTest, StreamedImportGivesTheSameArchiveAsInMemory) {
  fs::copy_file(kCornellBox.parent_path() / "scene.mtl", dir_ / "scene.mtl");
  {
    std::ofstream obj(dir_ / "panel.obj");
    std::ifstream in(kCornellBox);
    obj << in.rdbuf() << "\nusemtl white\n";
    constexpr int kN = 40;  // kN x kN quads on the back wall, slightly in front of it
    for (int j = 0; j <= kN; ++j)
      for (int i = 0; i <= kN; ++i)
        obj << "v " << -0.8 + 1.6 * i / kN << " " << -0.8 + 1.6 * j / kN << " "
            << -0.9 + 0.01 * ((i * 7 + j * 3) % 5) << "\n";
    const int first = -(kN + 1) * (kN + 1);  // relative index of the panel's first vertex
    for (int j = 0; j < kN; ++j)
      for (int i = 0; i < kN; ++i) {
        const int a = first + j * (kN + 1) + i, b = a + 1, c = a + kN + 2, d = a + kN + 1;
        obj << "f " << a << " " << b << " " << c << " " << d << "\n";
      }
  }
  fs::create_directories(dir_ / "streamed");
  fs::create_directories(dir_ / "memory");
  BuildOptions streamed = CornellOptions(dir_ / "streamed" / "cb.ooc");
  streamed.input = dir_ / "panel.obj";
  streamed.chunk_triangles = 256;
  streamed.host_budget = 192ull << 10;  // the sort gets 96 KiB: 1536 records per run
  ASSERT_TRUE(streamed.stream_import);
  BuildOptions memory = streamed;
  memory.output = dir_ / "memory" / "cb.ooc";
  memory.stream_import = false;
  const nlohmann::json a = Build(streamed);
  const nlohmann::json b = Build(memory);
  EXPECT_EQ(a["geometry"]["triangles"], 36u + 2 * 40 * 40);
  EXPECT_GE(a["geometry"]["sort_runs"].get<std::uint64_t>(), 2u);
  EXPECT_GT(a["geometry"]["chunks"].get<std::uint64_t>(), 10u);
  EXPECT_GT(a["lights"]["vpls"].get<std::uint64_t>(), 1000u);
  EXPECT_GT(a["view"]["samples"].get<std::uint64_t>(), 1000u);
  EXPECT_EQ(a["geometry"], b["geometry"]);
  EXPECT_EQ(a["view"], b["view"]);
  const auto bytes = ReadBytes(dir_ / "streamed" / "cb.ooc");
  ASSERT_GT(bytes.size(), 4096u);
  EXPECT_TRUE(bytes == ReadBytes(dir_ / "memory" / "cb.ooc")) << "archives differ";
  EXPECT_TRUE(ReadBytes(GraphPath(dir_ / "streamed" / "cb.ooc")) ==
              ReadBytes(GraphPath(dir_ / "memory" / "cb.ooc")))
      << "graph files differ";
  // The triangle file went with the scratch directory.
  EXPECT_EQ(Listing(dir_ / "streamed"), (std::set<std::string>{"cb.ooc", "cb.ooc.main.oocg"}));
}

TEST_F(BuildTest, MissingInputIsBadInputAndWritesNothing) {
  BuildOptions o = CornellOptions(dir_ / "out.ooc");
  o.input = dir_ / "no-such-scene.obj";
  try {
    Build(o);
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ExitCode::kBadInput) << e.what();
    EXPECT_NE(std::string(e.what()).find("no-such-scene.obj"), std::string::npos) << e.what();
  }
  EXPECT_TRUE(Listing(dir_).empty());
}

TEST_F(BuildTest, MissingOutputDirectoryIsWriteFailure) {
  const BuildOptions o = CornellOptions(dir_ / "no-such-dir" / "out.ooc");
  try {
    Build(o);
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ExitCode::kWriteFailure) << e.what();
    EXPECT_NE(std::string(e.what()).find("no-such-dir"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(fs::exists(dir_ / "no-such-dir"));
  EXPECT_TRUE(Listing(dir_).empty());
}

// Failures after chunks were streamed leave no archive, no graph, no temporary archive and no
// sort directory, and do not touch an older archive at the same path: a host budget below the
// external sort's minimum (fails in the geometry stage, after the materials chunk) and a device
// budget that cannot hold one sample and one VPL (fails at PARTITIONMATRIX, after every
// geometry and light chunk).
TEST_F(BuildTest, FailureMidwayLeavesNoFileAndNoTemporaries) {
  struct Case {
    const char* name;
    std::uint64_t host_budget, device_budget;
    const char* option;
  };
  for (const Case& c : {Case{"host budget", 16u << 10, 256u << 10, "--host-budget"},
                        Case{"device budget", 64u << 20, 500, "--device-budget"}}) {
    SCOPED_TRACE(c.name);
    BuildOptions o = CornellOptions(dir_ / "out.ooc");
    o.host_budget = c.host_budget;
    o.device_budget = c.device_budget;
    try {
      Build(o);
      ADD_FAILURE() << "no error";
    } catch (const Error& e) {
      EXPECT_EQ(e.code(), ExitCode::kResourceLimit) << e.what();
      EXPECT_EQ(int(e.code()), 5);
      EXPECT_NE(std::string(e.what()).find(c.option), std::string::npos) << e.what();
    }
    const auto left = Listing(dir_);
    EXPECT_TRUE(left.empty()) << *left.begin();
  }

  // An existing archive survives a failed rebuild unchanged.
  const fs::path good = dir_ / "good.ooc";
  Build(CornellOptions(good));
  const auto before = ReadBytes(good);
  const auto graph_before = ReadBytes(GraphPath(good));
  BuildOptions again = CornellOptions(good);
  again.device_budget = 500;
  EXPECT_THROW(Build(again), Error);
  EXPECT_TRUE(ReadBytes(good) == before);
  EXPECT_TRUE(ReadBytes(GraphPath(good)) == graph_before);
  EXPECT_EQ(Listing(dir_), (std::set<std::string>{"good.ooc", "good.ooc.main.oocg"}));
}

// Writes a closed box (emitter quad on top) with `grid` x `grid` small separate quads on its
// back wall: many triangles that the view sees, so every one-triangle chunk lies in some shaft.
void WriteTiledBox(const fs::path& obj, int grid) {
  std::ofstream mtl(obj.parent_path() / "tiles.mtl");
  mtl << "newmtl white\nKd 0.7 0.7 0.7\nnewmtl light\nKd 0 0 0\nKe 10 10 10\n";
  std::ofstream out(obj);
  out << "mtllib tiles.mtl\n";
  int v = 0;
  auto quad = [&](float x0, float y0, float z0, float dx0, float dy0, float dz0, float dx1, float dy1,
                  float dz1) {
    out << "v " << x0 << " " << y0 << " " << z0 << "\n";
    out << "v " << x0 + dx0 << " " << y0 + dy0 << " " << z0 + dz0 << "\n";
    out << "v " << x0 + dx0 + dx1 << " " << y0 + dy0 + dy1 << " " << z0 + dz0 + dz1 << "\n";
    out << "v " << x0 + dx1 << " " << y0 + dy1 << " " << z0 + dz1 << "\n";
    out << "f " << v + 1 << " " << v + 2 << " " << v + 3 << "\nf " << v + 1 << " " << v + 3 << " " << v + 4
        << "\n";
    v += 4;
  };
  out << "usemtl white\n";
  quad(-1, -1, -1, 0, 0, 2, 2, 0, 0);  // floor
  quad(-1, -1, -1, 0, 2, 0, 0, 0, 2);  // left wall
  quad(1, -1, -1, 0, 0, 2, 0, 2, 0);   // right wall
  const float step = 2.0f / float(grid);
  for (int y = 0; y < grid; ++y)  // back wall, as separate tiles
    for (int x = 0; x < grid; ++x) quad(-1 + x * step, -1 + y * step, -1, step, 0, 0, 0, step, 0);
  out << "usemtl light\n";
  quad(-0.25f, 0.99f, -0.25f, 0.5f, 0, 0, 0, 0, 0.5f);  // facing down
}

// A graph that needs more than 8192 mesh blocks is a resource limit (exit code 5) that names
// the option to raise: 2 x 66^2 one-triangle chunks, each its own mesh block.
TEST_F(BuildTest, TooManyMeshBlocksNamesTheOptionToRaise) {
  const fs::path obj = dir_ / "tiles.obj";
  WriteTiledBox(obj, 66);
  BuildOptions o = CornellOptions(dir_ / "out.ooc");
  o.input = obj;
  o.width = 16;
  o.height = 16;
  o.spp = 1;
  o.vpls = 64;
  o.chunk_triangles = 1;
  o.chunk_vpls = 64;
  o.block_bytes = 1024;  // one one-triangle chunk (~816 B) per block
  try {
    Build(o);
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_EQ(int(e.code()), 5) << e.what();
    EXPECT_NE(std::string(e.what()).find("--block-bytes"), std::string::npos) << e.what();
  }
  EXPECT_EQ(Listing(dir_), (std::set<std::string>{"tiles.obj", "tiles.mtl"}));
}

}  // namespace
}  // namespace ooc::prep
