// The option tables agree with schemas/: the strategy, eviction and cut-state names, and the
// fields of a job as serve reads them and submit writes them.
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <string>
#include <vector>

#include "ooc/format/error.h"
#include "ooc/shade/core/cut_state.h"
#include "ooc/shade/core/eviction.h"
#include "ooc/shade/service/job_options.h"
#include "ooc/shade/service/json_schema.h"
#include "ooc/shade/strategies/strategy.h"

namespace ooc::shade {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

template <typename Table>
std::vector<std::string> Names(const Table& table) {
  std::vector<std::string> names;
  for (const auto& c : table) names.emplace_back(c.name);
  return names;
}

// Every name once, and Parse and Name inverse to each other over the table.
template <typename Table, typename Parse, typename Name>
void ExpectConsistent(const Table& table, Parse parse, Name name) {
  std::set<std::string> seen;
  for (const auto& c : table) {
    EXPECT_TRUE(seen.insert(c.name).second) << c.name << " twice";
    EXPECT_EQ(parse(c.name), c.value) << c.name;
    EXPECT_STREQ(name(c.value), c.name);
    EXPECT_NE(std::string(c.help), "") << c.name;
  }
}

TEST(OptionTables, ParseAndNameComeFromTheTables) {
  ExpectConsistent(kStrategyChoices, ParseStrategy, StrategyName);
  ExpectConsistent(kEvictionChoices, ParseEviction, EvictionName);
  ExpectConsistent(kCutStateChoices, ParseCutState, CutStateName);
  ExpectConsistent(kLocalCostChoices, ParseLocalCost, LocalCostName);
  EXPECT_EQ(std::size(kStrategyChoices), std::size_t(Strategy::kAuto) + 1);  // every Strategy
  try {
    ParseStrategy("fastest");
    FAIL() << "an unknown strategy was accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("naive1, naive2, mst, local, ant, sweep, random or auto"),
              std::string::npos)
        << e.what();
  }
}

// Where a property named `key` with an enum appears in a schema: pointer -> the enum.
void CollectEnums(const json& s, const std::string& key, const std::string& pointer,
                  std::vector<std::pair<std::string, json>>& out) {
  if (s.is_object()) {
    if (s.contains("properties") && s["properties"].is_object() && s["properties"].contains(key) &&
        s["properties"][key].contains("enum"))
      out.emplace_back(pointer + "/properties/" + key, s["properties"][key]["enum"]);
    for (const auto& [k, v] : s.items()) CollectEnums(v, key, AppendPointer(pointer, k), out);
  } else if (s.is_array()) {
    for (std::size_t i = 0; i < s.size(); ++i)
      CollectEnums(s[i], key, pointer + "/" + std::to_string(i), out);
  }
}

// schema file name -> its enums of property `key`, over every schemas/*.json.
std::map<std::string, std::vector<std::pair<std::string, json>>> EnumsIn(const std::string& key) {
  std::map<std::string, std::vector<std::pair<std::string, json>>> found;
  for (const auto& entry : fs::directory_iterator(fs::path(OOC_SOURCE_DIR) / "schemas")) {
    if (entry.path().extension() != ".json") continue;
    std::ifstream f(entry.path());
    std::vector<std::pair<std::string, json>> enums;
    CollectEnums(json::parse(f), key, "", enums);
    if (!enums.empty()) found[entry.path().filename().string()] = enums;
  }
  return found;
}

TEST(OptionTables, SchemaEnumsAreTheTables) {
  std::vector<std::string> strategies = Names(kStrategyChoices);
  // The stats record names the strategy that ran: auto resolved to one of the others.
  std::vector<std::string> ran = strategies;
  ran.erase(std::find(ran.begin(), ran.end(), "auto"));
  const auto by_strategy = EnumsIn("strategy");
  EXPECT_EQ(by_strategy.size(), 3u) << "strategy names in job.json, scene.json and stats.json";
  for (const auto& [file, enums] : by_strategy)
    for (const auto& [pointer, e] : enums)
      EXPECT_EQ(e.get<std::vector<std::string>>(), file == "stats.json" ? ran : strategies)
          << file << pointer;
  for (const char* file : {"job.json", "scene.json", "stats.json"})
    EXPECT_TRUE(by_strategy.count(file)) << file;

  const auto by_eviction = EnumsIn("eviction");
  EXPECT_TRUE(by_eviction.count("job.json") && by_eviction.count("stats.json"));
  for (const auto& [file, enums] : by_eviction)
    for (const auto& [pointer, e] : enums)
      EXPECT_EQ(e.get<std::vector<std::string>>(), Names(kEvictionChoices)) << file << pointer;

  const auto by_cut_state = EnumsIn("cut_state");
  EXPECT_TRUE(by_cut_state.count("stats.json"));
  for (const auto& [file, enums] : by_cut_state)
    for (const auto& [pointer, e] : enums)
      EXPECT_EQ(e.get<std::vector<std::string>>(), Names(kCutStateChoices)) << file << pointer;
}

