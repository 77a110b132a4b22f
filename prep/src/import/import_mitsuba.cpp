// Mitsuba 3 XML scenes (`ooc-prep build scene.xml`): the objects of mitsuba_xml.cpp mapped onto
// the Scene — shapes (obj and ply through the OBJ and PLY readers, the built-in rectangle, cube,
// disk and sphere), BSDFs to layout::Material, area emitters to emissive materials, point / spot /
// directional emitters to PunctualLights, the first perspective sensor to the camera with its
// film's size, and the integrator's max_depth to --bounces. docs/mitsuba.md is the table of what
// maps, what is approximated (each approximation also logs a warning) and what is refused: an
// element or property ooc cannot map is Error kUnsupported (exit 3) naming file:line and the
// element; a malformed file is kBadInput (exit 2).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <deque>
#include <functional>
#include <future>
#include <glm/geometric.hpp>
#include <glm/mat3x3.hpp>
#include <glm/matrix.hpp>
#include <limits>
#include <map>
#include <optional>
#include <set>
#include <string>
#include <thread>
#include <tuple>
#include <unordered_map>

#include "import_common.h"
#include "mitsuba_xml.h"
#include "ooc/format/error.h"
#include "ooc/format/log.h"
#include "ooc/format/texture_chunk.h"

namespace ooc::prep::detail {
namespace mitsuba {
namespace {

namespace fs = std::filesystem;

constexpr double kPi = 3.14159265358979323846;

// Host bytes a PLY mesh holds, read ahead, per byte of its file (ImportOptions::parallel_bytes):
// a binary PLY of a closed mesh stores about 19 B a triangle (half a 12-byte vertex, a 13-byte
// face) and the builder holds 100 B a triangle, its positions and the normal pass's per-vertex
// arrays (36 B a vertex) besides.
constexpr std::uint64_t kHeldBytesPerFileByte = 8;

// Mitsuba's max_depth -1 (unlimited, Russian roulette from rr_depth) as --bounces: each bounce is
// one more pass of the light paths over the geometry chunks; 24 bounces leave 0.4 % of the
// light of the albedo-1 measured Cornell box (docs/accuracy.md), less in any scene that absorbs.
constexpr std::uint32_t kUnlimitedDepthBounces = 24;

// Mitsuba's index-of-refraction presets (its dielectric IOR list).
struct IorPreset {
  const char* name;
  double eta;
};
constexpr IorPreset kIorPresets[] = {
    {"vacuum", 1.0},      {"helium", 1.000036},        {"hydrogen", 1.000132},
    {"air", 1.000277},    {"carbon dioxide", 1.00045}, {"water", 1.333},
    {"acetone", 1.36},    {"ethanol", 1.361},          {"carbon tetrachloride", 1.461},
    {"glycerol", 1.4729}, {"benzene", 1.501},          {"silicone oil", 1.52045},
    {"bromine", 1.661},   {"water ice", 1.31},         {"fused quartz", 1.458},
    {"pyrex", 1.47},      {"acrylic glass", 1.49},     {"polypropylene", 1.49},
    {"bk7", 1.5046},      {"sodium chloride", 1.544},  {"amber", 1.55},
    {"pet", 1.575},       {"diamond", 2.419}};

// Mitsuba's conductor presets as its RGB modes see them (the spectral eta and k reduced to RGB by
// Mitsuba 3.9.1's scalar_rgb variant); "none" is its perfect mirror (F = 1). A "_palik" name is
// the plain one unless listed.
struct ConductorPreset {
  const char* name;
  double eta[3], k[3];
};
constexpr ConductorPreset kConductorPresets[] = {
    {"none", {0, 0, 0}, {1, 1, 1}},
    {"a-C", {2.94405, 2.22714, 1.96816}, {0.887465, 0.799299, 0.81529}},
    {"Ag", {0.155276, 0.116728, 0.138388}, {4.82835, 3.12222, 2.1469}},
    {"Al", {1.6575, 0.880405, 0.521244}, {9.22381, 6.2695, 4.837}},
    {"AlAs", {3.6053, 3.23294, 2.21632}, {0.000679437, 0, 0.00751271}},
    {"AlSb", {0, 4.13937, 4.66925}, {0, 0.0940091, 1.30057}},
    {"Au", {0.143036, 0.375307, 1.44205}, {3.983, 2.38556, 1.60336}},
    {"Be", {4.18501, 3.18503, 2.78406}, {3.83547, 3.01012, 2.86899}},
    {"Cr", {4.36967, 2.91651, 1.6549}, {5.20655, 4.23131, 3.7547}},
    {"CsI", {2.1449, 1.70232, 1.66243}, {0, 0, 0}},
    {"Cu", {0.201005, 0.92375, 1.10222}, {3.91326, 2.45305, 2.14209}},
    {"Cu_palik", {0.213229, 0.919715, 1.10241}, {3.92187, 2.45733, 2.13658}},
    {"Cu2O", {3.55177, 2.94987, 2.75188}, {0.114207, 0.193897, 0.606134}},
    {"CuO", {3.24754, 2.44781, 2.21022}, {0.52109, 0.570031, 0.722179}},
    {"d-C", {2.70872, 2.31883, 2.2289}, {0, 0, 0}},
    {"Hg", {2.39894, 1.44003, 0.90957}, {6.32759, 4.37192, 3.42176}},
    {"HgTe", {4.77904, 3.2312, 2.6599}, {1.63161, 1.58081, 1.72929}},
    {"Ir", {3.0863, 2.08219, 1.61791}, {5.59215, 4.06709, 3.26731}},
    {"K", {0.0640432, 0.0464098, 0.0381849}, {2.1042, 1.34894, 0.913126}},
    {"Li", {0.265791, 0.195618, 0.220949}, {3.54015, 2.31112, 1.66861}},
    {"MgO", {2.08958, 1.65072, 1.59488}, {0, 0, 0}},
    {"Mo", {4.48397, 3.52513, 2.77631}, {4.11144, 3.42083, 3.15061}},
    {"Na_palik", {0.0602694, 0.0561409, 0.0619884}, {3.17927, 2.11249, 1.57904}},
    {"Nb", {3.42007, 2.79009, 2.39563}, {3.44139, 2.73767, 2.57975}},
    {"Ni_palik", {2.3673, 1.66337, 1.46708}, {4.49881, 3.05015, 2.34544}},
    {"Rh", {2.58579, 1.86022, 1.55426}, {6.78226, 4.70299, 3.97607}},
    {"Se", {4.05831, 2.84294, 2.82085}, {0.75405, 0.638444, 0.521808}},
    {"SiC", {3.17234, 2.52597, 2.47937}, {0, 0, 0.0000101925}},
    {"SnTe", {4.52425, 1.98164, 1.28159}, {0, 0, 0}},
    {"Ta", {2.06272, 2.39294, 2.62793}, {2.40836, 1.74149, 1.94703}},
    {"Te", {7.39023, 4.4821, 2.63711}, {3.25602, 3.52706, 3.29205}},
    {"ThF4", {1.83071, 1.44223, 1.38765}, {0, 0, 0}},
    {"TiC", {3.70053, 2.83742, 2.58229}, {3.26564, 2.35159, 2.17279}},
    {"TiN", {1.64845, 1.15052, 1.37982}, {3.36833, 1.9435, 1.10207}},
    {"TiO2", {3.45661, 2.80174, 2.90517}, {0.000105265, 0, 0.000652887}},
    {"VC", {3.65757, 2.75274, 2.53267}, {3.0683, 2.19869, 1.96319}},
    {"V_palik", {4.27758, 3.51295, 2.76107}, {3.4913, 2.88945, 3.11152}},
    {"VN", {2.8656, 2.11919, 1.94009}, {3.03224, 2.05612, 1.61631}},
    {"W", {4.37082, 3.30025, 2.99841}, {3.50064, 2.60487, 2.27323}}};

const ConductorPreset* FindConductor(std::string name) {
  for (int attempt = 0; attempt < 2; ++attempt) {
    for (const ConductorPreset& c : kConductorPresets)
      if (name == c.name) return &c;
    const std::string suffix = "_palik";
    if (name.size() <= suffix.size() || name.compare(name.size() - suffix.size(), suffix.size(), suffix) != 0)
      break;
    name.resize(name.size() - suffix.size());
  }
  return nullptr;
}

std::string Fixed(double v, int digits = 4) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*g", digits, v);
  return buf;
}

// A bitmap anywhere but a diffuse reflectance (MapBitmap reads that one): ooc's textures
// modulate the diffuse colour only.
[[noreturn]] void BitmapTexture(const Property& p, const Object& texture) {
  ThrowUnsupported(texture.where.str() + ": " + texture.Describe() + " as '" + p.name +
                   "': not supported (ooc's bitmap textures are diffuse reflectances only)");
}

// Any texture where a constant is expected (a reflectance, an alpha): refused, bitmaps by the hook.
[[noreturn]] void Textured(const Property& p) {
  if (p.object->type == "bitmap") BitmapTexture(p, *p.object);
  ThrowUnsupported(p.object->where.str() + ": " + p.object->Describe() + " as '" + p.name +
                   "': not supported (ooc's materials are constants: <rgb>, <spectrum> or <float>)");
}

bool IsTexture(const Property& p) {
  return p.kind == PropertyKind::kObject && p.object &&
         (p.object->tag == "texture" || p.object->tag == "spectrum");
}

// The properties of one object, each read at most once by name. CheckUsed() refuses whatever
// the mapping did not read: every property Mitsuba would use must either change ooc's scene or
// be listed as knowingly without effect (Ignore).
class Props {
 public:
  explicit Props(const Object& o) : o_(o) {
    std::set<std::string> seen;
    for (const Property& p : o.properties) {
      if (p.name.empty()) continue;
      if (!seen.insert(p.name).second)
        ThrowBadInput(p.where.str() + ": " + o.Describe() + " has a second property named " + Quote(p.name));
    }
  }

