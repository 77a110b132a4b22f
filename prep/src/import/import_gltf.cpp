// glTF 2.0 import (.gltf with external or data-URI buffers, .glb) through tinygltf. A .glb's BIN
// chunk and a .gltf's external buffer files are not loaded: tinygltf parses the JSON, and each
// primitive's accessors are read from the files as it is imported (DiskBuffers, StubBuffers). Debian's
// libtinygltf is a shared library that already holds the implementation (README.Debian), so
// this file only includes the header. Images are decoded here, not by tinygltf, and only those
// a material's baseColorTexture uses (texture_store.h: PNG and JPEG, sRGB).
//
// What is read: the default scene's node hierarchy (matrix or TRS; positions by the world
// matrix, normals by its inverse transpose, winding flipped under a mirroring transform as the
// spec says), TRIANGLES / TRIANGLE_STRIP / TRIANGLE_FAN primitives (indexed or not; other
// modes are skipped and counted in a warning), the perspective cameras in traversal order (the
// first is the scene's), pbrMetallicRoughness factors with KHR_materials_specular / _ior /
// _emissive_strength, the baseColorTexture (its TEXCOORD_n, sampler wrap modes and magFilter,
// KHR_texture_transform), and KHR_lights_punctual. Everything this file reads from the buffers is
// bounds-checked here;
// tinygltf's own errors are passed on as kBadInput.
#include <sys/stat.h>
#include <tiny_gltf.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstring>
#include <glm/geometric.hpp>
#include <glm/gtc/matrix_inverse.hpp>
#include <glm/gtc/matrix_transform.hpp>
#include <glm/gtc/quaternion.hpp>
#include <glm/mat3x3.hpp>
#include <glm/mat4x4.hpp>
#include <limits>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <span>
#include <string>
#include <vector>

#include "import_common.h"
#include "ooc/format/error.h"
#include "ooc/format/log.h"
#include "ooc/prep/import/texture_store.h"

