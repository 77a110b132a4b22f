// Little-endian loads and stores at byte offsets, and the checksum of the archive and graph
// files. Private to format/src: memcpy only, so no alignment or aliasing assumptions.
#pragma once

#include <bit>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <span>
#include <string>
#include <vector>

namespace ooc::detail {

// The on-disk arrays (floats, BvhNode, Triangle, ...) are copied as host bytes, which is only
// the documented little-endian layout on a little-endian host.
static_assert(std::endian::native == std::endian::little, "ooc_format supports little-endian hosts only");

template <typename T>
inline void Store(std::span<std::byte> out, std::size_t offset, T value) {
  std::memcpy(out.data() + offset, &value, sizeof(T));
}
template <typename T>
inline T Load(std::span<const std::byte> in, std::size_t offset) {
  T value;
  std::memcpy(&value, in.data() + offset, sizeof(T));
  return value;
}

// Copies `count` elements of T from `in` at `offset` (already bounds checked by the caller).
template <typename T>
inline std::vector<T> LoadArray(std::span<const std::byte> in, std::size_t offset, std::size_t count) {
  std::vector<T> out(count);
  if (count) std::memcpy(out.data(), in.data() + offset, count * sizeof(T));
  return out;
}
template <typename T>
inline void StoreArray(std::span<std::byte> out, std::size_t offset, const std::vector<T>& v) {
  if (!v.empty()) std::memcpy(out.data() + offset, v.data(), v.size() * sizeof(T));
}

inline constexpr std::uint64_t AlignUp(std::uint64_t v, std::uint64_t a) { return (v + a - 1) / a * a; }

// True when [offset, offset + bytes) lies within a buffer of `size` bytes, checked by
// subtraction so no sum can wrap.
inline constexpr bool RangeFits(std::uint64_t offset, std::uint64_t bytes, std::uint64_t size) {
  return offset <= size && bytes <= size - offset;
}

std::uint64_t Checksum64(std::span<const std::byte> bytes);

// Readers compare checksums, except in the instrumented copy of the library that the fuzzers
// link (format/CMakeLists.txt defines FUZZING_BUILD_MODE_UNSAFE_FOR_PRODUCTION for it only), so
// mutated bytes reach the validation behind the checksums instead of stopping at them.
#ifdef FUZZING_BUILD_MODE_UNSAFE_FOR_PRODUCTION
inline constexpr bool kVerifyChecksums = false;
#else
inline constexpr bool kVerifyChecksums = true;
#endif
inline bool ChecksumMismatch(std::uint64_t computed, std::uint64_t stored) {
  return kVerifyChecksums && computed != stored;
}

// "0x1f40", for messages that name bit masks.
std::string Hex64(std::uint64_t v);

// errno text for write/read failures.
std::string ErrnoText(int err);

}  // namespace ooc::detail