  const Object& object() const { return o_; }

  const Property* Get(std::string_view name) const {
    for (const Property& p : o_.properties)
      if (p.name == name) {
        p.used = true;
        return &p;
      }
    return nullptr;
  }

  double Float(std::string_view name, double fallback) const {
    const Property* p = Get(name);
    if (!p) return fallback;
    if (IsTexture(*p)) Textured(*p);
    if (p->kind != PropertyKind::kFloat && p->kind != PropertyKind::kInteger) WrongKind(*p, "a <float>");
    return p->number;
  }
  bool Has(std::string_view name) const {
    return std::any_of(o_.properties.begin(), o_.properties.end(),
                       [&](const Property& p) { return p.name == name; });
  }
  std::int64_t Integer(std::string_view name, std::int64_t fallback) const {
    const Property* p = Get(name);
    if (!p) return fallback;
    if (p->kind != PropertyKind::kInteger) WrongKind(*p, "an <integer>");
    return p->integer;
  }
  bool Boolean(std::string_view name, bool fallback) const {
    const Property* p = Get(name);
    if (!p) return fallback;
    if (p->kind != PropertyKind::kBoolean) WrongKind(*p, "a <boolean>");
    return p->boolean;
  }
  std::string String(std::string_view name, const std::string& fallback) const {
    const Property* p = Get(name);
    if (!p) return fallback;
    if (p->kind != PropertyKind::kString) WrongKind(*p, "a <string>");
    return p->text;
  }
  std::optional<glm::dvec3> Vector(std::string_view name) const {
    const Property* p = Get(name);
    if (!p) return std::nullopt;
    if (p->kind != PropertyKind::kVector) WrongKind(*p, "a <point> or <vector>");
    return p->vector;
  }
  glm::dmat4 Transform(std::string_view name) const {
    const Property* p = Get(name);
    if (!p) return glm::dmat4(1.0);
    if (p->kind != PropertyKind::kTransform) WrongKind(*p, "a <transform>");
    return p->transform;
  }
  // A colour: <rgb>, <spectrum> or a number (grey); never negative. A texture is refused here.
  glm::dvec3 Color(std::string_view name, const glm::dvec3& fallback) const {
    const Property* p = Get(name);
    if (!p) return fallback;
    glm::dvec3 c;
    if (p->kind == PropertyKind::kColor) {
      c = p->vector;
    } else if (p->kind == PropertyKind::kFloat || p->kind == PropertyKind::kInteger) {
      c = glm::dvec3(p->number);
    } else if (IsTexture(*p)) {
      Textured(*p);
    } else {
      WrongKind(*p, "an <rgb>, <spectrum> or <float>");
    }
    if (c.x < 0 || c.y < 0 || c.z < 0)
      ThrowBadInput(p->where.str() + ": " + o_.Describe() + " '" + p->name + "' must not be negative");
    return c;
  }
  // The nested object (or <ref>) of element `tag`; at most one.
  const Object* Child(std::string_view tag) const {
    const Property* found = nullptr;
    for (const Property& p : o_.properties) {
      if (p.kind != PropertyKind::kObject || !p.object || p.object->tag != tag) continue;
      if (found)
        ThrowUnsupported(p.where.str() + ": " + o_.Describe() + " has more than one <" + std::string(tag) +
                         ">");
      found = &p;
    }
    if (!found) return nullptr;
    found->used = true;
    return found->object;
  }
  std::vector<const Object*> Children(std::string_view tag) const {
    std::vector<const Object*> out;
    for (const Property& p : o_.properties)
      if (p.kind == PropertyKind::kObject && p.object && p.object->tag == tag) {
        p.used = true;
        out.push_back(p.object);
      }
    return out;
  }
  // Properties Mitsuba reads that change nothing in ooc's scene.
  void Ignore(std::initializer_list<const char*> names) const {
    for (const char* n : names) Get(n);
  }
  void CheckUsed() const {
    for (const Property& p : o_.properties) {
      if (p.used) continue;
      const std::string what =
          p.kind == PropertyKind::kObject && p.object
              ? p.object->Describe() + (p.name.empty() ? std::string() : " as " + Quote(p.name))
              : "<" + p.element + " name=" + Quote(p.name) + ">";
      ThrowUnsupported(p.where.str() + ": " + what + " in " + o_.Describe() +
                       ": not supported by ooc's import");
    }
  }

