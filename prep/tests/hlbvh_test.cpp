// Tests of CONSTRUCTHIGHLEVELHLBVH (hlbvh.h) and of the geometry chunks it is built over
// (geometry_chunks.h).
#include "ooc/prep/geometry/hlbvh.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <map>
#include <random>
#include <string>
#include <vector>

#include "ooc/format/error.h"
#include "ooc/prep/geometry/geometry_chunks.h"
#include "ooc/prep/geometry/sbvh.h"

namespace ooc::prep {
namespace {

using layout::BvhNode;
using layout::kInvalidIndex;

Bounds3 MakeBox(double x, double y, double z, double sx, double sy, double sz) {
  Bounds3 b;
  const double c[3] = {x, y, z}, s[3] = {sx, sy, sz};
  for (int k = 0; k < 3; ++k) b.lo[k] = float(c[k] - s[k]), b.hi[k] = float(c[k] + s[k]);
  return b;
}

bool Contains(const float* olo, const float* ohi, const Bounds3& inner) {
  for (int k = 0; k < 3; ++k)
    if (inner.lo[k] < olo[k] || inner.hi[k] > ohi[k]) return false;
  return true;
}

Bounds3 SlotBounds(const BvhNode& n, int s) {
  Bounds3 b;
  std::copy(s == 0 ? n.lo0 : n.lo1, (s == 0 ? n.lo0 : n.lo1) + 3, b.lo);
  std::copy(s == 0 ? n.hi0 : n.hi1, (s == 0 ? n.hi0 : n.hi1) + 3, b.hi);
  return b;
}

// Every chunk reachable exactly once (through count == 1 slots), every node reached once,
// slot boxes contain their subtree; returns the depth.
int CheckTopLevel(const std::vector<BvhNode>& nodes, std::span<const Bounds3> chunks) {
  EXPECT_FALSE(nodes.empty());
  std::vector<int> chunk_seen(chunks.size(), 0), node_seen(nodes.size(), 0);
  struct Item {
    std::uint32_t node;
    int depth;
  };
  std::vector<Item> stack{{0, 1}};
  int depth = 0;
  while (!stack.empty()) {
    const Item it = stack.back();
    stack.pop_back();
    EXPECT_LT(it.node, nodes.size());
    if (it.node >= nodes.size()) return depth;
    EXPECT_EQ(node_seen[it.node]++, 0);
    depth = std::max(depth, it.depth);
    const BvhNode& n = nodes[it.node];
    for (int s = 0; s < 2; ++s) {
      const Bounds3 box = SlotBounds(n, s);
      if (n.count[s] > 0) {
        EXPECT_EQ(n.count[s], 1u) << "a top-level leaf holds one chunk";
        EXPECT_LT(n.child[s], chunks.size());
        if (n.child[s] >= chunks.size()) continue;
        ++chunk_seen[n.child[s]];
        EXPECT_TRUE(Contains(box.lo, box.hi, chunks[n.child[s]]));
      } else if (n.child[s] != kInvalidIndex) {
        EXPECT_LT(n.child[s], nodes.size());
        if (n.child[s] >= nodes.size()) continue;
        const BvhNode& c = nodes[n.child[s]];
        EXPECT_TRUE(Contains(box.lo, box.hi, SlotBounds(c, 0)));
        EXPECT_TRUE(Contains(box.lo, box.hi, SlotBounds(c, 1)));
        stack.push_back({n.child[s], it.depth + 1});
      } else {
        EXPECT_TRUE(box.empty());
      }
    }
  }
  for (std::size_t i = 0; i < chunks.size(); ++i) EXPECT_EQ(chunk_seen[i], 1) << "chunk " << i;
  for (std::size_t i = 0; i < nodes.size(); ++i) EXPECT_EQ(node_seen[i], 1) << "node " << i;
  return depth;
}

TEST(Hlbvh, NoOneAndTwoChunks) {
  const std::vector<BvhNode> none = ConstructHighLevelHlbvh({});
  ASSERT_EQ(none.size(), 1u);
  EXPECT_EQ(none[0].child[0], kInvalidIndex);
  EXPECT_EQ(none[0].child[1], kInvalidIndex);

  const std::vector<Bounds3> one = {MakeBox(1, 2, 3, 1, 1, 1)};
  const std::vector<BvhNode> n1 = ConstructHighLevelHlbvh(one);
  ASSERT_EQ(n1.size(), 1u);
  EXPECT_EQ(n1[0].count[0], 1u);
  EXPECT_EQ(n1[0].child[0], 0u);
  EXPECT_EQ(n1[0].child[1], kInvalidIndex);
  CheckTopLevel(n1, one);

  const std::vector<Bounds3> two = {MakeBox(0, 0, 0, 1, 1, 1), MakeBox(5, 0, 0, 1, 1, 1)};
  const std::vector<BvhNode> n2 = ConstructHighLevelHlbvh(two);
  ASSERT_EQ(n2.size(), 1u);
  EXPECT_EQ(n2[0].count[0] + n2[0].count[1], 2u);
  CheckTopLevel(n2, two);
}

TEST(Hlbvh, ManyRandomChunks) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-100, 100), s(0.1, 5);
  std::vector<Bounds3> boxes;
  for (int i = 0; i < 3000; ++i) boxes.push_back(MakeBox(u(rng), u(rng), u(rng), s(rng), s(rng), s(rng)));
  const std::vector<BvhNode> nodes = ConstructHighLevelHlbvh(boxes);
  EXPECT_EQ(nodes.size(), boxes.size() - 1);  // a binary tree with one chunk per leaf slot
  const int depth = CheckTopLevel(nodes, boxes);
  EXPECT_LE(depth, 40);
  // The tree is spatially sensible: the root's two boxes overlap less than they cover.
  const Bounds3 a = SlotBounds(nodes[0], 0), b = SlotBounds(nodes[0], 1);
  double overlap = 1, vol_a = 1;
  for (int k = 0; k < 3; ++k) {
    overlap *= std::max(0.0, double(std::min(a.hi[k], b.hi[k])) - std::max(a.lo[k], b.lo[k]));
    vol_a *= double(a.hi[k]) - a.lo[k];
  }
  EXPECT_LT(overlap, 0.5 * vol_a);
}

