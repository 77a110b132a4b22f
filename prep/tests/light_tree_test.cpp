// Tests of CONSTRUCTKDTREE / CONSTRUCTHIGHLEVELKDTREE (light_tree.h) and the light stage
// driver (light_chunks.h).
#include "ooc/prep/lights/light_tree.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <map>
#include <random>
#include <vector>

#include "ooc/format/error.h"
#include "ooc/prep/geometry/morton.h"
#include "ooc/prep/lights/light_chunks.h"

namespace ooc::prep {
namespace {

using layout::kInvalidIndex;
using layout::kLightLeafBit;

bool IsLeaf(std::uint32_t ref) { return (ref & kLightLeafBit) != 0; }

std::uint32_t RefCount(const LightTree& t, std::uint32_t ref) {
  return IsLeaf(ref) ? 1u : t.node_leaf_count[ref];
}

// Checks every structural and summary invariant of a chunk tree built from `input`.
void CheckChunkTree(const LightTree& t, const std::vector<Vpl>& input) {
  const std::uint32_t n = std::uint32_t(input.size());
  ASSERT_EQ(t.flags, 0u);
  ASSERT_EQ(t.leaf_count(), n);
  ASSERT_EQ(t.leaf_position.size(), 3u * n);
  ASSERT_EQ(t.leaf_normal.size(), 3u * n);
  ASSERT_EQ(t.internal_count(), n - 1);
  ASSERT_EQ(t.node_cone.size(), 4u * (n - 1));
  ASSERT_EQ(t.node_bounds.size(), 6u * (n - 1));
  ASSERT_EQ(t.node_children.size(), 2u * (n - 1));
  ASSERT_EQ(t.node_leaf_count.size(), n - 1u);
  ASSERT_EQ(t.node_index.size(), 2u * (2 * n - 1));
  // The leaves are a permutation of the input.
  std::vector<Vpl> leaves(n);
  for (std::uint32_t i = 0; i < n; ++i)
    for (int k = 0; k < 3; ++k) {
      leaves[i].position[k] = t.leaf_position[3 * i + k];
      leaves[i].normal[k] = t.leaf_normal[3 * i + k];
      leaves[i].energy[k] = t.leaf_energy[3 * i + k];
    }
  auto less = [](const Vpl& a, const Vpl& b) { return std::memcmp(&a, &b, sizeof(Vpl)) < 0; };
  std::vector<Vpl> sorted_in = input, sorted_leaves = leaves;
  std::sort(sorted_in.begin(), sorted_in.end(), less);
  std::sort(sorted_leaves.begin(), sorted_leaves.end(), less);
  ASSERT_EQ(std::memcmp(sorted_in.data(), sorted_leaves.data(), n * sizeof(Vpl)), 0);

  if (n == 1) {
    EXPECT_EQ(t.root, kLightLeafBit | 0u);
    EXPECT_EQ(t.node_index[0], kInvalidIndex);
    EXPECT_EQ(t.node_index[1], 0u);
    return;
  }
  ASSERT_EQ(t.root, 0u);
  EXPECT_EQ(t.node_index[2 * n + 0], kInvalidIndex);  // root's parent
  EXPECT_EQ(t.node_index[2 * n + 1], 0u);
  EXPECT_EQ(t.node_leaf_count[0], n);
  std::vector<int> seen_leaf(n, 0), seen_node(n - 1, 0);
  for (std::uint32_t j = 0; j < n - 1; ++j) {
    const std::uint32_t first = t.node_index[2 * (n + j) + 1], count = t.node_leaf_count[j];
    ASSERT_LE(std::uint64_t(first) + count, n);
    // Children: counts add up, ranges are consecutive, parents point back.
    std::uint32_t expect_first = first;
    for (int c = 0; c < 2; ++c) {
      const std::uint32_t ref = t.node_children[2 * j + c];
      std::uint32_t child_first;
      if (IsLeaf(ref)) {
        const std::uint32_t i = ref & ~kLightLeafBit;
        ASSERT_LT(i, n);
        ++seen_leaf[i];
        EXPECT_EQ(t.node_index[2 * i], j);
        child_first = t.node_index[2 * i + 1];
        EXPECT_EQ(child_first, i);
      } else {
        ASSERT_LT(ref, n - 1);
        ASSERT_GT(ref, j);  // pre-order
        ++seen_node[ref];
        EXPECT_EQ(t.node_index[2 * (n + ref)], j);
        child_first = t.node_index[2 * (n + ref) + 1];
      }
      EXPECT_EQ(child_first, expect_first);
      expect_first += RefCount(t, ref);
    }
    EXPECT_EQ(expect_first, first + count);
    // Energy, bounds, cone against the leaves of the range.
    double e[3] = {0, 0, 0};
    float lo[3] = {1e38f, 1e38f, 1e38f}, hi[3] = {-1e38f, -1e38f, -1e38f};
    bool has_isotropic = false, has_refine = false;
    const float* cone = &t.node_cone[4 * j];
    for (std::uint32_t i = first; i < first + count; ++i) {
      const float* p = &t.leaf_position[3 * i];
      const float* nn = &t.leaf_normal[3 * i];
      for (int k = 0; k < 3; ++k) {
        e[k] += t.leaf_energy[3 * i + k];
        lo[k] = std::min(lo[k], p[k]);
        hi[k] = std::max(hi[k], p[k]);
      }
      const VplKind kind = VplKindOf(nn);
      has_isotropic |= kind == VplKind::kIsotropic;
      has_refine |= kind == VplKind::kSpot || kind == VplKind::kDirectional;
      if (kind == VplKind::kCosine && cone[3] >= -1.0f) {
        const double l = std::sqrt(double(nn[0]) * nn[0] + double(nn[1]) * nn[1] + double(nn[2]) * nn[2]);
        const double d = (cone[0] * nn[0] + cone[1] * nn[1] + cone[2] * nn[2]) / l;
        EXPECT_GE(d, double(cone[3]) - 1e-5) << "node " << j << " leaf " << i;
      }
    }
    for (int k = 0; k < 3; ++k) {
      EXPECT_NEAR(t.node_energy[3 * j + k], e[k], 1e-5 * e[k]) << "node " << j;
      EXPECT_EQ(t.node_bounds[6 * j + k], lo[k]);  // contains and is tight
      EXPECT_EQ(t.node_bounds[6 * j + 3 + k], hi[k]);
    }
    if (has_refine)
      EXPECT_EQ(cone[3], kConeRefine) << "node " << j;
    else if (has_isotropic)
      EXPECT_EQ(cone[3], kConeAllDirections) << "node " << j;
    else
      EXPECT_TRUE(cone[3] >= -1.0f || cone[3] == kConeAllDirections) << "node " << j;
  }
  for (std::uint32_t i = 0; i < n; ++i) EXPECT_EQ(seen_leaf[i], 1) << "leaf " << i;
  for (std::uint32_t j = 1; j < n - 1; ++j) EXPECT_EQ(seen_node[j], 1) << "node " << j;
}

std::vector<Vpl> RandomVpls(std::uint32_t n, std::uint32_t seed, bool mixed_kinds) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  std::vector<Vpl> v(n);
  for (std::uint32_t i = 0; i < n; ++i) {
    for (int k = 0; k < 3; ++k) {
      v[i].position[k] = u(rng) * 10.0f - 5.0f;
      v[i].energy[k] = std::pow(10.0f, -8.0f + 16.0f * u(rng));  // 1e-8 .. 1e8
    }
    const float z = 2 * u(rng) - 1, r = std::sqrt(1 - z * z), phi = 6.2831853f * u(rng);
    const float nrm[3] = {r * std::cos(phi), r * std::sin(phi), z};
    std::copy(nrm, nrm + 3, v[i].normal);
    if (mixed_kinds && i % 97 == 5) std::fill(v[i].normal, v[i].normal + 3, 0.0f);
    if (mixed_kinds && i % 211 == 7) EncodeSpotNormal(nrm, 0.5f, 0.9f, v[i].normal);
  }
  return v;
}

TEST(LightTree, RandomVplsSatisfyAllInvariants) {
  const std::vector<Vpl> vpls = RandomVpls(3001, 1, false);
  CheckChunkTree(ConstructKdTree(vpls), vpls);
  const std::vector<Vpl> mixed = RandomVpls(1000, 2, true);
  const LightTree t = ConstructKdTree(mixed);
  CheckChunkTree(t, mixed);
  EXPECT_EQ(t.node_cone[3], kConeRefine);  // the root holds spots
}

TEST(LightTree, OrientedClustersGetTightCones) {
  // Normals within 10° of +z: the root cone must hold them all and be narrower than 25°.
  std::vector<Vpl> vpls = RandomVpls(500, 3, false);
  std::mt19937 rng(9);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  for (Vpl& v : vpls) {
    const float t = 0.17f * std::sqrt(u(rng)), phi = 6.2831853f * u(rng);
    v.normal[0] = std::sin(t) * std::cos(phi);
    v.normal[1] = std::sin(t) * std::sin(phi);
    v.normal[2] = std::cos(t);
  }
  const LightTree t = ConstructKdTree(vpls);
  CheckChunkTree(t, vpls);
  EXPECT_GT(t.node_cone[3], std::cos(25.0f * 3.14159265f / 180.0f));
}

TEST(LightTree, ChunkTreesRoundTripThroughTheArchiveCodec) {
  for (const std::uint32_t n : {1u, 2u, 777u}) {
    const std::vector<Vpl> vpls = RandomVpls(n, 40 + n, true);
    const LightTree t = ConstructKdTree(vpls);
    const LightTree d = DecodeLightTree(EncodeLightTree(t), "round trip");
    EXPECT_EQ(d.root, t.root);
    EXPECT_EQ(d.leaf_energy, t.leaf_energy);
    EXPECT_EQ(d.node_bounds, t.node_bounds);
    EXPECT_EQ(d.node_index, t.node_index);
  }
}

// The bounce of each VPL follows its leaf (for the direct / indirect AOVs); the tree is the same
// as without bounces, and survives the codec.
TEST(LightTree, LeafBounceFollowsTheLeaves) {
  const std::vector<Vpl> vpls = RandomVpls(1500, 77, true);
  std::vector<std::uint32_t> bounces(vpls.size());
  for (std::size_t i = 0; i < vpls.size(); ++i) bounces[i] = std::uint32_t((i * 7919) % 4);
  const LightTree t = ConstructKdTree(vpls, bounces);
  CheckChunkTree(t, vpls);
  ASSERT_EQ(t.leaf_bounce.size(), vpls.size());
  // Random positions are distinct: find each leaf's input VPL by its position.
  std::map<std::array<float, 3>, std::size_t> by_position;
  for (std::size_t i = 0; i < vpls.size(); ++i)
    by_position[{vpls[i].position[0], vpls[i].position[1], vpls[i].position[2]}] = i;
  ASSERT_EQ(by_position.size(), vpls.size());
  std::vector<std::uint32_t> histogram(4, 0);
  for (std::uint32_t l = 0; l < t.leaf_count(); ++l) {
    const auto it =
        by_position.find({t.leaf_position[3 * l], t.leaf_position[3 * l + 1], t.leaf_position[3 * l + 2]});
    ASSERT_NE(it, by_position.end());
    EXPECT_EQ(t.leaf_bounce[l], bounces[it->second]) << "leaf " << l;
    ++histogram[t.leaf_bounce[l]];
  }
  for (std::uint32_t b = 0; b < 4; ++b) EXPECT_GT(histogram[b], 300u);
  LightTree plain = ConstructKdTree(vpls);
  EXPECT_FALSE(plain.has_leaf_bounce());
  plain.leaf_bounce = t.leaf_bounce;
  EXPECT_EQ(EncodeLightTree(plain), EncodeLightTree(t));
  EXPECT_EQ(DecodeLightTree(EncodeLightTree(t), "round trip").leaf_bounce, t.leaf_bounce);
  bounces.pop_back();
  try {
    ConstructKdTree(vpls, bounces);
    ADD_FAILURE() << "mismatched bounce count accepted";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ExitCode::kBadArguments);
  }
}