 private:
  [[noreturn]] void WrongKind(const Property& p, const char* expected) const {
    ThrowBadInput(p.where.str() + ": " + o_.Describe() + " '" + p.name + "' must be " + expected + ", not <" +
                  p.element + ">");
  }
  const Object& o_;
};

[[noreturn]] void UnsupportedType(const Object& o, const std::string& supported) {
  ThrowUnsupported(o.where.str() + ": " + o.Describe() + ": not supported (ooc maps " + supported + ")");
}

glm::vec3 ToVec3(const glm::dvec3& v) { return glm::vec3(ToFloat(v.x), ToFloat(v.y), ToFloat(v.z)); }

bool FiniteMatrix(const glm::dmat4& m) {
  for (int c = 0; c < 4; ++c)
    for (int r = 0; r < 4; ++r)
      if (!std::isfinite(m[c][r])) return false;
  return true;
}

// The shapes' triangles, made on worker threads and appended to the builder in the order the
// shapes were added: at most kInFlight shapes at a time (each holds its triangles, 100 B each,
// and its reader's arrays until it is appended), so the import reads and cleans a mesh file on
// each core while the appends stay in file order. A shape's error is thrown when its turn to
// be appended comes (the first in document order, as a serial import would throw it).
class ShapeQueue {
 public:
  ShapeQueue(SceneBuilder& builder, std::uint64_t limit_bytes) : builder_(builder), limit_(limit_bytes) {}
  ~ShapeQueue() {
    for (Pending& p : pending_)
      if (p.part.valid()) p.part.wait();
  }
  // Whether a shape that holds `bytes` until it is appended may be made ahead.
  bool Fits(std::uint64_t bytes) const { return limit_ > 0 && bytes <= limit_; }
  // Precondition: Fits(bytes).
  void Add(std::uint64_t bytes, std::function<Scene()> make) {
    while (!pending_.empty() && (pending_.size() >= kInFlight || held_ + bytes > limit_)) AppendFront();
    pending_.push_back(Pending{std::async(std::launch::async, std::move(make)), bytes});
    held_ += bytes;
  }
  void Finish() {
    while (!pending_.empty()) AppendFront();
  }
  // Whether a shape's part failed (its error was thrown; the shapes after it are later in the
  // document, so their errors are not the one to report).
  bool failed() const { return failed_; }

 private:
  struct Pending {
    std::future<Scene> part;
    std::uint64_t bytes;
  };
  void AppendFront() {
    Pending front = std::move(pending_.front());
    pending_.pop_front();
    held_ -= front.bytes;
    failed_ = true;  // until its part is appended
    const Scene part = front.part.get();
    builder_.Append(part);
    failed_ = false;
  }
  // Shapes in flight: several a thread, so that small shapes (a pedestal's cube, a low-resolution
  // mesh) finishing behind a large one at the front leave the other cores work (with one more
  // than the threads, a scene alternating cubes and meshes of mixed sizes read one mesh at a
  // time); the bytes held bound the memory.
  const std::size_t kInFlight = 4 * std::max(1u, std::thread::hardware_concurrency()) + 1;
  SceneBuilder& builder_;
  const std::uint64_t limit_;
  std::uint64_t held_ = 0;
  bool failed_ = false;
  std::deque<Pending> pending_;
};

class MitsubaImporter {
 public:
  MitsubaImporter(const Document& doc, SceneBuilder& builder, std::uint64_t parallel_bytes)
      : doc_(doc), builder_(builder), shapes_(builder, parallel_bytes) {}

  void Run() {
    try {
      RunObjects();
    } catch (...) {
      // An object of the document failed while shapes before it were in flight: the first of
      // them to fail is the error a serial import would throw (Finish throws it); none, and it
      // is this one. A shape that failed at its turn was the first to fail in document order.
      if (!shapes_.failed()) shapes_.Finish();
      throw;
    }
  }

 private:
  void RunObjects() {
    const Object& scene = *doc_.scene;
    const Props props(scene);
    bool have_integrator = false;
    for (const Property& p : scene.properties) {
      if (p.kind != PropertyKind::kObject || !p.object) continue;
      const Object& o = *p.object;
      p.used = true;
      if (o.tag == "shape") {
        Shape(o);
      } else if (o.tag == "emitter") {
        Emitter(o);
      } else if (o.tag == "sensor") {
        if (builder_.scene().camera) {
          LogWarn(o.where.str() + ": " + o.Describe() + ": only the first sensor becomes the view's camera");
          continue;
        }
        Sensor(o);
      } else if (o.tag == "integrator") {
        if (have_integrator) ThrowBadInput(o.where.str() + ": a second <integrator>");
        Integrator(o);
        have_integrator = true;
      } else if (o.tag == "bsdf" || o.tag == "texture" || o.tag == "spectrum" || o.tag == "medium" ||
                 o.tag == "phase" || o.tag == "volume") {
        // Definitions for <ref>s; what they are is checked where they are used.
      } else if (o.tag == "sampler") {
        // The Monte Carlo sampler of the path tracer: nothing in a many-lights render.
      } else {
        ThrowUnsupported(o.where.str() + ": " + o.Describe() + " at the top of the scene: not supported");
      }
    }
    shapes_.Finish();
    props.CheckUsed();
    if (!have_integrator) {
      // Mitsuba renders a scene without an integrator with `path`, max_depth -1.
      builder_.scene().bounces = kUnlimitedDepthBounces;
      LogInfo(scene.where.file + ": no <integrator>: Mitsuba's default (path, max_depth -1) → --bounces " +
              std::to_string(kUnlimitedDepthBounces));
    }
    if (one_sided_shapes_ > 0)
      LogWarn(
          scene.where.file + ": " + std::to_string(one_sided_shapes_) +
          " shape(s) have a BSDF not wrapped in <bsdf type=\"twosided\">, which Mitsuba renders black from "
          "behind; ooc reflects light on both sides of every surface (docs/mitsuba.md)");
  }