TEST(Hlbvh, IdenticalFlatAndHugeBoxes) {
  std::vector<Bounds3> same(257, MakeBox(1, 1, 1, 0.5, 0.5, 0));  // identical and flat
  CheckTopLevel(ConstructHighLevelHlbvh(same), same);
  EXPECT_LE(CheckTopLevel(ConstructHighLevelHlbvh(same), same), 12);  // balanced despite ties
  std::vector<Bounds3> mixed;
  for (int i = 0; i < 200; ++i)
    mixed.push_back(MakeBox(1e30 * (i % 7 - 3), 1e-30 * i, 1e6 + i, 1e29, 1e-31, 0.5));
  mixed.push_back(Bounds3{});  // an empty box among them
  CheckTopLevel(ConstructHighLevelHlbvh(mixed), mixed);
}

// ---- the driver: Algorithm 1 of the paper, lines 2–9 ---------------------------------------

Scene MakeScene(std::size_t n, std::uint32_t seed) {
  Scene scene;
  scene.materials.resize(3);
  scene.material_names = {"diffuse", "emitter", "two-sided emitter"};
  scene.materials[1].flags = layout::kMaterialEmissive;
  scene.materials[2].flags = layout::kMaterialEmissive | layout::kMaterialDoubleSided;
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(0, 10), d(-0.1f, 0.1f);
  for (std::size_t i = 0; i < n; ++i) {
    SceneTriangle t;
    const glm::vec3 c(u(rng), u(rng), u(rng) * 0.3f);
    for (int k = 0; k < 3; ++k) t.p[k] = c + glm::vec3(d(rng), d(rng), d(rng));
    t.material = std::uint32_t(i % 3);
    scene.triangles.push_back(t);
  }
  return scene;
}

class TempDir {
 public:
  TempDir()
      : path_(std::filesystem::temp_directory_path() / ("ooc-geom-test-" + std::to_string(::getpid()))) {
    std::filesystem::create_directories(path_);
  }
  ~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
};

struct Streamed {
  std::vector<std::uint32_t> indices;
  std::vector<std::vector<std::uint32_t>> prim_ids;
  std::vector<Bounds3> bounds;
  std::size_t split_refs = 0;
};