TEST(LightTree, AntiparallelAndSphereCoveringCones) {
  std::vector<Vpl> two(2);
  for (Vpl& v : two) v = Vpl{{0, 0, 0}, {0, 0, 1}, {1, 1, 1}};
  two[1].normal[2] = -1;
  two[1].position[0] = 1;
  LightTree t = ConstructKdTree(two);
  CheckChunkTree(t, two);
  EXPECT_NEAR(t.node_cone[3], 0.0f, 1e-4f);  // a hemisphere around an axis ⟂ z
  std::vector<Vpl> six(6);
  const float dirs[6][3] = {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}};
  for (int i = 0; i < 6; ++i) six[i] = Vpl{{float(i), 0, 0}, {dirs[i][0], dirs[i][1], dirs[i][2]}, {1, 1, 1}};
  t = ConstructKdTree(six);
  CheckChunkTree(t, six);  // contains all six
  // The smallest cone around ±x, ±y, ±z has half-angle acos(-1/√3) = 125.3°.
  EXPECT_LE(t.node_cone[3], -0.57f);
  // Two wide cones facing apart cover the sphere: "all directions".
  std::vector<Vpl> wide;
  for (int i = 0; i < 400; ++i) {
    const float z = 1.0f - 2.0f * (i + 0.5f) / 400.0f, r = std::sqrt(1 - z * z), phi = 2.4f * i;
    wide.push_back(Vpl{{float(i), 0, 0}, {r * std::cos(phi), r * std::sin(phi), z}, {1, 1, 1}});
  }
  t = ConstructKdTree(wide);
  CheckChunkTree(t, wide);
  EXPECT_EQ(t.node_cone[3], kConeAllDirections);
}