 private:
  // ------------------------------------------------------------------------------------------
  // Shapes

  void Shape(const Object& s) {
    static const char* kShapes = "the shapes obj, ply, rectangle, cube, sphere and disk";
    const bool mesh_file = s.type == "obj" || s.type == "ply";
    if (!mesh_file && s.type != "rectangle" && s.type != "cube" && s.type != "sphere" && s.type != "disk")
      UnsupportedType(s, kShapes);
    const Props p(s);
    glm::dmat4 to_world = p.Transform("to_world");
    if (s.type == "sphere") {
      const glm::dvec3 center = p.Vector("center").value_or(glm::dvec3(0.0));
      const double radius = p.Float("radius", 1.0);
      if (!(radius > 0)) ThrowBadInput(s.where.str() + ": " + s.Describe() + " 'radius' must be positive");
      to_world = to_world * Translate(center) * Scale(glm::dvec3(radius));
    }
    const double det = glm::determinant(glm::dmat3(to_world));
    if (!FiniteMatrix(to_world) || !(std::abs(det) > 0) || !std::isfinite(det))
      ThrowBadInput(s.where.str() + ": " + s.Describe() + " 'to_world' is singular or not finite");

    glm::dvec3 emission(0.0);
    if (const Object* e = p.Child("emitter")) {
      if (e->type != "area")
        ThrowUnsupported(e->where.str() + ": " + e->Describe() +
                         " inside a shape: not supported (ooc maps area)");
      const Props ep(*e);
      emission = ep.Color("radiance", glm::dvec3(1.0));
      ep.CheckUsed();
    }
    const Object* bsdf = p.Child("bsdf");
    MeshPlacement placement;
    placement.to_world = to_world;
    if (!mesh_file && bsdf && MapBsdf(*bsdf, 0).bitmap)
      ThrowUnsupported(s.where.str() + ": " + s.Describe() +
                       " with a bitmap texture: not supported (ooc's built-in shapes have no texture "
                       "coordinates; use an obj or ply mesh)");
    placement.material = MaterialFor(bsdf, emission);
    placement.flip_normals = p.Boolean("flip_normals", false);
    if (mesh_file) placement.face_normals = p.Boolean("face_normals", false);
    std::string filename;
    if (mesh_file) {
      const Property* f = p.Get("filename");
      if (!f) ThrowBadInput(s.where.str() + ": " + s.Describe() + " needs <string name=\"filename\">");
      if (f->kind != PropertyKind::kString)
        ThrowBadInput(f->where.str() + ": " + s.Describe() + " 'filename' must be a <string>");
      filename = f->text;
      // Mitsuba flips an OBJ's v by default (OBJ puts (0, 0) at the image's bottom-left), as ooc's
      // OBJ reader does; a PLY's are taken as they are, by both.
      if (s.type == "obj" && !p.Boolean("flip_tex_coords", true) &&
          builder_.scene().textures.HasBaseColor(placement.material))
        ThrowUnsupported(s.where.str() + ": " + s.Describe() +
                         " flip_tex_coords false with a bitmap texture: not supported");
      if (s.type != "obj") p.Ignore({"flip_tex_coords"});
    }
    p.CheckUsed();

    const bool mirrored = det < 0;
    fs::path path;
    std::uint64_t bytes = 0;  // what the shape holds until it is appended (ShapeQueue)
    if (mesh_file) {
      path = ResolvePath(doc_, fs::path(s.where.file).parent_path(), filename);
      std::error_code error;
      const std::uintmax_t size = fs::file_size(path, error);
      if (!error) bytes = std::uint64_t(size) * kHeldBytesPerFileByte;  // else the reader names the error
    }
    if (s.type != "obj" && shapes_.Fits(bytes)) {
      // A PLY or a built-in shape: its triangles are made on a worker thread in a builder of its
      // own with the same placement (the same arithmetic, so the same floats) and appended here
      // in document order (Shapes). The PLY reader logs nothing, so its normal pass needs no
      // quiet log level (which is the process's, not the thread's).
      std::string where = s.where.str() + ": " + s.Describe() + ": ";
      shapes_.Add(bytes, [name = builder_.file_name(), placement, type = s.type, where = std::move(where),
                          path = std::move(path), mirrored] {
        SceneBuilder part(name);
        part.Place(placement);
        if (type == "ply") {
          try {
            if (!placement.face_normals) {
              part.BeginNormalPass();
              ReadPly(path, part);
              part.EndNormalPass();
            }
            ReadPly(path, part);
          } catch (const Error& e) {
            throw Error(e.code(), where + e.what());
          }
        }
        if (type == "rectangle") AddRectangle(part, mirrored);
        if (type == "cube") AddCube(part, mirrored);
        if (type == "disk") AddDisk(part, mirrored);
        if (type == "sphere") AddSphere(part, mirrored);
        part.Unplace();
        return std::move(part.scene());
      });
      return;
    }
    // An OBJ (its reader may log), a mesh too large to hold, or any shape without a limit to
    // read ahead in: made here, streamed, after the shapes before it.
    shapes_.Finish();
    builder_.Place(placement);
    if (mesh_file) {
      const auto read = [&] { s.type == "obj" ? ReadObj(path, builder_) : ReadPly(path, builder_); };
      try {
        if (!placement.face_normals) {
          // Mitsuba computes vertex normals for a mesh file without any: a first read
          // accumulates them (its messages are the second read's, so it runs quietly).
          const LogLevel level = GetLogLevel();
          SetLogLevel(LogLevel::kQuiet);
          builder_.BeginNormalPass();
          try {
            read();
          } catch (...) {
            SetLogLevel(level);
            throw;
          }
          SetLogLevel(level);
          builder_.EndNormalPass();
        }
        read();
      } catch (const Error& e) {
        throw Error(e.code(), s.where.str() + ": " + s.Describe() + ": " + e.what());
      }
    } else {
      if (s.type == "rectangle") AddRectangle(builder_, mirrored);
      if (s.type == "cube") AddCube(builder_, mirrored);
      if (s.type == "disk") AddDisk(builder_, mirrored);
      if (s.type == "sphere") AddSphere(builder_, mirrored);
    }
    builder_.Unplace();
  }

  // ------------------------------------------------------------------------------------------
  // Materials

