// Scene import: dispatch by file extension (.obj, .ply, .gltf / .glb, Mitsuba's .xml), and what
// every format shares:
// buffered reading with positions for error messages, number parsing, and the cleaning of
// triangles (NaN/Inf, out-of-range indices, zero area) with one summary warning per file.
#include <sys/stat.h>
#include <unistd.h>
#ifdef __GLIBC__
#include <malloc.h>
#endif

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdlib>
#include <glm/geometric.hpp>
#include <glm/mat3x3.hpp>
#include <glm/matrix.hpp>
#include <glm/vec3.hpp>
#include <glm/vec4.hpp>
#include <limits>
#include <new>
#include <string>

#include "import_common.h"
#include "ooc/format/error.h"
#include "ooc/format/log.h"
#include "ooc/format/open_beneath.h"
#include "ooc/prep/import/scene.h"

namespace ooc::prep {
namespace detail {
namespace {

constexpr std::size_t kBufferBytes = std::size_t(1) << 20;

bool IsBlank(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\v' || c == '\f'; }

// Non-blocking (OpenRegular), so a FIFO named as a scene or a buffer is refused instead of
// waiting for a writer.
std::FILE* OpenRegularFile(const std::filesystem::path& path, const std::string& name, std::uint64_t* size) {
  BeneathFile opened = OpenRegular(path);
  if (!opened.fd) ThrowBadInput(name + ": cannot open: " + opened.detail);
  struct stat st {};
  if (fstat(opened.fd.get(), &st) != 0) ThrowBadInput(name + ": cannot open: " + std::strerror(errno));
  std::FILE* f = ::fdopen(opened.fd.get(), "rb");
  if (!f) ThrowBadInput(name + ": cannot open: " + std::strerror(errno));
  opened.fd.release();  // the FILE owns it now
  *size = std::uint64_t(st.st_size);
  return f;
}

}  // namespace

// ---------------------------------------------------------------------------------------------
BufferedFile::BufferedFile(const std::filesystem::path& path) : name_(path.string()) {
  file_ = OpenRegularFile(path, name_, &size_);
  buffer_.resize(kBufferBytes);
}

BufferedFile::~BufferedFile() {
  if (file_) std::fclose(file_);
}

bool BufferedFile::Fill() {
  if (eof_) return false;
  if (pos_ > 0) {
    std::memmove(buffer_.data(), buffer_.data() + pos_, end_ - pos_);
    end_ -= pos_;
    pos_ = 0;
  }
  const std::size_t n = std::fread(buffer_.data() + end_, 1, buffer_.size() - end_, file_);
  if (n == 0) {
    if (std::ferror(file_)) ThrowBadInput(name_ + ": read error: " + std::strerror(errno));
    eof_ = true;
    return false;
  }
  end_ += n;
  return true;
}

bool BufferedFile::ReadLine(std::string* line, std::size_t max_length) {
  line->clear();
  bool any = false;
  for (;;) {
    if (pos_ == end_ && !Fill()) {
      if (!any) return false;
      break;  // the last line has no newline
    }
    any = true;
    const char* begin = buffer_.data() + pos_;
    const auto* newline = static_cast<const char*>(std::memchr(begin, '\n', end_ - pos_));
    const std::size_t take = newline ? std::size_t(newline - begin) : end_ - pos_;
    if (take > max_length - line->size())
      ThrowBadInput(name_ + ":" + std::to_string(line_number_ + 1) + ": line longer than " +
                    std::to_string(max_length) + " bytes");
    line->append(begin, take);
    pos_ += take;
    offset_ += take;
    if (newline) {
      ++pos_;
      ++offset_;
      break;
    }
  }
  ++line_number_;
  if (!line->empty() && line->back() == '\r') line->pop_back();
  return true;
}

bool BufferedFile::ReadBytesSlow(unsigned char* dst, std::size_t n) {
  while (n > 0) {
    if (pos_ == end_ && !Fill()) return false;
    const std::size_t take = std::min(n, end_ - pos_);
    std::memcpy(dst, buffer_.data() + pos_, take);
    dst += take;
    n -= take;
    pos_ += take;
    offset_ += take;
  }
  return true;
}

std::vector<unsigned char> ReadWholeFile(const std::filesystem::path& path) {
  const std::string name = path.string();
  std::uint64_t size = 0;
  std::FILE* f = OpenRegularFile(path, name, &size);
  std::vector<unsigned char> bytes;
  try {
    bytes.resize(std::size_t(size));
  } catch (const std::bad_alloc&) {
    std::fclose(f);
    ThrowResourceLimit(name + ": " + std::to_string(size) + " bytes do not fit in memory");
  }
  const std::size_t got = size ? std::fread(bytes.data(), 1, bytes.size(), f) : 0;
  const int e = errno;
  const bool failed = std::ferror(f) != 0;
  std::fclose(f);
  if (failed) ThrowBadInput(name + ": read error: " + std::strerror(e));
  bytes.resize(got);  // the file shrank while we read it: parse what is there
  return bytes;
}

RandomAccessFile::RandomAccessFile(const std::filesystem::path& path) : name_(path.string()) {
  file_ = OpenRegularFile(path, name_, &size_);
}

RandomAccessFile::~RandomAccessFile() {
  if (file_) std::fclose(file_);
}

void RandomAccessFile::Read(std::uint64_t offset, std::size_t n, std::vector<unsigned char>& out) const {
  try {
    out.resize(n);
  } catch (const std::bad_alloc&) {
    ThrowResourceLimit(name_ + ": " + std::to_string(n) + " bytes at byte " + std::to_string(offset) +
                       " do not fit in memory");
  }
  std::size_t done = 0;
  while (done < n) {
    const ssize_t got = ::pread(fileno(file_), out.data() + done, n - done, off_t(offset + done));
    if (got < 0 && errno == EINTR) continue;
    if (got < 0)
      ThrowBadInput(name_ + ": read error at byte " + std::to_string(offset + done) + ": " +
                    std::strerror(errno));
    if (got == 0)
      ThrowBadInput(name_ + ": " + std::to_string(n) + " bytes at byte " + std::to_string(offset) +
                    " run past the end of the file (it shrank while it was read)");
    done += std::size_t(got);
  }
}

// ---------------------------------------------------------------------------------------------
bool Tokenizer::Next(std::string_view* token) {
  std::size_t i = 0;
  while (i < rest_.size() && IsBlank(rest_[i])) ++i;
  if (i == rest_.size()) {
    rest_ = {};
    return false;
  }
  std::size_t j = i;
  while (j < rest_.size() && !IsBlank(rest_[j])) ++j;
  *token = rest_.substr(i, j - i);
  rest_ = rest_.substr(j);
  return true;
}

std::string_view Tokenizer::Rest() const { return TrimBlanks(rest_); }

std::string_view TrimBlanks(std::string_view s) {
  while (!s.empty() && IsBlank(s.front())) s.remove_prefix(1);
  while (!s.empty() && IsBlank(s.back())) s.remove_suffix(1);
  return s;
}

bool ParseFloat(std::string_view text, float* value) {
  if (text.size() > 1 && text[0] == '+' && text[1] != '-' && text[1] != '+') text.remove_prefix(1);
  if (text.empty()) return false;
  const char* end = text.data() + text.size();
  const auto [ptr, ec] = std::from_chars(text.data(), end, *value, std::chars_format::general);
  if (ptr != end) return false;
  if (ec == std::errc::result_out_of_range) {
    // from_chars leaves the value alone on overflow/underflow; strtof gives ±HUGE_VALF or 0.
    *value = std::strtof(std::string(text).c_str(), nullptr);
    return true;
  }
  return ec == std::errc();
}

bool ParseInt64(std::string_view text, std::int64_t* value) {
  if (text.size() > 1 && text[0] == '+' && text[1] != '-' && text[1] != '+') text.remove_prefix(1);
  if (text.empty()) return false;
  const char* end = text.data() + text.size();
  const auto [ptr, ec] = std::from_chars(text.data(), end, *value);
  return ec == std::errc() && ptr == end;
}

float ToFloat(double value) {
  constexpr double kMax = double(std::numeric_limits<float>::max());
  if (value > kMax) return std::numeric_limits<float>::infinity();
  if (value < -kMax) return -std::numeric_limits<float>::infinity();
  return float(value);  // NaN stays NaN
}

std::string Quote(std::string_view text) {
  constexpr std::size_t kMaxChars = 40;
  std::string out = "'";
  for (std::size_t i = 0; i < text.size() && i < kMaxChars; ++i) {
    const auto c = static_cast<unsigned char>(text[i]);
    if (c >= 0x20 && c < 0x7f) {
      out += char(c);
    } else {
      static const char kHex[] = "0123456789abcdef";
      out += "\\x";
      out += kHex[c >> 4];
      out += kHex[c & 15];
    }
  }
  if (text.size() > kMaxChars) out += "...";
  return out + "'";
}

layout::Material DefaultMaterial() {
  layout::Material m{};
  m.diffuse[0] = m.diffuse[1] = m.diffuse[2] = 0.8f;
  m.roughness = 1.0f;
  return m;
}

// ---------------------------------------------------------------------------------------------
std::uint32_t SceneBuilder::AddMaterial(std::string name, const layout::Material& material) {
  if (scene_.materials.size() >= std::numeric_limits<std::uint32_t>::max())
    ThrowResourceLimit(file_name_ + ": more than 2^32 - 1 materials");
  scene_.materials.push_back(material);
  scene_.material_names.push_back(std::move(name));
  return std::uint32_t(scene_.materials.size() - 1);
}

void SceneBuilder::Place(const MeshPlacement& placement) {
  placement_ = placement;
  normal_matrix_ = glm::transpose(glm::inverse(glm::dmat3(placement.to_world)));
  mode_ = NormalMode::kFile;
  vertex_normals_.clear();
  world_.clear();
}

void SceneBuilder::Unplace() {
  placement_.reset();
  mode_ = NormalMode::kFile;
  std::vector<glm::vec3>().swap(vertex_normals_);
  std::vector<glm::dvec3>().swap(world_);
}

void SceneBuilder::BeginNormalPass() {
  mode_ = NormalMode::kAccumulate;
  saw_file_normals_ = false;
  vertex_normals_.clear();
  world_.clear();
}

bool SceneBuilder::EndNormalPass() {
  mode_ = saw_file_normals_ ? NormalMode::kFile : NormalMode::kSmooth;
  if (saw_file_normals_) std::vector<glm::vec3>().swap(vertex_normals_);
  world_.clear();  // the second read has a new position array
  return !saw_file_normals_;
}

void SceneBuilder::AddTriangle(const glm::vec3 (&p)[3], const glm::vec3* n, std::uint32_t material,
                               const glm::vec2* uv) {
  if (!placement_) {
    AddWorldTriangle(p, n, material, uv);
    return;
  }
  const MeshPlacement& pl = *placement_;
  glm::vec3 wp[3], wn[3]{};
  for (int k = 0; k < 3; ++k) {
    const glm::dvec4 q = pl.to_world * glm::dvec4(glm::dvec3(p[k]), 1.0);
    wp[k] = glm::vec3(ToFloat(q.x), ToFloat(q.y), ToFloat(q.z));
    if (n) wn[k] = glm::vec3(normal_matrix_ * glm::dvec3(n[k]));
  }
  const bool normals = n && !pl.face_normals;
  glm::vec2 wuv[3];
  if (uv) wuv[0] = uv[0], wuv[1] = uv[1], wuv[2] = uv[2];
  if (pl.flip_normals) {
    std::swap(wp[1], wp[2]);
    std::swap(wn[1], wn[2]);
    std::swap(wuv[1], wuv[2]);
    for (glm::vec3& v : wn) v = -v;
  }
  AddWorldTriangle(wp, normals ? wn : nullptr, pl.material, uv ? wuv : nullptr);
}

void SceneBuilder::AddWorldTriangle(const glm::vec3 (&p)[3], const glm::vec3* n, std::uint32_t material,
                                    const glm::vec2* uv) {
  for (const glm::vec3& v : p) {
    if (!(std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z))) {
      ++scene_.stats.dropped_nonfinite;
      return;
    }
  }
  const glm::dvec3 a(p[0]), b(p[1]), c(p[2]);
  const glm::dvec3 e0 = b - a, e1 = c - a, e2 = c - b;
  const double cross = glm::length(glm::cross(e0, e1));
  const double longest2 = std::max({glm::dot(e0, e0), glm::dot(e1, e1), glm::dot(e2, e2)});
  if (!(cross > kDegenerateRelEps * longest2)) {
    ++scene_.stats.dropped_degenerate;
    return;
  }
  SceneTriangle t;
  t.p[0] = p[0];
  t.p[1] = p[1];
  t.p[2] = p[2];
  t.material = material;
  if (n) {
    bool usable = true;
    for (int k = 0; k < 3 && usable; ++k) {
      const glm::dvec3 d(n[k]);
      const double len = glm::length(d);
      usable = std::isfinite(len) && len > 0;
      if (usable) t.n[k] = glm::vec3(d / len);
    }
    if (!usable) t.n[0] = t.n[1] = t.n[2] = glm::vec3(0);
  }
  if (uv) {
    bool usable = true;
    for (int k = 0; k < 3; ++k) usable = usable && std::isfinite(uv[k].x) && std::isfinite(uv[k].y);
    if (usable) t.uv[0] = uv[0], t.uv[1] = uv[1], t.uv[2] = uv[2];
  }
  Keep(t);
}

void SceneBuilder::Keep(const SceneTriangle& t) {
  if (file_) {
    OOC_CHECK(t.material < scene_.materials.size());
    file_->Append(t, (scene_.materials[t.material].flags & layout::kMaterialEmissive) != 0);
  } else {
    scene_.triangles.push_back(t);
  }
}

void SceneBuilder::Append(const Scene& part) {
  for (const SceneTriangle& t : part.triangles) Keep(t);
  ImportStats& s = scene_.stats;
  s.faces_read += part.stats.faces_read;
  s.dropped_nonfinite += part.stats.dropped_nonfinite;
  s.dropped_out_of_range += part.stats.dropped_out_of_range;
  s.dropped_degenerate += part.stats.dropped_degenerate;
}

void SceneBuilder::AddPolygon(std::span<const std::int64_t> position_index,
                              std::span<const std::int64_t> normal_index,
                              std::span<const glm::vec3> positions, std::span<const glm::vec3> normals,
                              std::uint32_t material, std::span<const std::int64_t> uv_index,
                              std::span<const glm::vec2> uvs) {
  const std::size_t corners = position_index.size();
  if (corners < 3) {
    DropDegenerate();
    return;
  }
  const bool has_normals = !normal_index.empty(), has_uvs = !uv_index.empty();
  OOC_CHECK(!has_normals || normal_index.size() == corners);
  OOC_CHECK(!has_uvs || uv_index.size() == corners);
  if (mode_ == NormalMode::kAccumulate) {
    if (has_normals) {
      saw_file_normals_ = true;
    } else {
      AccumulateNormals(position_index, positions);
    }
    return;
  }
  const auto in_range = [](std::int64_t i, std::size_t size) { return i >= 0 && std::uint64_t(i) < size; };
  const bool smooth = mode_ == NormalMode::kSmooth && !has_normals && placement_ && !placement_->face_normals;
  for (std::size_t i = 1; i + 1 < corners; ++i) {
    const std::size_t corner[3] = {0, i, i + 1};
    glm::vec3 p[3], n[3];
    glm::vec2 uv[3];
    bool ok = true;
    for (int k = 0; k < 3 && ok; ++k) {
      const std::int64_t pi = position_index[corner[k]];
      ok = in_range(pi, positions.size());
      if (!ok) break;
      p[k] = positions[std::size_t(pi)];
      n[k] = glm::vec3(0);
      if (has_normals) {
        const std::int64_t ni = normal_index[corner[k]];
        if (ni >= 0) {
          ok = in_range(ni, normals.size());
          if (ok) n[k] = normals[std::size_t(ni)];
        }
      }
      uv[k] = glm::vec2(0);
      if (has_uvs && ok) {
        const std::int64_t ti = uv_index[corner[k]];
        if (ti >= 0) {
          ok = in_range(ti, uvs.size());
          if (ok) uv[k] = uvs[std::size_t(ti)];
        }
      }
    }
    if (!ok) {
      DropOutOfRange();
      continue;
    }
    if (smooth) {
      AddSmoothTriangle(position_index, corner, positions, has_uvs ? uv : nullptr);
      continue;
    }
    AddTriangle(p, has_normals ? n : nullptr, material, has_uvs ? uv : nullptr);
  }
}

void SceneBuilder::AddSmoothTriangle(std::span<const std::int64_t> position_index,
                                     const std::size_t (&corner)[3], std::span<const glm::vec3> positions,
                                     const glm::vec2* uv) {
  const MeshPlacement& pl = *placement_;
  glm::vec3 wp[3], wn[3]{};
  for (int k = 0; k < 3; ++k) {
    const std::size_t i = std::size_t(position_index[corner[k]]);
    const glm::dvec3& q = World(positions, i);  // = to_world · p[k]
    wp[k] = glm::vec3(ToFloat(q.x), ToFloat(q.y), ToFloat(q.z));
    wn[k] = i < vertex_normals_.size() ? vertex_normals_[i] : glm::vec3(0);
  }
  glm::vec2 wuv[3];
  if (uv) wuv[0] = uv[0], wuv[1] = uv[1], wuv[2] = uv[2];
  if (pl.flip_normals) {
    std::swap(wp[1], wp[2]);
    std::swap(wn[1], wn[2]);
    std::swap(wuv[1], wuv[2]);
    for (glm::vec3& v : wn) v = -v;
  }
  AddWorldTriangle(wp, wn, pl.material, uv ? wuv : nullptr);
}

const glm::dvec3& SceneBuilder::World(std::span<const glm::vec3> positions, std::size_t i) {
  if (world_.size() > positions.size()) world_.clear();  // not the array it was made from
  if (world_.size() <= i) {
    const glm::dmat4 to_world = placement_ ? placement_->to_world : glm::dmat4(1.0);
    world_.reserve(positions.size());
    for (std::size_t j = world_.size(); j < positions.size(); ++j)
      world_.push_back(glm::dvec3(to_world * glm::dvec4(glm::dvec3(positions[j]), 1.0)));
  }
  return world_[i];
}

// Mitsuba's Mesh::recompute_vertex_normals: each triangle adds its unit normal times its angle at
// the corner (Thuermer and Wuethrich 1998) to the corner's vertex, over the fan triangulation.
void SceneBuilder::AccumulateNormals(std::span<const std::int64_t> position_index,
                                     std::span<const glm::vec3> positions) {
  const auto world = [&](std::int64_t i) { return World(positions, std::size_t(i)); };
  for (std::size_t i = 1; i + 1 < position_index.size(); ++i) {
    const std::int64_t idx[3] = {position_index[0], position_index[i], position_index[i + 1]};
    bool ok = true;
    for (std::int64_t v : idx) ok = ok && v >= 0 && std::uint64_t(v) < positions.size();
    if (!ok) continue;
    const glm::dvec3 v[3] = {world(idx[0]), world(idx[1]), world(idx[2])};
    const glm::dvec3 c = glm::cross(v[1] - v[0], v[2] - v[0]);
    const double len = glm::length(c);
    if (!(len > 0) || !std::isfinite(len)) continue;
    const glm::dvec3 n = c / len;
    const std::size_t need = std::size_t(std::max({idx[0], idx[1], idx[2]})) + 1;
    if (vertex_normals_.size() < need) vertex_normals_.resize(need, glm::vec3(0));
    for (int k = 0; k < 3; ++k) {
      const glm::dvec3 a = glm::normalize(v[(k + 1) % 3] - v[k]), b = glm::normalize(v[(k + 2) % 3] - v[k]);
      const double angle = std::acos(std::clamp(glm::dot(a, b), -1.0, 1.0));
      if (std::isfinite(angle)) vertex_normals_[std::size_t(idx[k])] += glm::vec3(n * angle);
    }
  }
}

Scene SceneBuilder::Finish() {
  ImportStats& s = scene_.stats;
  s.triangles = triangle_count();
  if (file_) {
    file_->FinishWriting();
    scene_.triangle_file = std::move(file_);
  }
  if (s.dropped() > 0) {
    LogWarn(file_name_ + ": dropped " + std::to_string(s.dropped()) + " of " +
            std::to_string(s.dropped() + s.triangles) + " triangles (" + std::to_string(s.dropped_nonfinite) +
            " with NaN/Inf vertices, " + std::to_string(s.dropped_out_of_range) +
            " with out-of-range indices, " + std::to_string(s.dropped_degenerate) + " degenerate)");
  }
  if (s.triangles == 0) LogWarn(file_name_ + ": the scene has no triangles");
  return std::move(scene_);
}

}  // namespace detail

// ---------------------------------------------------------------------------------------------
namespace {

Scene Import(const std::filesystem::path& path, std::shared_ptr<SceneTriangleFile> triangles,
             const ImportOptions& options) {
  std::string ext = path.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return char(std::tolower(c)); });
  if (ext != ".obj" && ext != ".ply" && ext != ".gltf" && ext != ".glb" && ext != ".xml")
    ThrowUnsupported(path.string() + ": unknown scene format " +
                     detail::Quote(ext.empty() ? path.filename().string() : ext) +
                     " (expected .obj, .ply, .gltf, .glb or .xml)");
  if (ext != ".xml" && !options.defines.empty())
    ThrowBadArguments("--define " + options.defines.front().first +
                      ": only Mitsuba XML scenes (.xml) have parameters");
  Scene scene;
  try {
    scene = ext == ".obj"   ? detail::ImportObj(path, std::move(triangles))
            : ext == ".ply" ? detail::ImportPly(path, std::move(triangles))
            : ext == ".xml" ? detail::ImportMitsuba(path, std::move(triangles), options)
                            : detail::ImportGltf(path, std::move(triangles));
  } catch (const std::bad_alloc&) {
    // Counts are checked against the file size, but a legal file can still expand beyond
    // memory (glTF instancing, huge polygons).
    ThrowResourceLimit(path.string() + ": out of memory while importing");
  }
#ifdef __GLIBC__
  // The importers' temporaries (tinygltf's model and JSON, the OBJ/PLY vertex arrays) are freed
  // now, but glibc keeps freed heap pages unless asked: hand them back, so that the sort, which
  // gets --host-budget next, does not sit on top of them (peak RSS must stay near the budget;
  // this returns 29 MiB on the 4.4 M-triangle glTF bench scene).
  malloc_trim(0);
#endif
  LogDebug(path.string() + ": " + std::to_string(scene.stats.triangles) + " triangles, " +
           std::to_string(scene.materials.size()) + " materials, " + std::to_string(scene.lights.size()) +
           " punctual lights" + (scene.camera ? ", a camera" : ""));
  return scene;
}

}  // namespace

Scene ImportScene(const std::filesystem::path& path, const ImportOptions& options) {
  return Import(path, nullptr, options);
}

Scene ImportSceneStreamed(const std::filesystem::path& path, const std::filesystem::path& triangle_file,
                          const ImportOptions& options) {
  return Import(path, std::make_shared<SceneTriangleFile>(triangle_file), options);
}

}  // namespace ooc::prep