// Unit normals exactly opposite in float but not along an axis: in double their dot product is
// -1 + 3e-16, not -1, and the merge's slerp divided 0 by 0 (a NaN cone, which the encoder
// rejects; found on the 30 M-VPL museum). The merged cone must be finite and hold both.
TEST(LightTree, ExactlyOppositeNormalsOffTheAxes) {
  const float normals[3][3] = {{0.94963413f, -0.26921463f, 0.16037016f},
                               {-0.82079726f, -0.49846742f, -0.27896598f},
                               {-0.06710013f, 0.13139957f, -0.989056f}};
  for (const auto& n : normals) {
    std::vector<Vpl> two(2, Vpl{{0, 0, 0}, {n[0], n[1], n[2]}, {1, 1, 1}});
    for (int k = 0; k < 3; ++k) two[1].normal[k] = -n[k];
    two[1].position[0] = 1;
    const LightTree t = ConstructKdTree(two);
    for (float c : t.node_cone) EXPECT_TRUE(std::isfinite(c));
    CheckChunkTree(t, two);                                      // the cone holds both normals
    EXPECT_NO_THROW(ValidateLightTree(t, "two opposite VPLs"));  // what the encoder checks
  }
}

TEST(LightTree, CoincidentPositionsZeroEnergyAndSingleVpl) {
  std::vector<Vpl> same(1025, Vpl{{1, 2, 3}, {0, 1, 0}, {0.5f, 0.5f, 0.5f}});
  LightTree t = ConstructKdTree(same);
  CheckChunkTree(t, same);
  // Balanced despite zero-size boxes: depth <= ceil(log2 1025) + 1.
  std::function<int(std::uint32_t)> depth = [&](std::uint32_t ref) -> int {
    if (IsLeaf(ref)) return 0;
    return 1 + std::max(depth(t.node_children[2 * ref]), depth(t.node_children[2 * ref + 1]));
  };
  EXPECT_LE(depth(t.root), 12);
  EXPECT_GT(t.node_cone[3], 0.99999f);

  std::vector<Vpl> dark(64, Vpl{{0, 0, 0}, {1, 0, 0}, {0, 0, 0}});
  for (std::size_t i = 0; i < dark.size(); ++i) dark[i].position[1] = float(i % 3);
  t = ConstructKdTree(dark);
  CheckChunkTree(t, dark);
  EXPECT_EQ(t.node_energy[0], 0.0f);

  const std::vector<Vpl> one = {Vpl{{4, 5, 6}, {0, 0, 0}, {1, 2, 3}}};
  t = ConstructKdTree(one);
  CheckChunkTree(t, one);
  const LightChunkSummary s = SummarizeLightTree(t);
  EXPECT_EQ(s.energy[2], 3.0f);
  EXPECT_EQ(s.cone[3], kConeAllDirections);
  EXPECT_EQ(s.bounds.lo[0], 4.0f);
  EXPECT_EQ(s.vpls, 1u);

  t = ConstructKdTree({});
  EXPECT_EQ(t.root, kInvalidIndex);
  EXPECT_EQ(t.leaf_count(), 0u);
}

