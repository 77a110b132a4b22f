// Mitsuba 3 scene XML into a tree of objects with typed properties (mitsuba_xml.h), read with
// pugixml (Debian's libpugixml-dev; the parser Mitsuba itself uses), which never expands
// external entities or a DTD. What Mitsuba's parser does, in the same order:
// * each element's attributes get the parameters substituted first: every "$name" by its value,
//   the longest names first; the command line's (--define) come before the <default>s seen so far
//   in document order, and a <default> never replaces a parameter already set; a '$' left over is
//   an undefined parameter;
// * <include filename> parses another file in place (its <scene>'s children join the including
//   element's, any other root element becomes one child), sharing the parameters and ids;
// * <ref id> names an object defined anywhere in the scene (before or after), <alias id as> gives
//   one a second id, <path value> adds a folder to look file names up in;
// * transform operations compose in document order (each one multiplies from the left);
// * scene versions before 2.0.0 have their camelCase names turned into snake_case (toWorld →
//   to_world, and diffuse's diffuseReflectance → reflectance).
// Limits for hostile files: kMaxIncludeDepth nested includes, a file on the include stack
// again is a cycle, kMaxElementDepth nested elements, every number finite.
#include "mitsuba_xml.h"

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <glm/common.hpp>
#include <glm/geometric.hpp>
#include <optional>
#include <pugixml.hpp>
#include <unordered_map>

#include "import_common.h"
#include "ooc/format/error.h"
#include "ooc/format/log.h"

namespace ooc::prep::detail::mitsuba {

std::string Object::Describe() const {
  std::string d =
      "<" + tag + (type.empty() ? "" : " type=" + Quote(type)) + (id.empty() ? "" : " id=" + Quote(id));
  return d + ">";
}

namespace {

namespace fs = std::filesystem;

constexpr const char* kObjectTags[] = {"scene",  "shape",   "bsdf",    "emitter",    "sensor",
                                       "film",   "rfilter", "sampler", "integrator", "texture",
                                       "medium", "phase",   "volume"};
bool IsObjectTag(std::string_view tag) {
  return std::any_of(std::begin(kObjectTags), std::end(kObjectTags), [&](const char* t) { return tag == t; });
}
bool IsTransformOp(std::string_view tag) {
  return tag == "translate" || tag == "rotate" || tag == "scale" || tag == "matrix" || tag == "lookat";
}

struct Version {
  int major = 3, minor = 0, patch = 0;
  bool Before2() const { return major < 2; }
};

// One XML file in memory, with the byte offset of each line start (pugixml reports offsets).
struct Source {
  std::string name;  // as opened, for messages
  fs::path folder;
  pugi::xml_document doc;
  std::vector<std::size_t> line_starts;
  Version version;

  std::uint64_t LineOf(std::ptrdiff_t offset) const {
    if (offset < 0) return 0;
    return std::uint64_t(std::upper_bound(line_starts.begin(), line_starts.end(), std::size_t(offset)) -
                         line_starts.begin());
  }
  Where At(const pugi::xml_node& n) const { return {name, LineOf(n.offset_debug())}; }
};

std::vector<std::string_view> SplitList(std::string_view s) {
  std::vector<std::string_view> out;
  std::size_t i = 0;
  const auto sep = [](char c) { return c == ',' || c == ' ' || c == '\t' || c == '\n' || c == '\r'; };
  while (i < s.size()) {
    while (i < s.size() && sep(s[i])) ++i;
    std::size_t j = i;
    while (j < s.size() && !sep(s[j])) ++j;
    if (j > i) out.push_back(s.substr(i, j - i));
    i = j;
  }
  return out;
}

// "toWorld" → "to_world", "diffuseReflectance" → "diffuse_reflectance" (Mitsuba's upgrade_tree).
std::string SnakeCase(std::string name) {
  for (std::size_t i = 0; i + 1 < name.size(); ++i) {
    if (std::islower(static_cast<unsigned char>(name[i])) &&
        std::isupper(static_cast<unsigned char>(name[i + 1]))) {
      name.insert(i + 1, "_");
      i += 2;
      while (i < name.size() && std::isupper(static_cast<unsigned char>(name[i]))) {
        name[i] = char(std::tolower(static_cast<unsigned char>(name[i])));
        ++i;
      }
      --i;
    }
  }
  return name;
}

// The attributes of one element after parameter substitution, each taken at most once; whatever
// is left when the element is done was not expected.
class Attributes {
 public:
  Attributes(const Source& src, const pugi::xml_node& node, std::string tag,
             const std::vector<std::pair<std::string, std::string>>& params)
      : where_(src.At(node)), tag_(std::move(tag)) {
    for (const pugi::xml_attribute& a : node.attributes()) {
      std::string value = a.value();
      if (value.find('$') != std::string::npos) {
        for (const auto& [name, v] : params) {
          const std::string key = "$" + name;
          for (std::size_t at = value.find(key); at != std::string::npos; at = value.find(key, at + v.size()))
            value.replace(at, key.size(), v);
        }
        if (value.find('$') != std::string::npos)
          ThrowBadInput(where_.str() + ": <" + tag_ + "> attribute '" + a.name() +
                        "': undefined parameter in " + Quote(value));
      }
      attrs_.emplace_back(a.name(), std::move(value));
    }
  }

