// The manifest chunk's JSON shape.
#include "ooc/format/manifest.h"

#include <gtest/gtest.h>

#include <cstring>

#include "test_data.h"

namespace ooc {
namespace {

using test::ExpectError;

std::vector<std::byte> Bytes(const std::string& s) {
  std::vector<std::byte> b(s.size());
  std::memcpy(b.data(), s.data(), s.size());
  return b;
}

TEST(Manifest, RoundTripKeepsExtraKeys) {
  nlohmann::json m = test::MakeManifest();
  m["future_key"] = {{"x", 1}};
  const nlohmann::json d = ParseManifest(EncodeManifest(m), "m");
  EXPECT_EQ(d, m);
  EXPECT_EQ(EncodeManifest(d), EncodeManifest(m));  // deterministic bytes
}

TEST(Manifest, ShapeErrorsNameTheKey) {
  struct Case {
    std::function<void(nlohmann::json&)> edit;
    ExitCode code;
    std::string what;
  };
  const Case cases[] = {
      {[](nlohmann::json& m) { m = nlohmann::json::array(); }, ExitCode::kBadInput, "not a JSON object"},
      {[](nlohmann::json& m) { m["format"] = "other"; }, ExitCode::kBadInput, "\"format\""},
      {[](nlohmann::json& m) { m.erase("version"); }, ExitCode::kBadInput, "\"version\""},
      {[](nlohmann::json& m) { m["version"] = 2; }, ExitCode::kUnsupported, "newer than this build"},
      {[](nlohmann::json& m) { m["scene"] = 3; }, ExitCode::kBadInput, "\"scene\""},
      {[](nlohmann::json& m) { m["views"] = nlohmann::json::array({nlohmann::json{{"a", 1}}}); }, ExitCode::kBadInput, "views[0]"},
      {[](nlohmann::json& m) { m.erase("views"); }, ExitCode::kBadInput, "\"views\""},
      {[](nlohmann::json& m) { m["views"][0]["name"] = ""; }, ExitCode::kBadInput, "\"name\""},
      {[](nlohmann::json& m) { m["views"].push_back(m["views"][0]); }, ExitCode::kBadInput, "used twice"},
      {[](nlohmann::json& m) { m["views"][0]["resolution"] = {4}; }, ExitCode::kBadInput, "\"resolution\""},
      {[](nlohmann::json& m) { m["views"][0]["resolution"] = {0, 4}; }, ExitCode::kBadInput, "\"resolution\""},
      {[](nlohmann::json& m) { m["views"][0]["samples"] = -1; }, ExitCode::kBadInput, "\"samples\""},
      {[](nlohmann::json& m) { m["views"][0]["vertices"] = "2"; }, ExitCode::kBadInput, "\"vertices\""},
      {[](nlohmann::json& m) { m["views"][0].erase("light_blocks"); }, ExitCode::kBadInput, "missing \"light_blocks\""},
  };
  for (const Case& c : cases) {
    nlohmann::json m = test::MakeManifest();
    c.edit(m);
    ExpectError([&] { ParseManifest(Bytes(m.dump()), "chunk 0 (manifest)"); }, c.code, {"chunk 0 (manifest)", c.what});
  }
}

TEST(Manifest, MalformedTextAndDeepNesting) {
  ExpectError([] { ParseManifest(Bytes("{\"views\": ["), "w"); }, ExitCode::kBadInput, {"not valid JSON"});
  ExpectError([] { ParseManifest(Bytes("\xff\xfe"), "w"); }, ExitCode::kBadInput, {"not valid JSON"});
  ExpectError([] { ParseManifest({}, "w"); }, ExitCode::kBadInput, {"not valid JSON"});
  const std::string deep = std::string(100000, '[') + std::string(100000, ']');
  ExpectError([&] { ParseManifest(Bytes(deep), "w"); }, ExitCode::kBadInput, {"deeper than"});
}

}  // namespace
}  // namespace ooc