TEST(LightTree, RejectsNonFiniteAndNegativeInput) {
  std::vector<Vpl> v = RandomVpls(10, 4, false);
  v[3].position[1] = std::nanf("");
  EXPECT_THROW(ConstructKdTree(v), Error);
  v = RandomVpls(10, 4, false);
  v[5].energy[0] = -1.0f;
  try {
    ConstructKdTree(v);
    FAIL() << "negative energy accepted";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ExitCode::kBadInput);
    EXPECT_NE(std::string(e.what()).find("VPL 5"), std::string::npos);
  }
}

// Checks a top-level tree against the chunk summaries it was built from.
void CheckTopLevel(const LightTree& top, const std::vector<LightChunkSummary>& chunks) {
  const std::uint32_t n = std::uint32_t(chunks.size());
  ASSERT_EQ(top.flags & kLightTreeTopLevel, kLightTreeTopLevel);
  ASSERT_EQ(top.leaf_count(), n);  // leaf k is chunk k's digest
  ASSERT_EQ(top.leaf_position.size(), 3u * n);
  ASSERT_EQ(top.leaf_normal.size(), 3u * n);
  ASSERT_EQ(top.internal_count(), n - 1);
  ASSERT_EQ(top.node_index.size(), 2u * (2 * n - 1));
  for (std::uint32_t c = 0; c < n; ++c) {
    EXPECT_EQ(top.node_index[2 * c + 1], c);
    for (int k = 0; k < 3; ++k) {
      EXPECT_EQ(top.leaf_energy[3 * c + k], chunks[c].energy[k]);
      EXPECT_GE(top.leaf_position[3 * c + k], chunks[c].bounds.lo[k]);
      EXPECT_LE(top.leaf_position[3 * c + k], chunks[c].bounds.hi[k]);
    }
  }
  if (n == 1) {
    EXPECT_EQ(top.root, kLightLeafBit | 0u);
    EXPECT_EQ(top.node_index[0], kInvalidIndex);
    return;
  }
  ASSERT_EQ(top.root, 0u);
  EXPECT_EQ(top.node_index[2 * n], kInvalidIndex);
  std::vector<int> seen(n, 0);
  for (std::uint32_t j = 0; j < n - 1; ++j) {
    const std::uint32_t first = top.node_index[2 * (n + j) + 1], count = top.node_leaf_count[j];
    ASSERT_LE(first + count, n);
    std::uint32_t expect_first = first;
    for (int c = 0; c < 2; ++c) {
      const std::uint32_t ref = top.node_children[2 * j + c];
      if (IsLeaf(ref)) {
        const std::uint32_t chunk = ref & ~kLightLeafBit;
        ASSERT_LT(chunk, n);
        EXPECT_EQ(chunk, expect_first);  // chunks stay in stream order
        EXPECT_EQ(top.node_index[2 * chunk], j);
        ++seen[chunk];
        expect_first += 1;
      } else {
        ASSERT_LT(ref, n - 1);
        EXPECT_EQ(top.node_index[2 * (n + ref)], j);
        EXPECT_EQ(top.node_index[2 * (n + ref) + 1], expect_first);
        expect_first += top.node_leaf_count[ref];
      }
    }
    EXPECT_EQ(expect_first, first + count);
    double e[3] = {0, 0, 0};
    const float* cone = &top.node_cone[4 * j];
    const double node_angle = cone[3] >= -1 ? std::acos(double(cone[3])) : 0.0;
    for (std::uint32_t c = first; c < first + count; ++c) {
      for (int k = 0; k < 3; ++k) {
        e[k] += chunks[c].energy[k];
        EXPECT_LE(top.node_bounds[6 * j + k], chunks[c].bounds.lo[k]);
        EXPECT_GE(top.node_bounds[6 * j + 3 + k], chunks[c].bounds.hi[k]);
      }
      if (chunks[c].cone[3] < -1) {
        EXPECT_LE(cone[3], chunks[c].cone[3]);  // a special code propagates (-3 beats -2)
      } else if (cone[3] >= -1) {
        const float* cc = chunks[c].cone;
        const double d = std::clamp(double(cone[0] * cc[0] + cone[1] * cc[1] + cone[2] * cc[2]), -1.0, 1.0);
        EXPECT_LE(std::acos(d) + std::acos(double(cc[3])), node_angle + 1e-4)
            << "node " << j << " chunk " << c;
      }
    }
    for (int k = 0; k < 3; ++k) EXPECT_NEAR(top.node_energy[3 * j + k], e[k], 1e-5 * e[k]);
  }
  for (std::uint32_t c = 0; c < n; ++c) EXPECT_EQ(seen[c], 1) << "chunk " << c;
}