  std::optional<std::string> Take(std::string_view name) {
    for (auto& [n, v] : attrs_) {
      if (n == name && !taken(n)) {
        taken_.push_back(n);
        return v;
      }
    }
    return std::nullopt;
  }
  std::string Need(std::string_view name) {
    std::optional<std::string> v = Take(name);
    if (!v) ThrowBadInput(where_.str() + ": <" + tag_ + "> needs the attribute '" + std::string(name) + "'");
    return *v;
  }
  void Done() const {
    for (const auto& [n, v] : attrs_)
      if (!taken(n)) ThrowBadInput(where_.str() + ": <" + tag_ + ">: unexpected attribute '" + n + "'");
  }
  const Where& where() const { return where_; }
  const std::string& tag() const { return tag_; }

 private:
  bool taken(const std::string& n) const {
    return std::find(taken_.begin(), taken_.end(), n) != taken_.end();
  }
  Where where_;
  std::string tag_;
  std::vector<std::pair<std::string, std::string>> attrs_;
  std::vector<std::string> taken_;
};

double Number(std::string_view text, const Attributes& at, std::string_view what) {
  std::string_view t = TrimBlanks(text);
  if (!t.empty() && t.front() == '+') t.remove_prefix(1);
  double v = 0;
  const auto [ptr, ec] = std::from_chars(t.data(), t.data() + t.size(), v);
  if (t.empty() || ec != std::errc() || ptr != t.data() + t.size() || !std::isfinite(v))
    ThrowBadInput(at.where().str() + ": <" + at.tag() + "> " + std::string(what) + ": bad number " +
                  Quote(text));
  return v;
}

glm::dvec3 Vector3(std::string_view text, const Attributes& at, std::string_view what) {
  const std::vector<std::string_view> parts = SplitList(text);
  if (parts.size() != 3)
    ThrowBadInput(at.where().str() + ": <" + at.tag() + "> " + std::string(what) + " needs 3 numbers, got " +
                  Quote(text));
  return {Number(parts[0], at, what), Number(parts[1], at, what), Number(parts[2], at, what)};
}

// x, y, z attributes or one value (1 or 3 numbers); missing components are `fill`.
glm::dvec3 XyzOrValue(Attributes& at, double fill) {
  const std::optional<std::string> value = at.Take("value");
  const std::optional<std::string> x = at.Take("x"), y = at.Take("y"), z = at.Take("z");
  if (value) {
    if (x || y || z)
      ThrowBadInput(at.where().str() + ": <" + at.tag() + ">: both 'value' and 'x'/'y'/'z' attributes");
    const std::vector<std::string_view> parts = SplitList(*value);
    if (parts.size() == 1) return glm::dvec3(Number(parts[0], at, "value"));
    if (parts.size() != 3)
      ThrowBadInput(at.where().str() + ": <" + at.tag() + "> value needs 1 or 3 numbers, got " +
                    Quote(*value));
    return {Number(parts[0], at, "value"), Number(parts[1], at, "value"), Number(parts[2], at, "value")};
  }
  return {x ? Number(*x, at, "x") : fill, y ? Number(*y, at, "y") : fill, z ? Number(*z, at, "z") : fill};
}

class Parser {
 public:
  Parser(Document& doc, const std::vector<std::pair<std::string, std::string>>& defines) : doc_(doc) {
    for (const auto& d : defines) AddParam(d.first, d.second);
  }

