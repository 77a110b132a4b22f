// CLUSTERSURFACESSAMPLES (Algorithm 1 of the paper, line 20): a median-split binary tree over the
// surface samples of a view.
#include "ooc/prep/view/sample_tree.h"

#include <algorithm>
#include <cmath>
#include <string>
#include <utility>

#include "ooc/format/error.h"

namespace ooc::prep {
namespace {

// The normal cone of samples[first, first + count): axis = normalised sum of the unit normals,
// cos(half angle) = the smallest cosine to any normal, widened a little so that float rounding
// never leaves a normal outside. Zero normals are ignored; when the normals cancel out the cone
// is "all directions".
template <class T, class Get>
void ComputeCone(const std::vector<T>& samples, const Get& get, std::uint32_t first, std::uint32_t count,
                 float cone[4]) {
  double sum[3] = {0, 0, 0};
  for (std::uint32_t i = first; i < first + count; ++i) {
    const float* n = get(samples[i]).normal;
    const double len = std::sqrt(double(n[0]) * n[0] + double(n[1]) * n[1] + double(n[2]) * n[2]);
    if (!(len > 0) || !std::isfinite(len)) continue;
    for (int k = 0; k < 3; ++k) sum[k] += n[k] / len;
  }
  const double sum_len = std::sqrt(sum[0] * sum[0] + sum[1] * sum[1] + sum[2] * sum[2]);
  if (!(sum_len > 1e-9 * count)) {
    cone[0] = 0, cone[1] = 0, cone[2] = 1, cone[3] = -2;
    return;
  }
  double axis[3] = {sum[0] / sum_len, sum[1] / sum_len, sum[2] / sum_len};
  double min_cos = 1;
  for (std::uint32_t i = first; i < first + count; ++i) {
    const float* n = get(samples[i]).normal;
    const double len = std::sqrt(double(n[0]) * n[0] + double(n[1]) * n[1] + double(n[2]) * n[2]);
    if (!(len > 0) || !std::isfinite(len)) continue;
    min_cos = std::min(min_cos, (axis[0] * n[0] + axis[1] * n[1] + axis[2] * n[2]) / len);
  }
  for (int k = 0; k < 3; ++k) cone[k] = float(axis[k]);
  cone[3] = float(std::max(-1.0, min_cos - 1e-5));
}

// The tree over `samples`, whose element get(x) is the SurfaceSample (the sample itself, or the
// sample paired with its companion value): the median splits move whole elements, so a
// companion follows its sample. The reordering depends only on the comparisons of the samples,
// so it is the same for every element type.
template <class T, class Get>
SampleTree Cluster(std::vector<T>& samples, std::uint32_t max_leaf_samples, const Get& get) {
  SampleTree tree;
  tree.max_leaf_samples = max_leaf_samples;
  if (samples.empty()) return tree;
  for (std::size_t i = 0; i < samples.size(); ++i) {
    const float* p = get(samples[i]).position;
    if (!std::isfinite(p[0]) || !std::isfinite(p[1]) || !std::isfinite(p[2]))
      ThrowBadInput("surface sample " + std::to_string(i) + " (pixel " +
                    std::to_string(get(samples[i]).pixel) + ") has a non-finite position");
  }

  const std::uint32_t n = std::uint32_t(samples.size());
  tree.nodes.reserve(2 * (std::size_t(n) / max_leaf_samples) + 3);
  tree.nodes.emplace_back();
  tree.nodes[0].first = 0;
  tree.nodes[0].count = n;
  std::vector<std::uint32_t> stack = {0};
  while (!stack.empty()) {
    const std::uint32_t index = stack.back();
    stack.pop_back();
    const std::uint32_t first = tree.nodes[index].first, count = tree.nodes[index].count;
    Bounds3 bounds;
    for (std::uint32_t i = first; i < first + count; ++i) bounds.Extend(get(samples[i]).position);
    tree.nodes[index].bounds = bounds;
    ComputeCone(samples, get, first, count, tree.nodes[index].cone);
    if (count <= max_leaf_samples) continue;

    int axis = 0;
    float extent[3];
    for (int k = 0; k < 3; ++k) extent[k] = bounds.hi[k] - bounds.lo[k];
    if (extent[1] > extent[axis]) axis = 1;
    if (extent[2] > extent[axis]) axis = 2;
    // Median by position along the axis; ties (coincident samples) are broken by pixel so the
    // order is deterministic, and the split is by count, so it always makes progress.
    const std::uint32_t half = count / 2;
    auto begin = samples.begin() + first;
    std::nth_element(begin, begin + half, begin + count, [axis, &get](const T& x, const T& y) {
      const layout::SurfaceSample &a = get(x), &b = get(y);
      if (a.position[axis] != b.position[axis]) return a.position[axis] < b.position[axis];
      return a.pixel < b.pixel;
    });
    const std::uint32_t left = std::uint32_t(tree.nodes.size());
    tree.nodes.emplace_back();
    tree.nodes.emplace_back();
    tree.nodes[left].first = first;
    tree.nodes[left].count = half;
    tree.nodes[left + 1].first = first + half;
    tree.nodes[left + 1].count = count - half;
    tree.nodes[index].child[0] = left;
    tree.nodes[index].child[1] = left + 1;
    stack.push_back(left + 1);
    stack.push_back(left);
  }
  return tree;
}

}  // namespace

SampleTree ClusterSurfaceSamples(std::vector<layout::SurfaceSample>& samples, std::uint32_t max_leaf_samples,
                                 std::vector<std::uint32_t>* companion) {
  OOC_CHECK(max_leaf_samples >= 1);
  OOC_CHECK(samples.size() < 0xFFFFFFFFull);
  if (!companion)
    return Cluster(
        samples, max_leaf_samples, [](const layout::SurfaceSample& s) -> const auto& { return s; });
  OOC_CHECK(companion->size() == samples.size());
  struct Paired {
    layout::SurfaceSample sample;
    std::uint32_t value;
  };
  std::vector<Paired> paired(samples.size());
  for (std::size_t i = 0; i < samples.size(); ++i) paired[i] = {samples[i], (*companion)[i]};
  SampleTree tree = Cluster(
      paired, max_leaf_samples, [](const Paired& p) -> const auto& { return p.sample; });
  for (std::size_t i = 0; i < samples.size(); ++i) {
    samples[i] = paired[i].sample;
    (*companion)[i] = paired[i].value;
  }
  return tree;
}

}  // namespace ooc::prep
