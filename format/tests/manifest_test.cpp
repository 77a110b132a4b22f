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
      {[](nlohmann::json& m) { m = nlohmann::json::array(); }, ExitCode::kBadInput,
       "manifest: / must be a JSON object"},
      {[](nlohmann::json& m) { m["format"] = "other"; }, ExitCode::kBadInput, "/format must be"},
      {[](nlohmann::json& m) { m.erase("version"); }, ExitCode::kBadInput, "\"version\""},
      {[](nlohmann::json& m) { m["version"] = 2; }, ExitCode::kUnsupported, "newer than this build"},
      {[](nlohmann::json& m) { m["scene"] = 3; }, ExitCode::kBadInput, "/scene must be an object"},
      {[](nlohmann::json& m) {
         m["views"] = nlohmann::json::array({nlohmann::json{{"a", 1}}});
       },
       ExitCode::kBadInput, "/views/0 is missing \"name\""},
      {[](nlohmann::json& m) { m.erase("views"); }, ExitCode::kBadInput, "\"views\""},
      {[](nlohmann::json& m) { m["views"][0]["name"] = ""; }, ExitCode::kBadInput, "/views/0/name"},
      {[](nlohmann::json& m) { m["views"].push_back(m["views"][0]); }, ExitCode::kBadInput, "used twice"},
      {[](nlohmann::json& m) { m["views"][0]["resolution"] = {4}; }, ExitCode::kBadInput,
       "/views/0/resolution"},
      {[](nlohmann::json& m) {
         m["views"][0]["resolution"] = {0, 4};
       },
       ExitCode::kBadInput, "/views/0/resolution must be [width, height]"},
      {[](nlohmann::json& m) { m["views"][0]["samples"] = -1; }, ExitCode::kBadInput, "/views/0/samples"},
      {[](nlohmann::json& m) { m["views"][0]["vertices"] = "2"; }, ExitCode::kBadInput,
       "/views/0/vertices must be"},
      {[](nlohmann::json& m) { m["views"][0].erase("light_blocks"); }, ExitCode::kBadInput,
       "missing \"light_blocks\""},
      {[](nlohmann::json& m) { m["views"][0]["spp"] = 0; }, ExitCode::kBadInput, "/views/0/spp"},
      {[](nlohmann::json& m) { m["views"][0]["view_chunk"] = -1; }, ExitCode::kBadInput,
       "/views/0/view_chunk"},
      {[](nlohmann::json& m) { m["views"][0]["view_chunk"] = 0.5; }, ExitCode::kBadInput,
       "/views/0/view_chunk"},
      {[](nlohmann::json& m) { m["views"][0]["graph_file"] = 7; }, ExitCode::kBadInput,
       "/views/0/graph_file"},
      {[](nlohmann::json& m) { m["views"][0]["graph_file"] = ""; }, ExitCode::kBadInput,
       "/views/0/graph_file"},
      {[](nlohmann::json& m) { m["views"][0]["empty_mesh_block"] = "0"; }, ExitCode::kBadInput,
       "/views/0/empty_mesh_block"},
      {[](nlohmann::json& m) { m["views"][0]["empty_mesh_block"] = 1; }, ExitCode::kBadInput,
       "below \"mesh_blocks\" (1)"},
      {[](nlohmann::json& m) { m["views"][0]["empty_mesh_block"] = -1; }, ExitCode::kBadInput,
       "/views/0/empty_mesh_block"},
      {[](nlohmann::json& m) { m["effects"] = 1; }, ExitCode::kBadInput, "/effects must be an object"},
      {[](nlohmann::json& m) { m["effects"]["glossy"] = "on"; }, ExitCode::kBadInput,
       "/effects/glossy must be"},
      {[](nlohmann::json& m) { m["effects"]["glossy"]["simulated"] = "yes"; }, ExitCode::kBadInput,
       "/effects/glossy/simulated must be true or false"},
      {[](nlohmann::json& m) { m["effects"]["glossy"]["why"] = 3; }, ExitCode::kBadInput,
       "/effects/glossy/why must be a string"},
      {[](nlohmann::json& m) { m["generator"] = 3; }, ExitCode::kBadInput, "/generator must be a string"},
      // Format 1.3's per-view keys.
      {[](nlohmann::json& m) { m["views"][0]["light_block_first"] = -2; }, ExitCode::kBadInput,
       "/views/0/light_block_first"},
      {[](nlohmann::json& m) { m["views"][0]["mesh_block_first"] = "1"; }, ExitCode::kBadInput,
       "/views/0/mesh_block_first"},
      {[](nlohmann::json& m) {
         m["views"][0]["camera"] = {{"eye", {0, 0}}};
       },
       ExitCode::kBadInput, "/views/0/camera/eye must be an array of 3 numbers"},
      {[](nlohmann::json& m) {
         m["views"][0]["camera"] = {{"eye", {0, 0, 1}},
                                    {"target", {0, 0, 0}},
                                    {"up", {0, 1, 0}},
                                    {"fov_deg", 180},
                                    {"fov_axis", "x"}};
       },
       ExitCode::kBadInput, "/views/0/camera/fov_deg must be a number in (0, 180)"},
      {[](nlohmann::json& m) {
         m["views"][0]["camera"] = {{"eye", {0, 0, 1}},
                                    {"target", {0, 0, 0}},
                                    {"up", {0, 1, 0}},
                                    {"fov_deg", 40},
                                    {"fov_axis", "z"}};
       },
       ExitCode::kBadInput, "/views/0/camera/fov_axis must be"},
      {[](nlohmann::json& m) {
         m["views"][0]["effects"] = {{"occlusion", 1}};
       },
       ExitCode::kBadInput, "/views/0/effects/occlusion must be"},
      {[](nlohmann::json& m) {
         m["views"][0]["prep"] = {{"adaptive_spp", false}};
       },
       ExitCode::kBadInput, "/views/0/prep is missing \"max_cut\""},
      {[](nlohmann::json& m) {
         m["views"][0]["prep"] = {{"adaptive_spp", false},   {"max_cut", 64},          {"device_budget", 1},
                                  {"block_bytes", 1},        {"min_split_samples", 1}, {"min_split_vpls", 1},
                                  {"initial_light_depth", 9}};
       },
       ExitCode::kBadInput, "/views/0/prep/initial_light_depth must be an integer from 0 to 8"},
  };
  for (const Case& c : cases) {
    nlohmann::json m = test::MakeManifest();
    c.edit(m);
    ExpectError([&] { ParseManifest(Bytes(m.dump()), "chunk 0 (manifest)"); }, c.code,
                {"chunk 0 (manifest)", c.what});
  }
}

