// The JSON Schema subset validator, and that what the code emits validates against schemas/:
// the inspect output of the committed golden archive and of a real prep (the stats of a real
// render and the API's errors are checked in serve_test.cpp).
#include "ooc/shade/service/json_schema.h"

#include <gtest/gtest.h>

#include <cstdlib>
#include <fstream>

#include "ooc/format/error.h"
#include "ooc/format/inspect.h"

namespace ooc::shade {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

std::string PointerOf(const JsonSchema& s, const json& v) {
  const auto e = s.Validate(v);
  return e ? e->pointer : "<valid>";
}

TEST(JsonSchema, TypesAndNumbers) {
  const JsonSchema s(json::parse(R"({"type": "object", "properties": {
      "i": {"type": "integer", "minimum": 0, "maximum": 10},
      "x": {"type": "number", "exclusiveMinimum": 0, "exclusiveMaximum": 1},
      "n": {"type": ["null", "string"]}}})"));
  EXPECT_EQ(PointerOf(s, json::parse(R"({"i": 3, "x": 0.5, "n": null})")), "<valid>");
  EXPECT_EQ(PointerOf(s, json::parse(R"({"i": 3.0})")), "<valid>");  // 2020-12: 3.0 is an integer
  EXPECT_EQ(PointerOf(s, json::parse(R"({"i": 3.5})")), "/i");
  EXPECT_EQ(PointerOf(s, json::parse(R"({"i": -1})")), "/i");
  EXPECT_EQ(PointerOf(s, json::parse(R"({"i": 11})")), "/i");
  EXPECT_EQ(PointerOf(s, json::parse(R"({"x": 0})")), "/x");
  EXPECT_EQ(PointerOf(s, json::parse(R"({"x": 1})")), "/x");
  EXPECT_EQ(PointerOf(s, json::parse(R"({"x": "0.5"})")), "/x");
  EXPECT_EQ(PointerOf(s, json::parse(R"({"n": 1})")), "/n");
  EXPECT_EQ(PointerOf(s, json::parse(R"([])")), "");
  EXPECT_EQ(s.Validate(json::parse(R"({"i": -1})"))->message, "must be >= 0");
}

TEST(JsonSchema, ObjectsRequiredAndAdditionalProperties) {
  const JsonSchema s(json::parse(R"({"type": "object", "required": ["a"], "additionalProperties": false,
      "properties": {"a": {"type": "string", "minLength": 2, "maxLength": 3}, "b/c": {"const": 1}}})"));
  EXPECT_EQ(PointerOf(s, json::parse(R"({"a": "ab"})")), "<valid>");
  EXPECT_EQ(PointerOf(s, json::parse(R"({})")), "/a");
  EXPECT_EQ(s.Validate(json::parse(R"({})"))->message, "is required");
  EXPECT_EQ(PointerOf(s, json::parse(R"({"a": "a"})")), "/a");
  EXPECT_EQ(PointerOf(s, json::parse(R"({"a": "abcd"})")), "/a");
  EXPECT_EQ(PointerOf(s, json::parse(R"({"a": "é€x"})")), "<valid>");  // code points, not bytes
  EXPECT_EQ(PointerOf(s, json::parse(R"({"a": "ab", "z": 1})")), "/z");
  EXPECT_EQ(PointerOf(s, json::parse(R"({"a": "ab", "b/c": 2})")), "/b~1c");  // RFC 6901 escaping
  const JsonSchema m(json::parse(R"({"additionalProperties": {"type": "integer"}})"));
  EXPECT_EQ(PointerOf(m, json::parse(R"({"x": 1, "y~": "no"})")), "/y~0");
}

