// Tests of PARTITIONMATRIX (partition.h): termination, the submatrices tile the matrix, the
// budget, conservative mesh-chunk bits, and that occluders drive the split.
#include "ooc/prep/view/partition.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <functional>
#include <numeric>
#include <random>

#include "ooc/format/error.h"
#include "ooc/prep/view/light_blocks.h"
#include "ooc/prep/view/light_chunk_cache.h"

namespace ooc::prep {
namespace {

constexpr std::uint32_t kLeaf = layout::kLightLeafBit;

struct Vpl {
  float position[3];
  float normal[3];
  float energy[3];
};

int LongestAxis(const Bounds3& b) {
  int axis = 0;
  for (int k = 1; k < 3; ++k)
    if (b.hi[k] - b.lo[k] > b.hi[axis] - b.lo[axis]) axis = k;
  return axis;
}

// node_index (per node, leaves first: parent internal node, first leaf) of a tree whose leaves
// are stored in tree order, as the format's ValidateLightTree requires.
void FillNodeIndex(LightTree& tree) {
  const std::size_t n = tree.leaf_count(), m = tree.internal_count();
  tree.node_index.assign(2 * (n + m), 0);
  // Records `ref`'s entry and returns its first leaf.
  std::function<std::uint32_t(std::uint32_t, std::uint32_t)> walk;
  walk = [&](std::uint32_t ref, std::uint32_t parent) {
    std::size_t slot = ref & ~kLeaf;
    std::uint32_t first = ref & ~kLeaf;
    if (!(ref & kLeaf)) {
      slot = n + ref;
      first = std::min(walk(tree.node_children[2 * ref], ref), walk(tree.node_children[2 * ref + 1], ref));
    }
    tree.node_index[2 * slot] = parent;
    tree.node_index[2 * slot + 1] = first;
    return first;
  };
  if (tree.root != layout::kInvalidIndex) walk(tree.root, layout::kInvalidIndex);
}

// A median-split kd light tree in the SoA layout (the light stage's builder is not ours to test
// here); leaves are stored in tree order.
LightTree BuildLightTree(std::vector<Vpl> vpls) {
  LightTree tree;
  std::function<std::uint32_t(std::size_t, std::size_t, std::uint32_t)> build =
      [&](std::size_t first, std::size_t last, std::uint32_t parent) -> std::uint32_t {
    if (last - first == 1) {
      const Vpl& v = vpls[first];
      const std::uint32_t leaf = tree.leaf_count();
      tree.leaf_energy.insert(tree.leaf_energy.end(), v.energy, v.energy + 3);
      tree.leaf_position.insert(tree.leaf_position.end(), v.position, v.position + 3);
      tree.leaf_normal.insert(tree.leaf_normal.end(), v.normal, v.normal + 3);
      return kLeaf | leaf;
    }
    Bounds3 b;
    for (std::size_t i = first; i < last; ++i) b.Extend(vpls[i].position);
    const int axis = LongestAxis(b);
    std::sort(vpls.begin() + std::ptrdiff_t(first), vpls.begin() + std::ptrdiff_t(last),
              [axis](const Vpl& x, const Vpl& y) { return x.position[axis] < y.position[axis]; });
    const std::uint32_t node = tree.internal_count();
    tree.node_energy.insert(tree.node_energy.end(), 3, 0.0f);
    tree.node_cone.insert(tree.node_cone.end(), {0, 0, 1, -2});
    tree.node_bounds.insert(tree.node_bounds.end(), {b.lo[0], b.lo[1], b.lo[2], b.hi[0], b.hi[1], b.hi[2]});
    tree.node_children.insert(tree.node_children.end(), 2, 0u);
    tree.node_leaf_count.push_back(std::uint32_t(last - first));
    const std::size_t mid = (first + last) / 2;
    const std::uint32_t a = build(first, mid, node), c = build(mid, last, node);
    tree.node_children[2 * node] = a;
    tree.node_children[2 * node + 1] = c;
    for (std::size_t i = first; i < last; ++i)
      for (int k = 0; k < 3; ++k) tree.node_energy[3 * node + k] += vpls[i].energy[k];
    (void)parent;
    return node;
  };
  if (!vpls.empty()) tree.root = build(0, vpls.size(), layout::kInvalidIndex);
  FillNodeIndex(tree);
  return tree;
}

// The two-level hierarchy: VPLs sorted along x into chunks of `per_chunk`, a kd tree per chunk
// and a top-level tree over the chunk bounds.
struct TwoLevelLights {
  std::vector<LightTree> chunks;
  LightTree top;
  std::vector<std::uint64_t> chunk_offset;  // global VPL id of each chunk's leaf 0
};

TwoLevelLights BuildLights(std::vector<Vpl> vpls, std::size_t per_chunk) {
  TwoLevelLights lights;
  std::stable_sort(vpls.begin(), vpls.end(),
                   [](const Vpl& a, const Vpl& b) { return a.position[0] < b.position[0]; });
  std::vector<Bounds3> bounds;
  std::uint64_t offset = 0;
  for (std::size_t first = 0; first < vpls.size(); first += per_chunk) {
    std::vector<Vpl> part(vpls.begin() + std::ptrdiff_t(first),
                          vpls.begin() + std::ptrdiff_t(std::min(vpls.size(), first + per_chunk)));
    Bounds3 b;
    for (const Vpl& v : part) b.Extend(v.position);
    bounds.push_back(b);
    lights.chunk_offset.push_back(offset);
    offset += part.size();
    lights.chunks.push_back(BuildLightTree(std::move(part)));
  }
  // Top level over chunk indices (already in x order): a balanced binary tree.
  LightTree& top = lights.top;
  std::function<std::uint32_t(std::size_t, std::size_t)> build = [&](std::size_t first,
                                                                     std::size_t last) -> std::uint32_t {
    if (last - first == 1) return kLeaf | std::uint32_t(first);
    Bounds3 b;
    for (std::size_t i = first; i < last; ++i) b.Extend(bounds[i]);
    const std::uint32_t node = top.internal_count();
    top.node_energy.insert(top.node_energy.end(), 3, 1.0f);
    top.node_cone.insert(top.node_cone.end(), {0, 0, 1, -2});
    top.node_bounds.insert(top.node_bounds.end(), {b.lo[0], b.lo[1], b.lo[2], b.hi[0], b.hi[1], b.hi[2]});
    top.node_children.insert(top.node_children.end(), 2, 0u);
    top.node_leaf_count.push_back(std::uint32_t(last - first));
    const std::size_t mid = (first + last) / 2;
    const std::uint32_t a = build(first, mid), c = build(mid, last);
    top.node_children[2 * node] = a;
    top.node_children[2 * node + 1] = c;
    return node;
  };
  if (!bounds.empty()) top.root = build(0, bounds.size());
  // The leaf arrays hold a digest per chunk (energy, box centre, no normal), as the light
  // stage's top-level tree has; PARTITIONMATRIX never reads them.
  for (std::size_t c = 0; c < bounds.size(); ++c) {
    const LightTree& chunk = lights.chunks[c];
    float energy[3] = {0, 0, 0};
    for (std::size_t i = 0; i < chunk.leaf_energy.size(); ++i) energy[i % 3] += chunk.leaf_energy[i];
    for (int k = 0; k < 3; ++k) {
      top.leaf_energy.push_back(energy[k]);
      top.leaf_position.push_back(0.5f * bounds[c].lo[k] + 0.5f * bounds[c].hi[k]);
      top.leaf_normal.push_back(0.0f);
    }
  }
  FillNodeIndex(top);
  return lights;
}

using Triangle = std::array<std::array<float, 3>, 3>;

struct Mesh {
  std::vector<std::vector<Triangle>> chunks;
  std::vector<Bounds3> chunk_bounds;
  std::vector<layout::BvhNode> top_level;
};

// Chunks of `per_chunk` triangles (sorted along x) and a median BVH over the chunk boxes with
// one chunk per leaf, as the geometry stage's HLBVH has.
Mesh BuildMesh(std::vector<Triangle> triangles, std::size_t per_chunk) {
  Mesh mesh;
  std::sort(triangles.begin(), triangles.end(),
            [](const Triangle& a, const Triangle& b) { return a[0][0] < b[0][0]; });
  for (std::size_t first = 0; first < triangles.size(); first += per_chunk) {
    mesh.chunks.emplace_back(
        triangles.begin() + std::ptrdiff_t(first),
        triangles.begin() + std::ptrdiff_t(std::min(triangles.size(), first + per_chunk)));
    Bounds3 b;
    for (const Triangle& t : mesh.chunks.back())
      for (const auto& v : t) b.Extend(v.data());
    mesh.chunk_bounds.push_back(b);
  }
  if (mesh.chunks.empty()) return mesh;
  std::vector<std::uint32_t> order(mesh.chunks.size());
  std::iota(order.begin(), order.end(), 0u);
  mesh.top_level.emplace_back();
  auto range_bounds = [&](std::size_t first, std::size_t last) {
    Bounds3 b;
    for (std::size_t i = first; i < last; ++i) b.Extend(mesh.chunk_bounds[order[i]]);
    return b;
  };
  std::function<void(std::uint32_t, std::size_t, std::size_t)> build =
      [&](std::uint32_t node, std::size_t first, std::size_t last) {
        const std::size_t count = last - first;
        std::size_t ranges[2][2] = {{first, first + (count + 1) / 2}, {first + (count + 1) / 2, last}};
        if (count == 1) ranges[1][0] = ranges[1][1] = last;
        for (int k = 0; k < 2; ++k) {
          const auto [lo, hi] = std::pair(ranges[k][0], ranges[k][1]);
          if (lo == hi) {
            mesh.top_level[node].child[k] = layout::kInvalidIndex;
            mesh.top_level[node].count[k] = 0;
            continue;
          }
          const Bounds3 b = range_bounds(lo, hi);
          float* blo = k == 0 ? mesh.top_level[node].lo0 : mesh.top_level[node].lo1;
          float* bhi = k == 0 ? mesh.top_level[node].hi0 : mesh.top_level[node].hi1;
          for (int a = 0; a < 3; ++a) blo[a] = b.lo[a], bhi[a] = b.hi[a];
          if (hi - lo == 1) {
            mesh.top_level[node].child[k] = order[lo];
            mesh.top_level[node].count[k] = 1;
          } else {
            const std::uint32_t child = std::uint32_t(mesh.top_level.size());
            mesh.top_level.emplace_back();
            mesh.top_level[node].child[k] = child;
            mesh.top_level[node].count[k] = 0;
            build(child, lo, hi);
          }
        }
      };
  build(0, 0, order.size());
  return mesh;
}

// Slab test of the segment p->q against box b shrunk by a relative hair (so rounding cannot
// turn a graze into a hit).
bool SegmentHitsBox(const std::array<double, 3>& p, const std::array<double, 3>& q, const Bounds3& b) {
  double t0 = 0, t1 = 1;
  for (int k = 0; k < 3; ++k) {
    double hair = 1e-9 * (1 + std::fabs(double(b.lo[k])) + std::fabs(double(b.hi[k])));
    if (double(b.hi[k]) - double(b.lo[k]) <= 2 * hair) hair = 0;  // flat box: keep it flat
    const double lo = double(b.lo[k]) + hair, hi = double(b.hi[k]) - hair;
    const double d = q[k] - p[k];
    if (d == 0) {
      if (p[k] < lo || p[k] > hi) return false;
      continue;
    }
    double ta = (lo - p[k]) / d, tb = (hi - p[k]) / d;
    if (ta > tb) std::swap(ta, tb);
    t0 = std::max(t0, ta);
    t1 = std::min(t1, tb);
    if (t0 > t1) return false;
  }
  return true;
}

struct Scene {
  std::vector<layout::SurfaceSample> samples;
  SampleTree sample_tree;
  TwoLevelLights lights;
  Mesh mesh;
};

std::vector<Vpl> RandomVpls(std::mt19937& rng, std::size_t n, const float lo[3], const float hi[3]) {
  std::vector<Vpl> vpls(n);
  for (Vpl& v : vpls) {
    for (int k = 0; k < 3; ++k) {
      v.position[k] = std::uniform_real_distribution<float>(lo[k], hi[k])(rng);
      v.normal[k] = k == 2 ? 1.0f : 0.0f;
      v.energy[k] = 1.0f;
    }
  }
  return vpls;
}

std::vector<layout::SurfaceSample> RandomSamples(std::mt19937& rng, std::size_t n, const float lo[3],
                                                 const float hi[3]) {
  std::vector<layout::SurfaceSample> samples(n);
  for (std::size_t i = 0; i < n; ++i) {
    for (int k = 0; k < 3; ++k) {
      samples[i].position[k] = std::uniform_real_distribution<float>(lo[k], hi[k])(rng);
      samples[i].normal[k] = k == 2 ? 1.0f : 0.0f;
    }
    samples[i].pixel = std::uint32_t(i);
  }
  return samples;
}

std::vector<Triangle> RandomTriangles(std::mt19937& rng, std::size_t n, const float lo[3], const float hi[3],
                                      float size) {
  std::vector<Triangle> tris(n);
  std::uniform_real_distribution<float> jitter(-size, size);
  for (Triangle& t : tris) {
    float c[3];
    for (int k = 0; k < 3; ++k) c[k] = std::uniform_real_distribution<float>(lo[k], hi[k])(rng);
    for (auto& v : t)
      for (int k = 0; k < 3; ++k) v[k] = lo[k] == hi[k] ? lo[k] : c[k] + jitter(rng);
  }
  return tris;
}

// Every invariant of a partition: the submatrices tile the matrix exactly once, each fits the
// budget, and their bits are conservative for segments between their samples and VPLs.
// Returns how many (segment, chunk) crossings were checked.
std::size_t ExpectValidPartition(const Scene& scene, const PartitionResult& result,
                                 const PartitionOptions& options) {
  const InMemoryLightHierarchy lights(scene.lights.top, scene.lights.chunks);
  const std::size_t s_count = scene.samples.size();
  const std::size_t v_count = std::size_t(lights.VplCount());
  std::vector<std::uint8_t> cover(s_count * v_count, 0);
  std::mt19937 rng(99);
  std::size_t checked_segments = 0, missed_bits = 0;
  for (const Submatrix& sub : result.submatrices) {
    EXPECT_LE(sub.footprint_bytes, options.device_budget);
    EXPECT_EQ(sub.footprint_bytes, SubmatrixFootprintBytes(sub.sample_count, sub.light_leaf_count,
                                                           sub.light_leaf_count - 1, options.max_cut_size));
    const SampleNode& node = scene.sample_tree.nodes[sub.sample_node];
    EXPECT_EQ(node.first, sub.sample_first);
    EXPECT_EQ(node.count, sub.sample_count);
    EXPECT_EQ(sub.potential_mesh_chunks.size(), (scene.mesh.chunk_bounds.size() + 63) / 64);
    if (sub.potential_mesh_chunks.size() != (scene.mesh.chunk_bounds.size() + 63) / 64) return 0;
    // The VPLs below the light node, as (global id, position).
    std::vector<std::pair<std::uint64_t, std::array<double, 3>>> vpls;
    std::function<void(LightNodeRef)> collect = [&](LightNodeRef ref) {
      const LightNodeInfo info = lights.Node(ref);
      if (info.is_leaf) {
        EXPECT_TRUE(ref.IsVpl());
        const std::uint32_t leaf = ref.node & ~kLeaf;
        const float* p = &scene.lights.chunks[ref.chunk].leaf_position[3 * leaf];
        vpls.push_back({scene.lights.chunk_offset[ref.chunk] + leaf, {p[0], p[1], p[2]}});
        return;
      }
      collect(info.child[0]);
      collect(info.child[1]);
    };
    collect(sub.light);
    EXPECT_EQ(vpls.size(), sub.light_leaf_count);
    for (std::uint32_t s = sub.sample_first; s < sub.sample_first + sub.sample_count; ++s)
      for (const auto& v : vpls) ++cover[s * v_count + v.first];
    // Conservative bits: random (sample, VPL) segments of the submatrix against every chunk box.
    for (int i = 0; i < 24; ++i) {
      const auto& sample = scene.samples[sub.sample_first + rng() % sub.sample_count];
      const auto& v = vpls[rng() % vpls.size()];
      const std::array<double, 3> p = {sample.position[0], sample.position[1], sample.position[2]};
      for (std::size_t c = 0; c < scene.mesh.chunk_bounds.size(); ++c) {
        if (!SegmentHitsBox(p, v.second, scene.mesh.chunk_bounds[c])) continue;
        ++checked_segments;
        if (!((sub.potential_mesh_chunks[c / 64] >> (c % 64)) & 1) && missed_bits++ < 5)
          ADD_FAILURE() << "chunk " << c << " is crossed by a shadow ray of a submatrix but its bit is clear";
      }
    }
  }
  std::size_t bad = 0;
  for (std::size_t i = 0; i < cover.size(); ++i)
    if (cover[i] != 1 && bad++ < 5)
      ADD_FAILURE() << "sample " << i / v_count << " x VPL " << i % v_count << " covered " << int(cover[i])
                    << " times";
  EXPECT_EQ(bad, 0u);
  EXPECT_EQ(missed_bits, 0u);
  return checked_segments;
}

Scene MakeScene(std::vector<layout::SurfaceSample> samples, std::vector<Vpl> vpls, std::size_t vpls_per_chunk,
                std::vector<Triangle> triangles, std::size_t triangles_per_chunk) {
  Scene scene;
  scene.samples = std::move(samples);
  scene.sample_tree = ClusterSurfaceSamples(scene.samples, 4);
  scene.lights = BuildLights(std::move(vpls), vpls_per_chunk);
  scene.mesh = BuildMesh(std::move(triangles), triangles_per_chunk);
  return scene;
}

PartitionResult RunPartition(const Scene& scene, const PartitionOptions& options) {
  const InMemoryLightHierarchy lights(scene.lights.top, scene.lights.chunks);
  return PartitionMatrix(scene.sample_tree, lights, scene.mesh.chunk_bounds, scene.mesh.top_level, options);
}

TEST(Partition, RandomScenesTerminateTileTheMatrixAndFitTheBudget) {
  const float lo[3] = {-4, -4, -1}, hi[3] = {4, 4, 3};
  for (std::uint32_t seed = 1; seed <= 4; ++seed) {
    std::mt19937 rng(seed);
    Scene scene = MakeScene(RandomSamples(rng, 150, lo, hi), RandomVpls(rng, 200, lo, hi), 16,
                            RandomTriangles(rng, 240, lo, hi, 0.6f), 6);
    PartitionOptions options;
    options.device_budget = 24 << 10;  // far below the whole matrix: forces budget splits
    options.initial_sample_depth = seed % 3;
    options.initial_light_depth = (seed + 1) % 3;
    options.n_max = 16;
    options.threads = 2;
    const PartitionResult result = RunPartition(scene, options);
    ASSERT_GT(result.submatrices.size(), 1u);
    EXPECT_GT(result.stats.budget_splits, 0u);
    EXPECT_GE(result.stats.batches, result.stats.pairs_processed / options.n_max);
    EXPECT_GT(ExpectValidPartition(scene, result, options), 0u);  // some shadow rays crossed chunk boxes
    if (HasFatalFailure()) return;
  }
}

TEST(Partition, AllCoincidentSamples) {
  std::mt19937 rng(5);
  const float lo[3] = {-1, -1, -1}, hi[3] = {1, 1, 1};
  auto samples = RandomSamples(rng, 300, lo, hi);
  for (auto& s : samples) s.position[0] = 0.25f, s.position[1] = 0.5f, s.position[2] = 0.75f;
  Scene scene = MakeScene(std::move(samples), RandomVpls(rng, 100, lo, hi), 10,
                          RandomTriangles(rng, 100, lo, hi, 0.3f), 5);
  PartitionOptions options;
  options.device_budget = 16 << 10;
  const PartitionResult result = RunPartition(scene, options);
  EXPECT_GT(ExpectValidPartition(scene, result, options), 0u);  // some shadow rays crossed chunk boxes
}

TEST(Partition, CoincidentVplsAndSamples) {
  std::mt19937 rng(6);
  const float lo[3] = {0, 0, 0}, hi[3] = {0, 0, 0};
  const float tlo[3] = {-1, -1, -1}, thi[3] = {1, 1, 1};
  Scene scene = MakeScene(RandomSamples(rng, 64, lo, hi), RandomVpls(rng, 64, lo, hi), 8,
                          RandomTriangles(rng, 20, tlo, thi, 0.5f), 4);
  PartitionOptions options;
  options.device_budget = 1 << 20;
  options.initial_sample_depth = options.initial_light_depth = 0;
  const PartitionResult result = RunPartition(scene, options);
  // Identical boxes everywhere: no split changes a bit, so the root pair is the submatrix.
  EXPECT_EQ(result.submatrices.size(), 1u);
  ExpectValidPartition(scene, result, options);
}

TEST(Partition, FlatScene) {
  std::mt19937 rng(7);
  const float lo[3] = {-3, -3, 0}, hi[3] = {3, 3, 0};
  Scene scene = MakeScene(RandomSamples(rng, 120, lo, hi), RandomVpls(rng, 90, lo, hi), 9,
                          RandomTriangles(rng, 120, lo, hi, 0.4f), 4);
  PartitionOptions options;
  options.device_budget = 20 << 10;
  options.threads = 1;
  const PartitionResult result = RunPartition(scene, options);
  EXPECT_GT(ExpectValidPartition(scene, result, options), 0u);  // some shadow rays crossed chunk boxes
}

TEST(Partition, SingleSampleSingleVpl) {
  std::mt19937 rng(8);
  const float lo[3] = {0, 0, 0}, hi[3] = {1, 1, 1};
  Scene scene = MakeScene(RandomSamples(rng, 1, lo, hi), RandomVpls(rng, 1, lo, hi), 1,
                          RandomTriangles(rng, 3, lo, hi, 0.5f), 1);
  PartitionOptions options;
  const PartitionResult result = RunPartition(scene, options);
  ASSERT_EQ(result.submatrices.size(), 1u);
  EXPECT_EQ(result.submatrices[0].sample_count, 1u);
  EXPECT_EQ(result.submatrices[0].light_leaf_count, 1u);
  EXPECT_TRUE(result.submatrices[0].light.IsVpl());
  EXPECT_EQ(result.stats.leaf_outputs, 1u);
  ExpectValidPartition(scene, result, options);
}

TEST(Partition, NoSamplesOrNoVplsGiveNoSubmatrices) {
  std::mt19937 rng(9);
  const float lo[3] = {0, 0, 0}, hi[3] = {1, 1, 1};
  Scene scene = MakeScene({}, RandomVpls(rng, 5, lo, hi), 2, {}, 1);
  EXPECT_TRUE(RunPartition(scene, PartitionOptions{}).submatrices.empty());
  Scene no_lights = MakeScene(RandomSamples(rng, 5, lo, hi), {}, 2, {}, 1);
  EXPECT_TRUE(RunPartition(no_lights, PartitionOptions{}).submatrices.empty());
}

// Samples on the left, VPLs on both sides; a wall (one mesh chunk) at x = 0.
Scene WallScene(float wall_x) {
  std::mt19937 rng(10);
  const float slo[3] = {-2, -1, -1}, shi[3] = {-1, 1, 1};
  const float llo[3] = {-2, -1, -1}, lhi[3] = {-1, 1, 1};
  const float rlo[3] = {1, -1, -1}, rhi[3] = {2, 1, 1};
  auto vpls = RandomVpls(rng, 32, llo, lhi);
  const auto right = RandomVpls(rng, 32, rlo, rhi);
  vpls.insert(vpls.end(), right.begin(), right.end());
  std::vector<Triangle> wall = {Triangle{{{wall_x, -5, -5}, {wall_x, 5, -5}, {wall_x, 5, 5}}},
                                Triangle{{{wall_x, -5, -5}, {wall_x, 5, 5}, {wall_x, -5, 5}}}};
  return MakeScene(RandomSamples(rng, 64, slo, shi), std::move(vpls), 8, std::move(wall), 2);
}

TEST(Partition, AWallBetweenTwoHalvesSplitsTheMatrix) {
  PartitionOptions options;
  options.device_budget = 1ull << 30;
  options.initial_sample_depth = options.initial_light_depth = 0;
  const Scene wall = WallScene(0);
  const PartitionResult split = RunPartition(wall, options);
  EXPECT_GT(split.submatrices.size(), 1u);
  EXPECT_EQ(split.stats.budget_splits, 0u);
  EXPECT_GT(ExpectValidPartition(wall, split, options), 0u);  // some shadow rays crossed chunk boxes
  // The light side is split: the VPLs behind the wall get their own submatrix, whose bits hold
  // the wall, while the submatrix of the VPLs in front of it has no potential occluder.
  int with_wall = 0, without = 0;
  for (const Submatrix& s : split.submatrices) (s.potential_mesh_chunks[0] & 1) ? ++with_wall : ++without;
  EXPECT_GT(with_wall, 0);
  EXPECT_GT(without, 0);
  // Moving the wall out of the way leaves one submatrix: the XOR counts drive the split.
  const Scene away = WallScene(10);
  const PartitionResult whole = RunPartition(away, options);
  EXPECT_EQ(whole.submatrices.size(), 1u);
  ExpectValidPartition(away, whole, options);
}

// Past max_submatrices the partition either fails (floors the user gave) or raises both split
// floors until it fits, and the result is the partition at the floors it reports.
TEST(Partition, RaisesTheSplitFloorsPastTheSubmatrixLimit) {
  const float lo[3] = {-4, -4, -1}, hi[3] = {4, 4, 3};
  std::mt19937 rng(5);
  Scene scene = MakeScene(RandomSamples(rng, 300, lo, hi), RandomVpls(rng, 400, lo, hi), 16,
                          RandomTriangles(rng, 240, lo, hi, 0.6f), 6);
  const InMemoryLightHierarchy lights(scene.lights.top, scene.lights.chunks);
  PartitionOptions options;
  options.device_budget = 1ull << 30;  // no budget splits: only the visibility splits count
  options.threads = 2;
  const std::size_t free_count = RunPartition(scene, options).submatrices.size();
  ASSERT_GT(free_count, 16u);
  options.max_submatrices = std::uint32_t(free_count / 4);

  EXPECT_THROW(PartitionMatrixRaisingFloors(scene.sample_tree, lights, scene.mesh.chunk_bounds,
                                            scene.mesh.top_level, options, false),
               PartitionOverflow);
  try {
    RunPartition(scene, options);
    ADD_FAILURE() << "no overflow";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ExitCode::kResourceLimit);
  }

