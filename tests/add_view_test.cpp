// `ooc-prep view`: a view added to a finished archive renders the image a full prep with that
// camera renders (byte for byte), leaves the scene's chunks and the old views alone, adds one
// view per camera of a camera path or a glTF, refuses what it cannot do with the exit codes of
// the README, and survives a crash before its commit with the old archive intact.
#include "ooc/prep/build/add_view.h"

#include <fcntl.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "cornell_test_scenes.h"
#include "ooc/format/archive.h"
#include "ooc/format/chunks.h"
#include "ooc/format/error.h"
#include "ooc/format/manifest.h"
#include "ooc/format/open_beneath.h"
#include "ooc/format/shading_chunk.h"
#include "ooc/prep/build/build.h"
#include "ooc/prep/import/scene.h"
#include "ooc/shade/render/render.h"
#include "ooc/shade/service/json_schema.h"
#include "test_commands.h"

namespace ooc {
namespace {

namespace fs = std::filesystem;
using ooc::testing::ReadFile;
using ooc::testing::RunCommand;

// The second camera of the tests: left of and above the Cornell box's own, looking at its back.
prep::CameraOverride SideCamera() {
  prep::CameraOverride c;
  c.eye = glm::vec3(0.45f, 0.3f, 3.6f);
  c.target = glm::vec3(-0.1f, -0.05f, 0.0f);
  c.up = glm::vec3(0, 1, 0);
  c.fov_deg = 39.3077f;
  c.fov_axis = prep::FovAxis::kSmaller;
  return c;
}

std::string Bytes(const fs::path& p) { return ReadFile(p); }

// A glTF scene whose triangles have corner normals that differ from their geometric normal (a
// floor, a panel with bent normals, an emitter facing down), and two perspective cameras: the
// shading attributes a view reads from the archive, and --gltf-cameras.
fs::path WriteSmoothGltf(const fs::path& dir) {
  fs::create_directories(dir);
  const float p[] = {-1,    -1,   -1,    1,    -1,   -1,    1,    -1,   1,     -1,    -1,   1,      // floor
                     -0.6f, -1,   -0.5f, 0.6f, -1,   -0.5f, 0.6f, 0.4f, -0.5f, -0.6f, 0.4f, -0.5f,  // panel
                     -0.3f, 0.9f, -0.3f, 0.3f, 0.9f, -0.3f, 0.3f, 0.9f, 0.3f,  -0.3f, 0.9f, 0.3f};  // emitter
  const float n[] = {0.3f, 1,    0, -0.3f, 1,    0.2f, 0, 1,  -0.3f, 0, 1,  0, -0.6f, 0,  1, 0.6f, 0,  1,
                     0.6f, 0.4f, 1, -0.6f, 0.4f, 1,    0, -1, 0,     0, -1, 0, 0,     -1, 0, 0,    -1, 0};
  const std::uint16_t idx[] = {0, 2, 1, 0, 3, 2, 4, 5, 6, 4, 6, 7, 8, 9, 10, 8, 10, 11};
  std::string bin(reinterpret_cast<const char*>(p), sizeof p);
  bin.append(reinterpret_cast<const char*>(n), sizeof n);
  bin.append(reinterpret_cast<const char*>(idx), sizeof idx);
  std::ofstream(dir / "smooth.bin", std::ios::binary) << bin;
  std::ofstream(dir / "smooth.gltf") << R"({
  "asset": {"version": "2.0"},
  "extensionsUsed": ["KHR_materials_emissive_strength"],
  "scene": 0,
  "scenes": [{"nodes": [0, 1, 2]}],
  "nodes": [
    {"mesh": 0},
    {"translation": [0, 0, 3.2], "camera": 0},
    {"translation": [0.9, 0.3, 2.8], "rotation": [-0.04, 0.16, 0.0065, 0.986], "camera": 0}
  ],
  "cameras": [{"type": "perspective", "perspective": {"yfov": 0.75, "znear": 0.1}}],
  "materials": [
    {"name": "white", "pbrMetallicRoughness": {"baseColorFactor": [0.8, 0.8, 0.8, 1], "metallicFactor": 0},
     "extensions": {"KHR_materials_specular": {"specularFactor": 0}}},
    {"name": "lamp", "pbrMetallicRoughness": {"baseColorFactor": [0, 0, 0, 1], "metallicFactor": 0},
     "emissiveFactor": [1, 1, 1], "extensions": {"KHR_materials_emissive_strength": {"emissiveStrength": 15}}}
  ],
  "meshes": [{"primitives": [
    {"attributes": {"POSITION": 0, "NORMAL": 1}, "indices": 2, "material": 0},
    {"attributes": {"POSITION": 0, "NORMAL": 1}, "indices": 3, "material": 1}
  ]}],
  "buffers": [{"byteLength": 324, "uri": "smooth.bin"}],
  "bufferViews": [
    {"buffer": 0, "byteOffset": 0, "byteLength": 144},
    {"buffer": 0, "byteOffset": 144, "byteLength": 144},
    {"buffer": 0, "byteOffset": 288, "byteLength": 24},
    {"buffer": 0, "byteOffset": 312, "byteLength": 12}
  ],
  "accessors": [
    {"bufferView": 0, "componentType": 5126, "count": 12, "type": "VEC3"},
    {"bufferView": 1, "componentType": 5126, "count": 12, "type": "VEC3"},
    {"bufferView": 2, "componentType": 5123, "count": 12, "type": "SCALAR"},
    {"bufferView": 3, "componentType": 5123, "count": 6, "type": "SCALAR"}
  ]
})";
  return dir / "smooth.gltf";
}

class AddViewTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ =
        fs::temp_directory_path() /
        ("ooc_add_view_test_" + std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()) +
         "_" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  // The Cornell box at 32x32 with the README camera, or (camera set) with that camera.
  prep::BuildOptions Cornell(const std::string& name, const prep::CameraOverride* camera = nullptr,
                             const std::string& view = "main") {
    prep::BuildOptions o =
        ooc::testing::CornellOptions(ooc::testing::CornellBoxScene(), dir_ / (name + ".ooc"), 32, 1500, 1);
    if (camera) o.camera = *camera;
    o.view = view;
    return o;
  }
  fs::path Render(const fs::path& archive, const std::string& view, const std::string& name) {
    shade::RenderOptions o;
    o.archive = archive;
    o.view = view;
    o.output = dir_ / (name + ".exr");
    shade::Render(o);
    return o.output;
  }
  static std::string Prep() { return OOC_PREP_EXE; }
  // Runs ooc-prep with `args`; its stderr goes to `err` (a file in the test directory).
  int RunPrep(const std::string& args, std::string* err = nullptr) {
    const fs::path log = dir_ / "stderr.txt";
    const int rc = RunCommand(Prep() + " " + args + " > /dev/null 2> " + log.string());
    if (err) *err = ReadFile(log);
    return rc;
  }
  fs::path dir_;
};