  void ParseRoot(const fs::path& path) {
    doc_.search_path.push_back(path.has_parent_path() ? path.parent_path() : fs::path("."));
    ParseFile(path, nullptr, nullptr, 0);
    if (!doc_.scene) ThrowBadInput(path.string() + ": the file has no <scene> element");
    ResolveReferences();
  }

 private:
  void AddParam(const std::string& name, const std::string& value) {
    for (const auto& p : params_)
      if (p.first == name) return;
    params_.emplace_back(name, value);
    // Longest first, so that $ab is not read as $a followed by "b".
    std::stable_sort(params_.begin(), params_.end(),
                     [](const auto& a, const auto& b) { return a.first.size() > b.first.size(); });
  }

  // Parses `path` (the root scene when parent is null, else an include into `parent`).
  void ParseFile(const fs::path& path, const Where* included_at, Object* parent, int include_depth) {
    std::error_code ec;
    const fs::path canonical = fs::weakly_canonical(path, ec);
    const fs::path key = ec ? path : canonical;
    const std::string by = included_at ? included_at->str() + ": <include>: " : std::string();
    if (include_depth > kMaxIncludeDepth)
      ThrowBadInput(by + "more than " + std::to_string(kMaxIncludeDepth) + " nested includes");
    if (std::find(include_stack_.begin(), include_stack_.end(), key) != include_stack_.end())
      ThrowBadInput(by + path.string() + " includes itself (an include cycle)");
    include_stack_.push_back(key);

    sources_.push_back(std::make_unique<Source>());
    Source& src = *sources_.back();
    src.name = path.string();
    src.folder = path.has_parent_path() ? path.parent_path() : fs::path(".");
    std::vector<unsigned char> bytes;
    try {
      bytes = ReadWholeFile(path);
    } catch (const Error& e) {
      throw Error(e.code(), by + e.what());
    }
    src.line_starts.push_back(0);
    for (std::size_t i = 0; i < bytes.size(); ++i)
      if (bytes[i] == '\n') src.line_starts.push_back(i + 1);
    const pugi::xml_parse_result result =
        src.doc.load_buffer(bytes.data(), bytes.size(), pugi::parse_default);
    if (!result)
      ThrowBadInput(src.name + ":" + std::to_string(src.LineOf(result.offset)) +
                    ": malformed XML: " + result.description());
    const pugi::xml_node root = src.doc.document_element();
    if (!root) ThrowBadInput(src.name + ": no XML element in the file");

    // The root's version (required in the scene file; an include without one keeps the parent's).
    src.version = included_at ? version_ : Version{};
    const pugi::xml_attribute version_attr = root.attribute("version");
    if (!version_attr && !included_at)
      ThrowBadInput(src.At(root).str() + ": <" + root.name() +
                    "> needs the attribute 'version' (e.g. \"3.0.0\")");
    if (version_attr) {
      std::string v = version_attr.value();
      for (const auto& [name, value] : params_) {  // the version may be a parameter too
        const std::string k = "$" + name;
        if (const std::size_t at = v.find(k); at != std::string::npos) v.replace(at, k.size(), value);
      }
      std::string spaced = v;
      std::replace(spaced.begin(), spaced.end(), '.', ' ');
      const std::vector<std::string_view> nums = SplitList(spaced);
      int vals[3] = {0, 0, 0};
      bool ok = nums.size() == 3;
      for (int i = 0; i < 3 && ok; ++i) {
        const auto [ptr, e] = std::from_chars(nums[i].data(), nums[i].data() + nums[i].size(), vals[i]);
        ok = e == std::errc() && ptr == nums[i].data() + nums[i].size() && vals[i] >= 0;
      }
      if (!ok)
        ThrowBadInput(src.At(root).str() + ": bad version " + Quote(v) + " (expected major.minor.patch)");
      src.version = {vals[0], vals[1], vals[2]};
    }
    const Version saved = version_;
    version_ = src.version;

    if (!parent) {
      if (std::string_view(root.name()) != "scene")
        ThrowUnsupported(src.At(root).str() + ": the root element is <" + root.name() +
                         ">; ooc imports a <scene>");
      Element(src, root, nullptr, 0, include_depth, true);
    } else if (std::string_view(root.name()) == "scene") {
      for (const pugi::xml_node& child : root.children())
        Element(src, child, parent, 1, include_depth, false);
    } else {
      Element(src, root, parent, 1, include_depth, true);
    }
    version_ = saved;
    include_stack_.pop_back();
  }

