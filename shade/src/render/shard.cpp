// Shards of one frame (shard.h): the cost model and the partition of the view's submatrices.
#include "ooc/shade/render/shard.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <limits>
#include <numeric>
#include <string>

#include "ooc/format/error.h"

namespace ooc::shade {
namespace {

// The model in whole picoseconds per unit, and every sum in integers: floating-point sums may
// round differently where a compiler contracts them (FMA), and every node must find the same
// partition. 2^64 ps is 213 days of one node's time, far beyond a frame; sums saturate there.
struct IntegerModel {
  std::uint64_t lightcuts = 0, visibility = 0, integrate = 0, vertex = 0, per_byte = 0;
  explicit IntegerModel(const ShardCostModel& m)
      : lightcuts(Ps(m.lightcuts_s)),
        visibility(Ps(m.visibility_s)),
        integrate(Ps(m.integrate_s)),
        vertex(Ps(m.vertex_s)),
        per_byte(m.read_bytes_per_s > 0 ? Ps(1.0 / m.read_bytes_per_s) : 0) {}
  static std::uint64_t Ps(double seconds) {
    const double ps = std::round(seconds * 1e12);
    return ps > 0 ? (ps < 1.8e19 ? std::uint64_t(ps) : std::numeric_limits<std::uint64_t>::max()) : 0;
  }
};

std::uint64_t Add(std::uint64_t a, std::uint64_t b) {
  return a > std::numeric_limits<std::uint64_t>::max() - b ? std::numeric_limits<std::uint64_t>::max()
                                                           : a + b;
}
std::uint64_t Mul(std::uint64_t a, std::uint64_t b) {
  return b != 0 && a > std::numeric_limits<std::uint64_t>::max() / b
             ? std::numeric_limits<std::uint64_t>::max()
             : a * b;
}

std::uint64_t KernelPs(const SubmatrixWork& w, const IntegerModel& m) {
  return Add(
      Add(Add(Mul(w.lightcuts, m.lightcuts), Mul(w.visibility, m.visibility)), Mul(w.integrate, m.integrate)),
      Mul(w.vertices, m.vertex));
}

double Seconds(std::uint64_t ps) { return double(ps) * 1e-12; }

}  // namespace

ShardSpec ParseShard(std::string_view text, std::string_view what) {
  auto fail = [&]() -> ShardSpec {
    ThrowBadArguments(std::string(what) + ": '" + std::string(text) +
                      "' is not I/N with 1 <= I <= N <= " + std::to_string(kMaxShards));
  };
  const std::size_t slash = text.find('/');
  if (slash == std::string_view::npos) return fail();
  auto number = [&](std::string_view s, std::uint32_t& out) {
    if (s.empty() || s.size() > 9 || s.find_first_not_of("0123456789") != std::string_view::npos)
      return false;
    return std::from_chars(s.data(), s.data() + s.size(), out).ec == std::errc();
  };
  ShardSpec spec;
  if (!number(text.substr(0, slash), spec.index) || !number(text.substr(slash + 1), spec.count))
    return fail();
  if (spec.index < 1 || spec.index > spec.count || spec.count > kMaxShards) return fail();
  return spec;
}

nlohmann::json ToJson(const ShardCostModel& m) {
  return {{"lightcuts_s", m.lightcuts_s},           {"visibility_s", m.visibility_s},
          {"integrate_s", m.integrate_s},           {"vertex_s", m.vertex_s},
          {"read_bytes_per_s", m.read_bytes_per_s}, {"fixed_s", m.fixed_s}};
}

nlohmann::json ToJson(const ShardLoad& load, const ShardCostModel& model) {
  return {{"submatrices", load.submatrices.size()},
          {"invocations",
           {{"SAMPLELIGHTCUTS", load.lightcuts},
            {"VISIBILITYTEST", load.visibility},
            {"INTEGRATE", load.integrate}}},
          {"vertices", load.vertices},
          {"read_bytes", load.read_bytes},
          {"kernel_s", load.kernel_s},
          {"read_s", load.read_s},
          {"predicted_s", load.predicted_s(model)}};
}

double KernelSeconds(const SubmatrixWork& w, const ShardCostModel& model) {
  return Seconds(KernelPs(w, IntegerModel(model)));
}

std::vector<ShardLoad> PartitionShards(std::span<const SubmatrixWork> work,
                                       std::span<const std::uint64_t> light_block_bytes,
                                       std::span<const std::uint64_t> mesh_block_bytes, std::uint32_t count,
                                       const ShardCostModel& model) {
  OOC_CHECK(count >= 1);
  const IntegerModel m(model);
  const std::size_t light_count = light_block_bytes.size();
  const std::uint32_t n = std::uint32_t(work.size());
  // Each submatrix's blocks as dense keys (light l -> l, mesh j -> L + j) with their read cost.
  std::vector<std::vector<std::pair<std::uint32_t, std::uint64_t>>> blocks(n);
  std::vector<std::uint64_t> kernel(n);
  std::uint64_t largest = 0, total = 0;
  for (std::uint32_t i = 0; i < n; ++i) {
    OOC_CHECK(work[i].light_block < light_count);
    blocks[i].push_back({work[i].light_block, Mul(light_block_bytes[work[i].light_block], m.per_byte)});
    for (std::uint32_t j : work[i].mesh_blocks) {
      OOC_CHECK(j < mesh_block_bytes.size());
      blocks[i].push_back({std::uint32_t(light_count + j), Mul(mesh_block_bytes[j], m.per_byte)});
    }
    kernel[i] = KernelPs(work[i], m);
    std::uint64_t own = kernel[i];
    for (const auto& b : blocks[i]) own = Add(own, b.second);
    largest = std::max(largest, own);
    total = Add(total, own);
  }
  // The submatrices of one light block next to each other, in view order inside it.
  std::vector<std::uint32_t> order(n);
  std::iota(order.begin(), order.end(), 0u);
  std::stable_sort(order.begin(), order.end(), [&](std::uint32_t a, std::uint32_t b) {
    return work[a].light_block < work[b].light_block;
  });

  // Cuts `order` into consecutive runs of at most `bound` each (a run's cost: its kernels and
  // each block it reads once); with `exact`, also early enough that every shard gets a
  // submatrix while there are as many. Returns the runs' count and, with `shard_of`, each
  // submatrix's run.
  std::vector<std::uint32_t> stamp(light_count + mesh_block_bytes.size());
  auto cut = [&](std::uint64_t bound, bool exact, std::vector<std::uint32_t>* shard_of) {
    std::fill(stamp.begin(), stamp.end(), ~0u);
    std::uint32_t run = 0, in_run = 0;
    std::uint64_t cost = 0;
    for (std::uint32_t pos = 0; pos < n; ++pos) {
      const std::uint32_t i = order[pos];
      auto added = [&](std::uint32_t r) {
        std::uint64_t a = kernel[i];
        for (const auto& b : blocks[i])
          if (stamp[b.first] != r) a = Add(a, b.second);
        return a;
      };
      std::uint64_t add = added(run);
      const bool full = Add(cost, add) > bound;
      const bool spread = exact && n - pos <= count - run - 1;  // the rest one each to the shards left
      if (in_run > 0 && (full || spread)) {
        ++run;
        in_run = 0;
        cost = 0;
        add = added(run);
      }
      cost = Add(cost, add);
      ++in_run;
      for (const auto& b : blocks[i]) stamp[b.first] = run;
      if (shard_of) (*shard_of)[i] = run;
    }
    return n ? run + 1 : 0;
  };
  // The least bound that needs no more runs than shards: the balanced cut (every run fits it,
  // and it is no larger than a run must be). Bisection over whole picoseconds.
  std::uint64_t lo = largest, hi = std::max(largest, total);
  while (lo < hi) {
    const std::uint64_t mid = lo + (hi - lo) / 2;
    if (cut(mid, false, nullptr) <= count)
      hi = mid;
    else
      lo = mid + 1;
  }
  std::vector<std::uint32_t> shard_of(n, 0);
  cut(lo, true, &shard_of);

  std::vector<ShardLoad> shards(count);
  std::vector<std::uint64_t> kernel_ps(count, 0), read_ps(count, 0);
  std::fill(stamp.begin(), stamp.end(), ~0u);
  for (const std::uint32_t i : order) {  // a shard's submatrices are consecutive here
    const std::uint32_t k = shard_of[i];
    ShardLoad& s = shards[k];
    s.submatrices.push_back(i);
    s.lightcuts += work[i].lightcuts;
    s.visibility += work[i].visibility;
    s.integrate += work[i].integrate;
    s.vertices += work[i].vertices;
    kernel_ps[k] = Add(kernel_ps[k], kernel[i]);
    for (const auto& b : blocks[i]) {
      if (stamp[b.first] == k) continue;
      stamp[b.first] = k;
      read_ps[k] = Add(read_ps[k], b.second);
      s.read_bytes +=
          b.first < light_count ? light_block_bytes[b.first] : mesh_block_bytes[b.first - light_count];
    }
  }
  for (std::uint32_t k = 0; k < count; ++k) {
    std::sort(shards[k].submatrices.begin(), shards[k].submatrices.end());
    shards[k].kernel_s = Seconds(kernel_ps[k]);
    shards[k].read_s = Seconds(read_ps[k]);
  }
  return shards;
}

nlohmann::json ShardPlanJson(std::span<const SubmatrixWork> work,
                             std::span<const std::uint64_t> light_block_bytes,
                             std::span<const std::uint64_t> mesh_block_bytes,
                             std::span<const std::uint32_t> counts, const ShardCostModel& model) {
  const std::vector<ShardLoad> one = PartitionShards(work, light_block_bytes, mesh_block_bytes, 1, model);
  const double one_s = one[0].predicted_s(model);
  nlohmann::json rows = nlohmann::json::array();
  for (std::uint32_t n : counts) {
    const std::vector<ShardLoad> shards =
        PartitionShards(work, light_block_bytes, mesh_block_bytes, n, model);
    double slowest = 0, busy = 0;
    std::uint64_t bytes = 0, most_bytes = 0;
    nlohmann::json list = nlohmann::json::array();
    for (const ShardLoad& s : shards) {
      slowest = std::max(slowest, s.predicted_s(model));
      busy += s.kernel_s + s.read_s;
      bytes += s.read_bytes;
      most_bytes = std::max(most_bytes, s.read_bytes);
      list.push_back(ToJson(s, model));
    }
    const double variable_slowest = slowest - model.fixed_s;
    rows.push_back(
        {{"count", n},
         {"predicted_s", slowest},
         {"speedup", slowest > 0 ? one_s / slowest : 1.0},
         // mean over max of the shards' variable time: 1 when they balance exactly
         {"balance", variable_slowest > 0 ? busy / n / variable_slowest : 1.0},
         {"read_bytes", bytes},
         {"max_node_read_bytes", most_bytes},
         {"read_amplification", one[0].read_bytes ? double(bytes) / double(one[0].read_bytes) : 1.0},
         {"shards", list}});
  }
  return {{"model", ToJson(model)},
          {"one_node_s", one_s},
          {"one_node_read_bytes", one[0].read_bytes},
          {"counts", rows}};
}

nlohmann::json ToRuns(std::span<const std::uint32_t> ascending) {
  nlohmann::json runs = nlohmann::json::array();
  for (std::size_t k = 0; k < ascending.size();) {
    std::size_t e = k;
    while (e + 1 < ascending.size() && ascending[e + 1] == ascending[e] + 1) ++e;
    runs.push_back({ascending[k], ascending[e]});
    k = e + 1;
  }
  return runs;
}

std::vector<std::uint32_t> FromRuns(const nlohmann::json& runs, std::uint32_t limit,
                                    const std::string& where) {
  std::vector<std::uint32_t> out;
  if (!runs.is_array()) ThrowBadInput(where + ": not an array of [first, last] runs");
  std::int64_t next = 0;
  for (std::size_t k = 0; k < runs.size(); ++k) {
    const nlohmann::json& r = runs[k];
    if (!r.is_array() || r.size() != 2 || !r[0].is_number_unsigned() || !r[1].is_number_unsigned())
      ThrowBadInput(where + "/" + std::to_string(k) + ": not a [first, last] pair of submatrix ids");
    const std::uint64_t first = r[0].get<std::uint64_t>(), last = r[1].get<std::uint64_t>();
    if (std::int64_t(first) < next || last < first || last >= limit)
      ThrowBadInput(where + "/" + std::to_string(k) + ": [" + std::to_string(first) + ", " +
                    std::to_string(last) + "] is not an ascending run below " + std::to_string(limit));
    for (std::uint64_t i = first; i <= last; ++i) out.push_back(std::uint32_t(i));
    next = std::int64_t(last) + 1;
  }
  return out;
}

}  // namespace ooc::shade
