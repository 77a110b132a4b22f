// Wavefront OBJ + MTL import: v, vn, vt, f (fan-triangulated; a, a/b, a//c, a/b/c; negative
// indices relative to the vertices read so far), usemtl, mtllib (relative to the OBJ). Other
// statements that carry no surface (o, g, s, l, ...) are skipped.
//
// MTL → layout::Material: Kd → diffuse, Ke → emission (kMaterialEmissive when > 0), Ks →
// specular (kMaterialGlossy when > 0), Ns → roughness, map_Kd → the base colour texture
// (texture_store.h; PNG or JPEG, sRGB, relative to the MTL file, multiplied by Kd as the MTL
// spec says), with its -o / -s options: the texture coordinates are vt × s + o, and OBJ's v
// points up, so image space is (u', 1 - v'). Other map_Kd options are skipped with their values. Ns is a
// Phong exponent; the Beckmann width with the same highlight is alpha = sqrt(2 / (Ns + 2)) (Walter et al.
// 2007, eq. 33), and Scene stores the perceptual roughness of glTF (alpha = roughness²), so roughness = (2 /
// (Ns + 2))^(1/4): Ns 0 → 1, Ns 10 → 0.64, Ns 100 → 0.375, Ns 1000 → 0.211.
#include <algorithm>
#include <array>
#include <cmath>
#include <glm/vec3.hpp>
#include <limits>
#include <optional>
#include <string>
#include <unordered_map>
#include <vector>

#include "import_common.h"
#include "ooc/format/error.h"
#include "ooc/format/log.h"
#include "ooc/prep/import/texture_store.h"

