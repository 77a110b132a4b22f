// Hostile inputs end in a clean error of their class, never an abort or a hang: the manifest
// with each member's type mutated, and the command lines and files of the cases.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "cornell_test_scenes.h"
#include "ooc/format/archive.h"
#include "ooc/format/chunks.h"
#include "ooc/format/error.h"
#include "ooc/format/manifest.h"
#include "ooc/shade/shading/effects.h"
#include "small_cornell_archive.h"

namespace ooc {
namespace {

namespace fs = std::filesystem;

// Runs a shell command line; returns its exit status (-1 when it did not exit normally, as for
// an abort).
int RunCommand(const std::string& command) {
  const int status = std::system(command.c_str());
  return status != -1 && WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

std::string ReadFile(const fs::path& path) {
  std::ifstream f(path);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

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

// The cases through the programs: exit 2 naming the pointer, not SIGABRT.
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

}  // namespace
}  // namespace ooc
