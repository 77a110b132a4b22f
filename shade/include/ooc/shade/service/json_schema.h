// A JSON Schema (draft 2020-12) validator for the subset schemas/ uses, over nlohmann::json.
//
// Keywords: type, properties, required, additionalProperties (bool or schema), enum, const,
// minimum, maximum, exclusiveMinimum, exclusiveMaximum, minLength, maxLength, pattern
// (ECMAScript, unanchored as the spec says), items, minItems, maxItems, $ref to "#" or
// "#/$defs/NAME", oneOf, anyOf, allOf. Annotations ($schema, $id, $comment, title,
// description, default, examples) are ignored. Any other keyword is refused when the schema
// is loaded, so a schema never silently means less than it says.
#pragma once

#include <filesystem>
#include <nlohmann/json.hpp>
#include <optional>
#include <regex>
#include <string>
#include <string_view>
#include <unordered_map>

namespace ooc::shade {

// The first violation found, in document order of the schema's keywords.
struct SchemaViolation {
  std::string pointer;  // RFC 6901 pointer into the instance ("" = the root; "/a/0" ...)
  std::string message;  // what is wrong, e.g. "must be >= 0"; names no host path
};

class JsonSchema {
 public:
  // Compiles `schema`. Throws ooc::Error kUnsupported for a keyword outside the subset and
  // kBadInput for a malformed schema (bad regex, $ref to a missing $defs entry). Schemas are
  // trusted (they ship with the program); instances are not.
  explicit JsonSchema(nlohmann::json schema, std::string name = "schema");

  // Reads and compiles a schema file. Throws ooc::Error kBadInput naming the file.
  static JsonSchema Load(const std::filesystem::path& file);

  // One of the schemas compiled into the program from schemas/NAME.json ("job", "stats",
  // "inspect", "error", "job_status", "scene"). Throws ooc::Error kBadArguments for an
  // unknown name. The result is built once and cached; safe from any thread.
  static const JsonSchema& Builtin(std::string_view name);

  // Validates `instance`: nullopt when it conforms, else the first violation. Safe on
  // untrusted input: recursion follows the schema, so its depth is bounded by the schema's
  // (a $ref cycle would need a recursive schema, which the shipped ones are not).
  std::optional<SchemaViolation> Validate(const nlohmann::json& instance) const;

  const nlohmann::json& schema() const { return schema_; }

 private:
  std::optional<SchemaViolation> Check(const nlohmann::json& s, const nlohmann::json& v,
                                       const std::string& ptr, int depth) const;
  void Compile(const nlohmann::json& s, const std::string& where);
  const nlohmann::json& Resolve(const std::string& ref) const;

  nlohmann::json schema_;
  std::string name_;
  std::unordered_map<std::string, std::regex> patterns_;
};

// The raw text of schemas/NAME.json as compiled into the program; empty when unknown.
std::string_view EmbeddedSchemaText(std::string_view name);

// Appends an escaped reference token (RFC 6901: ~ -> ~0, / -> ~1) to a JSON pointer.
std::string AppendPointer(const std::string& pointer, std::string_view token);

}  // namespace ooc::shade
