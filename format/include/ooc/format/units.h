// Sizes on the command line and in JSON: "123", "64KiB", "256MiB", "2GiB".
#pragma once

#include <cstdint>
#include <string>
#include <string_view>

namespace ooc {

// Parses a byte size. Accepts a decimal integer with an optional binary suffix (KiB, MiB, GiB,
// TiB; also K/M/G/T and KB/MB/GB/TB read as the binary units). Throws Error(kBadArguments)
// naming `what` (the flag) on a malformed or overflowing value. Safe on any input.
std::uint64_t ParseSize(std::string_view text, std::string_view what);

// Parses a count: decimal digits only. Throws Error(kBadArguments) naming `what` when the text is
// not one; a count beyond 2^64 - 1 saturates to UINT64_MAX (never wraps), so the caller's range
// check refuses it and names its limit. Safe on any input.
std::uint64_t ParseCount(std::string_view text, std::string_view what);

// "1.50 MiB" style, for logs and inspect.
std::string FormatBytes(std::uint64_t bytes);

}  // namespace ooc