  // A <texture type="bitmap"> as a diffuse reflectance, bound to the material by MaterialFor.
  struct Bitmap {
    fs::path path;
    TextureSampler sampler;
    std::array<float, 6> to_uv = kIdentityUvTransform;  // u' = [0] u + [1] v + [2], v' = [3] u + [4] v + [5]
    TextureEncoding encoding = TextureEncoding::kSrgb;
    std::string where;  // file:line of the <texture>, for messages
  };

  struct Bsdf {
    layout::Material material{};
    bool twosided = false;
    std::string name;
    std::optional<Bitmap> bitmap;  // the diffuse reflectance's texture (material.diffuse = 1)
  };

  // Mitsuba 3's bitmap: filename, wrap_mode (repeat, mirror, clamp), filter_type (bilinear,
  // nearest), raw (linear texels instead of sRGB) and to_uv, which Mitsuba applies to the point
  // (u, v, 0, 1); its texture coordinates, like glTF's, put (0, 0) at the image's top-left.
  Bitmap MapBitmap(const Object& t) const {
    const Props q(t);
    Bitmap b;
    b.where = t.where.str();
    const std::string file = q.String("filename", "");
    if (file.empty())
      ThrowBadInput(t.where.str() + ": " + t.Describe() + " needs <string name=\"filename\">");
    b.path = ResolvePath(doc_, fs::path(t.where.file).parent_path(), file);
    const std::string wrap = q.String("wrap_mode", "repeat");
    if (wrap == "repeat")
      b.sampler.wrap_s = TextureWrap::kRepeat;
    else if (wrap == "mirror")
      b.sampler.wrap_s = TextureWrap::kMirroredRepeat;
    else if (wrap == "clamp")
      b.sampler.wrap_s = TextureWrap::kClampToEdge;
    else
      ThrowUnsupported(t.where.str() + ": " + t.Describe() + " wrap_mode " + Quote(wrap) +
                       ": not supported (repeat, mirror or clamp)");
    b.sampler.wrap_t = b.sampler.wrap_s;
    const std::string filter = q.String("filter_type", "bilinear");
    if (filter != "bilinear" && filter != "nearest")
      ThrowUnsupported(t.where.str() + ": " + t.Describe() + " filter_type " + Quote(filter) +
                       ": not supported (bilinear or nearest)");
    b.sampler.nearest = filter == "nearest";
    if (q.Boolean("raw", false)) b.encoding = TextureEncoding::kLinear;
    const glm::dmat4 m = q.Transform("to_uv");  // column-major: m[column][row]
    b.to_uv = {float(m[0][0]), float(m[1][0]), float(m[3][0]),
               float(m[0][1]), float(m[1][1]), float(m[3][1])};
    q.CheckUsed();
    return b;
  }

  // The scene material of a shape: its BSDF's (Mitsuba's default, diffuse 0.5, without one) with
  // the area emitter's radiance; one material per distinct pair.
  std::uint32_t MaterialFor(const Object* bsdf_object, const glm::dvec3& emission) {
    const Bsdf bsdf = bsdf_object ? MapBsdf(*bsdf_object, 0) : DefaultBsdf();
    if (!bsdf.twosided) ++one_sided_shapes_;
    const auto key = std::make_tuple(bsdf_object, emission.x, emission.y, emission.z);
    const auto it = materials_.find(key);
    if (it != materials_.end()) return it->second;
    layout::Material m = bsdf.material;
    std::string name = bsdf.name;
    if (emission.x > 0 || emission.y > 0 || emission.z > 0) {
      for (int k = 0; k < 3; ++k) m.emission[k] = ToFloat(emission[k]);
      m.flags |= layout::kMaterialEmissive;
      name += "+area(" + Fixed(emission.x) + "," + Fixed(emission.y) + "," + Fixed(emission.z) + ")";
    }
    const std::uint32_t index = builder_.AddMaterial(name, m);
    if (bsdf.bitmap) {
      try {
        builder_.scene().textures.BindBaseColorFile(index, bsdf.bitmap->path, bsdf.bitmap->sampler,
                                                    bsdf.bitmap->to_uv, bsdf.bitmap->encoding);
      } catch (const Error& e) {
        throw Error(e.code(), bsdf.bitmap->where + ": <texture type='bitmap'>: " + e.what());
      }
    }
    materials_.emplace(key, index);
    return index;
  }

  static Bsdf DefaultBsdf() {
    Bsdf b;
    for (float& d : b.material.diffuse) d = 0.5f;
    b.material.roughness = 1.0f;
    b.name = "default (diffuse 0.5)";
    return b;
  }

  const Bsdf& MapBsdf(const Object& o, int depth) {
    if (depth > 8)
      ThrowBadInput(o.where.str() + ": " + o.Describe() + ": BSDFs nested more than 8 deep (a <ref> cycle?)");
    if (const auto it = bsdfs_.find(&o); it != bsdfs_.end()) return it->second;
    Bsdf b;
    b.name = o.id.empty() ? o.type + "@" + o.where.str() : o.id;
    const Props p(o);
    layout::Material& m = b.material;
    m.roughness = 1.0f;
    if (o.type == "twosided") {
      const std::vector<const Object*> inner = p.Children("bsdf");
      if (inner.empty()) ThrowBadInput(o.where.str() + ": " + o.Describe() + " needs a nested <bsdf>");
      if (inner.size() > 2 || (inner.size() == 2 && inner[0] != inner[1]))
        ThrowUnsupported(
            o.where.str() + ": " + o.Describe() +
            " with a different BSDF on each side: not supported (ooc's surfaces reflect alike on "
            "both sides)");
      const Bsdf& in = MapBsdf(*inner[0], depth + 1);
      m = in.material;
      b.name = o.id.empty() ? in.name : o.id;
      b.twosided = true;
      b.bitmap = in.bitmap;
    } else if (o.type == "diffuse") {
      const Property* r = p.Get("reflectance");
      if (r && IsTexture(*r) && r->object->type == "bitmap") {
        b.bitmap = MapBitmap(*r->object);
        SetDiffuse(m, glm::dvec3(1.0));  // the texture is the reflectance
      } else {
        SetDiffuse(m, p.Color("reflectance", glm::dvec3(0.5)));
      }
    } else if (o.type == "plastic" || o.type == "roughplastic") {
      Plastic(o, p, m);
    } else if (o.type == "conductor" || o.type == "roughconductor") {
      Conductor(o, p, m);
    } else {
      UnsupportedType(o, "the BSDFs diffuse, twosided, plastic, roughplastic, conductor and roughconductor");
    }
    p.CheckUsed();
    return bsdfs_.emplace(&o, std::move(b)).first->second;
  }

  static void SetDiffuse(layout::Material& m, const glm::dvec3& c) {
    for (int k = 0; k < 3; ++k) m.diffuse[k] = ToFloat(c[k]);
  }