TEST(OptionTables, JobJsonWritesEverySchemaFieldAndReadsBack) {
  RenderOptions o;
  o.archive = "scenes/cb.ooc";
  o.view = "side";
  o.strategy = "sweep";
  o.eviction = Eviction::kLru;
  o.device_budget = 1 << 20;
  o.host_budget = std::uint64_t{3} << 30;
  o.error = 0.05f;
  o.clamp_compensation = ClampCompensation::kOff;
  o.exact = true;
  o.aovs = true;
  o.shard = ShardSpec{2, 3};
  const json job = JobJson(o, [](std::string_view) { return true; });
  // Every property of schemas/job.json, and nothing else.
  std::set<std::string> keys, properties;
  for (const auto& [k, v] : job.items()) keys.insert(k);
  for (const auto& [k, v] : JsonSchema::Builtin("job").schema()["properties"].items()) properties.insert(k);
  EXPECT_EQ(keys, properties);
  EXPECT_FALSE(JsonSchema::Builtin("job").Validate(job));
  EXPECT_EQ(job["error"].dump(), "0.05");  // the float's shortest decimal
  EXPECT_EQ(job["device_budget"], 1 << 20);

  RenderOptions back;
  EXPECT_FALSE(ReadJobFields(job, back));
  EXPECT_EQ(back.view, o.view);
  EXPECT_EQ(back.strategy, o.strategy);
  EXPECT_EQ(back.eviction, o.eviction);
  EXPECT_EQ(back.device_budget, o.device_budget);
  EXPECT_EQ(back.host_budget, o.host_budget);
  EXPECT_EQ(back.error, o.error);
  EXPECT_EQ(back.clamp_compensation, o.clamp_compensation);
  EXPECT_EQ(job["clamp_compensation"], "off");
  EXPECT_EQ(back.exact, o.exact);
  EXPECT_EQ(back.aovs, o.aovs);
  EXPECT_EQ(back.shard, o.shard);
  EXPECT_EQ(job["shard"], "2/3");
  EXPECT_TRUE(back.archive.empty()) << "the caller resolves the archive";
}

TEST(OptionTables, JobJsonSaysOnlyWhatWasGiven) {
  RenderOptions o;
  o.archive = "cb.ooc";
  o.view = "";
  const json job = JobJson(
      o, [](std::string_view f) { return f == "view" || f == "exact" || f == "device_budget"; }, "256MiB");
  EXPECT_EQ(job, json({{"archive", "cb.ooc"}, {"device_budget", "256MiB"}}));  // no empty view, no false
  const json none = JobJson(o, [](std::string_view) { return false; });
  EXPECT_EQ(none, json({{"archive", "cb.ooc"}}));

  RenderOptions read;  // render's defaults stay for what a job leaves out
  EXPECT_FALSE(ReadJobFields(none, read));
  EXPECT_EQ(read.view, "main");
  EXPECT_EQ(read.strategy, "auto");
  EXPECT_EQ(read.eviction, Eviction::kMin);
  EXPECT_EQ(read.error, 0.01f);
  const auto wrong =
      ReadJobFields(json({{"archive", "cb.ooc"}, {"device_budget", "99999999999999999999"}}), read);
  ASSERT_TRUE(wrong);
  EXPECT_EQ(wrong->pointer, "/device_budget");
  EXPECT_EQ(wrong->message, "/device_budget is not a size");
}

}  // namespace
}  // namespace ooc::shade

namespace ooc::shade {
namespace {

// "device_budget": 18446744073709551616 parses as a double; it became 2 GiB. A size is a
// non-negative integer of at most 2^64 - 1, or a size string.
TEST(OptionTables, JobDeviceBudgetBeyondTwoToTheSixtyFourIsRefused) {
  for (const char* body : {R"({"archive": "a.ooc", "device_budget": 18446744073709551616})",
                           R"({"archive": "a.ooc", "device_budget": 1e30})",
                           R"({"archive": "a.ooc", "device_budget": 1048576.5})"}) {
    RenderOptions o;
    const auto wrong = ReadJobFields(nlohmann::json::parse(body), o);
    ASSERT_TRUE(wrong) << body;
    EXPECT_EQ(wrong->pointer, "/device_budget") << body;
  }
  RenderOptions o;
  EXPECT_FALSE(ReadJobFields(
      nlohmann::json::parse(R"({"archive": "a.ooc", "device_budget": 18446744073709551615})"), o));
  EXPECT_EQ(o.device_budget, 18446744073709551615ull);
}

// The schema's pattern takes any I/N of digits; the shard must also have I <= N <= kMaxShards.
TEST(OptionTables, JobShardBeyondItsCountIsRefused) {
  for (const char* shard : {"3/2", "1/1025", "1234567890/12345"}) {
    const json body = {{"archive", "a.ooc"}, {"shard", shard}};
    EXPECT_FALSE(JsonSchema::Builtin("job").Validate(body)) << shard;
    RenderOptions o;
    const auto wrong = ReadJobFields(body, o);
    ASSERT_TRUE(wrong) << shard;
    EXPECT_EQ(wrong->pointer, "/shard") << shard;
  }
  for (const char* shard : {"0/2", "1/0", "1/", "a/b", "1/2/3"})
    EXPECT_TRUE(JsonSchema::Builtin("job").Validate({{"archive", "a.ooc"}, {"shard", shard}})) << shard;
  RenderOptions o;
  EXPECT_FALSE(ReadJobFields({{"archive", "a.ooc"}, {"shard", "2/2"}}, o));
  EXPECT_EQ(o.shard, (ShardSpec{2, 2}));
}

}  // namespace
}  // namespace ooc::shade
