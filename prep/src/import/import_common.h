// Private to the scene importers (import.cpp, import_obj.cpp, import_ply.cpp, import_gltf.cpp,
// import_mitsuba.cpp): a buffered reader that knows its line number and byte offset (for error
// positions), number parsing that never throws, and SceneBuilder, the cleaning step every format
// shares.
#pragma once

#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <glm/mat3x3.hpp>
#include <glm/mat4x4.hpp>
#include <glm/vec2.hpp>
#include <glm/vec3.hpp>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "ooc/format/layout.h"
#include "ooc/prep/import/scene.h"

namespace ooc::prep::detail {

// The per-format entry points ImportScene and ImportSceneStreamed dispatch to (same contract):
// the triangles go to `triangles` when it is not null (streamed), else to Scene::triangles.
Scene ImportObj(const std::filesystem::path& path, std::shared_ptr<SceneTriangleFile> triangles);
Scene ImportPly(const std::filesystem::path& path, std::shared_ptr<SceneTriangleFile> triangles);
Scene ImportGltf(const std::filesystem::path& path, std::shared_ptr<SceneTriangleFile> triangles);
Scene ImportMitsuba(const std::filesystem::path& path, std::shared_ptr<SceneTriangleFile> triangles,
                    const ImportOptions& options);

class SceneBuilder;
// The OBJ and PLY readers behind ImportObj / ImportPly, into a caller's builder (a Mitsuba XML
// scene reads its meshes through them): the file's faces and, unless the builder's placement
// overrides them, its materials. Same errors; no Finish().
void ReadObj(const std::filesystem::path& path, SceneBuilder& builder);
void ReadPly(const std::filesystem::path& path, SceneBuilder& builder);

// A file read front to back through a buffer, by lines (OBJ, MTL, PLY header and ascii body)
// or by bytes (binary PLY). Throws Error kBadInput "<file>: cannot open: <strerror>" when the
// file cannot be opened or is not a regular file, and "<file>: read error: ..." on I/O errors.
class BufferedFile {
 public:
  explicit BufferedFile(const std::filesystem::path& path);
  ~BufferedFile();
  BufferedFile(const BufferedFile&) = delete;
  BufferedFile& operator=(const BufferedFile&) = delete;

  const std::string& name() const { return name_; }
  std::uint64_t size() const { return size_; }
  std::uint64_t offset() const { return offset_; }
  std::uint64_t remaining() const { return size_ > offset_ ? size_ - offset_ : 0; }
  // 1-based number of the line the last ReadLine returned (0 before the first).
  std::uint64_t line_number() const { return line_number_; }

  // Reads the next line without its "\n" or "\r\n"; false at the end of the file. A line
  // longer than max_length throws kBadInput naming the line.
  bool ReadLine(std::string* line, std::size_t max_length = std::size_t(64) << 20);
  // Copies the next n bytes to dst; false (and the file is left at its end) when fewer remain.
  bool ReadBytes(void* dst, std::size_t n) {
    if (end_ - pos_ >= n) {
      if (n) std::memcpy(dst, buffer_.data() + pos_, n);
      pos_ += n;
      offset_ += n;
      return true;
    }
    return ReadBytesSlow(static_cast<unsigned char*>(dst), n);
  }

 private:
  bool Fill();  // refills the buffer after what is left in it; false at the end of the file
  bool ReadBytesSlow(unsigned char* dst, std::size_t n);

  std::string name_;
  std::FILE* file_ = nullptr;
  std::uint64_t size_ = 0, offset_ = 0, line_number_ = 0;
  std::vector<char> buffer_;
  std::size_t pos_ = 0, end_ = 0;
  bool eof_ = false;
};

// Reads a whole file into memory (.gltf and its external buffers). Same errors as BufferedFile.
std::vector<unsigned char> ReadWholeFile(const std::filesystem::path& path);

// A regular file read at given offsets (a GLB's BIN chunk and a .gltf's external buffers, which
// stay on disk while they are imported). Opened as BufferedFile opens; the same errors.
class RandomAccessFile {
 public:
  explicit RandomAccessFile(const std::filesystem::path& path);
  ~RandomAccessFile();
  RandomAccessFile(const RandomAccessFile&) = delete;
  RandomAccessFile& operator=(const RandomAccessFile&) = delete;