// The heart of it: the view `ooc-prep view` adds renders the same bytes as the only view of an
// archive built with that camera; and the view's chunks are those of that build.
TEST_F(AddViewTest, RendersTheImageOfAFullPrepWithThatCamera) {
  const prep::CameraOverride side = SideCamera();
  const prep::BuildOptions a = Cornell("a");
  prep::Build(a);
  prep::ViewOptions v;
  v.archive = a.output;
  v.view = "side";
  v.camera = side;
  const nlohmann::json summary = prep::AddViews(v);
  ASSERT_EQ(summary["views"].size(), 1u);
  const prep::BuildOptions b = Cornell("b", &side, "side");
  prep::Build(b);

  const std::string added = Bytes(Render(a.output, "side", "a_side"));
  EXPECT_EQ(added, Bytes(Render(b.output, "side", "b_side")))
      << "the added view's EXR differs from the full prep's";
  EXPECT_NE(added, Bytes(Render(a.output, "main", "a_main")));  // and it is another camera's image
  // Its chunks are the full prep's: view chunk, light and mesh blocks (at other ids), graph file.
  const ArchiveReader ra = ArchiveReader::Open(a.output), rb = ArchiveReader::Open(b.output);
  const ManifestView va = *FindManifestView(ReadManifest(ra), "side");
  const ManifestView vb = *FindManifestView(ReadManifest(rb), "side");
  EXPECT_EQ(va.view_chunk, 1u);
  EXPECT_GT(va.light_block_first, 0u);
  EXPECT_GT(va.mesh_block_first, 0u);
  EXPECT_NE(ra.header().required_features & kFeatureViewBlockFirst, 0u);
  EXPECT_EQ(rb.header().required_features & kFeatureViewBlockFirst, 0u);
  EXPECT_EQ(ra.ReadChunk(ChunkKind::kView, 1), rb.ReadChunk(ChunkKind::kView, 0));
  ASSERT_EQ(va.light_blocks, vb.light_blocks);
  for (std::uint64_t i = 0; i < va.light_blocks; ++i)
    EXPECT_EQ(ra.ReadChunk(ChunkKind::kLightBlock, va.light_block_first + i),
              rb.ReadChunk(ChunkKind::kLightBlock, i));
  ASSERT_EQ(va.mesh_blocks, vb.mesh_blocks);
  for (std::uint64_t i = 0; i < va.mesh_blocks; ++i)
    EXPECT_EQ(ra.ReadChunk(ChunkKind::kMeshBlock, va.mesh_block_first + i),
              rb.ReadChunk(ChunkKind::kMeshBlock, i));
  EXPECT_EQ(Bytes(dir_ / va.graph_file), Bytes(dir_ / vb.graph_file));
  EXPECT_EQ(va.effects, vb.effects);  // this view's analysis, not the first view's
}

// --initial-light-depth from the command line: build records it in the view's "prep" with the
// cut size that depth defaults to; a view added without it inherits both, one given with it
// gets that depth's default cut size. 1500 VPLs: below twice --min-split-vpls, so at depth 0
// visibility cannot split the lights and there is one light block; at depth 2, four.
TEST_F(AddViewTest, TheInitialLightDepthIsRecordedAndInherited) {
  const fs::path archive = dir_ / "d0.ooc";
  const std::string camera = " --eye 0,0,3.9 --target 0,0,2.9 --up 0,1,0 --fov 39.3077";
  std::string err;
  ASSERT_EQ(RunPrep("build " + ooc::testing::CornellBoxScene().string() + " -o " + archive.string() + camera +
                        " --resolution 32x32 --vpls 1500 --initial-light-depth 0",
                    &err),
            0)
      << err;
  ASSERT_EQ(RunPrep("view " + archive.string() + " --view same --eye 0.2,0,3.9", &err), 0) << err;
  ASSERT_EQ(
      RunPrep("view " + archive.string() + " --view four --eye 0.2,0,3.9 --initial-light-depth 2", &err), 0)
      << err;
  const std::vector<ManifestView> views = ManifestViews(ReadManifest(ArchiveReader::Open(archive)));
  ASSERT_EQ(views.size(), 3u);
  for (const ManifestView& v : views) {
    ASSERT_TRUE(v.prep) << v.name;
    const bool four = v.name == "four";
    EXPECT_EQ(v.prep->initial_light_depth, four ? 2u : 0u) << v.name;
    EXPECT_EQ(v.prep->max_cut, four ? 64u : 256u) << v.name;
    EXPECT_EQ(v.light_blocks, four ? 4u : 1u) << v.name;
  }
  EXPECT_EQ(RunPrep("build " + ooc::testing::CornellBoxScene().string() + " -o " +
                        (dir_ / "bad.ooc").string() + camera + " --initial-light-depth 9",
                    &err),
            int(ExitCode::kBadArguments));
  EXPECT_NE(err.find("--initial-light-depth"), std::string::npos) << err;
  EXPECT_FALSE(fs::exists(dir_ / "bad.ooc"));
}

