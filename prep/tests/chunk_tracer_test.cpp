// The chunk tracer's pass (TraceClosestHits) against tracing every ray through every chunk in
// id order: the tree over the chunk boxes may only skip work, never change a hit.
#include "ooc/prep/geometry/chunk_tracer.h"

#include <gtest/gtest.h>

#include <cstring>
#include <random>
#include <vector>

#include "ooc/prep/geometry/embree_device.h"
#include "ooc/prep/geometry/sbvh.h"

namespace ooc::prep {
namespace {

// Chunks of small random triangles in a grid of cells (one chunk per cell, some cells far
// apart), plus a chunk far from every ray, which a pass must never load.
struct Scene {
  std::vector<GeometryChunk> chunks;
  std::size_t unreachable = 0;
};

layout::Triangle RandomTriangle(std::mt19937& rng, const float centre[3], float spread, std::uint32_t prim) {
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  layout::Triangle t{};
  float* v[3] = {t.v0, t.v1, t.v2};
  float base[3];
  for (int k = 0; k < 3; ++k) base[k] = centre[k] + spread * u(rng);
  for (float* p : v)
    for (int k = 0; k < 3; ++k) p[k] = base[k] + 0.6f * u(rng);
  t.prim_id = prim;
  return t;
}

Scene MakeScene(RTCDevice device) {
  std::mt19937 rng(7);
  Scene scene;
  std::uint32_t prim = 0;
  for (int x = 0; x < 5; ++x)
    for (int y = 0; y < 4; ++y)
      for (int z = 0; z < 3; ++z) {
        const float centre[3] = {2.0f * float(x), 2.0f * float(y), 2.0f * float(z)};
        std::vector<layout::Triangle> tris;
        for (int i = 0; i < 80; ++i) tris.push_back(RandomTriangle(rng, centre, 0.9f, prim++));
        scene.chunks.push_back(ConstructSbvh(device, tris));
      }
  // Coincident triangles in two chunks: equal distances must go to the lower prim id in any
  // visiting order.
  const float shared[3] = {4.0f, 3.0f, 2.0f};
  std::mt19937 twin(11);
  const layout::Triangle a = RandomTriangle(twin, shared, 0.5f, prim++);
  layout::Triangle b = a;
  b.prim_id = prim++;
  scene.chunks.push_back(ConstructSbvh(device, std::vector<layout::Triangle>{b}));
  scene.chunks.push_back(ConstructSbvh(device, std::vector<layout::Triangle>{a}));
  const float far[3] = {1000.0f, 1000.0f, 1000.0f};
  scene.unreachable = scene.chunks.size();
  scene.chunks.push_back(
      ConstructSbvh(device, std::vector<layout::Triangle>{RandomTriangle(rng, far, 1, prim++)}));
  scene.chunks.push_back(ConstructSbvh(device, {}));  // an empty chunk
  return scene;
}

// Counts the loads of each chunk.
class CountingChunks final : public GeometryChunkSource {
 public:
  explicit CountingChunks(const std::vector<GeometryChunk>& chunks)
      : chunks_(chunks), loads_(chunks.size()) {}
  std::size_t chunk_count() const override { return chunks_.size(); }
  Bounds3 ChunkBounds(std::size_t c) const override { return chunks_[c].bounds; }
  GeometryChunk Load(std::size_t c) const override {
    ++loads_[c];
    return chunks_[c];
  }
  const std::vector<int>& loads() const { return loads_; }

 private:
  const std::vector<GeometryChunk>& chunks_;
  mutable std::vector<int> loads_;
};

// Rays from inside and outside the grid, in random directions, some with zero direction
// components (parallel to slabs: HitBox's infinite bounds) and some along an axis.
void MakeRays(std::size_t n, std::vector<glm::vec3>& origins, std::vector<glm::vec3>& dirs) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> pos(-1.0f, 10.0f), dir(-1.0f, 1.0f);
  origins.resize(n);
  dirs.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    origins[i] = glm::vec3(pos(rng), pos(rng), pos(rng));
    dirs[i] = glm::vec3(dir(rng), dir(rng), dir(rng));
    if (i % 7 == 0) dirs[i][i % 3] = 0.0f;
    if (i % 11 == 0) dirs[i] = glm::vec3(0.0f, 0.0f, i % 2 ? 1.0f : -1.0f);
  }
}

// The reference: every ray through every chunk, in id order.
std::vector<ClosestHit> TraceEveryChunk(const std::vector<GeometryChunk>& chunks,
                                        const std::vector<glm::vec3>& origins,
                                        const std::vector<glm::vec3>& dirs) {
  std::vector<ClosestHit> hits(dirs.size());
  for (const GeometryChunk& c : chunks) TraceChunkClosestHits(c, origins, dirs, hits, 1);
  return hits;
}