  const std::string& name() const { return name_; }
  std::uint64_t size() const { return size_; }
  // The n bytes at `offset` into `out` (resized to n). Fewer there (the file shrank since it was
  // opened) is kBadInput naming the offset; so is a read error.
  void Read(std::uint64_t offset, std::size_t n, std::vector<unsigned char>& out) const;

 private:
  std::string name_;
  std::FILE* file_ = nullptr;  // read only with pread (no stream position is shared)
  std::uint64_t size_ = 0;
};

// Splits a line into tokens separated by spaces and tabs.
class Tokenizer {
 public:
  explicit Tokenizer(std::string_view text) : rest_(text) {}
  bool Next(std::string_view* token);
  // What is left after the tokens taken so far, without surrounding blanks.
  std::string_view Rest() const;

 private:
  std::string_view rest_;
};

std::string_view TrimBlanks(std::string_view s);

// Parses the whole of `text` as a number. Overflow gives ±Inf and underflow 0 (so they reach
// the NaN/Inf cleaning, not an error); "nan" and "inf" are accepted for the same reason.
bool ParseFloat(std::string_view text, float* value);
bool ParseInt64(std::string_view text, std::int64_t* value);
// double → float without undefined behaviour: out-of-range values become ±Inf.
float ToFloat(double value);

// A human-readable quote of untrusted text for messages (cut to 40 characters, controls escaped).
std::string Quote(std::string_view text);

// The material of faces that name none (OBJ without usemtl, glTF primitives without one):
// Lambertian, albedo 0.8.
layout::Material DefaultMaterial();

// How a scene file (Mitsuba XML) places the triangles of a mesh it references: while a placement
// is set, SceneBuilder maps every triangle added through it.
struct MeshPlacement {
  glm::dmat4 to_world{1.0};    // positions; normals by its inverse transpose
  std::uint32_t material = 0;  // every triangle's; the mesh file's own materials are not read
  bool face_normals = false;   // drop the file's normals: the geometric normal shades
  bool flip_normals = false;   // reverse the winding (front side) and the normals
};

// Cleans triangles as every importer hands them over (ImportScene's contract): drops those with
// a NaN/Inf corner, an index that names no vertex, or zero area, counting each reason, and
// keeps per-corner shading normals only when all three are usable. Finish() logs ONE warning
// with all drop counts and the file name. Kept triangles go, in the order they are added, to
// Scene::triangles or (streamed) to a SceneTriangleFile; either way the importer must have
// added a triangle's material (AddMaterial) before the triangle.
class SceneBuilder {
 public:
  // A triangle is degenerate when |e1 × e2| <= kDegenerateRelEps · L², L its longest edge, in
  // double precision: exact repeats and exact collinearity give 0, and float-rounded collinear
  // points (whose cross product is noise of about FLT_EPSILON · L²) are caught as well. Such a
  // triangle is under FLT_EPSILON · L tall; a normal computed from it in float is noise.
  static constexpr double kDegenerateRelEps = 1.1920928955078125e-07;  // FLT_EPSILON

  // `triangles` null: in memory; else every kept triangle is appended to it.
  explicit SceneBuilder(std::string file_name, std::shared_ptr<SceneTriangleFile> triangles = nullptr)
      : file_name_(std::move(file_name)), file_(std::move(triangles)) {}

  const std::string& file_name() const { return file_name_; }
  Scene& scene() { return scene_; }

  std::uint32_t AddMaterial(std::string name, const layout::Material& material);
  void CountFaces(std::uint64_t n) {
    if (mode_ != NormalMode::kAccumulate) scene_.stats.faces_read += n;
  }
  void DropOutOfRange(std::uint64_t n = 1) {
    if (mode_ != NormalMode::kAccumulate) scene_.stats.dropped_out_of_range += n;
  }
  void DropDegenerate(std::uint64_t n = 1) {
    if (mode_ != NormalMode::kAccumulate) scene_.stats.dropped_degenerate += n;
  }

  // Triangles added from here on are placed (MeshPlacement) until Unplace().
  void Place(const MeshPlacement& placement);
  void Unplace();
  // The material every triangle gets while a placement is set (readers then skip their own).
  std::optional<std::uint32_t> material_override() const {
    return placement_ ? std::optional<std::uint32_t>(placement_->material) : std::nullopt;
  }