namespace ooc::prep::detail {
namespace {

namespace fs = std::filesystem;

constexpr double kPi = 3.14159265358979323846;

// Required extensions this importer implements (others in extensionsRequired → kUnsupported).
constexpr const char* kSupportedRequired[] = {"KHR_lights_punctual", "KHR_materials_emissive_strength",
                                              "KHR_materials_specular", "KHR_materials_ior",
                                              "KHR_texture_transform"};

// The encoded bytes of the images that have a uri (a data URI tinygltf decoded, or an external
// file it read through GltfReadWholeFile), by image index; tinygltf itself decodes nothing.
// Images in a bufferView are read from the buffer after loading, bounds-checked by the
// importer: tinygltf hands the callback a pointer into the buffer without checking the view's
// length against the buffer, so those bytes are never touched here.
struct CapturedImages {
  std::vector<std::vector<unsigned char>> bytes;
  std::vector<char> present;
};

bool CaptureImage(tinygltf::Image* image, const int index, std::string*, std::string*, int, int,
                  const unsigned char* bytes, int size, void* user) {
  if (image->bufferView != -1 || index < 0 || !bytes || size <= 0) return true;
  auto& captured = *static_cast<CapturedImages*>(user);
  if (captured.bytes.size() <= std::size_t(index)) {
    captured.bytes.resize(std::size_t(index) + 1);
    captured.present.resize(std::size_t(index) + 1, 0);
  }
  captured.bytes[std::size_t(index)].assign(bytes, bytes + size);
  captured.present[std::size_t(index)] = 1;
  return true;
}

// A uri's percent-escapes decoded (glTF uris are URI references), for the path of an external
// image that tinygltf could not read.
std::string PercentDecode(const std::string& uri) {
  std::string out;
  for (std::size_t i = 0; i < uri.size(); ++i) {
    if (uri[i] == '%' && i + 2 < uri.size() && std::isxdigit(static_cast<unsigned char>(uri[i + 1])) &&
        std::isxdigit(static_cast<unsigned char>(uri[i + 2]))) {
      out += char(std::stoi(uri.substr(i + 1, 2), nullptr, 16));
      i += 2;
    } else {
      out += uri[i];
    }
  }
  return out;
}

// External buffers (and images) through ReadWholeFile: tinygltf's own callbacks fopen() the file,
// even to test that it exists, which waits forever on a FIFO.
bool GltfFileExists(const std::string& path, void*) {
  struct stat st {};
  return ::stat(path.c_str(), &st) == 0;
}

bool GltfReadWholeFile(std::vector<unsigned char>* out, std::string* err, const std::string& path, void*) {
  try {
    *out = ReadWholeFile(path);
    return true;
  } catch (const Error& e) {
    if (err) *err += e.what();
    return false;
  }
}

std::string OneLine(std::string s) {
  while (!s.empty() && (s.back() == '\n' || s.back() == '\r')) s.pop_back();
  for (char& c : s)
    if (c == '\n') c = ';';
  return s;
}

std::uint32_t LoadU32(const unsigned char* p) {
  return std::uint32_t(p[0]) | std::uint32_t(p[1]) << 8 | std::uint32_t(p[2]) << 16 |
         std::uint32_t(p[3]) << 24;
}

constexpr std::uint32_t kGlbJson = 0x4E4F534Au, kGlbBin = 0x004E4942u;

// Where a GLB's chunks lie in the file.
struct GlbLayout {
  std::uint64_t json_offset = 0, json_length = 0;
  // The second chunk, where tinygltf looks for the BIN chunk.
  bool has_second = false;
  std::uint32_t second_type = 0;
  std::uint64_t second_offset = 0, second_length = 0;  // its data
};

// Walks the GLB container's headers before tinygltf sees it (tinygltf 2.7 trusts a BIN chunk
// header that ends within 8 bytes of the end): 12-byte header, then chunks of (length, type,
// data) that must each lie within the declared length, the first one JSON. Reads 8 bytes a chunk.
GlbLayout WalkGlbContainer(const RandomAccessFile& f, const std::string& file) {
  if (f.size() < 20)
    ThrowBadInput(file + ": GLB header: " + std::to_string(f.size()) + " bytes is too short");
  std::vector<unsigned char> b;
  f.Read(0, 12, b);
  GlbLayout layout;
  const std::uint32_t version = LoadU32(&b[4]), length = LoadU32(&b[8]);
  if (version != 2)
    ThrowUnsupported(file + ": GLB header: container version " + std::to_string(version) + " (expected 2)");
  if (length > f.size() || length < 20)
    ThrowBadInput(file + ": GLB header: declared length " + std::to_string(length) + " but the file has " +
                  std::to_string(f.size()) + " bytes");
  std::uint64_t offset = 12;
  for (int chunk = 0; offset < length; ++chunk) {
    const std::string where =
        file + ": GLB chunk " + std::to_string(chunk) + " at byte " + std::to_string(offset) + ": ";
    if (length - offset < 8) ThrowBadInput(where + "truncated chunk header");
    f.Read(offset, 8, b);
    const std::uint32_t chunk_length = LoadU32(&b[0]), type = LoadU32(&b[4]);
    if (chunk_length > length - offset - 8)
      ThrowBadInput(where + "chunk of " + std::to_string(chunk_length) + " bytes runs past the end (" +
                    std::to_string(length) + " bytes)");
    if (chunk == 0 && type != kGlbJson) ThrowBadInput(where + "the first chunk must be JSON");
    if (chunk == 0) layout.json_offset = offset + 8, layout.json_length = chunk_length;
    if (chunk == 1) {
      layout.has_second = true;
      layout.second_type = type;
      layout.second_offset = offset + 8;
      layout.second_length = chunk_length;
    }
    offset += 8 + std::uint64_t(chunk_length);
  }
  return layout;
}

// tinygltf converts extras and extensions to tinygltf::Value recursively: refuse JSON nested so
// deep that this could exhaust the stack, before tinygltf sees it.
void CheckJsonDepth(const unsigned char* p, std::size_t n, const std::string& file) {
  constexpr int kMaxDepth = 256;
  int depth = 0;
  bool in_string = false, escaped = false;
  for (std::size_t i = 0; i < n; ++i) {
    const unsigned char c = p[i];
    if (in_string) {
      if (escaped) {
        escaped = false;
      } else if (c == '\\') {
        escaped = true;
      } else if (c == '"') {
        in_string = false;
      }
    } else if (c == '"') {
      in_string = true;
    } else if (c == '[' || c == '{') {
      if (++depth > kMaxDepth)
        ThrowBadInput(file + ": JSON: nested deeper than " + std::to_string(kMaxDepth) + " levels at byte " +
                      std::to_string(i));
    } else if (c == ']' || c == '}') {
      --depth;
    }
  }
}

bool Finite(double v) { return std::isfinite(v); }

// Buffers left on disk: a GLB's BIN chunk, and a .gltf's external buffer files. tinygltf is
// given the JSON with each such buffer replaced by a stub of at most 4 bytes (StubBuffers), so it
// does not load them (it would hold the whole file, and copy every buffer out of it: twice the
// scene while it is imported); the importer reads what each accessor and image needs from the
// file, one primitive at a time.
struct DiskBuffers {
  struct Buffer {
    const RandomAccessFile* file = nullptr;  // null: the buffer is in the model
    std::uint64_t offset = 0, length = 0;    // its bytes in the file
  };
  std::vector<Buffer> buffer;   // per buffer
  std::vector<int> image_view;  // per image: its bufferView before StubBuffers moved it
  std::size_t view_count = 0;   // bufferViews in the file (StubBuffers may append one)
  std::vector<std::unique_ptr<RandomAccessFile>> external;  // the .bin files opened
  bool any() const {
    return std::any_of(buffer.begin(), buffer.end(), [](const Buffer& b) { return b.file != nullptr; });
  }
};

// A data URI of n <= 4 zero bytes, for an external buffer's stub.
std::string ZeroDataUri(std::int64_t n) {
  static const char* const kBase64[5] = {"", "AA==", "AAA=", "AAAA", "AAAAAA=="};
  return std::string("data:application/octet-stream;base64,") + kBase64[n];
}

// Where tinygltf would find an external buffer's uri (base_dir, then the working directory),
// for the uris its decoding ('%XX', '+') leaves as they are (letters, digits, '.', '_', '-' and
// '/' between names); empty for any other, which tinygltf then loads itself.
fs::path ExternalBufferPath(const std::string& uri, const std::string& base_dir) {
  if (uri.empty() || uri.front() == '/' || uri.find("..") != std::string::npos) return {};
  for (const char c : uri)
    if (!std::isalnum(static_cast<unsigned char>(c)) && c != '.' && c != '_' && c != '-' && c != '/')
      return {};
  struct stat st {};
  const std::string joined =
      base_dir.empty() ? uri : (base_dir.back() == '/' ? base_dir + uri : base_dir + "/" + uri);
  if (::stat(joined.c_str(), &st) == 0) return joined;
  if (::stat(("./" + uri).c_str(), &st) == 0) return "./" + uri;
  return {};
}

// The JSON for tinygltf with the buffers it need not load stubbed out, recording them in `disk`:
// a buffer without uri (the GLB's BIN chunk, `bin_length` bytes from `bin_offset` in `glb`; null
// for a .gltf or a GLB without one) gets a byteLength of at most 4, which StubGlb's 4-byte BIN chunk holds;
// an external buffer, whose file is the size its byteLength says, gets a data URI of that many zero bytes.
// Each image in a stubbed buffer is moved to an appended one-byte view of it (tinygltf hands the image loader
// a pointer at the view's offset into the buffer it copied). What tinygltf would refuse is left to it, so its
// checks and messages stand: an external file of another size stays as it is, and a BIN-chunk buffer with a
// byteLength of 0 or past the chunk stubs nothing (tinygltf then sees the real chunk). Returns an empty
// string when nothing is stubbed (or the JSON does not parse): the caller then loads the file as it is.
std::string StubBuffers(const std::vector<unsigned char>& json_bytes, const RandomAccessFile* glb,
                        std::uint64_t bin_offset, std::uint64_t bin_length, const std::string& base_dir,
                        DiskBuffers& disk) {
  nlohmann::json j = nlohmann::json::parse(json_bytes.begin(), json_bytes.end(), nullptr, false);
  if (j.is_discarded() || !j.is_object()) return {};
  const auto buffers = j.find("buffers");
  if (buffers == j.end() || !buffers->is_array()) return {};
  disk.buffer.assign(buffers->size(), {});
  int stub_buffer = -1;
  for (std::size_t i = 0; i < buffers->size(); ++i) {
    nlohmann::json& b = (*buffers)[i];
    if (!b.is_object()) continue;
    const auto uri = b.find("uri");
    const auto length = b.find("byteLength");
    const bool sized = length != b.end() && length->is_number_integer() && length->get<std::int64_t>() >= 1;
    // A BIN-chunk buffer tinygltf would refuse (or, without a chunk, any buffer without uri) is
    // refused against the file as it is: no stub at all.
    if (uri == b.end() && (!glb || !sized || std::uint64_t(length->get<std::int64_t>()) > bin_length))
      return {};
    if (!sized) continue;
    const std::int64_t n = length->get<std::int64_t>();
    DiskBuffers::Buffer& d = disk.buffer[i];
    if (uri == b.end()) {
      d = {glb, bin_offset, std::uint64_t(n)};
    } else {
      if (!uri->is_string()) continue;
      const std::string u = uri->get<std::string>();
      if (u.rfind("data:", 0) == 0) continue;  // in the JSON already
      const fs::path path = ExternalBufferPath(u, base_dir);
      if (path.empty()) continue;
      auto file = std::make_unique<RandomAccessFile>(path);
      if (file->size() != std::uint64_t(n)) continue;
      d = {file.get(), 0, std::uint64_t(n)};
      disk.external.push_back(std::move(file));
      *uri = ZeroDataUri(std::min<std::int64_t>(n, 4));
    }
    *length = std::min<std::int64_t>(n, 4);
    if (stub_buffer < 0) stub_buffer = int(i);
  }
  if (stub_buffer < 0) return {};
  const auto views = j.find("bufferViews");
  disk.view_count = views != j.end() && views->is_array() ? views->size() : 0;
  if (const auto images = j.find("images"); images != j.end() && images->is_array()) {
    disk.image_view.assign(images->size(), -1);
    for (std::size_t i = 0; i < images->size(); ++i) {
      nlohmann::json& image = (*images)[i];
      if (!image.is_object()) continue;
      const auto view = image.find("bufferView");
      if (view == image.end() || !view->is_number_integer()) continue;
      const std::int64_t v = view->get<std::int64_t>();
      if (v < 0 || std::uint64_t(v) >= disk.view_count || !(*views)[std::size_t(v)].is_object()) continue;
      const auto buffer = (*views)[std::size_t(v)].find("buffer");
      if (buffer == (*views)[std::size_t(v)].end() || !buffer->is_number_integer()) continue;
      const std::int64_t b = buffer->get<std::int64_t>();
      if (b < 0 || std::uint64_t(b) >= disk.buffer.size() || !disk.buffer[std::size_t(b)].file) continue;
      disk.image_view[i] = int(v);
      *view = disk.view_count;  // the stub view below
    }
    if (std::any_of(disk.image_view.begin(), disk.image_view.end(), [](int v) { return v >= 0; }))
      (*views).push_back({{"buffer", stub_buffer}, {"byteOffset", 0}, {"byteLength", 1}});
  }
  try {
    return j.dump();
  } catch (const nlohmann::json::exception&) {
    return {};  // a string nlohmann will not write back: tinygltf gets the file as it is
  }
}

// A GLB of `json` and, with `bin`, a BIN chunk of 4 zero bytes (what StubBuffers left of the
// buffers in it).
std::vector<unsigned char> StubGlb(std::string json, bool bin) {
  while (json.size() % 4) json += ' ';
  std::vector<unsigned char> out = {'g', 'l', 'T', 'F'};
  const auto append = [&](std::uint32_t v) {
    for (int k = 0; k < 4; ++k) out.push_back((unsigned char)((v >> (8 * k)) & 0xff));
  };
  append(2);
  append(std::uint32_t(12 + 8 + json.size() + (bin ? 8 + 4 : 0)));
  append(std::uint32_t(json.size()));
  append(kGlbJson);
  out.insert(out.end(), json.begin(), json.end());
  if (bin) {
    append(4);
    append(kGlbBin);
    out.insert(out.end(), 4, 0);
  }
  return out;
}

// One accessor, bounds-checked against its buffer view and buffer. Its bytes lie in the model's
// buffer, or (a buffer left on disk) were read from its file into `owned`.
struct AccessorView {
  const unsigned char* data = nullptr;  // null only when count is 0
  std::size_t count = 0;
  std::size_t stride = 0;
  int component_type = 0;
  std::vector<unsigned char> owned;
};

class GltfImporter {
 public:
  GltfImporter(const tinygltf::Model& model, SceneBuilder& builder, CapturedImages& images, fs::path base_dir,
               const DiskBuffers* disk)
      : model_(model),
        disk_(disk),
        view_count_(disk ? disk->view_count : model.bufferViews.size()),
        builder_(builder),
        file_(builder.file_name()),
        captured_(images),
        base_dir_(std::move(base_dir)),
        materials_(model.materials.size(), kNone),
        image_ids_(model.images.size(), kNone) {}