// The same on a textured archive: the added view's samples get their texture coordinates from the
// shading chunks and their texture colours from the archive's texture chunks, so the image is
// the full prep's with that camera, byte for byte.
TEST_F(AddViewTest, ATexturedArchiveGetsTheTextureColoursOfAFullPrep) {
  const fs::path scene = fs::path(OOC_SOURCE_DIR) / "tests/data/textured-scene/scene.gltf";
  auto textured = [&](const std::string& name, const prep::CameraOverride* camera, const std::string& view) {
    prep::BuildOptions o;
    o.input = scene;
    o.output = dir_ / (name + ".ooc");
    o.width = o.height = 32;
    o.spp = 1;
    o.vpls = 2000;
    o.bounces = 1;
    o.seed = 1;
    o.view = view;
    if (camera) o.camera = *camera;
    return o;
  };
  prep::CameraOverride side;
  side.eye = glm::vec3(0.6f, 1.2f, 2.7f);
  side.target = glm::vec3(0.0f, 0.3f, 0.0f);
  side.up = glm::vec3(0, 1, 0);
  side.fov_deg = 42.0f;
  side.fov_axis = prep::FovAxis::kSmaller;
  const prep::BuildOptions a = textured("a", nullptr, "main");
  prep::Build(a);
  prep::ViewOptions v;
  v.archive = a.output;
  v.view = "side";
  v.camera = side;
  prep::AddViews(v);
  const prep::BuildOptions b = textured("b", &side, "side");
  prep::Build(b);

  const ArchiveReader ra = ArchiveReader::Open(a.output), rb = ArchiveReader::Open(b.output);
  // The full prep's view carries texture colours, and so does the added one: the same chunk.
  ASSERT_NE(rb.header().required_features & kFeatureViewTextureColor, 0u);
  EXPECT_NE(ra.header().required_features & kFeatureViewTextureColor, 0u);
  EXPECT_EQ(ra.ReadChunk(ChunkKind::kView, 1), rb.ReadChunk(ChunkKind::kView, 0));
  const ManifestView va = *FindManifestView(ReadManifest(ra), "side");
  const ManifestView vb = *FindManifestView(ReadManifest(rb), "side");
  EXPECT_EQ(va.effects, vb.effects);
  EXPECT_EQ(va.effects["textures"]["simulated"], true);
  const std::string added = Bytes(Render(a.output, "side", "a_side"));
  EXPECT_EQ(added, Bytes(Render(b.output, "side", "b_side")))
      << "the added textured view's EXR differs from the full prep's";
  EXPECT_NE(added, Bytes(Render(a.output, "main", "a_main")));
}