  void Element(const Source& src, const pugi::xml_node& node, Object* parent, int depth, int include_depth,
               bool file_root) {
    if (node.type() == pugi::node_comment || node.type() == pugi::node_declaration ||
        node.type() == pugi::node_pi || node.type() == pugi::node_doctype)
      return;
    if (node.type() != pugi::node_element)
      ThrowBadInput(src.At(node.parent()).str() + ": unexpected text inside <" + node.parent().name() + ">");
    if (depth > kMaxElementDepth)
      ThrowBadInput(src.At(node).str() + ": elements nested more than " + std::to_string(kMaxElementDepth) +
                    " deep");
    std::string tag = node.name();
    if (version_.Before2() && tag == "lookAt") tag = "lookat";
    Attributes at(src, node, tag, params_);
    if (file_root) at.Take("version");

    if (tag == "scene" || IsObjectTag(tag) || (tag == "spectrum" && node.attribute("type"))) {
      ObjectElement(src, node, parent, depth, include_depth, tag, at);
      return;
    }
    if (!parent) ThrowBadInput(at.where().str() + ": <" + tag + "> must be inside an object such as <scene>");
    if (IsTransformOp(tag))
      ThrowBadInput(at.where().str() + ": <" + tag + "> may only appear inside a <transform>");
    if (tag == "include") {
      const std::string name = at.Need("filename");
      at.Done();
      ParseFile(ResolvePath(doc_, src.folder, name), &at.where(), parent, include_depth + 1);
      return;
    }
    if (tag == "default") {
      const std::string name = at.Need("name"), value = at.Need("value");
      at.Done();
      if (name.empty()) ThrowBadInput(at.where().str() + ": <default> needs a non-empty name");
      AddParam(name, value);
      return;
    }
    if (tag == "alias") {
      const std::string id = at.Need("id"), as = at.Need("as");
      at.Done();
      if (ids_.count(as) || aliases_.count(as))
        ThrowBadInput(at.where().str() + ": <alias>: the id " + Quote(as) + " is taken");
      aliases_[as] = {id, at.where()};
      return;
    }
    if (tag == "path") {
      const fs::path folder = fs::path(at.Need("value"));
      at.Done();
      const fs::path p = folder.is_absolute() ? folder : src.folder / folder;
      std::error_code ec;
      if (!fs::is_directory(p, ec)) ThrowBadInput(at.where().str() + ": <path>: no folder " + p.string());
      doc_.search_path.insert(doc_.search_path.begin() + 1, p);
      return;
    }

    static const char* kPropertyTags[] = {"ref",   "float",  "integer", "boolean",  "string",
                                          "point", "vector", "rgb",     "spectrum", "transform"};
    if (std::none_of(std::begin(kPropertyTags), std::end(kPropertyTags),
                     [&](const char* t) { return tag == t; }))
      ThrowBadInput(at.where().str() + ": unexpected element <" + tag + ">");
    Property prop;
    prop.element = tag;
    prop.where = at.where();
    if (tag == "ref") {
      prop.kind = PropertyKind::kObject;
      prop.ref_id = at.Need("id");
      prop.name = at.Take("name").value_or("");
    } else {
      prop.name = at.Need("name");
      if (version_.Before2()) {
        prop.name = SnakeCase(prop.name);
        if (parent->tag == "bsdf" && parent->type == "diffuse" && prop.name == "diffuse_reflectance")
          prop.name = "reflectance";
      }
      PropertyValue(src, node, *parent, tag, at, &prop);
    }
    at.Done();
    if (tag != "transform")
      for (const pugi::xml_node& child : node.children())
        if (child.type() == pugi::node_element || child.type() == pugi::node_pcdata)
          ThrowBadInput(src.At(child).str() + ": <" + tag + "> cannot hold " +
                        (child.type() == pugi::node_pcdata ? std::string("text")
                                                           : "<" + std::string(child.name()) + ">"));
    parent->properties.push_back(std::move(prop));
  }