  // The roughness of Material (glTF's perceptual roughness, alpha = roughness²) for a Mitsuba
  // alpha (the microfacet width). Smooth BSDFs have a delta lobe, which VPLs cannot light: they
  // get the rough variant's default alpha, 0.1.
  static double Roughness(const Object& o, const Props& p, std::string* note) {
    const bool rough = o.type.rfind("rough", 0) == 0;
    double alpha = 0.1;
    if (rough) {
      const std::string distribution = p.String("distribution", "beckmann");
      if (distribution != "beckmann" && distribution != "ggx")
        ThrowBadInput(o.where.str() + ": " + o.Describe() + " distribution " + Quote(distribution) +
                      " (Mitsuba knows beckmann and ggx)");
      if (distribution == "ggx") *note += "; GGX's longer tails are not reproduced";
      p.Ignore({"sample_visible"});
      if (p.Has("alpha_u") || p.Has("alpha_v")) {
        const double au = p.Float("alpha_u", 0.1), av = p.Float("alpha_v", 0.1);
        if (!(au >= 0 && av >= 0))
          ThrowBadInput(o.where.str() + ": " + o.Describe() + " alpha must not be negative");
        alpha = std::sqrt(au * av);
        *note += "; the anisotropic alpha_u " + Fixed(au) + " / alpha_v " + Fixed(av) +
                 " becomes isotropic " + Fixed(alpha);
      } else {
        alpha = p.Float("alpha", 0.1);
      }
      if (!(alpha >= 0)) ThrowBadInput(o.where.str() + ": " + o.Describe() + " alpha must not be negative");
    } else {
      *note +=
          "; its smooth (delta) reflection cannot be lit by VPLs and gets roughplastic's default alpha 0.1";
    }
    return std::min(std::sqrt(alpha), 1.0);
  }

  static double Ior(const Object& o, const Props& p, const char* name, double fallback) {
    const Property* prop = p.Get(name);
    if (!prop) return fallback;
    if (prop->kind == PropertyKind::kString) {
      for (const IorPreset& preset : kIorPresets)
        if (prop->text == preset.name) return preset.eta;
      ThrowBadInput(prop->where.str() + ": " + o.Describe() + " " + name + " " + Quote(prop->text) +
                    " is not one of Mitsuba's IOR presets");
    }
    if (prop->kind != PropertyKind::kFloat && prop->kind != PropertyKind::kInteger)
      ThrowBadInput(prop->where.str() + ": " + o.Describe() + " '" + name +
                    "' must be a <float> or <string>");
    if (!(prop->number > 0))
      ThrowBadInput(prop->where.str() + ": " + o.Describe() + " '" + name + "' must be positive");
    return prop->number;
  }

  void Plastic(const Object& o, const Props& p, layout::Material& m) {
    const glm::dvec3 kd = p.Color("diffuse_reflectance", glm::dvec3(0.5));
    const glm::dvec3 ks = p.Color("specular_reflectance", glm::dvec3(1.0));
    const double eta = Ior(o, p, "int_ior", 1.49) / Ior(o, p, "ext_ior", 1.000277);
    p.Ignore({"nonlinear"});
    std::string note;
    const double roughness = Roughness(o, p, &note);
    const double f0 = ((eta - 1) / (eta + 1)) * ((eta - 1) / (eta + 1));
    SetDiffuse(m, kd);
    for (int k = 0; k < 3; ++k) m.specular[k] = ToFloat(ks[k] * f0);
    m.roughness = float(roughness);
    if (f0 * std::max({ks.x, ks.y, ks.z}) > 0) m.flags |= layout::kMaterialGlossy;
    Approximated(
        o,
        "Lambertian diffuse_reflectance plus a normalised Phong lobe of weight specular_reflectance x F0 = " +
            Fixed(f0) + " (Fresnel at normal incidence for the IOR ratio " + Fixed(eta, 6) +
            ") with the Beckmann-equivalent exponent of alpha " + Fixed(roughness * roughness) +
            "; the Fresnel angle dependence and the internal scattering of the coating are not simulated" +
            note);
  }

  void Conductor(const Object& o, const Props& p, layout::Material& m) {
    glm::dvec3 eta, k;
    const bool explicit_ior = p.Has("eta") || p.Has("k");
    std::string what;
    if (explicit_ior) {
      if (p.Has("material"))
        ThrowBadInput(o.where.str() + ": " + o.Describe() + " has both a material preset and eta / k");
      eta = p.Color("eta", glm::dvec3(0.0));
      k = p.Color("k", glm::dvec3(1.0));
      what = "eta / k";
    } else {
      const std::string preset = p.String("material", "none");
      const ConductorPreset* c = FindConductor(preset);
      if (!c)
        ThrowUnsupported(o.where.str() + ": " + o.Describe() + " material " + Quote(preset) +
                         ": not one of Mitsuba's conductor presets (give eta and k)");
      eta = {c->eta[0], c->eta[1], c->eta[2]};
      k = {c->k[0], c->k[1], c->k[2]};
      what = "material " + preset;
    }
    const glm::dvec3 ks = p.Color("specular_reflectance", glm::dvec3(1.0));
    std::string note;
    const double roughness = Roughness(o, p, &note);
    glm::dvec3 f0;
    for (int c = 0; c < 3; ++c)
      f0[c] = ((eta[c] - 1) * (eta[c] - 1) + k[c] * k[c]) / ((eta[c] + 1) * (eta[c] + 1) + k[c] * k[c]);
    for (int c = 0; c < 3; ++c) m.specular[c] = ToFloat(ks[c] * f0[c]);
    m.roughness = float(roughness);
    if (std::max({m.specular[0], m.specular[1], m.specular[2]}) > 0) m.flags |= layout::kMaterialGlossy;
    Approximated(
        o, "a normalised Phong lobe of weight specular_reflectance x F0 = (" + Fixed(f0.x) + ", " +
               Fixed(f0.y) + ", " + Fixed(f0.z) + ") (the conductor Fresnel term of " + what +
               " at normal incidence) with the Beckmann-equivalent exponent of alpha " +
               Fixed(roughness * roughness) +
               ", no diffuse lobe; the Fresnel angle dependence is not simulated and light paths (VPLs) "
               "end on it" +
               note);
  }

  static void Approximated(const Object& o, const std::string& how) {
    LogWarn(o.where.str() + ": " + o.Describe() + " approximated by ooc's glossy model: " + how);
  }

  // ------------------------------------------------------------------------------------------
  // Emitters, sensor, integrator