// The same with corner normals: the samples' shading normals come from the archive's shading
// chunks, and the glTF's second camera (--gltf-cameras, the glTF found through the path the
// archive recorded) gives the image of a build with that camera.
TEST_F(AddViewTest, ShadingNormalsAndGltfCamerasComeFromTheArchive) {
  const fs::path gltf = WriteSmoothGltf(dir_ / "scene");
  prep::BuildOptions a;
  a.input = gltf;
  a.output = dir_ / "a.ooc";
  a.width = a.height = 32;
  a.vpls = 1200;
  prep::Build(a);  // the view "main" from the glTF's first camera
  prep::ViewOptions v;
  v.archive = a.output;
  v.view = "cam";
  v.gltf_cameras = true;
  prep::AddViews(v);
  const std::vector<ManifestView> views = ManifestViews(ReadManifest(ArchiveReader::Open(a.output)));
  ASSERT_EQ(views.size(), 3u);
  EXPECT_EQ(views[1].name, "cam-0000");
  EXPECT_EQ(views[2].name, "cam-0001");
  EXPECT_EQ(views[1].camera->eye, views[0].camera->eye);  // the first camera is the scene's

  const prep::Scene scene = prep::ImportScene(gltf);
  ASSERT_EQ(scene.cameras.size(), 2u);
  prep::BuildOptions b = a;
  b.output = dir_ / "b.ooc";
  b.view = "cam-0001";
  b.camera.eye = scene.cameras[1].eye;
  b.camera.target = scene.cameras[1].target;
  b.camera.up = scene.cameras[1].up;
  b.camera.fov_deg = scene.cameras[1].fov_deg;
  b.camera.fov_axis = scene.cameras[1].fov_axis;
  prep::Build(b);
  EXPECT_EQ(Bytes(Render(a.output, "cam-0001", "a_cam")), Bytes(Render(b.output, "cam-0001", "b_cam")));

  // The normals the archive carries are the imported corner normals, in chunk triangle order.
  const ArchiveReader r = ArchiveReader::Open(b.output);
  const ShadingChunk shading = DecodeShadingChunk(r.ReadChunk(ChunkKind::kShading, 0), "shading");
  const GeometryChunk geometry = DecodeGeometryChunk(r.ReadChunk(ChunkKind::kGeometry, 0), "geometry");
  ASSERT_EQ(shading.triangle_count, geometry.triangles.size());
  ASSERT_EQ(shading.fields, kShadingCornerNormals | kShadingUv);  // prep writes both
  for (std::size_t i = 0; i < geometry.triangles.size(); ++i) {
    const prep::SceneTriangle& t = scene.triangles[geometry.triangles[i].prim_id];
    for (int c = 0; c < 3; ++c)
      for (int k = 0; k < 3; ++k) EXPECT_EQ(shading.Record(i)[3 * c + k], t.n[c][k]) << i;
  }
}

// `view` writes after the archive's end and rewrites only its 64-byte header: the materials,
// geometry, shading and light chunks keep their offsets and bytes, and the first view renders
// as before.
TEST_F(AddViewTest, LeavesTheSceneChunksAndTheOldViewsAlone) {
  const prep::BuildOptions a = Cornell("a");
  prep::Build(a);
  const std::string before = Bytes(a.output);
  const std::string main_before = Bytes(Render(a.output, "main", "before"));
  const ArchiveReader old_reader = ArchiveReader::Open(a.output);
  prep::ViewOptions v;
  v.archive = a.output;
  v.view = "side";
  v.camera = SideCamera();
  prep::AddViews(v);
  const std::string after = Bytes(a.output);
  ASSERT_GT(after.size(), before.size());
  EXPECT_EQ(after.substr(64, before.size() - 64), before.substr(64)) << "bytes of the old archive changed";
  const ArchiveReader r = ArchiveReader::Open(a.output);
  std::size_t scene_chunks = 0;
  for (const ChunkEntry& e : old_reader.entries()) {
    if (e.kind == ChunkKind::kManifest) continue;
    const auto i = r.Find(e.kind, e.id);
    ASSERT_TRUE(i) << ChunkKindName(e.kind) << " " << e.id;
    EXPECT_EQ(r.entry(*i).header_offset(), e.header_offset());
    EXPECT_EQ(r.entry(*i).checksum, e.checksum);
    scene_chunks +=
        e.kind == ChunkKind::kGeometry || e.kind == ChunkKind::kShading || e.kind == ChunkKind::kLights;
  }
  EXPECT_GE(scene_chunks, 3u);
  EXPECT_EQ(Bytes(Render(a.output, "main", "after")), main_before);
}