  void ObjectElement(const Source& src, const pugi::xml_node& node, Object* parent, int depth,
                     int include_depth, const std::string& tag, Attributes& at) {
    auto owned = std::make_unique<Object>();
    Object& obj = *owned;
    doc_.objects.push_back(std::move(owned));
    obj.tag = tag;
    obj.where = at.where();
    if (tag == "scene") {
      if (parent) ThrowBadInput(at.where().str() + ": <scene> inside another element");
      doc_.scene = &obj;
    } else {
      obj.type = at.Need("type");
      if (!parent) ThrowBadInput(at.where().str() + ": <" + tag + "> must be inside a <scene>");
    }
    obj.id = at.Take("id").value_or("");
    std::string name = at.Take("name").value_or("");
    if (version_.Before2()) name = SnakeCase(name);
    at.Done();
    if (!obj.id.empty()) {
      const auto [it, inserted] = ids_.try_emplace(obj.id, &obj);
      if (!inserted || aliases_.count(obj.id))
        ThrowBadInput(at.where().str() + ": " + obj.Describe() + ": the id " + Quote(obj.id) +
                      " is already used" + (inserted ? std::string() : " at " + it->second->where.str()));
    }
    for (const pugi::xml_node& child : node.children())
      Element(src, child, &obj, depth + 1, include_depth, false);
    if (parent) {
      Property prop;
      prop.name = name;
      prop.kind = PropertyKind::kObject;
      prop.element = tag;
      prop.where = obj.where;
      prop.object = &obj;
      parent->properties.push_back(std::move(prop));
    }
  }

  void PropertyValue(const Source& src, const pugi::xml_node& node, const Object& parent,
                     const std::string& tag, Attributes& at, Property* prop) {
    if (tag == "float") {
      prop->kind = PropertyKind::kFloat;
      prop->number = Number(at.Need("value"), at, "value");
    } else if (tag == "integer") {
      prop->kind = PropertyKind::kInteger;
      const std::string v = at.Need("value");
      const std::string_view t = TrimBlanks(v);
      if (!ParseInt64(t, &prop->integer))
        ThrowBadInput(at.where().str() + ": <integer>: bad integer " + Quote(v));
      prop->number = double(prop->integer);
    } else if (tag == "boolean") {
      prop->kind = PropertyKind::kBoolean;
      std::string v = at.Need("value");
      std::transform(v.begin(), v.end(), v.begin(), [](unsigned char c) { return char(std::tolower(c)); });
      if (v != "true" && v != "false")
        ThrowBadInput(at.where().str() + ": <boolean>: " + Quote(v) + " is neither true nor false");
      prop->boolean = v == "true";
    } else if (tag == "string") {
      prop->kind = PropertyKind::kString;
      prop->text = at.Need("value");
    } else if (tag == "point" || tag == "vector") {
      prop->kind = PropertyKind::kVector;
      prop->vector = XyzOrValue(at, 0.0);
    } else if (tag == "rgb") {
      prop->kind = PropertyKind::kColor;
      const std::string v = at.Need("value");
      const std::vector<std::string_view> parts = SplitList(v);
      if (parts.size() == 1) {
        prop->vector = glm::dvec3(Number(parts[0], at, "value"));
      } else if (parts.size() == 3) {
        prop->vector = {Number(parts[0], at, "value"), Number(parts[1], at, "value"),
                        Number(parts[2], at, "value")};
      } else {
        ThrowBadInput(at.where().str() + ": <rgb> value needs 1 or 3 numbers, got " + Quote(v));
      }
    } else if (tag == "spectrum") {
      prop->kind = PropertyKind::kColor;
      prop->vector = Spectrum(src, parent, at, prop->name);
    } else if (tag == "transform") {
      prop->kind = PropertyKind::kTransform;
      prop->transform = Transform(src, node);
    } else {
      ThrowBadInput(at.where().str() + ": unexpected element <" + tag + ">");
    }
  }

