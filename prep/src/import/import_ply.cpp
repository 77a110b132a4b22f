// Stanford PLY import: ascii, binary_little_endian and binary_big_endian. The `vertex` element
// gives x, y, z (any scalar type, any order) and optionally nx, ny, nz and texture coordinates
// (u, v; s, t; texture_u, texture_v or texture_s, texture_t: kept on every triangle, for a
// texture a scene description binds to the mesh later, e.g. a Mitsuba bitmap); the `face` element's
// list `vertex_indices` (or `vertex_index`) gives polygons, fan-triangulated. Every other
// property and element is read past by its declared type. Header errors name the header line;
// body errors name the element and its index (and the line, in ascii files). Each element's
// count is checked against the bytes left in the file before anything is allocated for it.
#include <algorithm>
#include <bit>
#include <cstring>
#include <glm/vec2.hpp>
#include <glm/vec3.hpp>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include "import_common.h"
#include "ooc/format/error.h"

namespace ooc::prep::detail {
namespace {

enum class PlyType : std::uint8_t { kInt8, kUint8, kInt16, kUint16, kInt32, kUint32, kFloat32, kFloat64 };
enum class PlyFormat { kAscii, kBinaryLittleEndian, kBinaryBigEndian };

bool ParsePlyType(std::string_view s, PlyType* t) {
  struct Name {
    const char* name;
    PlyType type;
  };
  static constexpr Name kNames[] = {
      {"char", PlyType::kInt8},      {"int8", PlyType::kInt8},       {"uchar", PlyType::kUint8},
      {"uint8", PlyType::kUint8},    {"short", PlyType::kInt16},     {"int16", PlyType::kInt16},
      {"ushort", PlyType::kUint16},  {"uint16", PlyType::kUint16},   {"int", PlyType::kInt32},
      {"int32", PlyType::kInt32},    {"uint", PlyType::kUint32},     {"uint32", PlyType::kUint32},
      {"float", PlyType::kFloat32},  {"float32", PlyType::kFloat32}, {"double", PlyType::kFloat64},
      {"float64", PlyType::kFloat64}};
  for (const Name& n : kNames) {
    if (s == n.name) {
      *t = n.type;
      return true;
    }
  }
  return false;
}

std::size_t SizeOf(PlyType t) {
  switch (t) {
    case PlyType::kInt8:
    case PlyType::kUint8:
      return 1;
    case PlyType::kInt16:
    case PlyType::kUint16:
      return 2;
    case PlyType::kInt32:
    case PlyType::kUint32:
    case PlyType::kFloat32:
      return 4;
    case PlyType::kFloat64:
      return 8;
  }
  return 8;
}

bool IsIntegral(PlyType t) { return t != PlyType::kFloat32 && t != PlyType::kFloat64; }

struct PlyProperty {
  std::string name;
  PlyType type = PlyType::kFloat32;  // of the entries, for a list
  bool list = false;
  PlyType count_type = PlyType::kUint8;
  std::uint64_t line = 0;  // header line that declared it
};

struct PlyElement {
  std::string name;
  std::uint64_t count = 0;
  std::uint64_t line = 0;  // header line that declared it
  std::vector<PlyProperty> properties;
};

struct PlyHeader {
  PlyFormat format = PlyFormat::kAscii;
  std::vector<PlyElement> elements;
};

std::string HeaderAt(const BufferedFile& f, std::uint64_t line) {
  return f.name() + ":" + std::to_string(line) + ": ";
}

PlyHeader ReadHeader(BufferedFile& file) {
  constexpr std::size_t kMaxHeaderLine = 1 << 16;
  std::string line;
  if (!file.ReadLine(&line, kMaxHeaderLine) || TrimBlanks(line) != "ply")
    ThrowBadInput(HeaderAt(file, 1) + "not a PLY file (the first line must be 'ply')");
  PlyHeader header;
  bool have_format = false;
  for (;;) {
    if (!file.ReadLine(&line, kMaxHeaderLine))
      ThrowBadInput(HeaderAt(file, file.line_number()) + "the header has no end_header");
    const std::string at = HeaderAt(file, file.line_number());
    Tokenizer tok(line);
    std::string_view key;
    if (!tok.Next(&key)) continue;
    if (key == "comment" || key == "obj_info") continue;
    if (key == "end_header") break;
    if (key == "format") {
      std::string_view name, version;
      if (!tok.Next(&name) || !tok.Next(&version)) ThrowBadInput(at + "format needs a name and a version");
      if (name == "ascii") {
        header.format = PlyFormat::kAscii;
      } else if (name == "binary_little_endian") {
        header.format = PlyFormat::kBinaryLittleEndian;
      } else if (name == "binary_big_endian") {
        header.format = PlyFormat::kBinaryBigEndian;
      } else {
        ThrowBadInput(at + "unknown format " + Quote(name));
      }
      if (version != "1.0" && version != "1")
        ThrowUnsupported(at + "PLY version " + Quote(version) + " (expected 1.0)");
      have_format = true;
    } else if (key == "element") {
      std::string_view name, count;
      PlyElement e;
      std::int64_t n = -1;
      if (!tok.Next(&name) || !tok.Next(&count) || !ParseInt64(count, &n) || n < 0)
        ThrowBadInput(at + "element needs a name and a non-negative count");
      e.name = std::string(name);
      e.count = std::uint64_t(n);
      e.line = file.line_number();
      for (const PlyElement& other : header.elements)
        if (other.name == e.name) ThrowBadInput(at + "element " + Quote(name) + " declared twice");
      header.elements.push_back(std::move(e));
    } else if (key == "property") {
      if (header.elements.empty()) ThrowBadInput(at + "property before any element");
      PlyProperty p;
      std::string_view t0, t1, t2, name;
      if (!tok.Next(&t0)) ThrowBadInput(at + "property needs a type and a name");
      if (t0 == "list") {
        if (!tok.Next(&t1) || !tok.Next(&t2) || !tok.Next(&name))
          ThrowBadInput(at + "property list needs a count type, an entry type and a name");
        if (!ParsePlyType(t1, &p.count_type)) ThrowBadInput(at + "unknown type " + Quote(t1));
        if (!ParsePlyType(t2, &p.type)) ThrowBadInput(at + "unknown type " + Quote(t2));
        if (!IsIntegral(p.count_type))
          ThrowBadInput(at + "list count type must be an integer type, not " + Quote(t1));
        p.list = true;
      } else {
        if (!tok.Next(&name)) ThrowBadInput(at + "property needs a type and a name");
        if (!ParsePlyType(t0, &p.type)) ThrowBadInput(at + "unknown type " + Quote(t0));
      }
      p.name = std::string(name);
      p.line = file.line_number();
      header.elements.back().properties.push_back(std::move(p));
    } else {
      ThrowBadInput(at + "unknown header keyword " + Quote(key));
    }
  }
  if (!have_format) ThrowBadInput(HeaderAt(file, file.line_number()) + "the header has no format line");

  // A count the file cannot hold is a lie: reject it before allocating anything for it.
  std::uint64_t need = 0;
  const std::uint64_t remaining = file.remaining();
  for (const PlyElement& e : header.elements) {
    std::uint64_t min_bytes = 0;
    for (const PlyProperty& p : e.properties) {
      if (header.format == PlyFormat::kAscii) {
        min_bytes += 2;  // one digit and a separator
      } else {
        min_bytes += SizeOf(p.list ? p.count_type : p.type);
      }
    }
    if (header.format == PlyFormat::kAscii && min_bytes > 0) min_bytes -= 1;  // the last needs no separator
    if (min_bytes == 0 || e.count == 0) continue;
    if (e.count > (remaining - need) / min_bytes) {
      ThrowBadInput(HeaderAt(file, e.line) + "element " + Quote(e.name) + " declares " +
                    std::to_string(e.count) + " entries of at least " + std::to_string(min_bytes) +
                    " bytes, but only " + std::to_string(remaining - need) + " bytes are left in the file");
    }
    need += e.count * min_bytes;
  }
  return header;
}

// Reads the values of the body, in file order, with error messages that name the element.
class PlyBody {
 public:
  PlyBody(BufferedFile& file, PlyFormat format)
      : file_(file),
        format_(format),
        swap_(format == PlyFormat::kBinaryBigEndian ? std::endian::native == std::endian::little
                                                    : std::endian::native == std::endian::big) {}