// A camera path of two frames adds the views NAME-0000 and NAME-0001; a frame's members replace
// the flags', which replace the first view's camera.
TEST_F(AddViewTest, ACameraPathOfTwoFramesAddsTwoViews) {
  const prep::BuildOptions a = Cornell("a");
  prep::Build(a);
  const fs::path path = dir_ / "path.json";
  std::ofstream(path) << R"({"format": "ooc-camera-path", "version": 1, "cameras": [
    {"eye": [0.45, 0.3, 3.6], "target": [-0.1, -0.05, 0]},
    {"eye": [-0.4, 0.2, 3.5], "fov": 45, "near_clip": 0.5}]})";
  std::string err;
  ASSERT_EQ(
      RunPrep("view " + a.output.string() + " --view orbit --camera-path " + path.string() + " --fov 30",
              &err),
      0)
      << err;
  const nlohmann::json manifest = ReadManifest(ArchiveReader::Open(a.output));
  const std::vector<ManifestView> views = ManifestViews(manifest);
  ASSERT_EQ(views.size(), 3u);
  EXPECT_EQ(views[1].name, "orbit-0000");
  EXPECT_EQ(views[2].name, "orbit-0001");
  EXPECT_EQ(views[1].camera->eye[0], 0.45f);
  EXPECT_EQ(views[1].camera->target[0], -0.1f);
  EXPECT_EQ(views[1].camera->fov_deg, 30.0f);                   // the flag
  EXPECT_EQ(views[2].camera->fov_deg, 45.0f);                   // the frame over the flag
  EXPECT_EQ(views[2].camera->target, views[0].camera->target);  // the first view's
  EXPECT_FALSE(views[1].camera->near_clip);                     // unclipped, as the first view
  EXPECT_EQ(views[2].camera->near_clip, 0.5f);                  // the frame's clip plane
  for (const ManifestView& view : views) {
    EXPECT_TRUE(fs::exists(dir_ / view.graph_file)) << view.graph_file;
    EXPECT_EQ(view.width, 32u);  // the first view's resolution
  }
  EXPECT_NO_THROW(Render(a.output, "orbit-0001", "orbit1"));
}

