// Typed, checked reads of JSON that came from a file (a manifest, a job): every read names its
// JSON pointer, and a missing key or a wrong type is Error(kBadInput), never a nlohmann
// type_error (which, uncaught, aborts the process).
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <string_view>

namespace ooc {

// Appends an escaped reference token (RFC 6901: ~ -> ~0, / -> ~1) to a JSON pointer.
std::string AppendJsonPointer(const std::string& pointer, std::string_view token);

// A view of one value inside a JSON document: the value, the document's name (`where`, e.g.
// "scene.ooc: chunk 0 (manifest)") and the value's JSON pointer. Errors read
// "WHERE: /views/0/graph_file must be a non-empty string". The document must outlive the reader.
class JsonReader {
 public:
  JsonReader(const nlohmann::json& value, std::string where, std::string pointer = "");

  const nlohmann::json& json() const { return *value_; }
  // The JSON pointer of this value ("" for the root, as RFC 6901 has it).
  const std::string& pointer() const { return pointer_; }

  // Members of an object (Error when this is not an object): Member throws when `key` is
  // missing; Find returns nullopt.
  JsonReader Member(const std::string& key) const;
  std::optional<JsonReader> Find(const std::string& key) const;
  // Elements of an array (Error when this is not an array or i is out of range).
  std::size_t Size() const;
  JsonReader Element(std::size_t i) const;

  // The value as a type; Error naming the pointer when it has another one.
  const nlohmann::json& Object() const;
  const nlohmann::json& Array() const;
  std::uint64_t Unsigned() const;  // a non-negative integer
  std::int64_t Integer() const;
  double Number() const;  // any JSON number
  bool Bool() const;
  const std::string& String() const;
  bool IsNull() const { return value_->is_null(); }

  // Error(kBadInput) "WHERE: POINTER MESSAGE" (the pointer "/" for the root).
  [[noreturn]] void Fail(const std::string& message) const;

 private:
  const nlohmann::json* value_;
  std::string where_;
  std::string pointer_;
};

}  // namespace ooc