TEST(JsonSchema, ArraysEnumsPatterns) {
  const JsonSchema s(json::parse(R"({"type": "array", "minItems": 1, "maxItems": 3,
      "items": {"enum": ["a", "b", 3]}})"));
  EXPECT_EQ(PointerOf(s, json::parse(R"(["a", 3])")), "<valid>");
  EXPECT_EQ(PointerOf(s, json::parse(R"([])")), "");
  EXPECT_EQ(PointerOf(s, json::parse(R"(["a", "b", "a", "b"])")), "");
  EXPECT_EQ(PointerOf(s, json::parse(R"(["a", "c"])")), "/1");
  const JsonSchema p(json::parse(R"({"type": "string", "pattern": "^[0-9]+(KiB|MiB)?$"})"));
  EXPECT_EQ(PointerOf(p, "256MiB"), "<valid>");
  EXPECT_EQ(PointerOf(p, "256 MiB"), "");
  const JsonSchema unanchored(json::parse(R"({"pattern": "b"})"));
  EXPECT_EQ(PointerOf(unanchored, "abc"), "<valid>");  // patterns search, as the spec says
  EXPECT_EQ(PointerOf(unanchored, 12), "<valid>");     // and only apply to strings
}

TEST(JsonSchema, RefsOneOfAnyOf) {
  const JsonSchema s(json::parse(R"({
      "$defs": {"pos": {"type": "integer", "minimum": 0},
                "light": {"oneOf": [
                  {"type": "object", "required": ["type", "p"], "properties": {"type": {"const": "point"}, "p": {"$ref": "#/$defs/pos"}}},
                  {"type": "object", "required": ["type", "d"], "properties": {"type": {"const": "sun"}, "d": {"type": "string"}}}]}},
      "type": "array", "items": {"$ref": "#/$defs/light"}})"));
  EXPECT_EQ(PointerOf(s, json::parse(R"([{"type": "point", "p": 1}, {"type": "sun", "d": "x"}])")),
            "<valid>");
  // The failing branch that got furthest names the pointer.
  EXPECT_EQ(PointerOf(s, json::parse(R"([{"type": "point", "p": -1}])")), "/0/p");
  EXPECT_EQ(PointerOf(s, json::parse(R"([{"type": "sun", "d": 4}])")), "/0/d");
  const JsonSchema both(json::parse(R"({"oneOf": [{"type": "integer"}, {"type": "number"}]})"));
  EXPECT_EQ(PointerOf(both, 1.5), "<valid>");
  EXPECT_EQ(PointerOf(both, 1), "");  // matches two branches
  const JsonSchema any(json::parse(R"({"anyOf": [{"type": "integer"}, {"type": "number"}]})"));
  EXPECT_EQ(PointerOf(any, 1), "<valid>");
  EXPECT_EQ(PointerOf(any, "1"), "");
}