TEST(LightTree, TopLevelTreeOverChunkTrees) {
  std::vector<LightChunkSummary> chunks;
  for (std::uint32_t c = 0; c < 7; ++c) {
    std::vector<Vpl> vpls = RandomVpls(50 + 13 * c, 100 + c, c == 4);
    for (Vpl& v : vpls) v.position[0] += 20.0f * c;  // chunks apart along x, like Morton order
    if (c == 2) vpls.resize(1);
    const LightTree t = ConstructKdTree(vpls);
    CheckChunkTree(t, vpls);
    chunks.push_back(SummarizeLightTree(t));
    EXPECT_EQ(chunks.back().vpls, vpls.size());
  }
  const LightTree top = ConstructHighLevelKdTree(chunks);
  CheckTopLevel(top, chunks);
  EXPECT_EQ(top.node_cone[3], kConeRefine);  // chunk 4 holds spots
  // Both kinds of tree pass the archive's validating encoder and decoder unchanged.
  const LightTree decoded = DecodeLightTree(EncodeLightTree(top), "top-level test");
  EXPECT_EQ(decoded.flags, kLightTreeTopLevel);
  EXPECT_EQ(decoded.node_children, top.node_children);
  EXPECT_EQ(decoded.node_cone, top.node_cone);
  const LightTree single = ConstructHighLevelKdTree(std::span(chunks.data(), 1));
  CheckTopLevel(single, {chunks[0]});
  EXPECT_EQ(ConstructHighLevelKdTree({}).root, kInvalidIndex);
  std::vector<LightChunkSummary> bad = chunks;
  bad[3].energy[1] = std::nanf("");
  EXPECT_THROW(ConstructHighLevelKdTree(bad), Error);
}