  void Run() {
    const auto& scenes = model_.scenes;
    std::vector<int> roots;
    int scene = -1;
    if (model_.defaultScene >= 0) {
      if (std::size_t(model_.defaultScene) >= scenes.size())
        Bad("scene", model_.defaultScene, "the default scene does not exist");
      scene = model_.defaultScene;
    } else if (!scenes.empty()) {
      scene = 0;
    }
    if (scene >= 0) {
      roots = scenes[std::size_t(scene)].nodes;
    } else {
      // No scene: every node that is nobody's child.
      std::vector<char> is_child(model_.nodes.size(), 0);
      for (const auto& n : model_.nodes)
        for (int c : n.children)
          if (c >= 0 && std::size_t(c) < is_child.size()) is_child[std::size_t(c)] = 1;
      for (std::size_t i = 0; i < model_.nodes.size(); ++i)
        if (!is_child[i]) roots.push_back(int(i));
    }
    visited_.assign(model_.nodes.size(), 0);
    for (int root : roots) {
      if (root < 0 || std::size_t(root) >= model_.nodes.size())
        Bad("scene", scene, "node " + std::to_string(root) + " does not exist");
      Visit(root, glm::dmat4(1.0));
    }
    if (skipped_modes_ > 0)
      LogWarn(file_ + ": skipped " + std::to_string(skipped_modes_) +
              " primitive(s) that are not triangles (points or lines)");
    if (skipped_no_position_ > 0)
      LogWarn(file_ + ": skipped " + std::to_string(skipped_no_position_) + " primitive(s) without POSITION");
    if (textured_materials_ > 0)
      LogWarn(file_ + ": only base colour textures are supported; " + std::to_string(textured_materials_) +
              " material(s) reference other textures (metallic-roughness, normal, occlusion or "
              "specular), their factors are used");
    if (!emissive_textured_.empty())
      LogWarn(file_ + ": emissiveTexture is not supported: material " + first_emissive_textured_ +
              (emissive_textured_.size() > 1
                   ? " and " + std::to_string(emissive_textured_.size() - 1) + " more emit"
                   : " emits") +
              " the emissiveFactor uniformly, without the texture's pattern (the lights' VPLs and the "
              "emitters the camera sees alike)");
    if (sourceless_textures_ > 0)
      LogWarn(file_ + ": " + std::to_string(sourceless_textures_) +
              " base colour texture(s) have no PNG or JPEG source (an extension's image format?); their "
              "materials use the baseColorFactor alone");
    if (primitives_without_uv_ > 0)
      LogWarn(file_ + ": " + std::to_string(primitives_without_uv_) +
              " primitive(s) with a base colour texture have no TEXCOORD for it; they read the texel at "
              "texture coordinates (0, 0)");
    if (skinned_ > 0)
      LogWarn(file_ + ": skins and morph targets are ignored; " + std::to_string(skinned_) +
              " mesh instance(s) use the bind pose");
    if (!builder_.scene().camera && saw_orthographic_)
      LogWarn(file_ + ": orthographic cameras are not supported; the scene has no camera");
  }

 private:
  static constexpr std::uint32_t kNone = std::numeric_limits<std::uint32_t>::max();

  // Buffer `buffer` (an existing one) when it stayed on disk, or null.
  const DiskBuffers::Buffer* OnDisk(int buffer) const {
    if (!disk_ || std::size_t(buffer) >= disk_->buffer.size()) return nullptr;
    const DiskBuffers::Buffer& b = disk_->buffer[std::size_t(buffer)];
    return b.file ? &b : nullptr;
  }

  // Checks that bufferView `index` (an existing one) lies inside its buffer: tinygltf passes
  // views on unchecked.
  void CheckView(int index) const {
    const tinygltf::BufferView& bv = model_.bufferViews[std::size_t(index)];
    if (bv.buffer < 0 || std::size_t(bv.buffer) >= model_.buffers.size())
      Bad("bufferView", index, "buffer " + std::to_string(bv.buffer) + " does not exist");
    const DiskBuffers::Buffer* on_disk = OnDisk(bv.buffer);
    const std::uint64_t size = on_disk ? on_disk->length : model_.buffers[std::size_t(bv.buffer)].data.size();
    if (bv.byteOffset > size || bv.byteLength > size - bv.byteOffset)
      Bad("bufferView", index,
          "bytes " + std::to_string(bv.byteOffset) + " + " + std::to_string(bv.byteLength) +
              " run past the end of buffer " + std::to_string(bv.buffer) + " (" + std::to_string(size) +
              " bytes)");
  }