void ExpectSameHits(const std::vector<ClosestHit>& a, const std::vector<ClosestHit>& b) {
  ASSERT_EQ(a.size(), b.size());
  std::size_t hit = 0, differ = 0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    hit += a[i].hit();
    differ += std::memcmp(&a[i], &b[i], sizeof(ClosestHit)) != 0;
  }
  EXPECT_EQ(differ, 0u) << "of " << a.size() << " rays";
  EXPECT_GT(hit, a.size() / 4) << "too few hits: the comparison would be vacuous";
  EXPECT_LT(hit, a.size()) << "every ray hit: the misses are not tested";
}

// No chunk loaded twice in one pass, and the pass's count of loads is the source's; returns it.
std::size_t ExpectEachLoadedOnce(const CountingChunks& source, std::size_t loaded) {
  std::size_t loads = 0;
  for (int l : source.loads()) {
    EXPECT_LE(l, 1) << "a chunk loaded twice in one pass";
    loads += std::size_t(l);
  }
  EXPECT_EQ(loaded, loads);
  return loads;
}

TEST(ChunkTracer, TreePassFindsTheHitsOfEveryChunk) {
  EmbreeDevice device{"threads=1"};
  const Scene scene = MakeScene(device.get());
  std::vector<glm::vec3> origins, dirs;
  MakeRays(5000, origins, dirs);
  const std::vector<ClosestHit> expected = TraceEveryChunk(scene.chunks, origins, dirs);
  for (unsigned threads : {1u, 2u}) {
    CountingChunks source(scene.chunks);
    std::vector<ClosestHit> hits(dirs.size());
    const std::size_t loaded = TraceClosestHits(source, origins, dirs, hits, threads);
    ExpectSameHits(hits, expected);
    ExpectEachLoadedOnce(source, loaded);
    EXPECT_EQ(source.loads()[scene.unreachable], 0) << "a chunk no ray reaches was loaded";
    EXPECT_EQ(source.loads().back(), 0) << "the empty chunk was loaded";
  }
}

// Over 2^16 rays the partitions are split over the threads (chunk_tracer.cpp, kParallelRays).
TEST(ChunkTracer, ManyRaysOverTwoThreadsFindTheSameHits) {
  EmbreeDevice device{"threads=1"};
  const Scene scene = MakeScene(device.get());
  std::vector<glm::vec3> origins, dirs;
  MakeRays(70000, origins, dirs);
  const std::vector<ClosestHit> expected = TraceEveryChunk(scene.chunks, origins, dirs);
  InMemoryGeometryChunks source(scene.chunks);
  std::vector<ClosestHit> hits(dirs.size());
  TraceClosestHits(source, origins, dirs, hits, 2);
  ExpectSameHits(hits, expected);
}

// From 2^18 rays a pass loads the next chunk of its visit order while it traces one
// (chunk_tracer.cpp, kLoadAheadRays): the same hits, no chunk loaded twice, the count right, and
// only the chunk no ray reaches may be loaded for nothing (the empty one has no box).
TEST(ChunkTracer, LargePassLoadsAheadAndFindsTheSameHits) {
  EmbreeDevice device{"threads=1"};
  const Scene scene = MakeScene(device.get());
  std::vector<glm::vec3> origins, dirs;
  MakeRays(std::size_t(1) << 18, origins, dirs);
  const std::vector<ClosestHit> expected = TraceEveryChunk(scene.chunks, origins, dirs);
  CountingChunks source(scene.chunks);
  std::vector<ClosestHit> hits(dirs.size());
  const std::size_t loaded = TraceClosestHits(source, origins, dirs, hits, 2);
  ExpectSameHits(hits, expected);
  const std::size_t loads = ExpectEachLoadedOnce(source, loaded);
  // Every chunk the rays reach, and at most the unreachable one besides (loaded ahead when it
  // follows a reached one in the visit order).
  EXPECT_GE(loads, scene.chunks.size() - 2);
  EXPECT_LE(loads, scene.chunks.size() - 1);
  EXPECT_EQ(source.loads().back(), 0) << "the empty chunk was loaded";
}

TEST(ChunkTracer, SharedOriginAndNoChunks) {
  EmbreeDevice device{"threads=1"};
  const Scene scene = MakeScene(device.get());
  std::vector<glm::vec3> origins, dirs;
  MakeRays(3000, origins, dirs);
  origins.assign(1, glm::vec3(4.0f, 3.0f, 2.5f));  // inside the grid: most rays hit
  const std::vector<ClosestHit> expected = TraceEveryChunk(scene.chunks, origins, dirs);
  InMemoryGeometryChunks source(scene.chunks);
  std::vector<ClosestHit> hits(dirs.size());
  TraceClosestHits(source, origins, dirs, hits, 2);
  ExpectSameHits(hits, expected);

  InMemoryGeometryChunks none({});
  EXPECT_EQ(TraceClosestHits(none, origins, dirs, hits, 2), 0u);
  for (const ClosestHit& h : hits) EXPECT_FALSE(h.hit());
}

}  // namespace
}  // namespace ooc::prep