  // A <spectrum> value: one number (a constant), wavelength:value pairs, or a file of pairs.
  glm::dvec3 Spectrum(const Source& src, const Object& parent, Attributes& at, const std::string& name) {
    const std::optional<std::string> value = at.Take("value"), filename = at.Take("filename");
    if (value.has_value() == filename.has_value())
      ThrowBadInput(at.where().str() + ": <spectrum> needs one of the attributes 'value' and 'filename'");
    // Mitsuba's RGB modes: an emitter's spectrum is radiance (no illuminant, only negatives
    // clamped); any other is reflectance-like (under the illuminant), clamped to [0, 1] unless it
    // is an index of refraction.
    const bool emitter = parent.tag == "emitter";
    const bool unbounded = name == "eta" || name == "k" || name == "int_ior" || name == "ext_ior";
    std::vector<double> w, v;
    if (value) {
      const std::vector<std::string_view> parts = SplitList(*value);
      if (parts.size() == 1 && parts[0].find(':') == std::string_view::npos)
        return glm::dvec3(Number(parts[0], at, "value"));
      for (std::string_view p : parts) {
        const std::size_t colon = p.find(':');
        if (colon == std::string_view::npos)
          ThrowBadInput(at.where().str() + ": <spectrum>: " + Quote(p) + " is not a wavelength:value pair");
        w.push_back(Number(p.substr(0, colon), at, "wavelength"));
        v.push_back(Number(p.substr(colon + 1), at, "value"));
      }
    } else {
      ReadSpectrumFile(ResolvePath(doc_, src.folder, *filename), &w, &v);
    }
    for (std::size_t i = 1; i < w.size(); ++i)
      if (w[i] < w[i - 1])
        ThrowBadInput(at.where().str() + ": <spectrum>: the wavelengths must increase (" +
                      std::to_string(w[i - 1]) + " before " + std::to_string(w[i]) + ")");
    if (w.empty()) ThrowBadInput(at.where().str() + ": <spectrum> has no wavelength:value pairs");
    if (emitter) return SpectrumToRgb(w, v, false);
    if (!unbounded) return SpectrumToRgb(w, v, true);
    {
      // Reflectance-like but not clamped to 1: scale a copy of the pairs into [0, 1] and back.
      double top = 1.0;
      for (double x : v) top = std::max(top, std::abs(x));
      std::vector<double> scaled(v);
      for (double& x : scaled) x /= top;
      return glm::max(SpectrumToRgb(w, scaled, true) * top, 0.0);
    }
  }

  void ReadSpectrumFile(const fs::path& path, std::vector<double>* w, std::vector<double>* v) {
    constexpr std::size_t kMaxPairs = 1u << 20;
    BufferedFile file(path);
    std::string line;
    while (file.ReadLine(&line, 1 << 16)) {
      Tokenizer tok(line);
      std::string_view a, b, rest;
      if (!tok.Next(&a) || a.front() == '#') continue;
      double x = 0, y = 0;
      const std::string at = file.name() + ":" + std::to_string(file.line_number()) + ": ";
      const auto num = [&](std::string_view t, double* out) {
        const auto [ptr, ec] = std::from_chars(t.data(), t.data() + t.size(), *out);
        return ec == std::errc() && ptr == t.data() + t.size() && std::isfinite(*out);
      };
      if (!tok.Next(&b) || tok.Next(&rest) || !num(a, &x) || !num(b, &y))
        ThrowBadInput(at + "expected 'wavelength value'");
      if (w->size() == kMaxPairs) ThrowBadInput(at + "more than " + std::to_string(kMaxPairs) + " pairs");
      w->push_back(x);
      v->push_back(y);
    }
  }