  // `length` bytes from `offset` into bufferView `index` (checked by CheckView; the range within
  // the view by the caller): in the model's buffer, or read from its file into `storage`.
  // Accessors and images both read through this.
  std::span<const unsigned char> ViewRange(int index, std::size_t offset, std::size_t length,
                                           std::vector<unsigned char>& storage) const {
    const tinygltf::BufferView& bv = model_.bufferViews[std::size_t(index)];
    if (const DiskBuffers::Buffer* on_disk = OnDisk(bv.buffer)) {
      on_disk->file->Read(on_disk->offset + bv.byteOffset + offset, length, storage);
      return storage;
    }
    return {model_.buffers[std::size_t(bv.buffer)].data.data() + bv.byteOffset + offset, length};
  }

  [[noreturn]] void Bad(const char* element, std::int64_t index, const std::string& what) const {
    ThrowBadInput(file_ + ": " + element + " " + std::to_string(index) + ": " + what);
  }

  glm::dmat4 LocalMatrix(const tinygltf::Node& n, int index) const {
    for (const auto* v : {&n.matrix, &n.translation, &n.rotation, &n.scale})
      for (double x : *v)
        if (!Finite(x)) Bad("node", index, "non-finite transform");
    if (!n.matrix.empty()) {
      if (n.matrix.size() != 16) Bad("node", index, "matrix needs 16 numbers");
      glm::dmat4 m;
      for (int c = 0; c < 4; ++c)
        for (int r = 0; r < 4; ++r) m[c][r] = n.matrix[std::size_t(c * 4 + r)];  // column-major
      return m;
    }
    glm::dmat4 m(1.0);
    if (!n.translation.empty()) {
      if (n.translation.size() != 3) Bad("node", index, "translation needs 3 numbers");
      m = glm::translate(m, glm::dvec3(n.translation[0], n.translation[1], n.translation[2]));
    }
    if (!n.rotation.empty()) {
      if (n.rotation.size() != 4) Bad("node", index, "rotation needs 4 numbers");
      glm::dquat q(n.rotation[3], n.rotation[0], n.rotation[1], n.rotation[2]);  // glTF stores x, y, z, w
      const double len = glm::length(q);
      if (!(len > 0)) Bad("node", index, "rotation is a zero quaternion");
      m = m * glm::mat4_cast(q / len);
    }
    if (!n.scale.empty()) {
      if (n.scale.size() != 3) Bad("node", index, "scale needs 3 numbers");
      m = glm::scale(m, glm::dvec3(n.scale[0], n.scale[1], n.scale[2]));
    }
    return m;
  }

  // Depth-first, parents before children, children in order (so "the first camera" is well
  // defined), with an explicit stack: a hostile file may chain a million nodes.
  void Visit(int root, const glm::dmat4& root_parent) {
    std::vector<std::pair<int, glm::dmat4>> stack = {{root, root_parent}};
    while (!stack.empty()) {
      const auto [index, parent] = stack.back();
      stack.pop_back();
      // A node has at most one parent (spec 3.5.3): a second visit is a cycle or a shared child.
      if (visited_[std::size_t(index)])
        Bad("node", index, "is reached twice (a cycle or a node with two parents)");
      visited_[std::size_t(index)] = 1;
      const tinygltf::Node& node = model_.nodes[std::size_t(index)];
      const glm::dmat4 world = parent * LocalMatrix(node, index);
      VisitNode(index, node, world);
      for (auto it = node.children.rbegin(); it != node.children.rend(); ++it) {
        if (*it < 0 || std::size_t(*it) >= model_.nodes.size())
          Bad("node", index, "child " + std::to_string(*it) + " does not exist");
        stack.emplace_back(*it, world);
      }
    }
  }

  void VisitNode(int index, const tinygltf::Node& node, const glm::dmat4& world) {
    if (node.mesh >= 0) {
      if (std::size_t(node.mesh) >= model_.meshes.size())
        Bad("node", index, "mesh " + std::to_string(node.mesh) + " does not exist");
      if (node.skin >= 0) ++skinned_;
      AddMesh(node.mesh, world);
    } else if (node.mesh < -1) {
      Bad("node", index, "mesh " + std::to_string(node.mesh) + " does not exist");
    }
    if (node.camera >= 0) {
      if (std::size_t(node.camera) >= model_.cameras.size())
        Bad("node", index, "camera " + std::to_string(node.camera) + " does not exist");
      AddCamera(node.camera, world);
    }
    if (const auto it = node.extensions.find("KHR_lights_punctual"); it != node.extensions.end()) {
      const tinygltf::Value& ext = it->second;
      if (!ext.IsObject() || !ext.Has("light") || !ext.Get("light").IsInt())
        Bad("node", index, "KHR_lights_punctual needs an integer 'light'");
      const int light = ext.Get("light").GetNumberAsInt();
      if (light < 0 || std::size_t(light) >= model_.lights.size())
        Bad("node", index, "KHR_lights_punctual light " + std::to_string(light) + " does not exist");
      AddLight(light, world);
    }
  }

  AccessorView View(int index, const std::string& user) const {
    if (index < 0 || std::size_t(index) >= model_.accessors.size())
      ThrowBadInput(file_ + ": " + user + ": accessor " + std::to_string(index) + " does not exist");
    const tinygltf::Accessor& a = model_.accessors[std::size_t(index)];
    const auto fail = [&](const std::string& what) { Bad("accessor", index, what); };
    if (a.sparse.isSparse)
      ThrowUnsupported(file_ + ": accessor " + std::to_string(index) +
                       ": sparse accessors are not supported");
    const int component = tinygltf::GetComponentSizeInBytes(std::uint32_t(a.componentType));
    const int components = tinygltf::GetNumComponentsInType(std::uint32_t(a.type));
    if (component <= 0 || components <= 0) fail("unknown component type or type");
    const std::size_t element = std::size_t(component) * std::size_t(components);
    AccessorView v;
    v.count = a.count;
    v.component_type = a.componentType;
    v.stride = element;
    if (a.count == 0) return v;
    // Without a bufferView every value is zero unless a sparse part overrides it: there is
    // nothing to import, and the count would be unbounded by any buffer.
    if (a.bufferView < 0)
      ThrowUnsupported(file_ + ": accessor " + std::to_string(index) +
                       ": no bufferView (only sparse accessors may omit it)");
    if (std::size_t(a.bufferView) >= view_count_)
      fail("bufferView " + std::to_string(a.bufferView) + " does not exist");
    const tinygltf::BufferView& bv = model_.bufferViews[std::size_t(a.bufferView)];
    CheckView(a.bufferView);
    if (bv.byteStride != 0) {
      if (bv.byteStride < element) Bad("bufferView", a.bufferView, "byteStride is smaller than one element");
      v.stride = bv.byteStride;
    }
    // byteOffset + (count - 1) * stride + element <= byteLength, by subtraction.
    const std::size_t length = bv.byteLength;
    if (a.byteOffset > length || element > length - a.byteOffset ||
        (a.count - 1) > (length - a.byteOffset - element) / v.stride)
      fail(std::to_string(a.count) + " elements run past the end of bufferView " +
           std::to_string(a.bufferView));
    v.data = ViewRange(a.bufferView, a.byteOffset, (a.count - 1) * v.stride + element, v.owned).data();
    return v;
  }