// The optional view keys as older archives have them (absent) and as prep writes them.
TEST(Manifest, OptionalViewKeysReadWithTheirDefaults) {
  nlohmann::json m = test::MakeManifest();
  for (const char* key : {"spp", "view_chunk", "graph_file"}) m["views"][0].erase(key);
  ManifestView v = ManifestViews(ParseManifest(EncodeManifest(m), "m"))[0];
  EXPECT_FALSE(v.spp);
  EXPECT_EQ(v.view_chunk, 0u);
  EXPECT_EQ(v.graph_file, "");
  EXPECT_FALSE(v.empty_mesh_block);
  m["views"][0]["empty_mesh_block"] = nullptr;
  EXPECT_FALSE(ManifestViews(ParseManifest(EncodeManifest(m), "m"))[0].empty_mesh_block);
  m["views"][0]["empty_mesh_block"] = 0;
  v = ManifestViews(ParseManifest(EncodeManifest(m), "m"))[0];
  EXPECT_EQ(v.empty_mesh_block, 0u);
  EXPECT_TRUE(FindManifestView(m, "main"));
  EXPECT_FALSE(FindManifestView(m, "other"));
}

// The camera's clip planes (1.4): optional, read back as written, and checked.
TEST(Manifest, CameraClipPlanesAreOptionalAndChecked) {
  nlohmann::json m = test::MakeManifest();
  const nlohmann::json camera = {
      {"eye", {0, 0, 1}}, {"target", {0, 0, 0}}, {"up", {0, 1, 0}}, {"fov_deg", 40}, {"fov_axis", "x"}};
  m["views"][0]["camera"] = camera;
  ManifestView v = ManifestViews(ParseManifest(EncodeManifest(m), "m"))[0];
  ASSERT_TRUE(v.camera);
  EXPECT_FALSE(v.camera->near_clip);
  EXPECT_FALSE(v.camera->far_clip);
  // The typed writer leaves them out when unset: a view without clipping has the bytes it had.
  EXPECT_FALSE(ManifestViewJson(v)["camera"].contains("near_clip"));
  EXPECT_FALSE(ManifestViewJson(v)["camera"].contains("far_clip"));
  m["views"][0]["camera"]["near_clip"] = 0.5;
  m["views"][0]["camera"]["far_clip"] = 20;
  v = ManifestViews(ParseManifest(EncodeManifest(m), "m"))[0];
  EXPECT_EQ(v.camera->near_clip, 0.5f);
  EXPECT_EQ(v.camera->far_clip, 20.0f);
  EXPECT_EQ(ManifestViewJson(v)["camera"]["near_clip"], 0.5);
  EXPECT_EQ(ManifestViewJson(v)["camera"]["far_clip"], 20.0);
  const struct {
    const char* key;
    nlohmann::json near, far;
    const char* what;
  } bad[] = {
      {"near_clip", -1, nullptr, "/views/0/camera/near_clip must be a finite number >= 0"},
      {"near_clip", "1", nullptr, "/views/0/camera/near_clip"},
      {"far_clip", 2, 1, "/views/0/camera/far_clip must be a finite number beyond near_clip"},
      {"far_clip", nullptr, 0, "/views/0/camera/far_clip must be a finite number beyond near_clip"},
      {"far_clip", nullptr, 1e39, "/views/0/camera/far_clip"},
  };
  for (const auto& b : bad) {
    nlohmann::json e = test::MakeManifest();
    e["views"][0]["camera"] = camera;
    if (!b.near.is_null()) e["views"][0]["camera"]["near_clip"] = b.near;
    if (!b.far.is_null()) e["views"][0]["camera"]["far_clip"] = b.far;
    ExpectError([&] { ParseManifest(Bytes(e.dump()), "chunk 0 (manifest)"); }, ExitCode::kBadInput,
                {"chunk 0 (manifest)", b.what});
  }
}