  void Begin(const std::string& element, std::uint64_t index) {
    element_ = &element;
    index_ = index;
  }

  double Read(PlyType type) {
    if (format_ == PlyFormat::kAscii) return ReadAscii(type);
    unsigned char b[8];
    const std::size_t n = SizeOf(type);
    if (!file_.ReadBytes(b, n)) Fail("unexpected end of file");
    if (swap_) std::reverse(b, b + n);
    switch (type) {
      case PlyType::kInt8:
        return double(std::int8_t(b[0]));
      case PlyType::kUint8:
        return double(b[0]);
      case PlyType::kInt16:
        return double(Load<std::int16_t>(b));
      case PlyType::kUint16:
        return double(Load<std::uint16_t>(b));
      case PlyType::kInt32:
        return double(Load<std::int32_t>(b));
      case PlyType::kUint32:
        return double(Load<std::uint32_t>(b));
      case PlyType::kFloat32:
        return double(Load<float>(b));
      case PlyType::kFloat64:
        return Load<double>(b);
    }
    return 0;
  }

  // A list's entry count. In a binary file it must fit in the bytes left (an ascii list just
  // ends at the end of the file: entries are stored only as they are read).
  std::uint64_t ReadListCount(const PlyProperty& p) {
    const double n = Read(p.count_type);
    if (n < 0) Fail("negative list length " + std::to_string(std::int64_t(n)));
    const std::uint64_t count = std::uint64_t(n);
    if (format_ != PlyFormat::kAscii && count > file_.remaining() / SizeOf(p.type))
      Fail("list of " + std::to_string(count) + " entries runs past the end of the file");
    return count;
  }