namespace ooc::prep::detail {
namespace {

namespace fs = std::filesystem;

constexpr std::int64_t kNoNormal = -1;                                        // corner has no vn
constexpr std::int64_t kBadIndex = std::numeric_limits<std::int64_t>::max();  // names nothing
constexpr std::uint32_t kNoSlot = std::numeric_limits<std::uint32_t>::max();  // no usemtl yet

std::string At(const BufferedFile& f) { return f.name() + ":" + std::to_string(f.line_number()) + ": "; }

// Cuts a comment: '#' at the start of the line or after a blank.
std::string_view StripComment(std::string_view line) {
  for (std::size_t i = 0; i < line.size(); ++i) {
    if (line[i] == '#' && (i == 0 || line[i - 1] == ' ' || line[i - 1] == '\t')) return line.substr(0, i);
  }
  return line;
}

// Reads the next logical line (joining "\"-continued lines); false at the end of the file.
bool NextStatement(BufferedFile& file, std::string* line, std::string* scratch) {
  if (!file.ReadLine(line)) return false;
  while (!line->empty() && line->back() == '\\') {
    line->pop_back();
    if (!file.ReadLine(scratch)) break;
    *line += ' ';
    *line += *scratch;
  }
  return true;
}

glm::vec3 ParseVec3(Tokenizer& tok, const BufferedFile& f, std::string_view keyword) {
  glm::vec3 v;
  for (int k = 0; k < 3; ++k) {
    std::string_view t;
    if (!tok.Next(&t)) ThrowBadInput(At(f) + std::string(keyword) + " needs 3 numbers");
    if (!ParseFloat(t, &v[k]))
      ThrowBadInput(At(f) + "bad number " + Quote(t) + " in " + std::string(keyword));
  }
  return v;
}

// "vt u [v [w]]": v defaults to 0, w is ignored.
glm::vec2 ParseTexCoord(Tokenizer& tok, const BufferedFile& f) {
  glm::vec2 uv(0.0f);
  std::string_view t;
  if (!tok.Next(&t)) ThrowBadInput(At(f) + "vt needs 1 to 3 numbers");
  for (int k = 0; k < 2; ++k) {
    if (k == 1 && !tok.Next(&t)) break;
    if (!ParseFloat(t, &uv[k])) ThrowBadInput(At(f) + "bad number " + Quote(t) + " in vt");
  }
  return uv;
}

// ---------------------------------------------------------------------------------------------
// MTL

// A map_Kd statement: the image file and the texture-coordinate transform of its -o / -s.
struct MtlMap {
  fs::path file;
  std::string where;  // "scene.mtl:12: " for messages
  std::array<float, 6> transform = kIdentityUvTransform;
};

struct MtlEntry {
  glm::vec3 kd{0.8f}, ke{0.0f}, ks{0.0f};
  float ns = 0.0f;
  std::optional<MtlMap> map_kd;
};

// Values each option of a texture map statement takes (MTL spec; -o, -s and -t take 1 to 3).
int MapOptionValues(std::string_view option) {
  if (option == "-blendu" || option == "-blendv" || option == "-boost" || option == "-cc" ||
      option == "-clamp" || option == "-imfchan" || option == "-texres" || option == "-bm" ||
      option == "-type")
    return 1;
  if (option == "-mm") return 2;
  return -1;  // -o, -s, -t: 1 to 3 numbers; others: unknown
}

// "map_Kd [options] file": the options we apply (-o, -s) and the file name (the rest of the
// line, so names with blanks work), relative to the MTL's folder.
MtlMap ParseMapKd(Tokenizer& tok, const BufferedFile& f, const fs::path& mtl_dir) {
  MtlMap map;
  map.where = At(f);
  float offset[3] = {0, 0, 0}, scale[3] = {1, 1, 1};
  for (;;) {
    Tokenizer peek = tok;
    std::string_view option;
    if (!peek.Next(&option) || option.size() < 2 || option[0] != '-' ||
        (option[1] >= '0' && option[1] <= '9') || option[1] == '.')
      break;
    tok = peek;
    if (option == "-o" || option == "-s" || option == "-t") {
      float values[3];
      int n = 0;
      for (; n < 3; ++n) {
        Tokenizer next = tok;
        std::string_view t;
        if (!next.Next(&t) || !ParseFloat(t, &values[n])) break;
        tok = next;
      }
      if (n == 0) ThrowBadInput(At(f) + "map_Kd " + std::string(option) + " needs 1 to 3 numbers");
      for (int k = 0; k < n; ++k)
        if (!std::isfinite(values[k]))
          ThrowBadInput(At(f) + "map_Kd " + std::string(option) + " values must be finite");
      float* dst = option == "-o" ? offset : option == "-s" ? scale : nullptr;
      for (int k = 0; dst && k < n; ++k) dst[k] = values[k];
      continue;
    }
    const int values = MapOptionValues(option);
    if (values < 0) ThrowBadInput(At(f) + "map_Kd: unknown option " + Quote(option));
    for (int k = 0; k < values; ++k) {
      std::string_view t;
      if (!tok.Next(&t)) ThrowBadInput(At(f) + "map_Kd " + std::string(option) + " needs a value");
    }
  }
  const std::string_view name = tok.Rest();
  if (name.empty()) ThrowBadInput(At(f) + "map_Kd needs a file name");
  map.file = mtl_dir / std::string(name);
  // (u, v) → (s_u u + o_u, 1 - (s_v v + o_v)): image space has v down, OBJ has it up.
  map.transform = {scale[0], 0, offset[0], 0, -scale[1], 1 - offset[1]};
  return map;
}

// "Kd r g b" or "Kd r" (grey). Colours must be finite and non-negative (they scale radiance).
bool ParseColor(Tokenizer& tok, const BufferedFile& f, std::string_view keyword, glm::vec3* color) {
  std::string_view t[4];
  int count = 0;
  while (count < 4 && tok.Next(&t[count])) ++count;
  if (count >= 1 && (t[0] == "spectral" || t[0] == "xyz")) return false;
  if (count != 1 && count != 3)
    ThrowBadInput(At(f) + std::string(keyword) + " needs 1 or 3 numbers, got " +
                  (count == 4 ? "more" : std::to_string(count)));
  for (int k = 0; k < count; ++k) {
    float v;
    if (!ParseFloat(t[k], &v))
      ThrowBadInput(At(f) + "bad number " + Quote(t[k]) + " in " + std::string(keyword));
    if (!std::isfinite(v) || v < 0)
      ThrowBadInput(At(f) + std::string(keyword) + " must be finite and non-negative, got " + Quote(t[k]));
    (*color)[k] = v;
  }
  if (count == 1) *color = glm::vec3((*color)[0]);
  return true;
}

// Parses one material library into `library` (later definitions of a name replace earlier ones).
// A library that cannot be opened is a warning (the OBJ still imports); one that is there but not
// a regular file (a FIFO, a device) and malformed content throw.
void LoadMtl(const fs::path& path, const std::string& obj_where,
             std::unordered_map<std::string, MtlEntry>* library) {
  std::optional<BufferedFile> opened;
  try {
    opened.emplace(path);
  } catch (const Error& e) {
    std::error_code ec;
    if (fs::exists(path, ec) && !fs::is_regular_file(path, ec)) throw;
    LogWarn(obj_where + "material library: " + e.what() + "; its materials become the default material");
    return;
  }
  BufferedFile& file = *opened;
  std::string line, scratch;
  MtlEntry* current = nullptr;
  bool warned_texture = false, warned_spectral = false, warned_emissive = false;
  std::string current_name;
  while (NextStatement(file, &line, &scratch)) {
    Tokenizer tok(StripComment(line));
    std::string_view key;
    if (!tok.Next(&key)) continue;
    if (key == "newmtl") {
      const std::string name(tok.Rest());
      if (name.empty()) ThrowBadInput(At(file) + "newmtl needs a name");
      current = &(*library)[name];
      *current = MtlEntry{};
      current_name = name;
      continue;
    }
    const bool color = key == "Kd" || key == "Ke" || key == "Ks";
    if (color || key == "Ns") {
      if (!current) ThrowBadInput(At(file) + std::string(key) + " before any newmtl");
      if (key == "Ns") {
        std::string_view t;
        float ns;
        if (!tok.Next(&t) || !ParseFloat(t, &ns) || !std::isfinite(ns))
          ThrowBadInput(At(file) + "Ns needs one finite number");
        current->ns = std::max(ns, 0.0f);
        continue;
      }
      glm::vec3* dst = key == "Kd" ? &current->kd : key == "Ke" ? &current->ke : &current->ks;
      if (!ParseColor(tok, file, key, dst) && !warned_spectral) {
        warned_spectral = true;
        LogWarn(At(file) + std::string(key) +
                " spectral/xyz colours are not supported; the colour is ignored");
      }
      continue;
    }
    if (key == "map_Kd") {
      if (!current) ThrowBadInput(At(file) + "map_Kd before any newmtl");
      current->map_kd = ParseMapKd(tok, file, path.parent_path());
      continue;
    }
    if (key == "map_Ke" && !warned_emissive) {
      // Emissive textures are not simulated (docs: README "Textures"): said apart from the other
      // maps, since it changes what the scene's lights emit.
      warned_emissive = true;
      LogWarn(At(file) + "map_Ke (an emissive texture) is not supported: " +
              (current ? "material '" + current_name + "'" : std::string("the material")) +
              " emits its Ke uniformly, without the texture's pattern");
      continue;
    }
    const bool texture = key.substr(0, 4) == "map_" || key == "bump" || key == "disp" || key == "decal" ||
                         key == "refl" || key == "norm";
    if (texture && !warned_texture) {
      warned_texture = true;
      LogWarn(At(file) + "only map_Kd textures are supported; " + std::string(key) +
              " and other maps are ignored, their material factors are used");
    }
    // Ka, Tf, Ni, d, Tr, illum, sharpness, PBR extensions (Pr, Pm, ...): no effect here.
  }
}

layout::Material ToMaterial(const MtlEntry& e) {
  layout::Material m{};
  for (int k = 0; k < 3; ++k) {
    m.diffuse[k] = e.kd[k];
    m.specular[k] = e.ks[k];
    m.emission[k] = e.ke[k];
  }
  // See the top of the file: perceptual roughness from the Phong exponent.
  m.roughness = float(std::pow(2.0 / (double(e.ns) + 2.0), 0.25));
  if (std::max({e.ks.x, e.ks.y, e.ks.z}) > 0) m.flags |= layout::kMaterialGlossy;
  if (std::max({e.ke.x, e.ke.y, e.ke.z}) > 0) m.flags |= layout::kMaterialEmissive;
  return m;
}

// ---------------------------------------------------------------------------------------------
// OBJ

// Resolves an OBJ index (1-based, or negative = relative to the `count` elements read so far).
// Positive indices may name elements defined later; they are range-checked at the end.
std::int64_t ResolveIndex(std::int64_t v, std::uint64_t count) {
  if (v > 0) return v - 1;
  if (v < 0 && std::uint64_t(-(v + 1)) < count) return std::int64_t(count) + v;
  return kBadIndex;  // 0, or before the first element
}

struct MaterialSlot {
  std::string name;
  std::uint64_t line;  // of the first usemtl naming it
  bool used = false;
};

// Parses the corners of one "f" statement (a | a/b | a//c | a/b/c) into absolute indices
// (ResolveIndex against the vertices read so far); returns whether any corner names a normal,
// and sets *has_uvs to whether any names texture coordinates.
bool ParseFace(Tokenizer& tok, const BufferedFile& file, std::uint64_t position_count,
               std::uint64_t normal_count, std::uint64_t uv_count, std::vector<std::int64_t>* corner_position,
               std::vector<std::int64_t>* corner_normal, std::vector<std::int64_t>* corner_uv,
               bool* has_uvs) {
  corner_position->clear();
  corner_normal->clear();
  corner_uv->clear();
  bool has_normals = false;
  *has_uvs = false;
  std::string_view corner;
  while (tok.Next(&corner)) {
    std::string_view part[3], rest = corner;
    int parts = 0;
    bool too_many = false;
    for (;;) {
      if (parts == 3) {
        too_many = true;
        break;
      }
      const std::size_t slash = rest.find('/');
      part[parts++] = rest.substr(0, slash);
      if (slash == std::string_view::npos) break;
      rest = rest.substr(slash + 1);
    }
    std::int64_t v = 0, vt = 0, vn = 0;
    const bool ok = !too_many && ParseInt64(part[0], &v) && (part[1].empty() || ParseInt64(part[1], &vt)) &&
                    (parts < 3 || ParseInt64(part[2], &vn));
    if (!ok)
      ThrowBadInput(At(file) + "bad face vertex " + Quote(corner) + " (expected v, v/vt, v//vn or v/vt/vn)");
    corner_position->push_back(ResolveIndex(v, position_count));
    corner_normal->push_back(parts == 3 ? ResolveIndex(vn, normal_count) : kNoNormal);
    has_normals |= parts == 3;
    corner_uv->push_back(parts >= 2 && !part[1].empty() ? ResolveIndex(vt, uv_count) : kNoNormal);
    *has_uvs |= parts >= 2 && !part[1].empty();
    if (corner_position->size() == std::numeric_limits<std::uint32_t>::max())
      ThrowBadInput(At(file) + "face with more than 2^32 - 2 vertices");
  }
  if (corner_position->empty()) ThrowBadInput(At(file) + "f needs vertices");
  return has_normals;
}

bool IsSkippedStatement(std::string_view key) {
  return key == "o" || key == "g" || key == "s" || key == "l" || key == "p" || key == "vp" || key == "mg" ||
         key == "usemap" || key == "maplib" || key == "lod" || key == "shadow_obj" || key == "trace_obj" ||
         key == "bevel" || key == "c_interp" || key == "d_interp" || key == "cstype" || key == "deg" ||
         key == "bmat" || key == "step" || key == "curv" || key == "curv2" || key == "surf" ||
         key == "parm" || key == "trim" || key == "hole" || key == "scrv" || key == "sp" || key == "end" ||
         key == "con" || key == "ctech" || key == "stech";
}

}  // namespace

// Two passes over the file, so that no face is ever held (the triangles stream out as they
// are made). Pass 1 reads the vertex arrays, the material statements and which slots faces
// use: a face may name vertices defined after it, and the material indices follow the order of
// the first usemtl, so both must be complete before the first triangle is made. Pass 2 parses
// the faces and hands each to the builder at once, in file order, exactly the triangles a
// single pass holding every face would make. Errors in v, vn, usemtl and mtllib come from pass
// 1, errors in faces from pass 2 (so of two errors in a file the face's may be reported second).
// With a material override (a Mitsuba shape's BSDF) the file's mtllib and usemtl are not read.
void ReadObj(const fs::path& path, SceneBuilder& builder) {
  const std::optional<std::uint32_t> material_override = builder.material_override();
  std::vector<glm::vec3> positions, normals;
  std::vector<glm::vec2> uvs;
  std::vector<MaterialSlot> slots;
  std::unordered_map<std::string, std::uint32_t> slot_of_name;
  std::unordered_map<std::string, MtlEntry> library;
  std::uint64_t triangle_count = 0;
  std::string line, scratch;
  {
    BufferedFile file(path);
    std::uint32_t slot = kNoSlot;
    std::uint64_t unknown_lines = 0, first_unknown_line = 0;
    std::string first_unknown;
    std::uint64_t statements = 0;  // known ones; a file of only unknown ones is not an OBJ
    while (NextStatement(file, &line, &scratch)) {
      // OBJ is text: a NUL byte means a binary file (random bytes, a zeroed block), not a scene.
      if (line.find('\0') != std::string::npos) ThrowBadInput(At(file) + "a NUL byte: not an OBJ text file");
      Tokenizer tok(StripComment(line));
      std::string_view key;
      if (!tok.Next(&key)) continue;
      if (key != "v" && key != "vn" && key != "vt" && key != "f" && key != "usemtl" && key != "mtllib" &&
          !IsSkippedStatement(key)) {
        if (unknown_lines++ == 0) {
          first_unknown = std::string(key);
          first_unknown_line = file.line_number();
        }
        continue;
      }
      ++statements;
      if (key == "v") {
        positions.push_back(ParseVec3(tok, file, key));  // a w or colour after xyz is ignored
      } else if (key == "vn") {
        normals.push_back(ParseVec3(tok, file, key));
      } else if (key == "vt") {
        uvs.push_back(ParseTexCoord(tok, file));
      } else if (key == "f") {
        // Only counted here (for the reserve); pass 2 parses and checks the corners.
        std::uint64_t corners = 0;
        std::string_view corner;
        while (tok.Next(&corner)) ++corners;
        triangle_count += corners >= 3 ? corners - 2 : 0;
        if (slot != kNoSlot) slots[slot].used = true;
      } else if (key == "usemtl") {
        const std::string name(tok.Rest());
        if (name.empty()) ThrowBadInput(At(file) + "usemtl needs a material name");
        const auto [it, inserted] = slot_of_name.try_emplace(name, std::uint32_t(slots.size()));
        if (inserted) slots.push_back({name, file.line_number()});
        slot = it->second;
      } else if (key == "mtllib" && !material_override) {
        const std::string where = At(file);
        const std::string_view rest = tok.Rest();
        if (rest.empty()) ThrowBadInput(where + "mtllib needs a file name");
        // Usually one name; several are separated by blanks, unless the whole rest names a file.
        const fs::path whole = path.parent_path() / std::string(rest);
        std::error_code ec;
        if (fs::is_regular_file(whole, ec)) {
          LoadMtl(whole, where, &library);
        } else {
          std::string_view name;
          while (tok.Next(&name)) LoadMtl(path.parent_path() / std::string(name), where, &library);
        }
      }
    }
    // Valid but empty content (no lines, comments only) is an empty scene; lines that are all
    // unknown statements are garbage.
    if (statements == 0 && unknown_lines > 0)
      ThrowBadInput(file.name() + ":" + std::to_string(first_unknown_line) +
                    ": no OBJ statement in the file (first line: " + Quote(first_unknown.substr(0, 40)) +
                    ")");
    if (unknown_lines > 0) {
      LogWarn(file.name() + ":" + std::to_string(first_unknown_line) + ": skipped " +
              std::to_string(unknown_lines) +
              " line(s) with unknown statements (first: " + Quote(first_unknown) + ")");
    }
  }

  // Materials: only those faces use, in the order of their first usemtl.
  std::uint32_t default_material = kNoSlot;
  const auto default_index = [&] {
    if (default_material == kNoSlot) default_material = builder.AddMaterial("default", DefaultMaterial());
    return default_material;
  };
  std::vector<std::uint32_t> material_of_slot(slots.size(), kNoSlot);
  for (std::size_t i = 0; i < slots.size() && !material_override; ++i) {
    const auto it = library.find(slots[i].name);
    if (it == library.end()) {
      LogWarn(path.string() + ":" + std::to_string(slots[i].line) + ": material " + Quote(slots[i].name) +
              " is not defined in any material library; using the default material (diffuse 0.8)");
      if (slots[i].used) material_of_slot[i] = default_index();
    } else if (slots[i].used) {
      material_of_slot[i] = builder.AddMaterial(slots[i].name, ToMaterial(it->second));
      if (const auto& map = it->second.map_kd) {
        try {
          builder.scene().textures.BindBaseColorFile(material_of_slot[i], map->file, TextureSampler{},
                                                     map->transform);
        } catch (const Error& e) {
          throw Error(e.code(), map->where + "map_Kd: " + e.what());
        }
      }
    }
  }

  // Pass 2: the faces, streamed to the builder one by one.
  builder.Reserve(triangle_count);
  BufferedFile file(path);
  std::uint64_t position_count = 0, normal_count = 0, uv_count = 0;
  std::uint32_t slot = kNoSlot;
  std::vector<std::int64_t> corner_position, corner_normal, corner_uv;
  while (NextStatement(file, &line, &scratch)) {
    Tokenizer tok(StripComment(line));
    std::string_view key;
    if (!tok.Next(&key)) continue;
    if (key == "v") {
      ++position_count;
    } else if (key == "vn") {
      ++normal_count;
    } else if (key == "vt") {
      ++uv_count;
    } else if (key == "usemtl") {
      const auto it = slot_of_name.find(std::string(tok.Rest()));
      if (it == slot_of_name.end()) ThrowBadInput(At(file) + "the file changed while it was read");
      slot = it->second;
    } else if (key == "f") {
      bool has_uvs = false;
      const bool has_normals = ParseFace(tok, file, position_count, normal_count, uv_count, &corner_position,
                                         &corner_normal, &corner_uv, &has_uvs);
      builder.CountFaces(1);
      const std::uint32_t material = material_override ? *material_override
                                     : slot == kNoSlot ? default_index()
                                                       : material_of_slot[slot];
      if (material == kNoSlot) ThrowBadInput(At(file) + "the file changed while it was read");
      builder.AddPolygon(
          corner_position,
          has_normals ? std::span<const std::int64_t>(corner_normal) : std::span<const std::int64_t>(),
          positions, normals, material,
          has_uvs && builder.scene().textures.HasBaseColor(material)
              ? std::span<const std::int64_t>(corner_uv)
              : std::span<const std::int64_t>(),
          uvs);
    }
  }
}

Scene ImportObj(const fs::path& path, std::shared_ptr<SceneTriangleFile> triangles) {
  SceneBuilder builder(path.string(), std::move(triangles));
  ReadObj(path, builder);
  return builder.Finish();
}

}  // namespace ooc::prep::detail
