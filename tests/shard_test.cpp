// `ooc-shade render --shard I/N` and `ooc-shade merge` end to end on a small Cornell box (16
// submatrices over 4 light blocks): the merged image of 1, 2 and 3 shards is the single render's
// in every layer (relMSE <= 1e-6, float rounding only), shards of other strategies, budgets and
// cut states merge too, and merge refuses a set that makes no frame with exit code 2 naming the
// part or the missing shard.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "cornell_test_scenes.h"
#include "ooc/format/archive.h"
#include "ooc/prep/build/build.h"
#include "ooc/shade/output/image_metrics.h"
#include "ooc/shade/output/image_output.h"
#include "small_cornell_archive.h"
#include "test_commands.h"

namespace ooc::testing {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using shade::ExrChannels;
using shade::ReadExrChannels;

std::string Quoted(const fs::path& p) { return "\"" + p.string() + "\""; }

// relMSE (scenes/README.md: mean of d² / (ref² + 0.01)) of one channel.
double RelMse(const std::vector<float>& test, const std::vector<float>& ref) {
  double sum = 0;
  for (std::size_t i = 0; i < ref.size(); ++i) {
    const double d = double(test[i]) - ref[i];
    sum += d * d / (double(ref[i]) * ref[i] + 0.01);
  }
  return ref.empty() ? 0 : sum / double(ref.size());
}

const std::vector<float>& Plane(const ExrChannels& exr, const std::string& name) {
  for (std::size_t c = 0; c < exr.names.size(); ++c)
    if (exr.names[c] == name) return exr.planes[c];
  ADD_FAILURE() << "no channel " << name;
  static const std::vector<float> none;
  return none;
}

json ReadJson(const fs::path& p) { return json::parse(ReadFile(p)); }

class ShardTest : public SmallCornellArchive {
 protected:
  static fs::path In(const std::string& name) { return Dir() / name; }
  // Renders the archive with `flags` to `name`.exr and its stats to `name`.json.
  static void Render(const std::string& name, const std::string& flags) {
    const std::string cmd = std::string("\"") + OOC_SHADE_EXE + "\" render " + Quoted(Archive()) + " -o " +
                            Quoted(In(name + ".exr")) + " --stats " + Quoted(In(name + ".json")) + " " +
                            flags + " 2>> " + Quoted(In("log.txt"));
    ASSERT_EQ(RunCommand(cmd), 0) << cmd << "\n" << ReadFile(In("log.txt"));
  }
  // Runs merge on `parts` into `out`; returns its exit code, stderr in `err`.
  static int Merge(const std::vector<fs::path>& parts, const fs::path& out, std::string* err = nullptr,
                   const std::string& flags = "") {
    std::string cmd = std::string("\"") + OOC_SHADE_EXE + "\" merge";
    for (const fs::path& p : parts) cmd += " " + Quoted(p);
    cmd += " -o " + Quoted(out) + " " + flags + " 2> " + Quoted(In("merge.err"));
    const int rc = RunCommand(cmd);
    if (err) *err = ReadFile(In("merge.err"));
    return rc;
  }
  // The single render with AOVs, once per suite.
  static const ExrChannels& Single() {
    static const ExrChannels* single = nullptr;
    if (!single || !fs::exists(In("single.exr"))) {
      Render("single", "--aovs");
      delete single;
      single = new ExrChannels(ReadExrChannels(In("single.exr").string()));
    }
    return *single;
  }
  // The three shards of 3 with AOVs, once per suite.
  static std::vector<fs::path> ThreeShards() {
    std::vector<fs::path> parts;
    for (int i = 1; i <= 3; ++i) {
      const std::string name = "s" + std::to_string(i) + "of3";
      if (!fs::exists(In(name + ".exr"))) Render(name, "--aovs --shard " + std::to_string(i) + "/3");
      parts.push_back(In(name + ".exr"));
    }
    return parts;
  }
  // Rewrites a shard's EXR with `edit` applied to its record (and the record's checksum made
  // to match), or to its pixels only when `pixels` is set (the record left as it was).
  static fs::path Forge(const fs::path& from, const std::string& name, void (*edit)(json&),
                        bool pixels = false) {
    ExrChannels exr = ReadExrChannels(from.string());
    std::vector<float> rgb(3 * exr.planes[0].size());
    std::vector<shade::ExrChannel> extra;
    std::vector<shade::ExrAttribute> attributes;
    for (const auto& a : exr.attributes)
      if (a.name.rfind("ooc.", 0) == 0) attributes.push_back(a);
    for (std::size_t c = 0; c < exr.names.size(); ++c) {
      const std::string& n = exr.names[c];
      if (n == "R" || n == "G" || n == "B") {
        const int k = n == "R" ? 0 : n == "G" ? 1 : 2;
        for (std::size_t i = 0; i < exr.planes[c].size(); ++i) rgb[3 * i + k] = exr.planes[c][i];
      } else {
        extra.push_back({n, exr.planes[c]});
      }
    }
    std::string *record = nullptr, *checksum = nullptr;
    for (auto& a : attributes) {
      if (a.name == "ooc.shard") record = &a.value;
      if (a.name == "ooc.shard.checksum") checksum = &a.value;
    }
    EXPECT_TRUE(record && checksum);
    if (pixels) {
      rgb[3 * 100] += 1.0f;
    } else if (record && checksum) {
      json r = json::parse(*record);
      edit(r);
      *record = r.dump();
      char hex[17];
      std::snprintf(
          hex, sizeof hex, "%016llx",
          static_cast<unsigned long long>(Checksum64(std::as_bytes(std::span<const char>(*record)))));
      *checksum = hex;
    }
    const fs::path out = In(name);
    shade::WriteExr(out.string(), exr.width, exr.height, rgb, extra, shade::ExrPixelType::kFloat, attributes);
    return out;
  }
};

TEST_F(ShardTest, MergedShardsOfOneTwoAndThreeEqualTheSingleRender) {
  const ExrChannels& single = Single();
  const json single_stats = ReadJson(In("single.json"));
  for (const int n : {1, 2, 3}) {
    std::vector<fs::path> parts = n == 3 ? ThreeShards() : std::vector<fs::path>{};
    for (int i = 1; i <= n && n != 3; ++i) {
      const std::string name = "s" + std::to_string(i) + "of" + std::to_string(n);
      Render(name, "--aovs --shard " + std::to_string(i) + "/" + std::to_string(n));
      parts.push_back(In(name + ".exr"));
    }
    std::reverse(parts.begin(), parts.end());  // any order
    const fs::path out = In("merged" + std::to_string(n) + ".exr");
    const fs::path stats = In("merged" + std::to_string(n) + ".json");
    std::string err;
    ASSERT_EQ(Merge(parts, out, &err, "--stats " + Quoted(stats)), 0) << err;
    const ExrChannels merged = ReadExrChannels(out.string());
    ASSERT_EQ(merged.names, single.names) << n << " shards: the same layers";
    EXPECT_TRUE(std::find(merged.names.begin(), merged.names.end(), "error_bound") != merged.names.end());
    for (std::size_t c = 0; c < single.names.size(); ++c)
      EXPECT_LE(RelMse(merged.planes[c], single.planes[c]), 1e-6)
          << n << " shards, channel " << single.names[c];
    for (const auto& a : merged.attributes)
      EXPECT_NE(a.name, "ooc.shard") << "the merged image is a whole frame";

    // The merged stats count what the single render did: the same cuts, rays and vertices.
    const json s = ReadJson(stats);
    for (const char* p : {"/rays/shadow", "/lightcuts/cuts", "/work/cut_refinements",
                          "/work/visibility_tests", "/graph/scheduled_vertices", "/kernels/batches"})
      EXPECT_EQ(s[json::json_pointer(p)], single_stats[json::json_pointer(p)]) << n << " shards: " << p;
    EXPECT_NEAR(s["lightcuts"]["mean_cut_size"].get<double>(),
                single_stats["lightcuts"]["mean_cut_size"].get<double>(), 1e-9);
    EXPECT_NEAR(s["lightcuts"]["error_bound_fraction"].get<double>(),
                single_stats["lightcuts"]["error_bound_fraction"].get<double>(), 1e-6);
    ASSERT_EQ(s["shards"].size(), std::size_t(n));
    double slowest = 0;
    for (const json& row : s["shards"]) {
      EXPECT_GT(row["submatrices"].get<int>(), 0);
      slowest = std::max(slowest, row["time_s"].get<double>());
    }
    EXPECT_EQ(s["time_s"]["slowest_shard"].get<double>(), slowest);
  }
}

TEST_F(ShardTest, EachShardWalksASmallerGraphAndOnlyTheFirstCarriesTheEmitters) {
  Single();
  const std::vector<fs::path> parts = ThreeShards();
  const json single = ReadJson(In("single.json"));
  std::uint64_t vertices = 0;
  for (int i = 1; i <= 3; ++i) {
    const json s = ReadJson(In("s" + std::to_string(i) + "of3.json"));
    EXPECT_EQ(s["shard"]["index"], i);
    EXPECT_LT(s["graph"]["scheduled_vertices"], single["graph"]["scheduled_vertices"]) << "shard " << i;
    EXPECT_LT(s["io"]["bytes_read"], single["io"]["bytes_read"]) << "shard " << i;
    vertices += s["graph"]["scheduled_vertices"].get<std::uint64_t>();
    const ExrChannels exr = ReadExrChannels(parts[i - 1].string());
    double emission = 0;
    for (float v : Plane(exr, "emission.R")) emission += v;
    if (i == 1)
      EXPECT_EQ(Plane(exr, "emission.R"), Plane(Single(), "emission.R"));
    else
      EXPECT_EQ(emission, 0.0) << "shard " << i << " adds the visible emitters again";
  }
  EXPECT_EQ(vertices, single["graph"]["scheduled_vertices"].get<std::uint64_t>());
}

// Shards are independent renders: each may take its own strategy, budget, eviction and cut
// state (out of core here: 220 KiB holds about one compact light block at a time; 300 KiB did
// for the full layout of format 1.4), and they still merge.
TEST_F(ShardTest, ShardsOfOtherStrategiesBudgetsAndCutStatesMerge) {
  Render("plain", "");
  Render("o1", "--shard 1/3 --strategy sweep --device-budget 220KiB --eviction lru");
  Render("o2", "--shard 2/3 --strategy ant --cut-state recomputed --device-budget 220KiB");
  Render("o3", "--shard 3/3 --strategy naive2");
  std::uint64_t evictions = 0;
  for (const char* s : {"o1.json", "o2.json"})
    evictions += ReadJson(In(s))["io"]["evictions"].get<std::uint64_t>();
  EXPECT_GT(evictions, 0u) << "the budget did not make the shards out of core";
  EXPECT_EQ(ReadJson(In("o2.json"))["strategy"], "ant");
  std::string err;
  ASSERT_EQ(Merge({In("o1.exr"), In("o2.exr"), In("o3.exr")}, In("om.exr"), &err), 0) << err;
  const shade::ExrImage merged = shade::ReadExr(In("om.exr").string()),
                        plain = shade::ReadExr(In("plain.exr").string());
  EXPECT_LE(shade::CompareImages(merged.rgb, plain.rgb).relmse, 1e-6);
}

TEST_F(ShardTest, MoreShardsThanSubmatricesLeaveEmptyShards) {
  Render("empty", "--shard 17/17");  // the view has 16 submatrices
  const json s = ReadJson(In("empty.json"));
  EXPECT_EQ(s["graph"]["scheduled_vertices"], 0);
  EXPECT_EQ(s["shard"]["submatrices"], 0);
  EXPECT_EQ(s["io"]["bytes_read"], 0);
  const shade::ExrImage image = shade::ReadExr(In("empty.exr").string());
  for (float v : image.rgb) ASSERT_EQ(v, 0.0f);
}

// `plan --shards`: the partition's kernels add up to the view's, and each count's speed-up is at
// least 1 and at most the count.
TEST_F(ShardTest, PlanShardsAddUpToTheView) {
  const std::string cmd = std::string("\"") + OOC_SHADE_EXE + "\" plan " + Quoted(Archive()) +
                          " --strategies naive1 --shards 1,2,3,5,64 --json > " + Quoted(In("plan.json")) +
                          " 2>/dev/null";
  ASSERT_EQ(RunCommand(cmd), 0);
  const json plan = ReadJson(In("plan.json"));
  ASSERT_EQ(plan["shards"]["counts"].size(), 5u);
  for (const json& c : plan["shards"]["counts"]) {
    std::uint64_t submatrices = 0;
    std::map<std::string, std::uint64_t> invocations;
    for (const json& s : c["shards"]) {
      submatrices += s["submatrices"].get<std::uint64_t>();
      for (const auto& [k, v] : s["invocations"].items()) invocations[k] += v.get<std::uint64_t>();
    }
    EXPECT_EQ(submatrices, plan["graph"]["submatrices"].get<std::uint64_t>());
    for (const char* k : {"SAMPLELIGHTCUTS", "VISIBILITYTEST", "INTEGRATE"})
      EXPECT_EQ(invocations[k], plan["kernels"][k]["invocations"].get<std::uint64_t>()) << k;
    EXPECT_GE(c["speedup"].get<double>(), 1.0 - 1e-12);
    EXPECT_LE(c["speedup"].get<double>(), c["count"].get<double>() + 1e-12);
  }
}

// A set of parts that is no frame: exit 2, the part (or the missing shard) named, no output.
TEST_F(ShardTest, MergeRefusesMissingDuplicatedForeignMismatchedAndCorruptShards) {
  Single();
  const std::vector<fs::path> p = ThreeShards();
  const fs::path out = In("refused.exr");
  auto refuses = [&](const std::vector<fs::path>& parts, const std::string& named, const std::string& why) {
    std::string err;
    EXPECT_EQ(Merge(parts, out, &err), 2) << why << ": " << err;
    EXPECT_NE(err.find(named), std::string::npos) << why << ": " << err;
    EXPECT_NE(err.find(why), std::string::npos) << why << ": " << err;
    EXPECT_FALSE(fs::exists(out)) << why;
  };
  refuses({p[0], p[1]}, "shard 3/3", "missing");
  refuses({p[2], p[0]}, "shard 2/3", "missing");
  refuses({p[0], p[1], p[1], p[2]}, p[1].string(), "again");
  refuses({p[0], In("single.exr"), p[2]}, In("single.exr").string(), "no ooc.shard record");

  // Another archive: the same scene with another seed.
  prep::BuildOptions other = CornellOptions(CornellBoxScene(), In("other.ooc"), 32, 3000, 1);
  other.seed = 2;
  prep::Build(other);
  const std::string cmd = std::string("\"") + OOC_SHADE_EXE + "\" render " + Quoted(In("other.ooc")) +
                          " -o " + Quoted(In("other3.exr")) + " --aovs --shard 3/3 2>/dev/null";
  ASSERT_EQ(RunCommand(cmd), 0);
  refuses({p[0], p[1], In("other3.exr")}, In("other3.exr").string(), "archive");

  Render("err3", "--aovs --shard 3/3 --error 0.05");
  refuses({p[0], p[1], In("err3.exr")}, In("err3.exr").string(), "error 0.05");
  Render("noaov3", "--shard 3/3");
  refuses({p[0], p[1], In("noaov3.exr")}, In("noaov3.exr").string(), "aovs");
  Render("two2", "--aovs --shard 2/2");
  refuses({p[0], In("two2.exr")}, In("two2.exr").string(), "shard 2/2");

  refuses({p[0], p[1], Forge(p[2], "view3.exr", [](json& r) { r["view"] = "side"; })},
          In("view3.exr").string(), "view \"side\"");
  refuses({p[0], p[1],
           Forge(p[2], "cut3.exr",
                 [](json& r) {
                   r["submatrices"] = json::array({{0, 0}});
                 })},
          In("cut3.exr").string(), "different partitions");
  refuses({p[0], p[1], Forge(p[2], "pix3.exr", nullptr, true)}, In("pix3.exr").string(),
          "does not match its checksum");

  // Damaged files: bytes cut off the end, and a flipped byte inside the record.
  fs::copy_file(p[2], In("cut.exr"), fs::copy_options::overwrite_existing);
  fs::resize_file(In("cut.exr"), fs::file_size(p[2]) / 2);
  refuses({p[0], p[1], In("cut.exr")}, In("cut.exr").string(), "cannot read EXR");
  std::string bytes = ReadFile(p[2]);
  const std::size_t at = bytes.find("\"view\":\"main\"");
  ASSERT_NE(at, std::string::npos);
  bytes[at + 9] = 'x';
  {
    std::ofstream f(In("flip.exr"), std::ios::binary);
    f << bytes;
  }
  refuses({p[0], p[1], In("flip.exr")}, In("flip.exr").string(), "corrupt");
}

}  // namespace
}  // namespace ooc::testing