// The typed writer: prep's key set, sorted keys, and what the reader gives back.
TEST(Manifest, TypedWriterRoundTrips) {
  Manifest m;
  m.generator = "test";
  m.scene.source = "s.obj";
  m.scene.triangles = 12;
  m.scene.seed = 7;
  ManifestView v;
  v.name = "main";
  v.width = 8;
  v.height = 6;
  v.spp = 2;
  v.samples = 96;
  v.submatrices = 3;
  v.mesh_blocks = 2;
  v.light_blocks = 3;
  v.vertices = 4;
  v.graph_file = "s.ooc.main.oocg";
  v.empty_mesh_block = 1;
  v.camera = ManifestCamera{{0, 0, 3}, {0, 0, 0}, {0, 1, 0}, 40.0f, "smaller"};
  m.views = {v};
  m.effects = {{"occlusion", {{"simulated", true}}}};
  const std::vector<std::byte> bytes = EncodeManifest(m);
  const std::string text(reinterpret_cast<const char*>(bytes.data()), bytes.size());
  EXPECT_EQ(text,
            "{\"effects\":{\"occlusion\":{\"simulated\":true}},\"format\":\"ooc-manifest\","
            "\"generator\":\"test\",\"scene\":{\"bounces\":0,\"dropped_triangles\":0,\"materials\":0,"
            "\"punctual_lights\":0,\"seed\":7,\"source\":\"s.obj\",\"triangles\":12,\"vpls\":0},"
            "\"version\":1,\"views\":[{\"camera\":{\"eye\":[0.0,0.0,3.0],\"fov_axis\":\"smaller\","
            "\"fov_deg\":40.0,\"target\":[0.0,0.0,0.0],\"up\":[0.0,1.0,0.0]},\"empty_mesh_block\":1,"
            "\"graph_file\":\"s.ooc.main.oocg\",\"light_blocks\":3,\"mesh_blocks\":2,\"name\":\"main\","
            "\"resolution\":[8,6],\"samples\":96,\"spp\":2,\"submatrices\":3,\"vertices\":4,"
            "\"view_chunk\":0}]}");
  const ManifestView r = ManifestViews(ParseManifest(bytes, "m"))[0];
  EXPECT_EQ(r.name, v.name);
  EXPECT_EQ(r.width, v.width);
  EXPECT_EQ(r.height, v.height);
  EXPECT_EQ(r.spp, v.spp);
  EXPECT_EQ(r.samples, v.samples);
  EXPECT_EQ(r.submatrices, v.submatrices);
  EXPECT_EQ(r.mesh_blocks, v.mesh_blocks);
  EXPECT_EQ(r.light_blocks, v.light_blocks);
  EXPECT_EQ(r.vertices, v.vertices);
  EXPECT_EQ(r.view_chunk, v.view_chunk);
  EXPECT_EQ(r.graph_file, v.graph_file);
  EXPECT_EQ(r.empty_mesh_block, v.empty_mesh_block);
  m.views[0].empty_mesh_block.reset();  // written as null
  EXPECT_TRUE(ManifestJson(m)["views"][0]["empty_mesh_block"].is_null());
  // Absent in the text above, so read as their defaults.
  EXPECT_EQ(r.light_block_first, 0u);
  EXPECT_EQ(r.mesh_block_first, 0u);
  EXPECT_TRUE(r.effects.is_null());
  EXPECT_FALSE(r.prep);
  ASSERT_TRUE(r.camera);
  EXPECT_EQ(r.camera->fov_deg, 40.0f);
  EXPECT_EQ(r.camera->eye[2], 3.0f);
}