// What the README's exit code table says for each refusal, with the message naming the cause.
TEST_F(AddViewTest, RefusalsHaveTheirExitCodesAndSayWhere) {
  const prep::BuildOptions a = Cornell("a");
  prep::Build(a);
  const std::string archive = a.output.string();
  std::string err;
  // A view name the archive has: 1, unless --replace.
  EXPECT_EQ(RunPrep("view " + archive + " --view main --eye 0.4,0.3,3.6", &err), 1);
  EXPECT_NE(err.find("already has a view 'main' (--replace replaces it)"), std::string::npos) << err;
  const std::string before = Bytes(a.output);
  EXPECT_EQ(Bytes(a.output), before);
  ASSERT_EQ(RunPrep("view " + archive + " --view main --replace --eye 0.4,0.3,3.6", &err), 0) << err;
  std::vector<ManifestView> views = ManifestViews(ReadManifest(ArchiveReader::Open(a.output)));
  ASSERT_EQ(views.size(), 1u);
  EXPECT_EQ(views[0].camera->eye[0], 0.4f);
  EXPECT_EQ(views[0].graph_file, "a.ooc.main.1.oocg");  // the old graph file stayed until the commit
  EXPECT_FALSE(fs::exists(dir_ / "a.ooc.main.oocg"));   // and went after it
  EXPECT_NO_THROW(Render(a.output, "main", "replaced"));

  // An archive written before format 1.3 has no shading chunks: 3, "build again".
  fs::copy_file(fs::path(OOC_SOURCE_DIR) / "tests/data/golden-1.2.ooc", dir_ / "old.ooc");
  const std::string old_bytes = Bytes(dir_ / "old.ooc");
  EXPECT_EQ(RunPrep("view " + (dir_ / "old.ooc").string() + " --view side --eye 1,1,1", &err), 3);
  EXPECT_NE(err.find("has no shading chunk"), std::string::npos) << err;
  EXPECT_NE(err.find("run ooc-prep build again"), std::string::npos) << err;
  EXPECT_EQ(Bytes(dir_ / "old.ooc"), old_bytes);

  // Bad camera paths: 2, naming the file and the JSON pointer; a newer version is 3.
  struct Case {
    const char* text;
    int code;
    const char* what;
  };
  const Case cases[] = {
      {R"({"cameras": [{"eye": [0, 0, 3]}, {"eye": [0, 0, "x"]}]})", 2, "/cameras/1/eye/2 must be a number"},
      {R"({"cameras": [{"eye": [0, 0]}]})", 2, "/cameras/0/eye must be an array of 3 numbers"},
      {R"({"cameras": [{"fov": 180}]})", 2, "/cameras/0/fov must be a number of degrees in (0, 180)"},
      {R"({"cameras": [{"fov_axis": "z"}]})", 2, "/cameras/0/fov_axis must be"},
      {R"({"cameras": [{"zoom": 2}]})", 2, "/cameras/0/zoom is not a camera member"},
      {R"({"cameras": [{"near_clip": -1}]})", 2, "/cameras/0/near_clip must be a finite distance >= 0"},
      {R"({"cameras": [{"near_clip": 2, "far_clip": 1}]})", 2, "/cameras/0: camera: --far-clip"},
      {R"({"cameras": []})", 2, "/cameras must be an array of 1 to 10000 cameras"},
      {R"({"frames": []})", 2, "/frames is not a camera path member"},
      {R"({"format": "other", "cameras": [{}]})", 2, "/format must be \"ooc-camera-path\""},
      {R"({"version": 2, "cameras": [{}]})", 3, "camera path version 2 is newer"},
      {R"({"cameras": [{"eye": [0, 0, 0], "target": [0, 0, 0]}]})", 2,
       "/cameras/0: camera: --eye and --target"},
      {R"({"cameras": [)", 2, "camera path is not valid JSON"},
  };
  const shade::JsonSchema& schema = shade::JsonSchema::Builtin("camera_path");
  for (const Case& c : cases) {
    const fs::path path = dir_ / "bad.json";
    std::ofstream(path) << c.text;
    EXPECT_EQ(RunPrep("view " + archive + " --view p --camera-path " + path.string(), &err), c.code)
        << c.text;
    EXPECT_NE(err.find(path.string() + ": "), std::string::npos) << err;
    EXPECT_NE(err.find(c.what), std::string::npos) << c.text << "\n" << err;
    // schemas/camera_path.json refuses the same documents (those it can judge: not the
    // distinct-points rule, nor text that is not JSON).
    const nlohmann::json doc = nlohmann::json::parse(c.text, nullptr, false);
    if (!doc.is_discarded() && std::string(c.what).find("camera: --") == std::string::npos) {
      EXPECT_TRUE(schema.Validate(doc)) << "the schema accepts " << c.text;
    }
  }
  EXPECT_FALSE(schema.Validate(nlohmann::json::parse(R"({"format": "ooc-camera-path", "version": 1,
      "cameras": [{"eye": [1, 2, 3], "target": [0, 0, 0], "up": [0, 1, 0], "fov": 40, "fov_axis": "y",
                   "near_clip": 0.5, "far_clip": 100}, {}]})")));
  views = ManifestViews(ReadManifest(ArchiveReader::Open(a.output)));
  EXPECT_EQ(views.size(), 1u);  // none of the refusals added a view

  // Bad arguments: 1.
  EXPECT_EQ(RunPrep("view " + archive + " --view 'a b' --eye 1,1,1", &err), 1);
  EXPECT_NE(err.find("without slashes or spaces"), std::string::npos) << err;
  EXPECT_EQ(RunPrep("view " + archive + " --view x --camera-path p.json --gltf-cameras", &err), 1);
  EXPECT_EQ(RunPrep("view " + archive + " --view x --eye 0,0,1 --target 0,0,1", &err), 1);
  EXPECT_NE(err.find("--eye and --target must be distinct"), std::string::npos) << err;
  EXPECT_EQ(RunPrep("view " + archive + " --view x --gltf-cameras", &err), 1);  // an OBJ scene
  EXPECT_NE(err.find("is not a glTF file"), std::string::npos) << err;
  EXPECT_EQ(RunPrep("view " + (dir_ / "missing.ooc").string() + " --view x", &err), 2);
}

// While one `ooc-prep view` appends, another is refused at once (exit 4) and readers go on.
TEST_F(AddViewTest, ASecondAppendIsRefusedWhileOneRuns) {
  const prep::BuildOptions a = Cornell("a");
  prep::Build(a);
  ArchiveWriter holder = ArchiveWriter::OpenForAppend(a.output);  // as a running `view` does
  std::string err;
  EXPECT_EQ(RunPrep("view " + a.output.string() + " --view side --eye 0.4,0.3,3.6", &err), 4);
  EXPECT_NE(err.find("another process is adding to this archive"), std::string::npos) << err;
  EXPECT_NO_THROW(Render(a.output, "main", "during"));
}

// A serve job holds the archive and the graph file it opened when it was posted. Views added
// meanwhile change nothing for it; a --replace of its own view (another view chunk, another graph
// file) is refused when the job runs instead of mixing the old graph with the new view.
TEST_F(AddViewTest, AJobPostedBeforeItsViewWasReplacedIsRefused) {
  const prep::BuildOptions a = Cornell("a");
  prep::Build(a);
  auto job = [&] {
    auto files = std::make_shared<shade::OpenedFiles>();
    files->archive = UniqueFd(::open(a.output.c_str(), O_RDONLY | O_CLOEXEC));
    const ManifestView v = *FindManifestView(ReadManifest(ArchiveReader::Open(a.output)), "main");
    files->graph = UniqueFd(::open((dir_ / v.graph_file).c_str(), O_RDONLY | O_CLOEXEC));
    files->view_chunk = v.view_chunk;
    shade::RenderOptions o;
    o.archive = a.output;
    o.opened = files;
    return o;
  };
  shade::RenderOptions posted = job();
  posted.output = dir_ / "posted.exr";
  prep::ViewOptions v;
  v.archive = a.output;
  v.view = "side";
  v.camera = SideCamera();
  prep::AddViews(v);  // another view: the posted job renders as before
  shade::Render(posted);
  EXPECT_EQ(Bytes(posted.output), Bytes(Render(a.output, "main", "now")));
  shade::RenderOptions stale = job();
  stale.output = dir_ / "stale.exr";
  v.view = "main";
  v.replace = true;
  prep::AddViews(v);
  try {
    shade::Render(stale);
    ADD_FAILURE() << "a job whose view was replaced rendered";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ExitCode::kBadInput);
    EXPECT_NE(std::string(e.what()).find("was replaced (ooc-prep view --replace) after the job was posted"),
              std::string::npos)
        << e.what();
  }
}