  glm::dmat4 Transform(const Source& src, const pugi::xml_node& node) {
    glm::dmat4 m(1.0);
    for (const pugi::xml_node& child : node.children()) {
      if (child.type() == pugi::node_comment) continue;
      if (child.type() != pugi::node_element)
        ThrowBadInput(src.At(node).str() + ": unexpected text inside <transform>");
      std::string tag = child.name();
      if (version_.Before2() && tag == "lookAt") tag = "lookat";
      Attributes at(src, child, tag, params_);
      if (!IsTransformOp(tag))
        ThrowBadInput(at.where().str() + ": <" + tag +
                      "> inside <transform> (expected translate, rotate, scale, "
                      "matrix or lookat)");
      if (child.first_child()) ThrowBadInput(at.where().str() + ": <" + tag + "> cannot hold other elements");
      glm::dmat4 op(1.0);
      if (tag == "translate") {
        op = Translate(XyzOrValue(at, 0.0));
      } else if (tag == "scale") {
        op = Scale(XyzOrValue(at, 1.0));
      } else if (tag == "rotate") {
        const glm::dvec3 axis = XyzOrValue(at, 0.0);
        const double angle = Number(at.Need("angle"), at, "angle");
        if (!(glm::length(axis) > 0)) ThrowBadInput(at.where().str() + ": <rotate> needs a non-zero axis");
        op = Rotate(axis, angle);
      } else if (tag == "matrix") {
        const std::string v = at.Need("value");
        const std::vector<std::string_view> parts = SplitList(v);
        if (parts.size() == 16) {
          for (int r = 0; r < 4; ++r)
            for (int c = 0; c < 4; ++c) op[c][r] = Number(parts[std::size_t(r * 4 + c)], at, "value");
        } else if (parts.size() == 9) {
          for (int r = 0; r < 3; ++r)
            for (int c = 0; c < 3; ++c) op[c][r] = Number(parts[std::size_t(r * 3 + c)], at, "value");
        } else {
          ThrowBadInput(at.where().str() + ": <matrix> needs 16 (or 9) numbers, got " +
                        std::to_string(parts.size()));
        }
      } else {  // lookat
        const glm::dvec3 origin = Vector3(at.Need("origin"), at, "origin");
        const glm::dvec3 target = Vector3(at.Need("target"), at, "target");
        const std::optional<std::string> up = at.Take("up");
        if (!LookAt(origin, target, up ? Vector3(*up, at, "up") : glm::dvec3(0.0), &op))
          ThrowBadInput(at.where().str() +
                        ": <lookat>: origin and target coincide or up is parallel to the view");
      }
      at.Done();
      m = op * m;
    }
    return m;
  }

  void ResolveReferences() {
    for (const auto& obj : doc_.objects) {
      for (Property& p : obj->properties) {
        if (p.ref_id.empty()) continue;
        std::string id = p.ref_id;
        for (int hops = 0; hops <= int(aliases_.size()); ++hops) {
          const auto a = aliases_.find(id);
          if (a == aliases_.end()) break;
          id = a->second.first;
        }
        const auto it = ids_.find(id);
        if (it == ids_.end())
          ThrowBadInput(p.where.str() + ": <ref id=" + Quote(p.ref_id) + ">: no object has this id");
        p.object = it->second;
        if (p.object->tag == "scene") ThrowBadInput(p.where.str() + ": <ref> to the <scene>");
      }
    }
  }

  Document& doc_;
  std::vector<std::unique_ptr<Source>> sources_;
  std::vector<std::pair<std::string, std::string>> params_;
  std::unordered_map<std::string, Object*> ids_;
  std::unordered_map<std::string, std::pair<std::string, Where>> aliases_;
  std::vector<fs::path> include_stack_;
  Version version_;
};

}  // namespace

fs::path ResolvePath(const Document& doc, const fs::path& first, const std::string& name) {
  const fs::path p(name);
  if (p.is_absolute()) return p;
  std::error_code ec;
  if (fs::exists(first / p, ec)) return first / p;
  for (const fs::path& folder : doc.search_path)
    if (fs::exists(folder / p, ec)) return folder / p;
  return first / p;
}

Document ParseScene(const fs::path& path, const std::vector<std::pair<std::string, std::string>>& defines) {
  Document doc;
  Parser parser(doc, defines);
  parser.ParseRoot(path);
  return doc;
}

}  // namespace ooc::prep::detail::mitsuba