TEST(JsonSchema, RefusesWhatItDoesNotImplement) {
  try {
    JsonSchema s(json::parse(R"({"properties": {"a": {"uniqueItems": true}}})"));
    FAIL() << "an unknown keyword was accepted";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ExitCode::kUnsupported);
    EXPECT_NE(std::string(e.what()).find("uniqueItems"), std::string::npos);
  }
  EXPECT_THROW(JsonSchema(json::parse(R"({"$ref": "#/$defs/missing"})")), Error);
  EXPECT_THROW(JsonSchema(json::parse(R"({"$ref": "other.json"})")), Error);
  EXPECT_THROW(JsonSchema(json::parse(R"({"pattern": "("})")), Error);
  EXPECT_THROW(JsonSchema::Builtin("nonexistent"), Error);
}

TEST(JsonSchema, BuiltinSchemasAreTheFilesInSchemas) {
  int count = 0;
  for (const auto& entry : fs::directory_iterator(fs::path(OOC_SOURCE_DIR) / "schemas")) {
    if (entry.path().extension() != ".json") continue;
    const std::string name = entry.path().stem().string();
    const JsonSchema file = JsonSchema::Load(entry.path());
    EXPECT_EQ(JsonSchema::Builtin(name).schema(), file.schema())
        << name << ": rebuild to embed the new schema";
    EXPECT_EQ(file.schema().value("$schema", std::string()), "https://json-schema.org/draft/2020-12/schema")
        << name;
    ++count;
  }
  EXPECT_GE(count, 6);
}

TEST(JsonSchema, JobSchemaAcceptsTheDesignExampleAndRejectsTypos) {
  const JsonSchema& job = JsonSchema::Builtin("job");
  EXPECT_EQ(PointerOf(job, json::parse(R"({"archive": "a/cb.ooc", "view": "main", "strategy": "mst",
      "device_budget": "256MiB", "error": 0.02, "exact": false})")),
            "<valid>");
  EXPECT_EQ(PointerOf(job, json::parse(R"({"archive": "cb.ooc", "device_budget": 1048576})")), "<valid>");
  EXPECT_EQ(PointerOf(job, json::parse(R"({"archive": "cb.ooc", "stratgy": "mst"})")), "/stratgy");
  EXPECT_EQ(PointerOf(job, json::parse(R"({"archive": "/abs.ooc"})")), "/archive");
}

TEST(JsonSchema, SceneSchemaCoversCamerasLightsMaterialsAndSettings) {
  const JsonSchema& scene = JsonSchema::Builtin("scene");
  const json good = json::parse(R"({
      "format": "ooc-scene", "version": 1,
      "meshes": [{"file": "bunny.ply", "material": "white"}, {"file": "room.obj"}],
      "materials": {"white": {"base_color": [0.8, 0.8, 0.8], "roughness": 0.5, "specular": 0},
                    "lamp": {"emissive": [1, 1, 1], "emissive_strength": 10}},
      "cameras": [{"name": "main", "eye": [0, 0, 3.9], "target": [0, 0, 2.9], "up": [0, 1, 0], "fov_deg": 39.3, "fov_axis": "smaller"}],
      "lights": [{"type": "point", "position": [0, 1, 0], "intensity": [5, 5, 5]},
                 {"type": "directional", "direction": [0, -1, 0], "irradiance": [1, 1, 1]},
                 {"type": "environment", "radiance": [0.1, 0.1, 0.1]}],
      "render": {"resolution": [256, 256], "spp": 1, "vpls": 50000, "bounces": 1, "seed": 7, "error": 0.01}})");
  EXPECT_EQ(PointerOf(scene, good), "<valid>");
  json bad = good;
  bad["lights"][0]["position"] = json::array({0, 1});
  EXPECT_EQ(PointerOf(scene, bad), "/lights/0/position");
  bad = good;
  bad["cameras"][0]["fov_deg"] = 0;
  EXPECT_EQ(PointerOf(scene, bad), "/cameras/0/fov_deg");
  bad = good;
  bad["materials"]["white"]["roughnes"] = 0.5;
  EXPECT_EQ(PointerOf(scene, bad), "/materials/white/roughnes");
  bad = good;
  bad["meshes"] = json::array();
  EXPECT_EQ(PointerOf(scene, bad), "/meshes");
}

TEST(JsonSchema, InspectOfTheGoldenArchiveValidates) {
  const json info = InspectArchive(fs::path(OOC_SOURCE_DIR) / "tests" / "data" / "golden.ooc");
  const auto v = JsonSchema::Builtin("inspect").Validate(info);
  EXPECT_FALSE(v) << v->pointer << " " << v->message;
  json broken = info;
  broken["geometry"].erase("triangles");
  EXPECT_EQ(PointerOf(JsonSchema::Builtin("inspect"), broken), "/geometry/triangles");
}

TEST(JsonSchema, InspectOfARealPrepValidates) {
  std::string t = (fs::temp_directory_path() / "ooc-schema-test-XXXXXX").string();
  ASSERT_NE(::mkdtemp(t.data()), nullptr);
  const fs::path dir = t, archive = dir / "cb.ooc";
  const std::string cmd = std::string("\"") + OOC_PREP_EXE + "\" build \"" + OOC_SOURCE_DIR +
                          "/examples/cornell-box/scene.obj\" -o \"" + archive.string() +
                          "\" --eye 0,0,3.9 --target 0,0,2.9 --up 0,1,0 --fov 39.3077 --fov-axis smaller"
                          " --resolution 16x16 --vpls 200 > /dev/null 2>&1";
  ASSERT_EQ(std::system(cmd.c_str()), 0);
  const json info = InspectArchive(archive);
  const auto v = JsonSchema::Builtin("inspect").Validate(info);
  EXPECT_FALSE(v) << v->pointer << " " << v->message << "\n" << info.dump(2);
  EXPECT_EQ(info["views"].size(), 1u);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace ooc::shade