// A crash after the new chunks and index are written, before the header that commits them: the
// archive still reads with its old views and renders them as before, and the next `view` works.
TEST_F(AddViewTest, AnInterruptedAppendLeavesTheOldArchiveReadable) {
  const prep::BuildOptions a = Cornell("a");
  prep::Build(a);
  const std::string main_before = Bytes(Render(a.output, "main", "before"));
  const std::uint64_t size_before = fs::file_size(a.output);
  prep::ViewOptions v;
  v.archive = a.output;
  v.view = "side";
  v.camera = SideCamera();
  v.before_commit_for_test = [] { std::_Exit(42); };
  EXPECT_EXIT(prep::AddViews(v), ::testing::ExitedWithCode(42), "");
  EXPECT_GT(fs::file_size(a.output), size_before);  // the uncommitted append's bytes are there
  const ArchiveReader r = ArchiveReader::Open(a.output);
  EXPECT_EQ(r.file_bytes(), size_before);
  const std::vector<ManifestView> views = ManifestViews(ReadManifest(r));
  ASSERT_EQ(views.size(), 1u);
  EXPECT_EQ(views[0].name, "main");
  EXPECT_EQ(Bytes(Render(a.output, "main", "after")), main_before);

  v.before_commit_for_test = nullptr;
  prep::AddViews(v);
  EXPECT_EQ(ManifestViews(ReadManifest(ArchiveReader::Open(a.output))).size(), 2u);
  EXPECT_EQ(ArchiveReader::Open(a.output).file_bytes(), fs::file_size(a.output));
  EXPECT_NO_THROW(Render(a.output, "side", "side"));
}

}  // namespace
}  // namespace ooc