  // A TEXCOORD_n value: VEC2 of FLOAT, or of normalized UNSIGNED_BYTE / UNSIGNED_SHORT (spec 3.7.2.1).
  static glm::vec2 TexCoord(const AccessorView& v, std::size_t i) {
    const unsigned char* p = v.data + i * v.stride;
    if (v.component_type == TINYGLTF_COMPONENT_TYPE_FLOAT) {
      glm::vec2 uv;
      std::memcpy(&uv, p, sizeof uv);
      return uv;
    }
    if (v.component_type == TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE) return glm::vec2(p[0], p[1]) / 255.0f;
    std::uint16_t c[2];
    std::memcpy(c, p, sizeof c);
    return glm::vec2(c[0], c[1]) / 65535.0f;
  }

  // The texture coordinates of a primitive's textured material, one per vertex (`count` of
  // them), or none when the primitive lacks the TEXCOORD set (counted for a warning).
  void ReadTexCoords(const tinygltf::Primitive& prim, std::uint32_t material, std::size_t count,
                     const std::string& user, std::vector<glm::vec2>& uvs) {
    uvs.clear();
    const auto set = texcoord_of_.find(material);
    if (set == texcoord_of_.end()) return;
    const auto it = prim.attributes.find("TEXCOORD_" + std::to_string(set->second));
    if (it == prim.attributes.end()) {
      ++primitives_without_uv_;
      return;
    }
    const AccessorView tv = View(it->second, user + " " + it->first);
    const tinygltf::Accessor& a = model_.accessors[std::size_t(it->second)];
    if (a.type != TINYGLTF_TYPE_VEC2 || (a.componentType != TINYGLTF_COMPONENT_TYPE_FLOAT &&
                                         a.componentType != TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE &&
                                         a.componentType != TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT))
      Bad("accessor", it->second, it->first + " must be VEC2 of FLOAT, UNSIGNED_BYTE or UNSIGNED_SHORT");
    if (tv.count != count) Bad("accessor", it->second, it->first + " has a different count than POSITION");
    uvs.resize(count);
    for (std::size_t i = 0; i < count; ++i) uvs[i] = TexCoord(tv, i);
  }

  static glm::vec3 Vec3(const AccessorView& v, std::size_t i) {
    glm::vec3 p(0);
    if (v.data) std::memcpy(&p, v.data + i * v.stride, sizeof p);
    return p;
  }

  static std::int64_t Index(const AccessorView& v, std::size_t i) {
    if (!v.data) return 0;
    const unsigned char* p = v.data + i * v.stride;
    switch (v.component_type) {
      case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE:
        return p[0];
      case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: {
        std::uint16_t x;
        std::memcpy(&x, p, 2);
        return x;
      }
      default: {
        std::uint32_t x;
        std::memcpy(&x, p, 4);
        return x;
      }
    }
  }

  void CheckVec3Float(int accessor, const char* attribute) const {
    const tinygltf::Accessor& a = model_.accessors[std::size_t(accessor)];
    if (a.type != TINYGLTF_TYPE_VEC3 || a.componentType != TINYGLTF_COMPONENT_TYPE_FLOAT)
      Bad("accessor", accessor, std::string(attribute) + " must be VEC3 of FLOAT");
  }

  void AddMesh(int mesh_index, const glm::dmat4& world) {
    const tinygltf::Mesh& mesh = model_.meshes[std::size_t(mesh_index)];
    const glm::dmat3 linear(world);
    const glm::dmat3 normal_matrix = glm::inverseTranspose(linear);
    const bool mirrored = glm::determinant(linear) < 0;  // CCW stays the front (spec 3.7.4)
    std::vector<glm::vec3> positions, normals;
    std::vector<glm::vec2> uvs;
    std::vector<std::int64_t> indices;
    for (std::size_t pi = 0; pi < mesh.primitives.size(); ++pi) {
      const tinygltf::Primitive& prim = mesh.primitives[pi];
      const std::string user = "mesh " + std::to_string(mesh_index) + " primitive " + std::to_string(pi);
      const int mode = prim.mode < 0 ? TINYGLTF_MODE_TRIANGLES : prim.mode;
      if (mode != TINYGLTF_MODE_TRIANGLES && mode != TINYGLTF_MODE_TRIANGLE_STRIP &&
          mode != TINYGLTF_MODE_TRIANGLE_FAN) {
        if (mode > TINYGLTF_MODE_TRIANGLE_FAN)
          ThrowBadInput(file_ + ": " + user + ": unknown mode " + std::to_string(mode));
        ++skipped_modes_;
        continue;
      }
      const auto pos = prim.attributes.find("POSITION");
      if (pos == prim.attributes.end()) {
        ++skipped_no_position_;
        continue;
      }
      if (!prim.targets.empty()) ++skinned_;
      const AccessorView pv = View(pos->second, user + " POSITION");
      CheckVec3Float(pos->second, "POSITION");
      positions.resize(pv.count);
      for (std::size_t i = 0; i < pv.count; ++i) {
        const glm::dvec4 p = world * glm::dvec4(glm::dvec3(Vec3(pv, i)), 1.0);
        positions[i] = glm::vec3(ToFloat(p.x), ToFloat(p.y), ToFloat(p.z));
      }
      normals.clear();
      if (const auto nrm = prim.attributes.find("NORMAL"); nrm != prim.attributes.end()) {
        const AccessorView nv = View(nrm->second, user + " NORMAL");
        CheckVec3Float(nrm->second, "NORMAL");
        if (nv.count != pv.count) Bad("accessor", nrm->second, "NORMAL has a different count than POSITION");
        normals.resize(nv.count);
        for (std::size_t i = 0; i < nv.count; ++i) {
          const glm::dvec3 n = normal_matrix * glm::dvec3(Vec3(nv, i));
          normals[i] = glm::vec3(ToFloat(n.x), ToFloat(n.y), ToFloat(n.z));
        }
      }
      indices.clear();
      if (prim.indices >= 0) {
        const AccessorView iv = View(prim.indices, user + " indices");
        const tinygltf::Accessor& a = model_.accessors[std::size_t(prim.indices)];
        if (a.type != TINYGLTF_TYPE_SCALAR || (a.componentType != TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE &&
                                               a.componentType != TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT &&
                                               a.componentType != TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT))
          Bad("accessor", prim.indices,
              "indices must be SCALAR of UNSIGNED_BYTE, UNSIGNED_SHORT or UNSIGNED_INT");
        indices.resize(iv.count);
        for (std::size_t i = 0; i < iv.count; ++i) indices[i] = Index(iv, i);
      } else {
        indices.resize(pv.count);
        for (std::size_t i = 0; i < pv.count; ++i) indices[i] = std::int64_t(i);
      }
      const std::uint32_t material = Material(prim.material, user);
      ReadTexCoords(prim, material, pv.count, user, uvs);
      const std::span<const std::int64_t> none;
      const auto emit = [&](std::int64_t a, std::int64_t b, std::int64_t c) {
        if (mirrored) std::swap(b, c);
        const std::int64_t tri[3] = {a, b, c};
        builder_.CountFaces(1);
        builder_.AddPolygon(tri, normals.empty() ? none : std::span<const std::int64_t>(tri), positions,
                            normals, material, uvs.empty() ? none : std::span<const std::int64_t>(tri), uvs);
      };
      const std::size_t n = indices.size();
      if (mode == TINYGLTF_MODE_TRIANGLES) {
        for (std::size_t i = 0; i + 2 < n; i += 3) emit(indices[i], indices[i + 1], indices[i + 2]);
      } else if (mode == TINYGLTF_MODE_TRIANGLE_STRIP) {
        for (std::size_t i = 0; i + 2 < n; ++i) {
          const std::int64_t a = indices[i], b = indices[i + 1 + i % 2], c = indices[i + 2 - i % 2];
          if (a != b && b != c && a != c) emit(a, b, c);  // repeats join strips; they are not faces
        }
      } else {
        for (std::size_t i = 1; i + 1 < n; ++i) emit(indices[i], indices[i + 1], indices[0]);
      }
    }
  }

