// Byte sizes on the command line and in messages: ParseSize and FormatBytes (units.h).
#include "ooc/format/units.h"

#include <cctype>
#include <cstdio>

#include "ooc/format/error.h"

namespace ooc {

std::uint64_t ParseCount(std::string_view text, std::string_view what) {
  if (text.empty()) ThrowBadArguments(std::string(what) + ": '' is not a count");
  std::uint64_t value = 0;
  for (char c : text) {
    if (!std::isdigit(static_cast<unsigned char>(c)))
      ThrowBadArguments(std::string(what) + ": '" + std::string(text) + "' is not a count");
    const std::uint64_t digit = std::uint64_t(c - '0');
    value = value > (UINT64_MAX - digit) / 10 ? UINT64_MAX : value * 10 + digit;
  }
  return value;
}

std::uint64_t ParseSize(std::string_view text, std::string_view what) {
  auto fail = [&]() -> std::uint64_t {
    ThrowBadArguments(std::string(what) + ": '" + std::string(text) +
                      "' is not a size (use e.g. 123, 64KiB, 256MiB, 2GiB)");
  };
  std::size_t i = 0;
  std::uint64_t value = 0;
  if (text.empty() || !std::isdigit(static_cast<unsigned char>(text[0]))) return fail();
  for (; i < text.size() && std::isdigit(static_cast<unsigned char>(text[i])); ++i) {
    const std::uint64_t digit = std::uint64_t(text[i] - '0');
    if (value > (UINT64_MAX - digit) / 10) return fail();
    value = value * 10 + digit;
  }
  std::string suffix;
  for (; i < text.size(); ++i) suffix += char(std::tolower(static_cast<unsigned char>(text[i])));
  int shift = 0;
  if (suffix.empty() || suffix == "b")
    shift = 0;
  else if (suffix == "k" || suffix == "kib" || suffix == "kb")
    shift = 10;
  else if (suffix == "m" || suffix == "mib" || suffix == "mb")
    shift = 20;
  else if (suffix == "g" || suffix == "gib" || suffix == "gb")
    shift = 30;
  else if (suffix == "t" || suffix == "tib" || suffix == "tb")
    shift = 40;
  else
    return fail();
  if (shift > 0 && value > (UINT64_MAX >> shift)) return fail();
  return value << shift;
}

std::string FormatBytes(std::uint64_t bytes) {
  static const char* kUnits[] = {"B", "KiB", "MiB", "GiB", "TiB"};
  double v = double(bytes);
  int u = 0;
  while (v >= 1024.0 && u < 4) {
    v /= 1024.0;
    ++u;
  }
  char buf[32];
  if (u == 0)
    std::snprintf(buf, sizeof buf, "%llu B", static_cast<unsigned long long>(bytes));
  else
    std::snprintf(buf, sizeof buf, "%.2f %s", v, kUnits[u]);
  return buf;
}

}  // namespace ooc