// The whole light stage on a closed box with a host budget far below the VPLs' size: the
// external sort spills, the chunks come out in Morton order with sizes within one, every tree
// is valid, and the chunks hold all the generated power.
TEST(LightTreeChunks, BuildLightChunksStreamsSortedValidChunks) {
  Scene s;
  layout::Material wall{}, light{};
  wall.diffuse[0] = wall.diffuse[1] = wall.diffuse[2] = 0.5f;
  light = wall;
  light.flags = layout::kMaterialEmissive;
  light.emission[0] = light.emission[1] = light.emission[2] = 5.0f;
  s.materials = {wall, light};
  auto quad = [&](glm::vec3 a, glm::vec3 b, glm::vec3 c, glm::vec3 d, std::uint32_t m) {
    SceneTriangle t0, t1;
    t0.p[0] = a, t0.p[1] = b, t0.p[2] = c;
    t1.p[0] = a, t1.p[1] = c, t1.p[2] = d;
    t0.material = t1.material = m;
    s.triangles.push_back(t0);
    s.triangles.push_back(t1);
  };
  quad({0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}, 0);
  quad({0, 0, 1}, {0, 1, 1}, {1, 1, 1}, {1, 0, 1}, 0);
  quad({0, 0, 0}, {0, 0, 1}, {1, 0, 1}, {1, 0, 0}, 0);
  quad({0, 1, 0}, {1, 1, 0}, {1, 1, 1}, {0, 1, 1}, 0);
  quad({0, 0, 0}, {0, 1, 0}, {0, 1, 1}, {0, 0, 1}, 0);
  quad({1, 0, 0}, {1, 0, 1}, {1, 1, 1}, {1, 1, 0}, 0);
  quad({0.4f, 0.95f, 0.4f}, {0.6f, 0.95f, 0.4f}, {0.6f, 0.95f, 0.6f}, {0.4f, 0.95f, 0.6f}, 1);
  PunctualLight point;
  point.position = {0.2f, 0.5f, 0.5f};
  s.lights.push_back(point);

  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() /
      ("ooc-light-chunks-test-" +
       std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()) + "_" +
       std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  VplGenerationParams gen;
  gen.vpl_count = 5000;
  gen.bounces = 2;
  gen.seed = 11;
  std::vector<std::uint32_t> indices;
  std::vector<std::vector<Vpl>> streamed;
  double chunk_power = 0;
  std::vector<std::uint64_t> per_bounce(3, 0);  // from the chunks' leaf_bounce
  LightStageResult r = BuildLightChunks(s, gen, Bounds3{{0, 0, 0}, {1, 1, 1}}, 700, 64 << 10, dir,
                                        [&](std::uint32_t index, const LightTree& t) {
                                          indices.push_back(index);
                                          EXPECT_EQ(t.leaf_bounce.size(), t.leaf_count())
                                              << "chunk " << index;
                                          for (std::uint32_t b : t.leaf_bounce)
                                            ++per_bounce[std::min<std::uint32_t>(b, 2)];
                                          std::vector<Vpl> vpls(t.leaf_count());
                                          for (std::uint32_t i = 0; i < t.leaf_count(); ++i) {
                                            std::memcpy(vpls[i].position, &t.leaf_position[3 * i], 12);
                                            std::memcpy(vpls[i].normal, &t.leaf_normal[3 * i], 12);
                                            std::memcpy(vpls[i].energy, &t.leaf_energy[3 * i], 12);
                                            chunk_power += vpls[i].energy[1];
                                          }
                                          CheckChunkTree(t, vpls);
                                          streamed.push_back(std::move(vpls));
                                        });
  std::filesystem::remove_all(dir);
  const std::uint64_t total = r.stats.vpls;
  ASSERT_GT(total, 4000u);
  const std::uint64_t chunks = (total + 699) / 700;
  ASSERT_EQ(r.chunk_summaries.size(), chunks);
  ASSERT_EQ(indices.size(), chunks);
  for (std::uint32_t i = 0; i < chunks; ++i) EXPECT_EQ(indices[i], i);
  const auto [mn, mx] = std::minmax_element(r.chunk_vpls.begin(), r.chunk_vpls.end());
  EXPECT_LE(*mx - *mn, 1u);
  EXPECT_LE(*mx, 700u);
  std::uint64_t sum = 0;
  for (std::uint64_t c : r.chunk_vpls) sum += c;
  EXPECT_EQ(sum, total);
  EXPECT_GT(r.sort_runs, 0u) << "64 KiB budget should have spilled runs";
  // The bounces went through the spilled sort runs with their VPLs.
  EXPECT_EQ(per_bounce, r.stats.vpls_per_bounce);
  double generated = 0;
  for (const auto& b : r.stats.power_per_bounce) generated += b[1];
  EXPECT_NEAR(chunk_power, generated, 1e-5 * generated);
  CheckTopLevel(r.top_level, r.chunk_summaries);
  EXPECT_EQ(r.top_level.node_cone[3], kConeAllDirections);  // the point light is isotropic
  // Chunks follow each other in Morton order (codes in the stage's bounds).
  std::uint64_t previous_max = 0;
  for (std::size_t c = 0; c < streamed.size(); ++c) {
    std::uint64_t lo = ~0ull, hi = 0;
    for (const Vpl& v : streamed[c]) {
      const std::uint64_t code = MortonCode64(v.position, r.morton_bounds);
      lo = std::min(lo, code);
      hi = std::max(hi, code);
    }
    EXPECT_GE(lo, previous_max) << "chunk " << c;
    previous_max = hi;
  }
  // The morton bounds contain every chunk.
  for (const Bounds3& b : r.chunk_bounds)
    for (int k = 0; k < 3; ++k) {
      EXPECT_GE(b.lo[k], r.morton_bounds.lo[k]);
      EXPECT_LE(b.hi[k], r.morton_bounds.hi[k]);
    }
}

}  // namespace
}  // namespace ooc::prep
