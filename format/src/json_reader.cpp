// JsonReader: typed, checked reads of JSON from a file, errors named by JSON pointer.
#include "ooc/format/json_reader.h"

#include <limits>

#include "ooc/format/error.h"

namespace ooc {

std::string AppendJsonPointer(const std::string& pointer, std::string_view token) {
  std::string out = pointer + "/";
  for (char c : token) {
    if (c == '~')
      out += "~0";
    else if (c == '/')
      out += "~1";
    else
      out += c;
  }
  return out;
}

JsonReader::JsonReader(const nlohmann::json& value, std::string where, std::string pointer)
    : value_(&value), where_(std::move(where)), pointer_(std::move(pointer)) {}

void JsonReader::Fail(const std::string& message) const {
  ThrowBadInput(where_ + ": " + (pointer_.empty() ? "/" : pointer_) + " " + message);
}

const nlohmann::json& JsonReader::Object() const {
  if (!value_->is_object()) Fail("must be an object");
  return *value_;
}

const nlohmann::json& JsonReader::Array() const {
  if (!value_->is_array()) Fail("must be an array");
  return *value_;
}

JsonReader JsonReader::Member(const std::string& key) const {
  if (auto m = Find(key)) return *m;
  Fail("is missing \"" + key + "\"");
}

std::optional<JsonReader> JsonReader::Find(const std::string& key) const {
  const auto it = Object().find(key);
  if (it == value_->end()) return std::nullopt;
  return JsonReader(*it, where_, AppendJsonPointer(pointer_, key));
}

std::size_t JsonReader::Size() const { return Array().size(); }

JsonReader JsonReader::Element(std::size_t i) const {
  if (i >= Size()) Fail("has no element " + std::to_string(i));
  return JsonReader((*value_)[i], where_, pointer_ + "/" + std::to_string(i));
}

std::uint64_t JsonReader::Unsigned() const {
  // Parsed text gives unsigned numbers, json built in C++ signed ones: accept both.
  if (value_->is_number_unsigned()) return value_->get<std::uint64_t>();
  if (value_->is_number_integer() && value_->get<std::int64_t>() >= 0)
    return std::uint64_t(value_->get<std::int64_t>());
  Fail("must be a non-negative integer");
}

std::int64_t JsonReader::Integer() const {
  if (value_->is_number_unsigned() &&
      value_->get<std::uint64_t>() > std::uint64_t(std::numeric_limits<std::int64_t>::max()))
    Fail("is too large");
  if (!value_->is_number_integer()) Fail("must be an integer");
  return value_->get<std::int64_t>();
}

double JsonReader::Number() const {
  if (!value_->is_number()) Fail("must be a number");
  return value_->get<double>();
}

bool JsonReader::Bool() const {
  if (!value_->is_boolean()) Fail("must be true or false");
  return value_->get<bool>();
}

const std::string& JsonReader::String() const {
  if (!value_->is_string()) Fail("must be a string");
  return value_->get_ref<const std::string&>();
}

}  // namespace ooc