GeometryStageResult RunStage(const Scene& scene, std::uint64_t chunk, std::uint64_t budget,
                             const TempDir& dir, Streamed& streamed) {
  return BuildGeometryChunks(
      scene, chunk, budget, dir.path(), [&](std::uint32_t index, const GeometryChunk& c) {
        streamed.indices.push_back(index);
        std::vector<std::uint32_t> ids;
        for (const layout::Triangle& t : c.triangles) ids.push_back(t.prim_id);
        streamed.prim_ids.push_back(ids);
        streamed.bounds.push_back(c.bounds);
        streamed.split_refs += c.refs.size() - c.triangles.size();
        // The chunk's own SBVH is valid enough to reach every triangle.
        std::vector<int> seen(c.triangles.size(), 0);
        for (std::uint32_t r : c.refs) seen[r] = 1;
        EXPECT_EQ(std::count(seen.begin(), seen.end(), 1), std::ptrdiff_t(c.triangles.size()));
        // Flags follow the material.
        for (const layout::Triangle& t : c.triangles) {
          const std::uint32_t want = t.material == 0 ? 0u
                                     : t.material == 1
                                         ? layout::kTriangleEmissive
                                         : layout::kTriangleEmissive | layout::kTriangleDoubleSidedEmitter;
          EXPECT_EQ(t.flags, want);
          EXPECT_EQ(t.material, t.prim_id % 3);
        }
      });
}

TEST(Hlbvh, GeometryChunksOfAScene) {
  const Scene scene = MakeScene(3217, 9);
  TempDir dir;
  Streamed s;
  const GeometryStageResult r = RunStage(scene, 500, 64u << 20, dir, s);
  const std::size_t n_chunks = (3217 + 499) / 500;  // 7 chunks of 459 or 460
  ASSERT_EQ(r.chunk_bounds.size(), n_chunks);
  ASSERT_EQ(r.chunk_triangles.size(), n_chunks);
  EXPECT_EQ(r.sort_runs, 0u);
  for (std::size_t i = 0; i < n_chunks; ++i) {
    EXPECT_EQ(s.indices[i], i) << "chunks stream in index order";
    EXPECT_GE(r.chunk_triangles[i], 3217 / n_chunks);
    EXPECT_LE(r.chunk_triangles[i], 3217 / n_chunks + 1);
    EXPECT_LE(r.chunk_triangles[i], 500u);
    EXPECT_EQ(r.chunk_triangles[i], s.prim_ids[i].size());
    EXPECT_EQ(std::memcmp(&r.chunk_bounds[i], &s.bounds[i], sizeof(Bounds3)), 0);
  }
  // Every triangle in exactly one chunk.
  std::vector<int> seen(scene.triangles.size(), 0);
  for (const auto& ids : s.prim_ids)
    for (std::uint32_t id : ids) ++seen[id];
  for (std::size_t i = 0; i < seen.size(); ++i) ASSERT_EQ(seen[i], 1) << "triangle " << i;
  // The chunks of a Morton order are compact: on average far smaller than the scene.
  double scene_area = 0, chunk_area = 0;
  auto area = [](const Bounds3& b) {
    const double x = b.hi[0] - b.lo[0], y = b.hi[1] - b.lo[1], z = b.hi[2] - b.lo[2];
    return x * y + y * z + z * x;
  };
  scene_area = area(r.scene_bounds);
  for (const Bounds3& b : r.chunk_bounds) chunk_area += area(b) / double(n_chunks);
  EXPECT_LT(chunk_area, 0.5 * scene_area);
  CheckTopLevel(r.top_level, r.chunk_bounds);
  EXPECT_EQ(r.references, 3217u + s.split_refs);

  // The same scene under a budget that forces an external sort gives identical chunks.
  Streamed s2;
  const std::uint64_t tight =
      500 * kChunkBytesPerTriangle + ExternalSorter<layout::Triangle>::kMinBudgetBytes;
  const GeometryStageResult r2 = RunStage(scene, 500, tight, dir, s2);
  EXPECT_GT(r2.sort_runs, 1u);
  EXPECT_EQ(s2.prim_ids, s.prim_ids);
  EXPECT_TRUE(std::filesystem::is_empty(dir.path())) << "the sort's run files must be gone";
}