  const FloorRaisedPartition raised = PartitionMatrixRaisingFloors(
      scene.sample_tree, lights, scene.mesh.chunk_bounds, scene.mesh.top_level, options, true);
  EXPECT_GE(raised.raises, 1u);
  EXPECT_EQ(raised.min_split_samples, 1u << raised.raises);
  EXPECT_EQ(raised.min_split_vpls, 1u << raised.raises);
  EXPECT_LE(raised.partition.submatrices.size(), options.max_submatrices);
  EXPECT_GT(raised.partition.submatrices.size(), 0u);
  PartitionOptions at = options;
  at.min_split_samples = raised.min_split_samples;
  at.min_split_vpls = raised.min_split_vpls;
  ExpectValidPartition(scene, raised.partition, at);
  const PartitionResult direct = RunPartition(scene, at);
  ASSERT_EQ(direct.submatrices.size(), raised.partition.submatrices.size());
  for (std::size_t i = 0; i < direct.submatrices.size(); ++i) {
    EXPECT_EQ(direct.submatrices[i].sample_node, raised.partition.submatrices[i].sample_node);
    EXPECT_EQ(direct.submatrices[i].light_leaf_count, raised.partition.submatrices[i].light_leaf_count);
    // The raised attempts take SPLITNODES's results from the earlier ones where the floors
    // decide alike (SplitMemo): the same submatrices, shafts and all.
    EXPECT_EQ(direct.submatrices[i].light, raised.partition.submatrices[i].light);
    EXPECT_EQ(direct.submatrices[i].potential_mesh_chunks,
              raised.partition.submatrices[i].potential_mesh_chunks);
    EXPECT_EQ(direct.submatrices[i].footprint_bytes, raised.partition.submatrices[i].footprint_bytes);
  }
  EXPECT_EQ(direct.stats.pairs_processed, raised.partition.stats.pairs_processed);
  EXPECT_EQ(direct.stats.shafts, raised.partition.stats.shafts);
  EXPECT_EQ(direct.stats.reused_splits, 0u);
  EXPECT_GT(raised.partition.stats.reused_splits, 0u) << "the raised attempt reused no split";
  EXPECT_LT(raised.partition.stats.reused_splits, raised.partition.stats.pairs_processed);
  // One raise less would not have fitted.
  at.min_split_samples = at.min_split_vpls = raised.min_split_samples / 2;
  EXPECT_THROW(RunPartition(scene, at), PartitionOverflow);