  [[noreturn]] void Fail(const std::string& what) const {
    std::string where = file_.name() + ":";
    if (format_ == PlyFormat::kAscii && !at_end_) where += std::to_string(file_.line_number()) + ":";
    ThrowBadInput(where + " " + *element_ + " " + std::to_string(index_) + ": " + what);
  }

 private:
  template <typename T>
  static T Load(const unsigned char* b) {
    T v;
    std::memcpy(&v, b, sizeof v);
    return v;
  }

  double ReadAscii(PlyType type) {
    std::string_view t;
    while (!tokens_.Next(&t)) {
      if (!file_.ReadLine(&line_)) {
        at_end_ = true;
        Fail("unexpected end of file");
      }
      tokens_ = Tokenizer(line_);
    }
    if (IsIntegral(type)) {
      std::int64_t v;
      if (!ParseInt64(t, &v)) Fail("bad integer " + Quote(t));
      return double(v);
    }
    float v;
    if (!ParseFloat(t, &v)) Fail("bad number " + Quote(t));
    return double(v);
  }

  BufferedFile& file_;
  PlyFormat format_;
  bool swap_;
  const std::string* element_ = nullptr;
  std::uint64_t index_ = 0;
  std::string line_;
  Tokenizer tokens_{std::string_view()};
  bool at_end_ = false;
};

int FindScalar(const PlyElement& e, std::string_view name, const BufferedFile& file) {
  for (std::size_t i = 0; i < e.properties.size(); ++i) {
    if (e.properties[i].name != name) continue;
    if (e.properties[i].list)
      ThrowBadInput(HeaderAt(file, e.properties[i].line) + "vertex property " + Quote(name) + " is a list");
    return int(i);
  }
  return -1;
}

// The least bytes a binary body holds: every scalar and list count, and no list entries; exact
// where no property is a list (`exact`). Saturates at 2^64-1 (a hostile count).
std::uint64_t LeastBodyBytes(const PlyHeader& h, bool* exact) {
  constexpr std::uint64_t kMax = ~std::uint64_t(0);
  std::uint64_t total = 0;
  *exact = true;
  for (const PlyElement& e : h.elements) {
    std::uint64_t per = 0;
    for (const PlyProperty& p : e.properties) {
      per += SizeOf(p.list ? p.count_type : p.type);
      if (p.list) *exact = false;
    }
    if (per && e.count > (kMax - total) / per) return kMax;
    total += e.count * per;
  }
  return total;
}

// A binary body's sizes must add up to the file's: a type declared wider than its data, or bytes
// after the last element, would otherwise import garbage or pass unnoticed.
void CheckBinarySizeBefore(const PlyHeader& h, const BufferedFile& file) {
  bool exact = false;
  const std::uint64_t body = LeastBodyBytes(h, &exact);
  const std::uint64_t start = file.offset();
  const std::uint64_t need = body > ~std::uint64_t(0) - start ? ~std::uint64_t(0) : start + body;
  if (need > file.size() || (exact && need != file.size()))
    ThrowBadInput(file.name() + ": binary PLY: the header (" + std::to_string(start) +
                  " bytes) and its elements need " + (exact ? "" : "at least ") + std::to_string(need) +
                  " bytes, but the file has " + std::to_string(file.size()));
}

void CheckBinarySizeAfter(const BufferedFile& file) {
  if (file.offset() != file.size())
    ThrowBadInput(file.name() + ": binary PLY: the elements end at byte " + std::to_string(file.offset()) +
                  ", but the file has " + std::to_string(file.size()) + " bytes (" +
                  std::to_string(file.size() - file.offset()) + " trailing)");
}

}  // namespace

void ReadPly(const std::filesystem::path& path, SceneBuilder& builder) {
  BufferedFile file(path);
  const PlyHeader header = ReadHeader(file);
  PlyBody body(file, header.format);
  const bool binary = header.format != PlyFormat::kAscii;
  if (binary) CheckBinarySizeBefore(header, file);

  std::vector<glm::vec3> positions, normals;
  std::vector<glm::vec2> uvs;
  bool have_vertices = false, have_normals = false, have_uvs = false;
  // Faces that come before the vertex element wait here until the vertices are known.
  std::vector<std::int64_t> deferred_index;
  std::vector<std::uint64_t> deferred_start;
  std::vector<std::int64_t> polygon;
  std::vector<double> values;
  const std::optional<std::uint32_t> material_override = builder.material_override();
  const std::uint32_t material =
      material_override ? *material_override : builder.AddMaterial("default", DefaultMaterial());

  for (const PlyElement& e : header.elements) {
    if (e.properties.empty()) continue;  // nothing to read, however large the count
    values.resize(e.properties.size());
    if (e.name == "vertex") {
      const int x = FindScalar(e, "x", file), y = FindScalar(e, "y", file), z = FindScalar(e, "z", file);
      if (x < 0 || y < 0 || z < 0)
        ThrowBadInput(HeaderAt(file, e.line) + "element 'vertex' needs properties x, y and z");
      const int nx = FindScalar(e, "nx", file), ny = FindScalar(e, "ny", file),
                nz = FindScalar(e, "nz", file);
      have_normals = nx >= 0 && ny >= 0 && nz >= 0;
      int tu = -1, tv = -1;
      for (const auto& [a, b] : {std::pair{"u", "v"}, std::pair{"s", "t"},
                                 std::pair{"texture_u", "texture_v"}, std::pair{"texture_s", "texture_t"}}) {
        if (tu >= 0) break;
        tu = FindScalar(e, a, file);
        tv = FindScalar(e, b, file);
        if (tu < 0 || tv < 0) tu = tv = -1;
      }
      have_uvs = tu >= 0;
      positions.reserve(e.count);
      if (have_normals) normals.reserve(e.count);
      if (have_uvs) uvs.reserve(e.count);
      for (std::uint64_t i = 0; i < e.count; ++i) {
        body.Begin(e.name, i);
        for (std::size_t k = 0; k < e.properties.size(); ++k) {
          const PlyProperty& p = e.properties[k];
          if (p.list) {
            const std::uint64_t n = body.ReadListCount(p);
            for (std::uint64_t j = 0; j < n; ++j) body.Read(p.type);
          } else {
            values[k] = body.Read(p.type);
          }
        }
        positions.emplace_back(ToFloat(values[x]), ToFloat(values[y]), ToFloat(values[z]));
        if (have_normals) normals.emplace_back(ToFloat(values[nx]), ToFloat(values[ny]), ToFloat(values[nz]));
        if (have_uvs) uvs.emplace_back(ToFloat(values[tu]), ToFloat(values[tv]));
      }
      have_vertices = true;
    } else if (e.name == "face") {
      int list = -1;
      for (std::size_t k = 0; k < e.properties.size() && list < 0; ++k) {
        const PlyProperty& p = e.properties[k];
        if (p.name == "vertex_indices" || p.name == "vertex_index") list = int(k);
      }
      if (list < 0 || !e.properties[list].list)
        ThrowBadInput(HeaderAt(file, e.line) + "element 'face' needs a list property vertex_indices");
      if (!IsIntegral(e.properties[list].type))
        ThrowBadInput(HeaderAt(file, e.properties[list].line) +
                      "vertex_indices must have an integer entry type");
      // A triangle a face, in memory (a hint, nothing when streamed); the header's count is
      // untrusted, so at most one a 4 bytes left in the file (the least a face takes).
      builder.Reserve(builder.triangle_count() + std::min<std::uint64_t>(e.count, file.remaining() / 4));
      for (std::uint64_t i = 0; i < e.count; ++i) {
        body.Begin(e.name, i);
        for (std::size_t k = 0; k < e.properties.size(); ++k) {
          const PlyProperty& p = e.properties[k];
          if (!p.list) {
            body.Read(p.type);
            continue;
          }
          const std::uint64_t n = body.ReadListCount(p);
          if (int(k) != list) {
            for (std::uint64_t j = 0; j < n; ++j) body.Read(p.type);
            continue;
          }
          polygon.clear();
          for (std::uint64_t j = 0; j < n; ++j) polygon.push_back(std::int64_t(body.Read(p.type)));
        }
        builder.CountFaces(1);
        if (have_vertices) {
          builder.AddPolygon(
              polygon,
              have_normals ? std::span<const std::int64_t>(polygon) : std::span<const std::int64_t>(),
              positions, normals, material,
              have_uvs ? std::span<const std::int64_t>(polygon) : std::span<const std::int64_t>(), uvs);
        } else {
          deferred_start.push_back(deferred_index.size());
          deferred_index.insert(deferred_index.end(), polygon.begin(), polygon.end());
        }
      }
    } else {
      for (std::uint64_t i = 0; i < e.count; ++i) {
        body.Begin(e.name, i);
        for (const PlyProperty& p : e.properties) {
          const std::uint64_t n = p.list ? body.ReadListCount(p) : 1;
          for (std::uint64_t j = 0; j < n; ++j) body.Read(p.type);
        }
      }
    }
  }
  if (binary) CheckBinarySizeAfter(file);
  deferred_start.push_back(deferred_index.size());
  for (std::size_t f = 0; f + 1 < deferred_start.size(); ++f) {
    const std::span<const std::int64_t> poly(deferred_index.data() + deferred_start[f],
                                             deferred_start[f + 1] - deferred_start[f]);
    builder.AddPolygon(poly, have_normals ? poly : std::span<const std::int64_t>(), positions, normals,
                       material, have_uvs ? poly : std::span<const std::int64_t>(), uvs);
  }
}

Scene ImportPly(const std::filesystem::path& path, std::shared_ptr<SceneTriangleFile> triangles) {
  SceneBuilder builder(path.string(), std::move(triangles));
  ReadPly(path, builder);
  return builder.Finish();
}

}  // namespace ooc::prep::detail
