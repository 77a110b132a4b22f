// Hostile inputs end in a clean error of their class, never an abort or a hang: the manifest
// with each member's type mutated, and the command lines and files of the issue's cases.
#include <gtest/gtest.h>
#include <signal.h>
#include <spawn.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>

#include "cornell_test_scenes.h"
#include "ooc/format/archive.h"
#include "ooc/format/chunks.h"
#include "ooc/format/error.h"
#include "ooc/format/manifest.h"
#include "ooc/shade/shading/effects.h"
#include "small_cornell_archive.h"
#include "test_commands.h"

namespace ooc {
namespace {

namespace fs = std::filesystem;

using ooc::testing::ReadFile;
using ooc::testing::RunCommand;

std::vector<std::byte> Bytes(const std::string& s) {
  std::vector<std::byte> b(s.size());
  std::memcpy(b.data(), s.data(), s.size());
  return b;
}

class BadInputTest : public ooc::testing::SmallCornellArchive {
 protected:
  // A copy of the archive (in directory `sub`, with its graph file) whose manifest is `manifest`,
  // written as is (EncodeManifest would refuse a bad one).
  static fs::path WithManifest(const nlohmann::json& manifest, const std::string& sub) {
    fs::create_directories(Dir() / sub);
    const fs::path dst = Dir() / sub / Archive().filename();
    const ArchiveReader r = ArchiveReader::Open(Archive());
    ArchiveWriter w = ArchiveWriter::Create(dst);
    for (std::size_t i = 0; i < r.chunk_count(); ++i) {
      const ChunkEntry& e = r.entry(i);
      const std::vector<std::byte> payload =
          e.kind == ChunkKind::kManifest ? Bytes(manifest.dump()) : r.ReadChunk(i);
      w.AddChunk(e.kind, e.id, payload, e.item_count, e.bounds);
    }
    w.Finish();
    for (const auto& f : fs::directory_iterator(Dir()))
      if (f.path().extension() == ".oocg") fs::copy_file(f.path(), Dir() / sub / f.path().filename());
    return dst;
  }
  static std::string Shade() { return OOC_SHADE_EXE; }
  static std::string Prep() { return OOC_PREP_EXE; }
};

// Every JSON pointer of `j` below the root (objects' members and arrays' elements).
void Pointers(const nlohmann::json& j, const std::string& at, std::vector<std::string>& out) {
  if (j.is_object())
    for (const auto& [key, value] : j.items()) {
      const std::string p = at + "/" + key;
      out.push_back(p);
      Pointers(value, p, out);
    }
  if (j.is_array())
    for (std::size_t i = 0; i < j.size(); ++i) {
      const std::string p = at + "/" + std::to_string(i);
      out.push_back(p);
      Pointers(j[i], p, out);
    }
}

// Each member of prep's manifest replaced by a value of each JSON type: reading it as render,
// plan and inspect do (ParseManifest, the view entries, the effects with and without --effects)
// either succeeds or throws Error(kBadInput) naming the pointer's parent; never a nlohmann
// exception (an abort, exit 134, in the programs).
TEST_F(BadInputTest, EveryManifestMemberOfEveryTypeIsACleanBadInput) {
  const ArchiveReader archive = ArchiveReader::Open(Archive());
  const nlohmann::json manifest = ReadManifest(archive);
  const std::vector<layout::Material> materials =
      DecodeMaterials(archive.ReadChunk(ChunkKind::kMaterials, 0), "materials");
  ASSERT_TRUE(manifest.contains("effects"));
  std::vector<std::string> pointers;
  Pointers(manifest, "", pointers);
  const nlohmann::json values[] = {
      nullptr, true, 7, -1, 0.5, "x", nlohmann::json::array(), nlohmann::json::object()};
  int mutations = 0, refused = 0;
  for (const std::string& p : pointers)
    for (const nlohmann::json& value : values) {
      nlohmann::json m = manifest;
      m[nlohmann::json::json_pointer(p)] = value;
      ++mutations;
      try {
        const nlohmann::json parsed = ParseManifest(Bytes(m.dump()), "cb.ooc: chunk 0 (manifest)");
        ManifestViews(parsed);
        FindManifestView(parsed, "main");
        const nlohmann::json effects = parsed.contains("effects") ? parsed["effects"] : nlohmann::json();
        shade::ResolveEffects(effects, materials, "");
        shade::ResolveEffects(effects, materials, "glossy=on,occlusion=on,visible_emitters=on");
      } catch (const Error& e) {
        ++refused;
        const std::string what = e.what();
        if (p == "/version" && value == 7) {
          EXPECT_EQ(e.code(), ExitCode::kUnsupported) << what;
          continue;
        }
        EXPECT_EQ(e.code(), ExitCode::kBadInput) << p << " = " << value.dump() << ": " << what;
        const std::string parent = p.substr(0, p.rfind('/'));
        EXPECT_NE(what.find("manifest: " + parent + "/"), std::string::npos)
            << p << " = " << value.dump() << ": " << what;
      } catch (const std::exception& e) {
        ADD_FAILURE() << p << " = " << value.dump() << ": not an ooc::Error: " << e.what();
      }
    }
  EXPECT_GT(mutations, 200);
  EXPECT_GT(refused, mutations / 2);
}

// The issue's cases through the programs: exit 2 naming the pointer, not SIGABRT.
TEST_F(BadInputTest, RenderPlanAndInspectRefuseAWrongManifestTypeWithExit2) {
  const nlohmann::json manifest = ReadManifest(ArchiveReader::Open(Archive()));
  struct Case {
    const char* pointer;
    nlohmann::json value;
  };
  const Case cases[] = {{"/views/0/graph_file", 7},
                        {"/views/0/view_chunk", "0"},
                        {"/views/0/view_chunk", nullptr},
                        {"/effects/glossy/simulated", "yes"}};
  int n = 0;
  for (const Case& c : cases) {
    nlohmann::json m = manifest;
    m[nlohmann::json::json_pointer(c.pointer)] = c.value;
    const fs::path a = WithManifest(m, "mutated" + std::to_string(n++));
    const fs::path log = a.parent_path() / "log.txt";
    for (const std::string& command :
         {Shade() + " plan " + a.string(),
          Shade() + " render " + a.string() + " -o " + (Dir() / "x.exr").string(),
          Prep() + " inspect " + a.string()}) {
      EXPECT_EQ(RunCommand(command + " > " + log.string() + " 2>&1"), 2) << command;
      EXPECT_NE(ReadFile(log).find(c.pointer), std::string::npos) << command << ": " << ReadFile(log);
    }
  }
}

// Values beyond what the format or the flag holds are refused, never wrapped or ignored.
TEST_F(BadInputTest, OutOfRangeCountsAndValuesAreRefused) {
  const std::string scene = ooc::testing::CornellBoxScene().string();
  const std::string out = (Dir() / "refused.ooc").string();
  const fs::path log = Dir() / "refused.txt";
  struct Case {
    std::string command;
    int exit_code;
    const char* says;
  };
  const Case cases[] = {
      {Prep() + " build " + scene + " -o " + out + " --vpls 99999999999999999999", 5,
       "more VPLs than an archive holds"},
      {Prep() + " build " + scene + " -o " + out + " --vpls 18446744073709551616", 5, "at most 4294967295"},
      {Prep() + " build " + scene + " -o " + out + " --vpls 4294967296", 5, "4294967296 is more VPLs"},
      {Prep() + " build " + scene + " -o " + out + " --vpls 0", 1, "--vpls"},
      {Prep() + " build " + scene + " -o " + out + " --resolution 4294967297x1", 1, "--resolution"},
      {Prep() + " build " + scene + " -o " + out + " --resolution 16x16x", 1, "--resolution"},
      {Shade() + " render " + Archive().string() + " -o " + out + ".exr --error 0", 1, "--error"},
      {Shade() + " render " + Archive().string() + " -o " + out + ".exr --error nan", 1, "--error"},
      {Shade() + " render " + Archive().string() + " -o " + out + ".exr --effects ,,,", 1, "--effects"},
  };
  for (const Case& c : cases) {
    EXPECT_EQ(RunCommand(c.command + " > " + log.string() + " 2>&1"), c.exit_code) << c.command;
    EXPECT_NE(ReadFile(log).find(c.says), std::string::npos) << c.command << ": " << ReadFile(log);
    EXPECT_FALSE(fs::exists(out)) << c.command;
  }
}

// A manifest followed by a NUL and garbage was accepted (nlohmann's lexer stops at a NUL).
TEST_F(BadInputTest, AManifestWithANulByteIsRefused) {
  const nlohmann::json manifest = ReadManifest(ArchiveReader::Open(Archive()));
  std::string text = manifest.dump();
  text += std::string(1, '\0') + "garbage";
  try {
    ParseManifest(Bytes(text), "m");
    ADD_FAILURE() << "accepted";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ExitCode::kBadInput);
    EXPECT_NE(std::string(e.what()).find("NUL byte at offset"), std::string::npos) << e.what();
  }
}

// Every input the programs open by path is opened non-blocking and must be a regular file: a FIFO
// as the scene (each format), an external glTF buffer, a material library, the archive or the
// graph file is exit 2 naming it. `timeout` turns a hang back into a failure (exit 124).
TEST_F(BadInputTest, AFifoAsAnInputIsRefusedWithoutWaiting) {
  const fs::path d = Dir() / "fifo_in";
  fs::create_directories(d);
  for (const char* f :
       {"scene.obj", "scene.ply", "scene.gltf", "scene.glb", "buffer.bin", "lib.mtl", "a.ooc"})
    ASSERT_EQ(::mkfifo((d / f).c_str(), 0600), 0) << f;
  std::ofstream(d / "external.gltf")
      << R"({"asset":{"version":"2.0"},"buffers":[{"uri":"buffer.bin","byteLength":36}]})";
  std::ofstream(d / "with_mtl.obj") << "mtllib lib.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n";
  fs::create_directories(d / "graph");
  fs::copy_file(Archive(), d / "graph" / Archive().filename());
  const fs::path graph = d / "graph" / (Archive().filename().string() + ".main.oocg");
  ASSERT_EQ(::mkfifo(graph.c_str(), 0600), 0);

  const std::string out = (d / "out.ooc").string(), exr = (d / "out.exr").string();
  const fs::path log = d / "log.txt";
  const std::pair<std::string, fs::path> cases[] = {
      {Prep() + " build " + (d / "scene.obj").string() + " -o " + out, d / "scene.obj"},
      {Prep() + " build " + (d / "scene.ply").string() + " -o " + out, d / "scene.ply"},
      {Prep() + " build " + (d / "scene.gltf").string() + " -o " + out, d / "scene.gltf"},
      {Prep() + " build " + (d / "scene.glb").string() + " -o " + out, d / "scene.glb"},
      {Prep() + " build " + (d / "external.gltf").string() + " -o " + out, d / "buffer.bin"},
      {Prep() + " build " + (d / "with_mtl.obj").string() + " -o " + out, d / "lib.mtl"},
      {Prep() + " inspect " + (d / "a.ooc").string(), d / "a.ooc"},
      {Shade() + " render " + (d / "a.ooc").string() + " -o " + exr, d / "a.ooc"},
      {Shade() + " plan " + (d / "a.ooc").string(), d / "a.ooc"},
      {Shade() + " render " + (d / "graph" / Archive().filename()).string() + " -o " + exr, graph},
      {Shade() + " plan " + (d / "graph" / Archive().filename()).string(), graph},
  };
  for (const auto& [command, named] : cases) {
    EXPECT_EQ(RunCommand("timeout 30 " + command + " > " + log.string() + " 2>&1"), 2) << command;
    const std::string text = ReadFile(log);
    EXPECT_NE(text.find(named.string()), std::string::npos) << command << ": " << text;
    EXPECT_NE(text.find("FIFO"), std::string::npos) << command << ": " << text;
    EXPECT_FALSE(fs::exists(out)) << command;
  }
}

// Outputs are written to a temporary and renamed over the path: over a FIFO (or, as root, over
// /dev/full) that replaced the special file with a regular one. Refused with exit 4 naming it,
// before the work and without a temporary left beside it.
TEST_F(BadInputTest, AnOutputThatIsNotARegularFileIsRefused) {
  const fs::path d = Dir() / "fifo_out";
  fs::create_directories(d / "stats_dir");
  const fs::path fifo = d / "out.fifo";
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  const std::string scene = ooc::testing::CornellBoxScene().string(), exr = (d / "x.exr").string();
  const std::string render = Shade() + " render " + Archive().string() + " -o ";
  const fs::path log = d / "log.txt";
  const std::pair<std::string, std::string> cases[] = {
      {Prep() + " build " + scene + " -o " + fifo.string(), fifo.string()},
      {Prep() + " build " + scene + " -o /dev/null", "/dev/null"},
      {render + fifo.string(), fifo.string()},
      {render + "/dev/null", "/dev/null"},
      {render + exr + " --png " + fifo.string(), fifo.string()},
      {render + exr + " --stats " + fifo.string(), fifo.string()},
      {render + exr + " --stats " + (d / "stats_dir").string() + "/", (d / "stats_dir").string() + "/"},
  };
  for (const auto& [command, named] : cases) {
    EXPECT_EQ(RunCommand("timeout 30 " + command + " > " + log.string() + " 2>&1"), 4) << command;
    const std::string text = ReadFile(log);
    EXPECT_NE(text.find(named + ": refusing to write"), std::string::npos) << command << ": " << text;
    EXPECT_TRUE(fs::is_fifo(fifo)) << command;
    EXPECT_TRUE(fs::is_character_file("/dev/null")) << command;
    EXPECT_FALSE(fs::exists(exr)) << command;
  }
  EXPECT_TRUE(fs::is_empty(d / "stats_dir"));  // no DIR/.tmp
  std::vector<std::string> left;
  for (const auto& e : fs::directory_iterator(d))
    if (e.path().filename().string().find("tmp") != std::string::npos) left.push_back(e.path().string());
  EXPECT_TRUE(left.empty()) << left.front();
}

// prep stopped by SIGTERM or SIGINT once its archive temporary exists removes OUT.tmp-PID and
// OUT.sort-tmp-PID/ and exits 128 + the signal (143, 130).
TEST_F(BadInputTest, PrepStoppedBySignalLeavesNoTemporaries) {
  for (const int sig : {SIGTERM, SIGINT}) {
    const fs::path d = Dir() / ("signal_" + std::to_string(sig));
    fs::create_directories(d);
    const std::string out = (d / "big.ooc").string(), scene = ooc::testing::CornellBoxScene().string();
    // Millions of VPLs: seconds of work after the archive is created, so the signal lands mid-build.
    std::vector<std::string> args = {Prep(),   "build",   scene,          "-o",   out,
                                     "--vpls", "4000000", "--resolution", "64x64"};
    std::vector<char*> argv;
    for (std::string& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    pid_t pid = 0;
    ASSERT_EQ(::posix_spawn(&pid, argv[0], nullptr, nullptr, argv.data(), environ), 0);
    const fs::path temp = out + ".tmp-" + std::to_string(pid);
    const fs::path sort = out + ".sort-tmp-" + std::to_string(pid);
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(30);
    while (!fs::exists(temp) && std::chrono::steady_clock::now() < deadline)
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    EXPECT_TRUE(fs::exists(temp) && fs::exists(sort)) << "the build did not start its archive";
    ::kill(pid, sig);
    int status = 0;
    ASSERT_EQ(::waitpid(pid, &status, 0), pid);
    EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 128 + sig) << "status " << status;
    EXPECT_FALSE(fs::exists(temp)) << temp;
    EXPECT_FALSE(fs::exists(sort)) << sort;
    EXPECT_FALSE(fs::exists(out)) << out;
  }
}

}  // namespace
}  // namespace ooc