  // A limit no floor can meet ends in the overflow, after kMaxFloorRaises doublings.
  options.max_submatrices = 0;
  EXPECT_THROW(PartitionMatrixRaisingFloors(scene.sample_tree, lights, scene.mesh.chunk_bounds,
                                            scene.mesh.top_level, options, true),
               PartitionOverflow);
}

// The overflow is decided from a lower bound of the final count (the output plus the pending
// pairs), before the output reaches the limit: it must still fire exactly when the partition's
// count exceeds the limit, never at a limit the partition meets.
TEST(Partition, OverflowsExactlyWhereTheCountPassesTheLimit) {
  const float lo[3] = {-4, -4, -1}, hi[3] = {4, 4, 3};
  std::mt19937 rng(5);
  Scene scene = MakeScene(RandomSamples(rng, 300, lo, hi), RandomVpls(rng, 400, lo, hi), 16,
                          RandomTriangles(rng, 240, lo, hi, 0.6f), 6);
  PartitionOptions options;
  options.device_budget = 1ull << 30;
  for (std::uint32_t n_max : {1u, 7u, 256u}) {
    SCOPED_TRACE(n_max);
    options.n_max = n_max;
    options.max_submatrices = kMaxSubmatrices;
    const std::size_t count = RunPartition(scene, options).submatrices.size();
    ASSERT_GT(count, 16u);
    options.max_submatrices = std::uint32_t(count);
    EXPECT_EQ(RunPartition(scene, options).submatrices.size(), count);
    options.max_submatrices = std::uint32_t(count - 1);
    EXPECT_THROW(RunPartition(scene, options), PartitionOverflow);
  }
}

TEST(Partition, DeterministicAcrossThreadCountsAndBatchSizes) {
  std::mt19937 rng(11);
  const float lo[3] = {-2, -2, -2}, hi[3] = {2, 2, 2};
  Scene scene = MakeScene(RandomSamples(rng, 100, lo, hi), RandomVpls(rng, 80, lo, hi), 8,
                          RandomTriangles(rng, 80, lo, hi, 0.5f), 4);
  PartitionOptions options;
  options.device_budget = 16 << 10;
  options.threads = 1;
  options.n_max = 1;
  const PartitionResult a = RunPartition(scene, options);
  EXPECT_EQ(a.stats.batches, a.stats.pairs_processed);
  options.threads = 3;
  const PartitionResult b = RunPartition(scene, options);
  ASSERT_EQ(a.submatrices.size(), b.submatrices.size());
  for (std::size_t i = 0; i < a.submatrices.size(); ++i) {
    EXPECT_EQ(a.submatrices[i].sample_node, b.submatrices[i].sample_node);
    EXPECT_EQ(a.submatrices[i].light, b.submatrices[i].light);
    EXPECT_EQ(a.submatrices[i].potential_mesh_chunks, b.submatrices[i].potential_mesh_chunks);
  }
  options.n_max = 1000;  // batch size changes the order, never the partition's validity
  ExpectValidPartition(scene, RunPartition(scene, options), options);
}

// The chunk trees read back through a bounded cache (copies, as the build decodes them
// from the archive; BuildTest.LightChunkCacheSizeDoesNotChangeTheArchive covers the decode) must give exactly
// the partition and the light blocks of the in-memory trees, even when the cache holds one tree and several
// threads share it.
TEST(Partition, StreamedHierarchyThroughATinyCacheMatchesInMemory) {
  std::mt19937 rng(5);
  const float lo[3] = {-3, -3, -1}, hi[3] = {3, 3, 2};
  Scene scene = MakeScene(RandomSamples(rng, 160, lo, hi), RandomVpls(rng, 300, lo, hi), 12,
                          RandomTriangles(rng, 120, lo, hi, 0.5f), 5);
  const std::size_t chunks = scene.lights.chunks.size();
  ASSERT_GT(chunks, 10u);
  std::vector<std::uint32_t> roots;
  std::vector<std::uint64_t> vpls;
  for (const LightTree& t : scene.lights.chunks) roots.push_back(t.root), vpls.push_back(t.leaf_count());
  const LightChunkCache cache(roots, vpls, 1, [&](std::uint32_t c) {
    return scene.lights.chunks[c];  // a copy, as a decode from the archive would give
  });
  const StreamedLightHierarchy streamed(scene.lights.top, cache);
  const InMemoryLightHierarchy in_memory(scene.lights.top, scene.lights.chunks);
  EXPECT_EQ(streamed.VplCount(), in_memory.VplCount());
  EXPECT_EQ(streamed.Root(), in_memory.Root());
  PartitionOptions options;
  options.device_budget = 20 << 10;
  options.threads = 3;
  options.n_max = 8;
  const PartitionResult a =
      PartitionMatrix(scene.sample_tree, in_memory, scene.mesh.chunk_bounds, scene.mesh.top_level, options);
  const PartitionResult b =
      PartitionMatrix(scene.sample_tree, streamed, scene.mesh.chunk_bounds, scene.mesh.top_level, options);
  ASSERT_GT(a.submatrices.size(), 4u);
  ASSERT_EQ(a.submatrices.size(), b.submatrices.size());
  for (std::size_t i = 0; i < a.submatrices.size(); ++i) {
    EXPECT_EQ(a.submatrices[i].sample_node, b.submatrices[i].sample_node);
    EXPECT_EQ(a.submatrices[i].light, b.submatrices[i].light);
    EXPECT_EQ(a.submatrices[i].light_leaf_count, b.submatrices[i].light_leaf_count);
    EXPECT_EQ(a.submatrices[i].potential_mesh_chunks, b.submatrices[i].potential_mesh_chunks);
  }
  EXPECT_EQ(a.stats.pairs_processed, b.stats.pairs_processed);
  // Light blocks: the whole tree, a chunk root and a node inside a chunk.
  std::vector<LightNodeRef> roots_to_copy = {in_memory.Root()};
  for (const Submatrix& m : a.submatrices) roots_to_copy.push_back(m.light);
  for (std::size_t i = 0; i < roots_to_copy.size(); ++i) {
    const auto x =
        EncodeLightTree(ExtractLightBlock(scene.lights.top, scene.lights.chunks, roots_to_copy[i], 7 + i));
    const auto y = EncodeLightTree(ExtractLightBlock(scene.lights.top, cache, roots_to_copy[i], 7 + i));
    ASSERT_EQ(x, y) << "light block " << i;
  }
  const LightChunkCacheStats st = cache.stats();
  EXPECT_GT(st.evictions, 0u);
  EXPECT_GT(st.loads, chunks);
}

TEST(LightChunkCache, EvictsLeastRecentlyUsedByBytesAndChecksWhatItLoads) {
  std::mt19937 rng(3);
  const float lo[3] = {0, 0, 0}, hi[3] = {1, 1, 1};
  const TwoLevelLights lights = BuildLights(RandomVpls(rng, 40, lo, hi), 10);
  ASSERT_EQ(lights.chunks.size(), 4u);
  std::vector<std::uint32_t> roots;
  std::vector<std::uint64_t> vpls;
  for (const LightTree& t : lights.chunks) roots.push_back(t.root), vpls.push_back(t.leaf_count());
  std::vector<std::uint32_t> loaded;
  const std::uint64_t two = LightTreeBytes(lights.chunks[0]) + LightTreeBytes(lights.chunks[1]);
  const LightChunkCache cache(roots, vpls, two, [&](std::uint32_t c) {
    loaded.push_back(c);
    return lights.chunks[c];
  });
  cache.Chunk(0);
  cache.Chunk(1);
  cache.Chunk(0);  // hit; 1 is now the least recently used
  cache.Chunk(2);  // evicts 1
  cache.Chunk(0);  // still cached
  cache.Chunk(1);  // reloaded
  EXPECT_EQ(loaded, (std::vector<std::uint32_t>{0, 1, 2, 1}));
  const LightChunkCacheStats st = cache.stats();
  EXPECT_EQ(st.hits, 2u);
  EXPECT_EQ(st.loads, 4u);
  EXPECT_GE(st.evictions, 2u);
  EXPECT_LE(st.peak_bytes, two + LightTreeBytes(lights.chunks[2]));
  // A tree that does not match what was written is bad input, not a silent substitute.
  const LightChunkCache wrong(roots, vpls, two, [&](std::uint32_t) {
    return lights.chunks[0].leaf_count() > 1 ? BuildLights(RandomVpls(rng, 1, lo, hi), 1).chunks[0]
                                             : LightTree{};
  });
  try {
    wrong.Chunk(0);
    ADD_FAILURE() << "a mismatching tree was accepted";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ExitCode::kBadInput);
    EXPECT_NE(std::string(e.what()).find("light chunk 0"), std::string::npos) << e.what();
  }
}