  void Emitter(const Object& e) {
    const Props p(e);
    PunctualLight light;
    const auto from_world = [&](bool direction) {
      const glm::dmat4 m = p.Transform("to_world");
      if (!FiniteMatrix(m)) ThrowBadInput(e.where.str() + ": " + e.Describe() + " 'to_world' is not finite");
      light.position = ToVec3(glm::dvec3(m[3]));
      if (direction) {
        const glm::dvec3 d = glm::dvec3(m * glm::dvec4(0, 0, 1, 0));
        if (!(glm::length(d) > 0))
          ThrowBadInput(e.where.str() + ": " + e.Describe() + " 'to_world' has no direction (+z maps to 0)");
        light.direction = ToVec3(glm::normalize(d));
      }
    };
    if (e.type == "point") {
      light.kind = PunctualKind::kPoint;
      const std::optional<glm::dvec3> position = p.Vector("position");
      if (position && p.Has("to_world"))
        ThrowBadInput(e.where.str() + ": " + e.Describe() + " has both 'position' and 'to_world'");
      if (position) {
        light.position = ToVec3(*position);
      } else {
        from_world(false);
      }
      light.intensity = ToVec3(p.Color("intensity", glm::dvec3(1.0)));
    } else if (e.type == "spot") {
      light.kind = PunctualKind::kSpot;
      from_world(true);
      light.intensity = ToVec3(p.Color("intensity", glm::dvec3(1.0)));
      const double cutoff = p.Float("cutoff_angle", 20.0);
      const double beam = p.Float("beam_width", cutoff * 0.75);
      if (!(cutoff > 0 && cutoff < 180 && beam >= 0 && beam <= cutoff))
        ThrowBadInput(e.where.str() + ": " + e.Describe() +
                      " needs 0 <= beam_width <= cutoff_angle < 180 degrees");
      light.outer_cone = float(cutoff * kPi / 180.0);
      light.inner_cone = float(beam * kPi / 180.0);
      LogWarn(
          e.where.str() + ": " + e.Describe() +
          " approximated: Mitsuba's falloff is linear in the angle from beam_width to cutoff_angle, ooc's "
          "the KHR_lights_punctual ramp (squared, in the cosine) between the same angles");
    } else if (e.type == "directional") {
      light.kind = PunctualKind::kDirectional;
      const std::optional<glm::dvec3> direction = p.Vector("direction");
      if (direction && p.Has("to_world"))
        ThrowBadInput(e.where.str() + ": " + e.Describe() + " has both 'direction' and 'to_world'");
      if (direction) {
        if (!(glm::length(*direction) > 0))
          ThrowBadInput(e.where.str() + ": " + e.Describe() + " 'direction' must not be zero");
        light.direction = ToVec3(glm::normalize(*direction));
      } else {
        from_world(true);
      }
      light.intensity = ToVec3(p.Color("irradiance", glm::dvec3(1.0)));
    } else if (e.type == "area") {
      ThrowBadInput(e.where.str() + ": " + e.Describe() + " must be inside the <shape> that emits");
    } else if (e.type == "constant" || e.type == "envmap" || e.type == "sunsky" || e.type == "skysphere") {
      ThrowUnsupported(e.where.str() + ": " + e.Describe() +
                       ": environment lighting is not supported (ooc's lights are area, point, spot and "
                       "directional emitters)");
    } else {
      UnsupportedType(e, "the emitters area (on a shape), point, spot and directional");
    }
    p.CheckUsed();
    builder_.scene().lights.push_back(light);
  }

  void Sensor(const Object& s) {
    if (s.type != "perspective") UnsupportedType(s, "the perspective sensor: ooc's camera is a pinhole");
    const Props p(s);
    std::uint32_t width = 768, height = 576;  // Mitsuba's hdrfilm defaults
    if (const Object* film = p.Child("film")) Film(*film, &width, &height);
    const double aspect = double(width) / double(height);

    // The opening angle, as Mitsuba's parse_fov reads it; ooc's camera knows the x, y and smaller
    // axes, so larger and diagonal (and a focal length) become the x or y angle for the film's aspect.
    if (p.Has("fov") && p.Has("focal_length"))
      ThrowBadInput(s.where.str() + ": " + s.Describe() + " has both 'fov' and 'focal_length'");
    double fov = 0;
    std::string axis;
    if (p.Has("fov")) {
      fov = p.Float("fov", 0);
      axis = p.String("fov_axis", "x");
      std::transform(axis.begin(), axis.end(), axis.begin(),
                     [](unsigned char c) { return char(std::tolower(c)); });
    } else {
      std::string f = p.String("focal_length", "50mm");
      if (f.size() > 2 && f.compare(f.size() - 2, 2, "mm") == 0) f.resize(f.size() - 2);
      float mm = 0;
      if (!ParseFloat(TrimBlanks(f), &mm) || !(mm > 0) || !std::isfinite(mm))
        ThrowBadInput(s.where.str() + ": " + s.Describe() + " focal_length must be a positive number of mm");
      fov = 2.0 * std::atan(std::sqrt(36.0 * 36.0 + 24.0 * 24.0) / (2.0 * mm)) * 180.0 / kPi;
      axis = "diagonal";
    }
    Camera camera;
    if (axis == "x" || axis == "y" || axis == "smaller") {
      camera.fov_axis = axis == "x" ? FovAxis::kX : axis == "y" ? FovAxis::kY : FovAxis::kSmaller;
    } else if (axis == "larger") {
      camera.fov_axis = aspect > 1 ? FovAxis::kX : FovAxis::kY;
    } else if (axis == "diagonal") {
      const double diagonal = 2.0 * std::tan(0.5 * fov * kPi / 180.0);
      fov = 2.0 * std::atan(0.5 * diagonal / std::sqrt(1.0 + 1.0 / (aspect * aspect))) * 180.0 / kPi;
      camera.fov_axis = FovAxis::kX;
    } else {
      ThrowBadInput(s.where.str() + ": " + s.Describe() + " fov_axis " + Quote(axis) +
                    " (Mitsuba knows x, y, diagonal, smaller and larger)");
    }
    if (!(fov > 0 && fov < 180))
      ThrowBadInput(s.where.str() + ": " + s.Describe() + " field of view " + Fixed(fov) +
                    " is not in (0, 180) degrees");
    camera.fov_deg = float(fov);

    // Camera space: +x left, +y up, +z forward (Mitsuba's look_at frame).
    const glm::dmat4 m = p.Transform("to_world");
    const glm::dvec3 left(m[0]), up(m[1]), forward(m[2]), eye(m[3]);
    const double ll = glm::length(left), lu = glm::length(up), lf = glm::length(forward);
    if (!FiniteMatrix(m) || !(ll > 0 && lu > 0 && lf > 0))
      ThrowBadInput(s.where.str() + ": " + s.Describe() + " 'to_world' is singular or not finite");
    const double skew =
        std::max({std::abs(glm::dot(left, up)) / (ll * lu), std::abs(glm::dot(left, forward)) / (ll * lf),
                  std::abs(glm::dot(up, forward)) / (lu * lf)});
    if (skew > 1e-4 || std::abs(ll / lf - 1) > 1e-4 || std::abs(lu / lf - 1) > 1e-4)
      ThrowUnsupported(
          s.where.str() + ": " + s.Describe() +
          " 'to_world' shears or scales the camera axes unevenly: not supported (ooc's camera is a "
          "pinhole with square pixels)");
    if (glm::dot(glm::cross(up, forward), left) < 0)
      ThrowUnsupported(s.where.str() + ": " + s.Describe() + " 'to_world' mirrors the image: not supported");
    camera.eye = ToVec3(eye);
    camera.target = ToVec3(eye + forward / lf);
    camera.up = ToVec3(up / lu);

    const double near_clip = p.Float("near_clip", 1e-2), far_clip = p.Float("far_clip", 1e4);
    if (!(near_clip > 0 && near_clip < far_clip))
      ThrowBadInput(s.where.str() + ": " + s.Describe() + " needs 0 < near_clip < far_clip");
    // The clip planes a scene sets are the view's (primary rays start and end on them, as
    // Mitsuba's do); Mitsuba's defaults (0.01, 10^4) are left out, so a scene that sets neither
    // renders from the eye, unclipped, as the same scene from OBJ or glTF does.
    if (p.Has("near_clip")) camera.near_clip = float(near_clip);
    if (p.Has("far_clip")) camera.far_clip = float(far_clip);
    for (const char* offset : {"principal_point_offset_x", "principal_point_offset_y"})
      if (p.Float(offset, 0.0) != 0.0)
        ThrowUnsupported(s.where.str() + ": " + s.Describe() + " " + offset +
                         ": not supported (a centred pinhole)");
    // The sampler is the path tracer's; ooc's surface samples per pixel are --spp.
    p.Children("sampler");
    p.Ignore({"focus_distance", "shutter_open", "shutter_close"});
    p.CheckUsed();
    builder_.scene().camera = camera;
    builder_.scene().resolution = std::array<std::uint32_t, 2>{width, height};
  }