  // Vertex normals for a mesh file without normals, as Mitsuba computes them (angle-weighted face
  // normals per vertex index, after the placement's transform): read the file once between
  // BeginNormalPass() and EndNormalPass(), which adds nothing and only accumulates, then read it
  // again; polygons without normals then shade with the accumulated ones. A file with normals
  // anywhere keeps its own (EndNormalPass returns false). Unplace() forgets them.
  void BeginNormalPass();
  bool EndNormalPass();

  // Appends one triangle (mapped by the placement, when one is set) after the finiteness and area
  // checks. `n` is null or three corner normals (any length; normalised here, all three zeroed
  // when one is zero or not finite). `uv` is null or three corner texture coordinates (all three
  // zeroed when one is not finite).
  void AddTriangle(const glm::vec3 (&p)[3], const glm::vec3* n, std::uint32_t material,
                   const glm::vec2* uv = nullptr);

  // Fan-triangulates one polygon (v0, vi, vi+1) over indexed arrays. Indices are absolute;
  // negative or >= size means out of range (that triangle is dropped and counted). An empty
  // normal_index means no normals; an entry < 0 there means that corner has none. Texture
  // coordinates likewise through uv_index (empty: none; an entry < 0: that corner has none, read
  // as (0, 0)). Polygons of fewer than 3 corners count as one degenerate drop. Does not count
  // the face (CountFaces).
  void AddPolygon(std::span<const std::int64_t> position_index, std::span<const std::int64_t> normal_index,
                  std::span<const glm::vec3> positions, std::span<const glm::vec3> normals,
                  std::uint32_t material, std::span<const std::int64_t> uv_index = {},
                  std::span<const glm::vec2> uvs = {});

  // Appends the kept triangles of `part` (an in-memory builder's Finish()-less scene(), e.g. a
  // mesh read on a worker thread with the same placement) as if they had been added here, in
  // their order, and adds its face and drop counts. Its materials are not read: the triangles
  // must name this builder's.
  void Append(const Scene& part);

  // Triangles kept so far.
  std::uint64_t triangle_count() const { return file_ ? file_->size() : scene_.triangles.size(); }
  // In memory: reserves room for n triangles (a hint; nothing when streamed).
  void Reserve(std::uint64_t n) {
    if (!file_) scene_.triangles.reserve(std::size_t(n));
  }

  // Logs the drop summary (if anything was dropped) and hands the scene over (streamed: with
  // the finished triangle file).
  Scene Finish();

 private:
  enum class NormalMode { kFile, kAccumulate, kSmooth };
  // The cleaning and the append, for corners already in world space.
  void AddWorldTriangle(const glm::vec3 (&p)[3], const glm::vec3* n, std::uint32_t material,
                        const glm::vec2* uv);
  void Keep(const SceneTriangle& t);  // the append of a triangle that passed the cleaning
  void AddSmoothTriangle(std::span<const std::int64_t> position_index, const std::size_t (&corner)[3],
                         std::span<const glm::vec3> positions, const glm::vec2* uv);
  void AccumulateNormals(std::span<const std::int64_t> position_index, std::span<const glm::vec3> positions);

  std::string file_name_;
  std::shared_ptr<SceneTriangleFile> file_;
  Scene scene_;
  std::optional<MeshPlacement> placement_;
  glm::dmat3 normal_matrix_{1.0};  // inverse transpose of the placement's linear part
  NormalMode mode_ = NormalMode::kFile;
  bool saw_file_normals_ = false;
  std::vector<glm::vec3> vertex_normals_;  // per position index, world space (kAccumulate/kSmooth)
  // World(): the placement's map of positions[i], in double, per position index, computed once
  // per vertex instead of once per corner (a vertex is a corner of about six triangles). Valid
  // while the readers' position arrays only grow (a PLY's is complete before its faces, an OBJ's
  // is appended to); cleared with the placement and at each pass.
  const glm::dvec3& World(std::span<const glm::vec3> positions, std::size_t i);
  std::vector<glm::dvec3> world_;
};

}  // namespace ooc::prep::detail