TEST(Partition, LeafPairOverBudgetIsAResourceLimit) {
  std::mt19937 rng(12);
  const float lo[3] = {0, 0, 0}, hi[3] = {1, 1, 1};
  Scene scene = MakeScene(RandomSamples(rng, 16, lo, hi), RandomVpls(rng, 4, lo, hi), 2, {}, 1);
  PartitionOptions options;
  options.device_budget = 1000;  // less than 4 samples' state
  try {
    RunPartition(scene, options);
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ExitCode::kResourceLimit);
    EXPECT_NE(std::string(e.what()).find("--device-budget"), std::string::npos);
  }
}

TEST(Partition, BadHierarchiesAreBadInput) {
  std::mt19937 rng(13);
  const float lo[3] = {0, 0, 0}, hi[3] = {1, 1, 1};
  Scene scene = MakeScene(RandomSamples(rng, 8, lo, hi), RandomVpls(rng, 8, lo, hi), 4,
                          RandomTriangles(rng, 8, lo, hi, 0.2f), 2);
  auto expect_bad = [](const std::function<void()>& f) {
    try {
      f();
      ADD_FAILURE() << "no error";
    } catch (const Error& e) {
      EXPECT_EQ(e.code(), ExitCode::kBadInput);
    }
  };
  TwoLevelLights broken = scene.lights;
  broken.chunks[0].node_children[0] = 999;  // out of range
  expect_bad([&] { InMemoryLightHierarchy h(broken.top, broken.chunks); });
  broken = scene.lights;
  broken.top.node_children[1] = broken.top.node_children[0];  // a chunk referenced twice
  expect_bad([&] { InMemoryLightHierarchy h(broken.top, broken.chunks); });
  broken = scene.lights;
  broken.chunks[1].node_leaf_count[0] += 1;
  expect_bad([&] { InMemoryLightHierarchy h(broken.top, broken.chunks); });
  broken = scene.lights;
  broken.chunks.pop_back();  // a top-level leaf names a chunk that is not there
  expect_bad([&] { InMemoryLightHierarchy h(broken.top, broken.chunks); });
  broken = scene.lights;
  broken.top.node_index[0] = 5;  // a wrong parent: the format's check, now also prep's
  expect_bad([&] { InMemoryLightHierarchy h(broken.top, broken.chunks); });
  std::vector<layout::BvhNode> bvh = scene.mesh.top_level;
  bvh[0].child[0] = 77;
  bvh[0].count[0] = 0;
  expect_bad([&] { ValidateTopLevelBvh(bvh, scene.mesh.chunk_bounds.size()); });
  bvh = scene.mesh.top_level;
  bvh[0].count[1] = 0;
  bvh[0].child[1] = layout::kInvalidIndex;  // half the chunks unreachable
  expect_bad([&] { ValidateTopLevelBvh(bvh, scene.mesh.chunk_bounds.size()); });
}