  void Film(const Object& f, std::uint32_t* width, std::uint32_t* height) {
    if (f.type != "hdrfilm") UnsupportedType(f, "the hdrfilm film");
    const Props p(f);
    const std::int64_t w = p.Integer("width", 768), h = p.Integer("height", 576);
    if (w < 1 || h < 1 || w > 65536 || h > 65536)
      ThrowUnsupported(f.where.str() + ": " + f.Describe() + " " + std::to_string(w) + "x" +
                       std::to_string(h) + ": ooc's views are 1 to 65536 pixels on a side");
    if (p.Integer("crop_offset_x", 0) != 0 || p.Integer("crop_offset_y", 0) != 0 ||
        p.Integer("crop_width", w) != w || p.Integer("crop_height", h) != h)
      ThrowUnsupported(f.where.str() + ": " + f.Describe() +
                       " crop window: not supported (ooc renders the whole film)");
    if (const Object* filter = p.Child("rfilter")) {
      const Props fp(*filter);
      fp.Ignore({"stddev", "radius", "lobes", "b", "c"});
      fp.CheckUsed();
      if (filter->type != "box")
        LogWarn(filter->where.str() + ": " + filter->Describe() +
                " approximated: ooc averages each pixel's surface samples with a box filter");
    }
    p.Ignore({"pixel_format", "component_format", "file_format", "banner", "high_quality_edges",
              "sample_border", "compensate"});
    p.CheckUsed();
    *width = std::uint32_t(w);
    *height = std::uint32_t(h);
  }

  // Mitsuba's max_depth counts the path's vertices after the camera, ooc's --bounces K the
  // indirect bounces: max_depth 2 (direct light) is --bounces 0, max_depth K + 2 is K.
  void Integrator(const Object& i) {
    const bool path_like = i.type == "path" || i.type == "volpath" || i.type == "volpathmis" ||
                           i.type == "prb" || i.type == "ptracer";
    if (!path_like && i.type != "direct")
      UnsupportedType(i, "the integrators path, volpath, volpathmis, prb, ptracer and direct");
    const Props p(i);
    std::uint32_t bounces = 0;
    if (path_like) {
      const std::int64_t max_depth = p.Integer("max_depth", -1);
      if (max_depth == -1) {
        bounces = kUnlimitedDepthBounces;
      } else if (max_depth >= 2) {
        if (max_depth - 2 > std::int64_t(std::numeric_limits<std::uint32_t>::max()))
          ThrowUnsupported(i.where.str() + ": " + i.Describe() + " max_depth " + std::to_string(max_depth) +
                           ": too many bounces");
        bounces = std::uint32_t(max_depth - 2);
      } else if (max_depth >= 0) {
        ThrowUnsupported(i.where.str() + ": " + i.Describe() + " max_depth " + std::to_string(max_depth) +
                         ": ooc renders at least direct light (max_depth 2, --bounces 0)");
      } else {
        ThrowBadInput(i.where.str() + ": " + i.Describe() + " max_depth must be -1 or at least 0");
      }
      p.Ignore({"rr_depth", "samples_per_pass", "max_ray_depth"});
    } else {
      p.Ignore({"emitter_samples", "bsdf_samples", "shading_samples"});
    }
    if (p.Boolean("hide_emitters", false))
      LogWarn(
          i.where.str() + ": " + i.Describe() +
          " hide_emitters: the archive keeps the emitters visible; render with `ooc-shade render --effects "
          "visible_emitters=off` to hide them");
    p.CheckUsed();
    builder_.scene().bounces = bounces;
  }

  const Document& doc_;
  SceneBuilder& builder_;
  ShapeQueue shapes_;
  std::unordered_map<const Object*, Bsdf> bsdfs_;
  std::map<std::tuple<const Object*, double, double, double>, std::uint32_t> materials_;
  std::uint64_t one_sided_shapes_ = 0;
};

}  // namespace
}  // namespace mitsuba

Scene ImportMitsuba(const std::filesystem::path& path, std::shared_ptr<SceneTriangleFile> triangles,
                    const ImportOptions& options) {
  const mitsuba::Document doc = mitsuba::ParseScene(path, options.defines);
  SceneBuilder builder(path.string(), std::move(triangles));
  mitsuba::MitsubaImporter(doc, builder, options.parallel_bytes).Run();
  return builder.Finish();
}

}  // namespace ooc::prep::detail