  static double Number(const tinygltf::Value& object, const char* key, double fallback) {
    if (!object.IsObject() || !object.Has(key)) return fallback;
    const tinygltf::Value& v = object.Get(key);
    return v.IsNumber() ? v.GetNumberAsDouble() : fallback;
  }

  static bool HasTexture(const tinygltf::Value& object, const char* key) {
    return object.IsObject() && object.Has(key) && object.Get(key).IsObject();
  }

  std::uint32_t Material(int index, const std::string& user) {
    if (index < 0) {
      if (default_material_ == kNone) default_material_ = builder_.AddMaterial("default", DefaultMaterial());
      return default_material_;
    }
    if (std::size_t(index) >= model_.materials.size())
      ThrowBadInput(file_ + ": " + user + ": material " + std::to_string(index) + " does not exist");
    std::uint32_t& slot = materials_[std::size_t(index)];
    if (slot != kNone) return slot;
    const tinygltf::Material& gm = model_.materials[std::size_t(index)];
    const auto& pbr = gm.pbrMetallicRoughness;
    const auto fail = [&](const std::string& what) { Bad("material", index, what); };

    glm::dvec3 base(1.0);
    if (!pbr.baseColorFactor.empty()) {
      if (pbr.baseColorFactor.size() != 4) fail("baseColorFactor needs 4 numbers");
      base = glm::dvec3(pbr.baseColorFactor[0], pbr.baseColorFactor[1], pbr.baseColorFactor[2]);
    }
    glm::dvec3 emissive(0.0);
    if (!gm.emissiveFactor.empty()) {
      if (gm.emissiveFactor.size() != 3) fail("emissiveFactor needs 3 numbers");
      emissive = glm::dvec3(gm.emissiveFactor[0], gm.emissiveFactor[1], gm.emissiveFactor[2]);
    }
    double metallic = pbr.metallicFactor, roughness = pbr.roughnessFactor;
    double f0 = 0.04;  // dielectric reflectance at normal incidence for ior 1.5
    glm::dvec3 specular_color(1.0);
    double specular_weight = 1.0, strength = 1.0;
    bool textured = pbr.metallicRoughnessTexture.index >= 0 || gm.normalTexture.index >= 0 ||
                    gm.occlusionTexture.index >= 0;
    // An emissive texture changes what the scene's lights emit: said apart (below), by name.
    if (gm.emissiveTexture.index >= 0) {
      if (emissive_textured_.empty())
        first_emissive_textured_ =
            gm.name.empty() ? "material " + std::to_string(index) : "'" + gm.name + "'";
      emissive_textured_.push_back(index);
    }
    if (const auto it = gm.extensions.find("KHR_materials_emissive_strength"); it != gm.extensions.end())
      strength = Number(it->second, "emissiveStrength", 1.0);
    if (const auto it = gm.extensions.find("KHR_materials_ior"); it != gm.extensions.end()) {
      const double ior = Number(it->second, "ior", 1.5);
      if (ior >= 1.0) f0 = ((ior - 1) / (ior + 1)) * ((ior - 1) / (ior + 1));
    }
    if (const auto it = gm.extensions.find("KHR_materials_specular"); it != gm.extensions.end()) {
      const tinygltf::Value& ext = it->second;
      specular_weight = Number(ext, "specularFactor", 1.0);
      if (ext.IsObject() && ext.Has("specularColorFactor")) {
        const tinygltf::Value& c = ext.Get("specularColorFactor");
        if (!c.IsArray() || c.ArrayLen() != 3)
          fail("KHR_materials_specular specularColorFactor needs 3 numbers");
        for (int k = 0; k < 3; ++k)
          specular_color[k] = c.Get(k).IsNumber() ? c.Get(k).GetNumberAsDouble() : 1.0;
      }
      textured |= HasTexture(ext, "specularTexture") || HasTexture(ext, "specularColorTexture");
    }
    for (double v : {base.x, base.y, base.z, emissive.x, emissive.y, emissive.z, metallic, roughness, f0,
                     specular_color.x, specular_color.y, specular_color.z, specular_weight, strength})
      if (!Finite(v) || v < 0) fail("factors must be finite and non-negative");
    metallic = std::min(metallic, 1.0);
    roughness = std::min(roughness, 1.0);
    specular_weight = std::min(specular_weight, 1.0);
    if (textured) ++textured_materials_;

    // Metallic-roughness to diffuse + specular (spec appendix B): metals have no diffuse and
    // reflect their base colour; dielectrics reflect f0 (scaled by KHR_materials_specular).
    const glm::dvec3 dielectric_f0 = glm::min(f0 * specular_color, glm::dvec3(1.0)) * specular_weight;
    const glm::dvec3 diffuse = base * (1.0 - metallic);
    const glm::dvec3 specular = glm::mix(dielectric_f0, base, metallic);
    const glm::dvec3 emission = emissive * strength;
    layout::Material m{};
    for (int k = 0; k < 3; ++k) {
      m.diffuse[k] = ToFloat(diffuse[k]);
      m.specular[k] = ToFloat(specular[k]);
      m.emission[k] = ToFloat(emission[k]);
    }
    m.roughness = float(roughness);
    if (std::max({specular.x, specular.y, specular.z}) > 0) m.flags |= layout::kMaterialGlossy;
    if (std::max({emission.x, emission.y, emission.z}) > 0) m.flags |= layout::kMaterialEmissive;
    if (gm.doubleSided) m.flags |= layout::kMaterialDoubleSided;
    slot = builder_.AddMaterial(gm.name.empty() ? "material " + std::to_string(index) : gm.name, m);
    if (pbr.baseColorTexture.index >= 0) BindBaseColor(pbr.baseColorTexture, index, slot);
    return slot;
  }