TEST(Partition, PotentialMeshChunksMatchBruteForceOverAllChunks) {
  std::mt19937 rng(14);
  const float lo[3] = {-5, -5, -5}, hi[3] = {5, 5, 5};
  const Mesh mesh = BuildMesh(RandomTriangles(rng, 400, lo, hi, 0.3f), 2);
  std::uniform_real_distribution<float> u(-5, 5);
  int set = 0, clear = 0;
  for (int i = 0; i < 50; ++i) {
    Bounds3 a, b;
    const float p[3] = {u(rng), u(rng), u(rng)}, q[3] = {u(rng), u(rng), u(rng)};
    const float p2[3] = {p[0] + 0.5f, p[1] + 0.5f, p[2] + 0.5f},
                q2[3] = {q[0] + 0.3f, q[1] + 0.3f, q[2] + 0.3f};
    a.Extend(p), a.Extend(p2), b.Extend(q), b.Extend(q2);
    const Shaft shaft = ComputeBoundingShaft(a, b);
    std::vector<std::uint64_t> fast, brute;
    ComputePotentialMeshChunk(shaft, mesh.chunk_bounds, mesh.top_level, fast);
    ComputePotentialMeshChunk(shaft, mesh.chunk_bounds, {}, brute);  // no HLBVH: every chunk
    EXPECT_EQ(fast, brute);                                          // pruning by HLBVH boxes loses nothing
    for (std::size_t c = 0; c < mesh.chunk_bounds.size(); ++c)
      ((brute[c / 64] >> (c % 64)) & 1) ? ++set : ++clear;
  }
  EXPECT_GT(set, 0);
  EXPECT_GT(clear, set);  // the shafts cull most chunks
}

}  // namespace
}  // namespace ooc::prep
