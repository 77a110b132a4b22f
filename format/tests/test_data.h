// Deterministic sample chunks for the format tests and for the golden-file generator.
#pragma once

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include "ooc/format/archive.h"
#include "ooc/format/chunks.h"
#include "ooc/format/error.h"
#include "ooc/format/graph.h"
#include "ooc/format/manifest.h"

namespace ooc::test {

// A row of `n` triangles along x with a median-split BVH whose leaves hold <= 2 references,
// plus one extra reference to triangle 0 from the last leaf, as SBVH spatial splits make.
inline GeometryChunk MakeGeometry(std::uint32_t n) {
  GeometryChunk c;
  for (std::uint32_t i = 0; i < n; ++i) {
    layout::Triangle t{};
    const float x = float(i);
    const float v0[3] = {x, 0, 0}, v1[3] = {x + 1, 0, 0}, v2[3] = {x, 1, 0.5f};
    std::memcpy(t.v0, v0, sizeof v0);
    std::memcpy(t.v1, v1, sizeof v1);
    std::memcpy(t.v2, v2, sizeof v2);
    t.material = i % 2;
    t.prim_id = 1000 + i;
    t.flags = (i == 0) ? layout::kTriangleEmissive : 0;
    c.triangles.push_back(t);
    c.refs.push_back(i);
    c.bounds.Extend(v0);
    c.bounds.Extend(v1);
    c.bounds.Extend(v2);
  }
  if (n == 0) return c;
  auto box = [&](std::uint32_t a, std::uint32_t b) {
    Bounds3 bb;
    for (std::uint32_t i = a; i < b; ++i) {
      bb.Extend(c.triangles[i].v0);
      bb.Extend(c.triangles[i].v1);
      bb.Extend(c.triangles[i].v2);
    }
    return bb;
  };
  // Pre-order allocation: children get larger indices than their parent.
  auto build = [&](auto&& self, std::uint32_t a, std::uint32_t b) -> std::uint32_t {
    const std::uint32_t me = std::uint32_t(c.nodes.size());
    c.nodes.push_back(layout::BvhNode{});
    const std::uint32_t mid = (b - a <= 2) ? b : a + (b - a) / 2;
    const std::uint32_t lo[2] = {a, mid}, hi[2] = {mid, b};
    for (int k = 0; k < 2; ++k) {
      std::uint32_t child = layout::kInvalidIndex, count = 0;
      Bounds3 bb = box(lo[k], hi[k]);
      if (hi[k] == lo[k]) {
        bb = Bounds3{};
      } else if (hi[k] - lo[k] <= 2 || b - a <= 2) {
        child = lo[k];
        count = hi[k] - lo[k];
      } else {
        child = self(self, lo[k], hi[k]);
      }
      float* dlo = k ? c.nodes[me].lo1 : c.nodes[me].lo0;
      float* dhi = k ? c.nodes[me].hi1 : c.nodes[me].hi0;
      std::memcpy(dlo, bb.lo, 12);
      std::memcpy(dhi, bb.hi, 12);
      c.nodes[me].child[k] = child;
      c.nodes[me].count[k] = count;
    }
    return me;
  };
  build(build, 0, n);
  // A spatial-split style duplicate reference: the last leaf grows to include ref n (= tri 0).
  c.refs.push_back(0);
  for (auto& node : c.nodes)
    for (int k = 0; k < 2; ++k)
      if (node.count[k] > 0 && node.child[k] + node.count[k] == n) ++node.count[k];
  return c;
}

// The internal nodes of `t` over its leaves (already filled), as ExtractLightBlock lays them
// out: pre-order, child 0 first; children, leaf counts, node_index, energies summed over the
// leaves and their tight boxes. split(a, b) picks the first leaf of child 1 of the node over
// leaves [a, b) (called before its children are built); cone(j, a, b) writes node j's cone.
template <class Split, class Cone>
void BuildPreOrderLightTree(LightTree& t, Split split, Cone cone) {
  const std::uint32_t n = t.leaf_count();
  const std::uint32_t m = n - 1;
  t.node_energy.assign(3 * m, 0.0f);
  t.node_cone.resize(4 * m);
  t.node_bounds.resize(6 * m);
  t.node_children.resize(2 * m);
  t.node_leaf_count.resize(m);
  t.node_index.resize(2 * (n + m));
  std::uint32_t next = 0;
  auto build = [&](auto&& self, std::uint32_t a, std::uint32_t b, std::uint32_t parent) -> std::uint32_t {
    if (b - a == 1) {
      t.node_index[2 * a] = parent;
      t.node_index[2 * a + 1] = a;
      return LightLeafRef(a);
    }
    const std::uint32_t j = next++;
    const std::uint32_t mid = split(a, b);
    t.node_children[2 * j] = self(self, a, mid, j);
    t.node_children[2 * j + 1] = self(self, mid, b, j);
    t.node_leaf_count[j] = b - a;
    t.node_index[2 * (n + j)] = parent;
    t.node_index[2 * (n + j) + 1] = a;
    Bounds3 bb;
    for (std::uint32_t i = a; i < b; ++i) {
      for (int k = 0; k < 3; ++k) t.node_energy[3 * j + k] += t.leaf_energy[3 * i + k];
      bb.Extend(&t.leaf_position[3 * i]);
    }
    cone(j, a, b);
    std::memcpy(&t.node_bounds[6 * j], bb.lo, 12);
    std::memcpy(&t.node_bounds[6 * j + 3], bb.hi, 12);
    return j;
  };
  t.root = build(build, 0, n, layout::kInvalidIndex);
}

// A balanced light tree over `n` VPLs on a line; internal nodes numbered in pre-order.
inline LightTree MakeLightTree(std::uint32_t n) {
  LightTree t;
  for (std::uint32_t i = 0; i < n; ++i) {
    const float e[3] = {1.0f + float(i), 0.5f, 0.25f * float(i % 4)};
    const float p[3] = {float(i), 2.0f, -1.0f};
    const float nn[3] = {0.0f, -1.0f, 0.0f};
    t.leaf_energy.insert(t.leaf_energy.end(), e, e + 3);
    t.leaf_position.insert(t.leaf_position.end(), p, p + 3);
    t.leaf_normal.insert(t.leaf_normal.end(), nn, nn + 3);
  }
  if (n == 0) return t;
  BuildPreOrderLightTree(
      t, [](std::uint32_t a, std::uint32_t b) { return a + (b - a) / 2; },
      [&](std::uint32_t j, std::uint32_t, std::uint32_t) {
        const float cone[4] = {0.0f, -1.0f, 0.0f, 1.0f};
        std::memcpy(&t.node_cone[4 * j], cone, sizeof cone);
      });
  return t;
}

inline std::vector<layout::Material> MakeMaterials() {
  layout::Material white{{0.8f, 0.8f, 0.8f}, 1.0f, {0, 0, 0}, 0, {0, 0, 0}, 0};
  layout::Material lamp{{0.0f, 0.0f, 0.0f},   1.0f, {0, 0, 0}, layout::kMaterialEmissive,
                        {17.0f, 12.0f, 4.0f}, 0};
  return {white, lamp};
}

inline nlohmann::json MakeManifest() {
  return {
      {"format", kManifestFormat},
      {"version", kManifestVersion},
      {"generator", "ooc format golden generator"},
      {"scene", {{"source", "golden"}, {"triangles", 2}, {"vpls", 3}, {"materials", 2}}},
      {"views",
       {{{"name", "main"},
         {"resolution", {4, 4}},
         {"spp", 1},
         {"samples", 16},
         {"submatrices", 2},
         {"mesh_blocks", 1},
         {"light_blocks", 2},
         {"vertices", 2},
         {"view_chunk", 0},
         {"graph_file", "golden.oocg"}}}},
  };
}

// The small archive used by the truncation, corruption and golden tests: a manifest,
// materials, one geometry chunk (2 triangles), one light chunk (3 VPLs) and an opaque view
// chunk. Written through ArchiveWriter to `path`.
inline void WriteSmallArchive(const std::filesystem::path& path) {
  ArchiveWriter w = ArchiveWriter::Create(path);
  const std::vector<layout::Material> mats = MakeMaterials();
  w.AddChunk(ChunkKind::kMaterials, 0, EncodeMaterials(mats), mats.size());
  const GeometryChunk g = MakeGeometry(2);
  w.AddChunk(ChunkKind::kGeometry, 0, EncodeGeometryChunk(g), g.triangles.size(), g.bounds);
  const LightTree lt = MakeLightTree(3);
  Bounds3 lb;
  for (std::uint32_t i = 0; i < 3; ++i) lb.Extend(&lt.leaf_position[3 * i]);
  w.AddChunk(ChunkKind::kLights, 0, EncodeLightTree(lt), lt.leaf_count(), lb);
  const char view[] = "opaque view payload";
  w.AddChunk(ChunkKind::kView, 0, std::as_bytes(std::span(view, sizeof view - 1)), 16);
  w.AddChunk(ChunkKind::kManifest, 0, EncodeManifest(MakeManifest()), 0);
  w.Finish();
}

// The golden graph: 2 submatrices x 1 mesh block, both vertices present.
inline Graph MakeGoldenGraph() {
  const GraphVertex v[] = {{1, 0}, {0, 0}};
  return BuildGraph(2, 1, v);
}

inline std::vector<std::byte> ReadBytes(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  const std::string s((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  std::vector<std::byte> out(s.size());
  std::memcpy(out.data(), s.data(), s.size());
  return out;
}

// A fresh directory under the system temp dir, removed at scope exit.
class TempDir {
 public:
  TempDir() {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    path_ = std::filesystem::temp_directory_path() /
            ("ooc_format_" + std::string(info ? info->name() : "x") + "_" + std::to_string(::getpid()));
    std::filesystem::remove_all(path_);
    std::filesystem::create_directories(path_);
  }
  ~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  const std::filesystem::path& path() const { return path_; }
  std::filesystem::path operator/(const std::string& name) const { return path_ / name; }

 private:
  std::filesystem::path path_;
};

// Runs `f`, expects an ooc::Error of `code` whose message contains every string in `parts`.
template <typename F>
void ExpectError(F&& f, ExitCode code, std::initializer_list<std::string> parts = {}) {
  try {
    f();
    ADD_FAILURE() << "no ooc::Error thrown";
  } catch (const Error& e) {
    EXPECT_EQ(int(e.code()), int(code)) << e.what();
    for (const std::string& p : parts)
      EXPECT_NE(std::string(e.what()).find(p), std::string::npos) << e.what() << "\n  missing: " << p;
  }
}

}  // namespace ooc::test