  // baseColorTexture → the scene's texture store: the image (decoded once however many
  // materials use it), the sampler's wrap modes and magFilter, KHR_texture_transform, and the
  // TEXCOORD set the material's primitives must provide.
  void BindBaseColor(const tinygltf::TextureInfo& info, int material, std::uint32_t scene_material) {
    const auto fail = [&](const std::string& what) {
      Bad("material", material, "baseColorTexture: " + what);
    };
    if (std::size_t(info.index) >= model_.textures.size())
      fail("texture " + std::to_string(info.index) + " does not exist");
    const tinygltf::Texture& tex = model_.textures[std::size_t(info.index)];
    if (tex.source < 0) {
      ++sourceless_textures_;
      return;
    }
    if (std::size_t(tex.source) >= model_.images.size())
      Bad("texture", info.index, "source image " + std::to_string(tex.source) + " does not exist");
    TextureBinding b;
    b.material = scene_material;
    b.slot = TextureSlot::kBaseColor;
    b.sampler = Sampler(tex.sampler, info.index);
    int texcoord = info.texCoord;
    if (const auto it = info.extensions.find("KHR_texture_transform"); it != info.extensions.end()) {
      const tinygltf::Value& ext = it->second;
      auto pair = [&](const char* key, double fallback, double out[2]) {
        out[0] = out[1] = fallback;
        if (!ext.IsObject() || !ext.Has(key)) return;
        const tinygltf::Value& v = ext.Get(key);
        if (!v.IsArray() || v.ArrayLen() != 2 || !v.Get(0).IsNumber() || !v.Get(1).IsNumber())
          fail(std::string("KHR_texture_transform ") + key + " needs 2 numbers");
        out[0] = v.Get(0).GetNumberAsDouble();
        out[1] = v.Get(1).GetNumberAsDouble();
      };
      double offset[2], scale[2];
      pair("offset", 0.0, offset);
      pair("scale", 1.0, scale);
      const double rotation = Number(ext, "rotation", 0.0);
      if (ext.IsObject() && ext.Has("texCoord")) {
        if (!ext.Get("texCoord").IsInt()) fail("KHR_texture_transform texCoord must be an integer");
        texcoord = ext.Get("texCoord").GetNumberAsInt();
      }
      for (double v : {offset[0], offset[1], scale[0], scale[1], rotation})
        if (!Finite(v)) fail("KHR_texture_transform values must be finite");
      // T · R · S of the extension, with R rotating in glTF's uv space (v down): the matrix the
      // extension's own example (the lower-left quadrant, rotated) needs (KhronosGroup/glTF#1563).
      const double c = std::cos(rotation), s = std::sin(rotation);
      b.transform = {ToFloat(c * scale[0]),  ToFloat(s * scale[1]), ToFloat(offset[0]),
                     ToFloat(-s * scale[0]), ToFloat(c * scale[1]), ToFloat(offset[1])};
      for (float v : b.transform)
        if (!std::isfinite(v)) fail("KHR_texture_transform values overflow a float");
    }
    if (texcoord < 0) fail("texCoord " + std::to_string(texcoord) + " is negative");
    b.texture = ImageId(tex.source);
    builder_.scene().textures.Bind(b);
    texcoord_of_[scene_material] = texcoord;
  }

  TextureSampler Sampler(int index, int texture) const {
    TextureSampler out;  // no sampler: repeat, and the filter is the implementation's (bilinear)
    if (index < 0) return out;
    if (std::size_t(index) >= model_.samplers.size())
      Bad("texture", texture, "sampler " + std::to_string(index) + " does not exist");
    const tinygltf::Sampler& s = model_.samplers[std::size_t(index)];
    const auto wrap = [&](int mode, const char* which) {
      switch (mode) {
        case TINYGLTF_TEXTURE_WRAP_REPEAT:
          return TextureWrap::kRepeat;
        case TINYGLTF_TEXTURE_WRAP_CLAMP_TO_EDGE:
          return TextureWrap::kClampToEdge;
        case TINYGLTF_TEXTURE_WRAP_MIRRORED_REPEAT:
          return TextureWrap::kMirroredRepeat;
      }
      Bad("sampler", index, std::string(which) + " " + std::to_string(mode) + " is not a wrap mode");
    };
    out.wrap_s = wrap(s.wrapS, "wrapS");
    out.wrap_t = wrap(s.wrapT, "wrapT");
    out.nearest = s.magFilter == TINYGLTF_TEXTURE_FILTER_NEAREST;
    return out;
  }

  // Image `index` decoded into the texture store (once). Its bytes: a bufferView of a buffer
  // (bounds-checked here), or what tinygltf read for its uri; an external file tinygltf could
  // not read is opened again here so the error names the file and the reason.
  std::uint32_t ImageId(int index) {
    std::uint32_t& id = image_ids_[std::size_t(index)];
    if (id != kNone) return id;
    const tinygltf::Image& image = model_.images[std::size_t(index)];
    const std::string where = file_ + ": image " + std::to_string(index);
    // StubBuffers moved the images of a buffer on disk to its stub view: their own view.
    const int image_view =
        disk_ && std::size_t(index) < disk_->image_view.size() && disk_->image_view[std::size_t(index)] >= 0
            ? disk_->image_view[std::size_t(index)]
            : image.bufferView;
    const bool external = image_view < 0 && !image.uri.empty();
    const fs::path path = external ? base_dir_ / PercentDecode(image.uri) : fs::path();
    const std::string name =
        external ? path.string() + " (" + where + ")"
                 : where + (image.name.empty() ? "" : " " + Quote(image.name)) + " (embedded)";
    std::vector<unsigned char> read;
    std::span<const unsigned char> bytes;
    if (image_view >= 0) {
      if (std::size_t(image_view) >= view_count_)
        ThrowBadInput(where + ": bufferView " + std::to_string(image_view) + " does not exist");
      CheckView(image_view);
      bytes = ViewRange(image_view, 0, model_.bufferViews[std::size_t(image_view)].byteLength, read);
    } else if (std::size_t(index) < captured_.present.size() && captured_.present[std::size_t(index)]) {
      bytes = captured_.bytes[std::size_t(index)];
    } else if (external) {
      try {
        read = ReadWholeFile(path);
      } catch (const Error& e) {
        throw Error(e.code(), where + ": " + e.what());
      }
      bytes = read;
    } else {
      ThrowBadInput(where + ": no image data");
    }
    id = builder_.scene().textures.AddImage(DecodeTextureBytes(bytes, name, TextureEncoding::kSrgb));
    // The encoded bytes are not needed again.
    if (std::size_t(index) < captured_.bytes.size())
      std::vector<unsigned char>().swap(captured_.bytes[std::size_t(index)]);
    return id;
  }

  // Eye, forward (-z) and up (+y) of a node's world frame, as a look-at camera.
  void AddCamera(int index, const glm::dmat4& world) {
    const tinygltf::Camera& c = model_.cameras[std::size_t(index)];
    if (c.type != "perspective") {
      saw_orthographic_ |= c.type == "orthographic";
      return;
    }
    const double yfov = c.perspective.yfov;
    if (!(yfov > 0 && yfov < kPi)) Bad("camera", index, "yfov must be in (0, pi)");
    const glm::dvec3 eye(world[3]);
    const glm::dvec3 forward = -glm::dvec3(world[2]), up = glm::dvec3(world[1]);
    const double fl = glm::length(forward), ul = glm::length(up);
    if (!(fl > 0 && ul > 0 && Finite(fl) && Finite(ul)))
      Bad("camera", index, "the node's transform is singular");
    Camera camera;
    camera.eye = glm::vec3(eye);
    camera.target = glm::vec3(eye + forward / fl);
    camera.up = glm::vec3(up / ul);
    camera.fov_deg = float(yfov * 180.0 / kPi);
    camera.fov_axis = FovAxis::kY;
    builder_.scene().cameras.push_back(camera);
    if (!builder_.scene().camera) builder_.scene().camera = camera;  // the first one is the scene's
  }

