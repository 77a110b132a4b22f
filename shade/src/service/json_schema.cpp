// A JSON Schema draft 2020-12 validator for the subset schemas/ uses (see json_schema.h).
// Nothing in Debian 12 validates nlohmann::json against 2020-12, and the subset is small enough
// to own.
#include "ooc/shade/service/json_schema.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <map>
#include <memory>
#include <mutex>
#include <set>

#include "ooc/format/error.h"
#include "ooc/format/json_reader.h"

namespace ooc::shade {
namespace {

using nlohmann::json;

// Keywords that only annotate; they never fail an instance.
const std::set<std::string>& AnnotationKeywords() {
  static const std::set<std::string> k = {"$schema",     "$id",     "$comment", "title",
                                          "description", "default", "examples", "$defs"};
  return k;
}

const std::set<std::string>& AssertionKeywords() {
  static const std::set<std::string> k = {"type",
                                          "properties",
                                          "required",
                                          "additionalProperties",
                                          "enum",
                                          "const",
                                          "minimum",
                                          "maximum",
                                          "exclusiveMinimum",
                                          "exclusiveMaximum",
                                          "minLength",
                                          "maxLength",
                                          "pattern",
                                          "items",
                                          "minItems",
                                          "maxItems",
                                          "$ref",
                                          "oneOf",
                                          "anyOf",
                                          "allOf"};
  return k;
}

bool HasType(const json& v, const std::string& type) {
  if (type == "null") return v.is_null();
  if (type == "boolean") return v.is_boolean();
  if (type == "object") return v.is_object();
  if (type == "array") return v.is_array();
  if (type == "string") return v.is_string();
  if (type == "number") return v.is_number();
  if (type == "integer") {
    if (v.is_number_integer()) return true;
    if (!v.is_number_float()) return false;
    const double d = v.get<double>();
    return std::isfinite(d) && d == std::floor(d);  // 2020-12: 1.0 is an integer
  }
  return false;
}

// Length in Unicode code points, as the spec counts minLength (UTF-8 continuation bytes skipped).
std::size_t CodePoints(const std::string& s) {
  std::size_t n = 0;
  for (unsigned char c : s) n += (c & 0xC0) != 0x80;
  return n;
}

std::string Short(const json& v) {
  std::string s = v.dump();
  if (s.size() > 40) s = s.substr(0, 37) + "...";
  return s;
}

std::string NumberText(double d) {
  json j = d;
  if (d == std::floor(d) && std::fabs(d) < 1e15) j = std::int64_t(d);
  return j.dump();
}

}  // namespace

std::string AppendPointer(const std::string& pointer, std::string_view token) {
  return AppendJsonPointer(pointer, token);
}

JsonSchema::JsonSchema(nlohmann::json schema, std::string name)
    : schema_(std::move(schema)), name_(std::move(name)) {
  Compile(schema_, "");
}

JsonSchema JsonSchema::Load(const std::filesystem::path& file) {
  std::ifstream f(file, std::ios::binary);
  if (!f) ThrowBadInput(file.string() + ": cannot open the schema");
  json j = json::parse(f, nullptr, false);
  if (j.is_discarded()) ThrowBadInput(file.string() + ": the schema is not valid JSON");
  return JsonSchema(std::move(j), file.filename().string());
}

const JsonSchema& JsonSchema::Builtin(std::string_view name) {
  static std::mutex mutex;
  static std::map<std::string, std::unique_ptr<JsonSchema>, std::less<>> cache;
  std::lock_guard lock(mutex);
  if (auto it = cache.find(name); it != cache.end()) return *it->second;
  const std::string_view text = EmbeddedSchemaText(name);
  if (text.empty()) ThrowBadArguments("no built-in schema '" + std::string(name) + "'");
  json j = json::parse(text, nullptr, false);
  if (j.is_discarded()) ThrowBadInput("schemas/" + std::string(name) + ".json: not valid JSON");
  auto schema = std::make_unique<JsonSchema>(std::move(j), "schemas/" + std::string(name) + ".json");
  return *cache.emplace(std::string(name), std::move(schema)).first->second;
}

void JsonSchema::Compile(const json& s, const std::string& where) {
  const std::string at = name_ + (where.empty() ? "" : " at " + where);
  if (s.is_boolean()) return;
  if (!s.is_object()) ThrowBadInput(at + ": a schema must be an object or a boolean");
  for (const auto& [key, value] : s.items()) {
    if (AnnotationKeywords().count(key)) continue;
    if (!AssertionKeywords().count(key))
      ThrowUnsupported(at + ": keyword '" + key + "' is outside the subset this validator implements");
  }
  if (s.contains("$defs"))
    for (const auto& [k, sub] : s["$defs"].items()) Compile(sub, AppendPointer(where + "/$defs", k));
  if (s.contains("properties")) {
    if (!s["properties"].is_object()) ThrowBadInput(at + ": properties must be an object");
    for (const auto& [k, sub] : s["properties"].items())
      Compile(sub, AppendPointer(where + "/properties", k));
  }
  if (s.contains("additionalProperties")) Compile(s["additionalProperties"], where + "/additionalProperties");
  if (s.contains("items")) Compile(s["items"], where + "/items");
  for (const char* k : {"oneOf", "anyOf", "allOf"})
    if (s.contains(k)) {
      if (!s[k].is_array() || s[k].empty()) ThrowBadInput(at + ": " + k + " must be a non-empty array");
      for (std::size_t i = 0; i < s[k].size(); ++i)
        Compile(s[k][i], where + "/" + k + "/" + std::to_string(i));
    }
  if (s.contains("pattern")) {
    if (!s["pattern"].is_string()) ThrowBadInput(at + ": pattern must be a string");
    const std::string p = s["pattern"].get<std::string>();
    try {
      patterns_.emplace(p, std::regex(p, std::regex::ECMAScript));
    } catch (const std::regex_error& e) {
      ThrowBadInput(at + ": bad pattern '" + p + "': " + e.what());
    }
  }
  if (s.contains("$ref")) {
    if (!s["$ref"].is_string()) ThrowBadInput(at + ": $ref must be a string");
    Resolve(s["$ref"].get<std::string>());  // throws when it names nothing
  }
  if (s.contains("type")) {
    const json& t = s["type"];
    if (!t.is_string() && !t.is_array()) ThrowBadInput(at + ": type must be a string or an array");
  }
  if (s.contains("required") && !s["required"].is_array()) ThrowBadInput(at + ": required must be an array");
  if (s.contains("enum") && !s["enum"].is_array()) ThrowBadInput(at + ": enum must be an array");
}

const json& JsonSchema::Resolve(const std::string& ref) const {
  if (ref == "#") return schema_;
  const std::string prefix = "#/$defs/";
  if (ref.rfind(prefix, 0) != 0)
    ThrowUnsupported(name_ + ": $ref '" + ref + "': only '#' and '#/$defs/NAME' references are supported");
  try {
    const json& target = schema_.at(json::json_pointer(ref.substr(1)));
    return target;
  } catch (const json::exception&) {
    ThrowBadInput(name_ + ": $ref '" + ref + "' names nothing");
  }
}

std::optional<SchemaViolation> JsonSchema::Validate(const json& instance) const {
  return Check(schema_, instance, "", 0);
}

std::optional<SchemaViolation> JsonSchema::Check(const json& s, const json& v, const std::string& ptr,
                                                 int depth) const {
  constexpr int kMaxDepth = 128;
  if (depth > kMaxDepth) return SchemaViolation{ptr, "nested too deeply"};
  if (s.is_boolean()) {
    if (s.get<bool>()) return std::nullopt;
    return SchemaViolation{ptr, "is not allowed"};
  }
  // Keywords in a fixed order (structure first, then values), so "the first violation" is stable.
  if (auto it = s.find("$ref"); it != s.end())
    if (auto e = Check(Resolve(it->get<std::string>()), v, ptr, depth + 1)) return e;

  if (auto it = s.find("type"); it != s.end()) {
    bool ok = false;
    std::string names;
    if (it->is_string()) {
      ok = HasType(v, it->get<std::string>());
      names = it->get<std::string>();
    } else {
      for (const auto& t : *it) {
        ok |= HasType(v, t.get<std::string>());
        names += (names.empty() ? "" : " or ") + t.get<std::string>();
      }
    }
    if (!ok) return SchemaViolation{ptr, "must be of type " + names};
  }
  if (auto it = s.find("const"); it != s.end() && v != *it)
    return SchemaViolation{ptr, "must be " + Short(*it)};
  if (auto it = s.find("enum"); it != s.end()) {
    bool found = false;
    for (const auto& e : *it) found |= (v == e);
    if (!found) {
      std::string list;
      for (const auto& e : *it) list += (list.empty() ? "" : ", ") + e.dump();
      return SchemaViolation{ptr, "must be one of " + list};
    }
  }

  if (v.is_number()) {
    const double d = v.get<double>();
    if (auto it = s.find("minimum"); it != s.end() && !(d >= it->get<double>()))
      return SchemaViolation{ptr, "must be >= " + NumberText(it->get<double>())};
    if (auto it = s.find("maximum"); it != s.end() && !(d <= it->get<double>()))
      return SchemaViolation{ptr, "must be <= " + NumberText(it->get<double>())};
    if (auto it = s.find("exclusiveMinimum"); it != s.end() && !(d > it->get<double>()))
      return SchemaViolation{ptr, "must be > " + NumberText(it->get<double>())};
    if (auto it = s.find("exclusiveMaximum"); it != s.end() && !(d < it->get<double>()))
      return SchemaViolation{ptr, "must be < " + NumberText(it->get<double>())};
  }

  if (v.is_string()) {
    const std::string& str = v.get_ref<const std::string&>();
    if (auto it = s.find("minLength"); it != s.end() && CodePoints(str) < it->get<std::size_t>())
      return SchemaViolation{
          ptr, "must be at least " + std::to_string(it->get<std::size_t>()) + " characters long"};
    if (auto it = s.find("maxLength"); it != s.end() && CodePoints(str) > it->get<std::size_t>())
      return SchemaViolation{
          ptr, "must be at most " + std::to_string(it->get<std::size_t>()) + " characters long"};
    if (auto it = s.find("pattern"); it != s.end()) {
      const std::string& p = it->get_ref<const std::string&>();
      if (!std::regex_search(str, patterns_.at(p)))
        return SchemaViolation{ptr, "must match the pattern " + p};
    }
  }

  if (v.is_array()) {
    if (auto it = s.find("minItems"); it != s.end() && v.size() < it->get<std::size_t>())
      return SchemaViolation{ptr, "must have at least " + std::to_string(it->get<std::size_t>()) + " items"};
    if (auto it = s.find("maxItems"); it != s.end() && v.size() > it->get<std::size_t>())
      return SchemaViolation{ptr, "must have at most " + std::to_string(it->get<std::size_t>()) + " items"};
    if (auto it = s.find("items"); it != s.end())
      for (std::size_t i = 0; i < v.size(); ++i)
        if (auto e = Check(*it, v[i], ptr + "/" + std::to_string(i), depth + 1)) return e;
  }

  if (v.is_object()) {
    if (auto it = s.find("required"); it != s.end())
      for (const auto& name : *it)
        if (!v.contains(name.get<std::string>()))
          return SchemaViolation{AppendPointer(ptr, name.get<std::string>()), "is required"};
    const auto props = s.find("properties");
    const auto extra = s.find("additionalProperties");
    for (const auto& [key, value] : v.items()) {
      const std::string child = AppendPointer(ptr, key);
      if (props != s.end() && props->contains(key)) {
        if (auto e = Check((*props)[key], value, child, depth + 1)) return e;
      } else if (extra != s.end()) {
        if (extra->is_boolean() && !extra->get<bool>())
          return SchemaViolation{child, "is not an allowed member"};
        if (auto e = Check(*extra, value, child, depth + 1)) return e;
      }
    }
  }

  if (auto it = s.find("allOf"); it != s.end())
    for (const auto& sub : *it)
      if (auto e = Check(sub, v, ptr, depth + 1)) return e;
  // anyOf / oneOf: when no branch fits, report the branch the author most likely meant: one
  // whose `const` discriminators ({"type": {"const": "point"}}) the instance matches, then the
  // failure that got deepest (a missing member counts at its parent's depth), then the first.
  auto plausible = [&](const json& sub) {
    const json& b = sub.is_object() && sub.contains("$ref") ? Resolve(sub["$ref"].get<std::string>()) : sub;
    if (!v.is_object() || !b.is_object() || !b.contains("properties")) return true;
    for (const auto& [k, p] : b["properties"].items())
      if (p.is_object() && p.contains("const") && v.contains(k) && v[k] != p["const"]) return false;
    return true;
  };
  auto rank = [](const SchemaViolation& e, bool fits) {
    int d = int(std::count(e.pointer.begin(), e.pointer.end(), '/'));
    if (e.message == "is required") --d;
    return (fits ? 1 << 20 : 0) + d;
  };
  auto best_of = [&](const json& branches, std::size_t& matches) {
    std::optional<SchemaViolation> best;
    int best_rank = -1;
    matches = 0;
    for (const auto& sub : branches) {
      auto e = Check(sub, v, ptr, depth + 1);
      if (!e) {
        ++matches;
        continue;
      }
      const int r = rank(*e, plausible(sub));
      if (r > best_rank) {
        best_rank = r;
        best = std::move(e);
      }
    }
    return best;
  };
  if (auto it = s.find("anyOf"); it != s.end()) {
    std::size_t matches = 0;
    auto best = best_of(*it, matches);
    if (matches == 0) return best;
  }
  if (auto it = s.find("oneOf"); it != s.end()) {
    std::size_t matches = 0;
    auto best = best_of(*it, matches);
    if (matches == 0) return best;
    if (matches > 1) return SchemaViolation{ptr, "matches more than one of the allowed forms"};
  }
  return std::nullopt;
}

}  // namespace ooc::shade