// A view added to a finished archive (format 1.3): its block ids, its own effects and the
// options it was made with, written and read back; a view's effects win over the manifest's.
TEST(Manifest, AddedViewKeysRoundTrip) {
  Manifest m;
  m.scene.source_path = "/scenes/a.gltf";
  ManifestView v;
  v.name = "side";
  v.width = v.height = 4;
  v.light_block_first = 7;
  v.mesh_block_first = 3;
  v.effects = {{"visible_emitters", {{"simulated", false}, {"why", "none"}}}};
  v.prep = ManifestViewPrep{true, 32, 1u << 20, 4096, 16, 256};
  m.views = {v};
  m.effects = {{"visible_emitters", {{"simulated", true}}}};
  const nlohmann::json j = ParseManifest(EncodeManifest(m), "m");
  EXPECT_EQ(j["scene"]["source_path"], "/scenes/a.gltf");
  const ManifestView r = ManifestViews(j)[0];
  EXPECT_EQ(r.light_block_first, 7u);
  EXPECT_EQ(r.mesh_block_first, 3u);
  EXPECT_EQ(r.effects, v.effects);
  ASSERT_TRUE(r.prep);
  EXPECT_TRUE(r.prep->adaptive_spp);
  EXPECT_EQ(r.prep->max_cut, 32u);
  EXPECT_EQ(r.prep->device_budget, 1u << 20);
  EXPECT_EQ(r.prep->block_bytes, 4096u);
  EXPECT_EQ(r.prep->min_split_samples, 16u);
  EXPECT_EQ(r.prep->min_split_vpls, 256u);
  // The initial light depth is written only where it is not the default 2, and read back.
  EXPECT_FALSE(j["views"][0]["prep"].contains("initial_light_depth"));
  EXPECT_EQ(r.prep->initial_light_depth, 2u);
  ManifestView one_part = v;
  one_part.prep->initial_light_depth = 0;
  const nlohmann::json j0 = ManifestViewJson(one_part);
  EXPECT_EQ(j0["prep"]["initial_light_depth"], 0);
  Manifest m0 = m;
  m0.views = {one_part};
  EXPECT_EQ(ManifestViews(ParseManifest(EncodeManifest(m0), "m"))[0].prep->initial_light_depth, 0u);
  EXPECT_EQ(ViewEffects(j, r), v.effects);
  ManifestView plain = r;
  plain.effects = nullptr;
  EXPECT_EQ(ViewEffects(j, plain), m.effects);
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