  void AddLight(int index, const glm::dmat4& world) {
    const tinygltf::Light& l = model_.lights[std::size_t(index)];
    const auto fail = [&](const std::string& what) { Bad("light", index, what); };
    PunctualLight light;
    if (l.type == "point") {
      light.kind = PunctualKind::kPoint;
    } else if (l.type == "spot") {
      light.kind = PunctualKind::kSpot;
    } else if (l.type == "directional") {
      light.kind = PunctualKind::kDirectional;
    } else {
      fail("unknown type " + Quote(l.type));
    }
    glm::dvec3 color(1.0);
    if (!l.color.empty()) {
      if (l.color.size() != 3) fail("color needs 3 numbers");
      color = glm::dvec3(l.color[0], l.color[1], l.color[2]);
    }
    for (double v : {color.x, color.y, color.z, l.intensity})
      if (!Finite(v) || v < 0) fail("color and intensity must be finite and non-negative");
    const glm::dvec3 intensity = color * l.intensity;
    light.intensity = glm::vec3(ToFloat(intensity.x), ToFloat(intensity.y), ToFloat(intensity.z));
    if (light.kind == PunctualKind::kSpot) {
      const double inner = l.spot.innerConeAngle, outer = l.spot.outerConeAngle;
      if (!(inner >= 0 && inner < outer && outer <= kPi / 2))
        fail("spot cone angles need 0 <= inner < outer <= pi/2");
      light.inner_cone = float(inner);
      light.outer_cone = float(outer);
    }
    const glm::dvec3 position(world[3]);
    const glm::dvec3 direction = -glm::dvec3(world[2]);
    const double len = glm::length(direction);
    if (light.kind != PunctualKind::kPoint && !(len > 0 && Finite(len)))
      fail("the node's transform is singular");
    light.position = glm::vec3(ToFloat(position.x), ToFloat(position.y), ToFloat(position.z));
    if (len > 0 && Finite(len)) light.direction = glm::vec3(direction / len);
    builder_.scene().lights.push_back(light);
  }

  const tinygltf::Model& model_;
  const DiskBuffers* disk_;  // the buffers left on disk, or null
  const std::size_t view_count_;
  SceneBuilder& builder_;
  const std::string file_;
  CapturedImages& captured_;
  const fs::path base_dir_;
  std::vector<std::uint32_t> materials_;      // glTF material → scene material, kNone until used
  std::vector<std::uint32_t> image_ids_;      // glTF image → texture store image, kNone until decoded
  std::map<std::uint32_t, int> texcoord_of_;  // scene material with a base colour texture → its TEXCOORD set
  std::uint32_t default_material_ = kNone;
  std::vector<char> visited_;
  std::uint64_t skipped_modes_ = 0, skipped_no_position_ = 0, textured_materials_ = 0, skinned_ = 0;
  std::vector<int> emissive_textured_;  // glTF material indices with an emissiveTexture
  std::string first_emissive_textured_;
  std::uint64_t sourceless_textures_ = 0, primitives_without_uv_ = 0;
  bool saw_orthographic_ = false;
};

}  // namespace

Scene ImportGltf(const fs::path& path, std::shared_ptr<SceneTriangleFile> triangles) {
  const std::string file = path.string();
  const RandomAccessFile input(path);
  if (input.size() >= std::numeric_limits<unsigned int>::max())
    ThrowUnsupported(file + ": glTF files of 4 GiB or more are not supported");
  std::vector<unsigned char> bytes;
  input.Read(0, std::size_t(std::min<std::uint64_t>(4, input.size())), bytes);
  const bool binary = bytes.size() >= 4 && std::memcmp(bytes.data(), "glTF", 4) == 0;
  std::string ext = path.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return char(std::tolower(c)); });
  if (ext == ".glb" && !binary) ThrowBadInput(file + ": GLB header: not a GLB file (no 'glTF' magic)");
  // The buffers stay on disk where they can (StubBuffers); tinygltf is given the rest.
  const std::string base_dir = path.has_parent_path() ? path.parent_path().string() : std::string(".");
  DiskBuffers disk;
  if (binary) {
    const GlbLayout layout = WalkGlbContainer(input, file);
    input.Read(layout.json_offset, std::size_t(layout.json_length), bytes);
    CheckJsonDepth(bytes.data(), bytes.size(), file);
    // A second chunk must be a BIN chunk tinygltf takes (4-byte aligned, at least 4 bytes);
    // otherwise tinygltf gets the file as it is and says what is wrong with it.
    const bool bin = layout.has_second && layout.second_type == kGlbBin && layout.second_length >= 4 &&
                     layout.second_length % 4 == 0;
    std::string json;
    if (bin || !layout.has_second)
      json = StubBuffers(bytes, bin ? &input : nullptr, layout.second_offset, layout.second_length, base_dir,
                         disk);
    if (!json.empty() && disk.any()) {
      bytes = StubGlb(std::move(json), bin);
    } else {
      disk = DiskBuffers{};
      input.Read(0, std::size_t(input.size()), bytes);
    }
  } else {
    input.Read(0, std::size_t(input.size()), bytes);
    CheckJsonDepth(bytes.data(), bytes.size(), file);
    std::string json = StubBuffers(bytes, nullptr, 0, 0, base_dir, disk);
    if (!json.empty() && disk.any()) {
      bytes.assign(json.begin(), json.end());
    } else {
      disk = DiskBuffers{};
    }
  }

  tinygltf::Model model;
  tinygltf::TinyGLTF loader;
  CapturedImages images;
  loader.SetImageLoader(&CaptureImage, &images);
  loader.SetFsCallbacks(
      {&GltfFileExists, &tinygltf::ExpandFilePath, &GltfReadWholeFile, &tinygltf::WriteWholeFile, nullptr});
  std::string err, warn;
  bool ok = false;
  try {
    if (binary) {
      ok = loader.LoadBinaryFromMemory(&model, &err, &warn, bytes.data(), unsigned(bytes.size()), base_dir);
    } else {
      ok = loader.LoadASCIIFromString(&model, &err, &warn, reinterpret_cast<const char*>(bytes.data()),
                                      unsigned(bytes.size()), base_dir);
    }
  } catch (const Error&) {
    throw;
  } catch (const std::exception& e) {
    ThrowBadInput(file + ": " + e.what());
  }
  if (!ok) ThrowBadInput(file + ": " + OneLine(err.empty() ? "tinygltf could not load the file" : err));
  std::vector<unsigned char>().swap(bytes);  // the model holds copies of the buffers
  if (!warn.empty()) LogWarn(file + ": " + OneLine(warn));

  for (const std::string& required : model.extensionsRequired) {
    const bool known = std::any_of(std::begin(kSupportedRequired), std::end(kSupportedRequired),
                                   [&](const char* s) { return required == s; });
    if (!known) ThrowUnsupported(file + ": extensionsRequired: " + required + " is not supported");
  }

  SceneBuilder builder(file, std::move(triangles));
  GltfImporter(model, builder, images, base_dir, disk.any() ? &disk : nullptr).Run();
  return builder.Finish();
}

}  // namespace ooc::prep::detail