// The payloads made on the worker threads reach stream_out with their own chunk, in chunk order,
// and are what the chunk encodes to; an exception of `encode` propagates and the sort's files
// are removed.
TEST(Hlbvh, GeometryChunksEncodeOnWorkersStreamInOrder) {
  const Scene scene = MakeScene(3217, 9);
  TempDir dir;
  std::vector<std::uint32_t> order;
  std::size_t mismatches = 0;
  const auto encode = [](std::uint32_t index, const GeometryChunk& c) {
    EncodedChunk out(2);
    out[0] = EncodeGeometryChunk(c);
    out[1].resize(4);
    std::memcpy(out[1].data(), &index, 4);
    return out;
  };
  const GeometryStageResult r =
      BuildGeometryChunks(scene, 200, 64u << 20, dir.path(), encode,
                          [&](std::uint32_t index, const GeometryChunk& c, EncodedChunk&& payloads) {
                            order.push_back(index);
                            std::uint32_t tag = ~0u;
                            std::memcpy(&tag, payloads[1].data(), 4);
                            if (tag != index || payloads[0] != EncodeGeometryChunk(c)) ++mismatches;
                          });
  ASSERT_EQ(r.chunk_bounds.size(), 17u);  // more chunks than are in flight at once
  ASSERT_EQ(order.size(), 17u);
  for (std::uint32_t i = 0; i < order.size(); ++i) EXPECT_EQ(order[i], i);
  EXPECT_EQ(mismatches, 0u);

  const std::uint64_t tight =
      200 * kChunkBytesPerTriangle + ExternalSorter<layout::Triangle>::kMinBudgetBytes;
  for (const std::uint64_t budget : {std::uint64_t(64u << 20), tight}) {
    std::size_t streamed = 0;
    try {
      BuildGeometryChunks(
          scene, 200, budget, dir.path(),
          [&](std::uint32_t index, const GeometryChunk& c) {
            if (index == 5) ThrowBadInput("chunk 5 does not encode");
            return encode(index, c);
          },
          [&](std::uint32_t, const GeometryChunk&, EncodedChunk&&) { ++streamed; });
      ADD_FAILURE() << "the encoder's error was lost (budget " << budget << ")";
    } catch (const Error& e) {
      EXPECT_EQ(int(e.code()), int(ExitCode::kBadInput));
      EXPECT_NE(std::string(e.what()).find("chunk 5 does not encode"), std::string::npos);
    }
    EXPECT_EQ(streamed, 5u) << "the chunks before the failing one were streamed, none after";
    EXPECT_TRUE(std::filesystem::is_empty(dir.path())) << "the sort's run files must be gone";
  }
}

TEST(Hlbvh, GeometryChunksErrors) {
  TempDir dir;
  Scene scene = MakeScene(100, 3);
  auto code_of = [&](const Scene& sc, std::uint64_t chunk, std::uint64_t budget) {
    try {
      BuildGeometryChunks(sc, chunk, budget, dir.path(), nullptr);
    } catch (const Error& e) {
      return int(e.code());
    }
    return 0;
  };
  EXPECT_EQ(code_of(scene, 0, 64u << 20), int(ExitCode::kBadArguments));
  EXPECT_EQ(code_of(scene, 100, 1000), int(ExitCode::kResourceLimit));
  EXPECT_EQ(code_of(scene, 1, 64u << 20), 0);  // one triangle per chunk works
  scene.triangles[7].material = 99;
  EXPECT_EQ(code_of(scene, 50, 64u << 20), int(ExitCode::kBadInput));
  scene.triangles[7].material = 0;
  scene.triangles[9].p[1].y = INFINITY;
  EXPECT_EQ(code_of(scene, 50, 64u << 20), int(ExitCode::kBadInput));
  EXPECT_EQ(code_of(Scene{}, 50, 64u << 20), 0);
}

TEST(Hlbvh, ChunkSizesAreBalanced) {
  EXPECT_EQ(ChunkSizes(0, 10), std::vector<std::uint64_t>{});
  EXPECT_EQ(ChunkSizes(10, 10), std::vector<std::uint64_t>{10});
  EXPECT_EQ(ChunkSizes(11, 10), (std::vector<std::uint64_t>{6, 5}));
  EXPECT_EQ(ChunkSizes(3, 1), (std::vector<std::uint64_t>{1, 1, 1}));
  for (std::uint64_t total : {1u, 999u, 1000u, 1001u, 123457u})
    for (std::uint64_t chunk : {1u, 7u, 500u, 1000u}) {
      const auto sizes = ChunkSizes(total, chunk);
      EXPECT_EQ(sizes.size(), (total + chunk - 1) / chunk);
      std::uint64_t sum = 0;
      for (std::uint64_t s : sizes) {
        sum += s;
        EXPECT_LE(s, chunk);
        EXPECT_LE(s, sizes.back() + 1);
        EXPECT_GE(s, sizes.back());
      }
      EXPECT_EQ(sum, total);
    }
}

}  // namespace
}  // namespace ooc::prep
