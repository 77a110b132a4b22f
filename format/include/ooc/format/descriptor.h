// The 64-bit chunk/block descriptor of the paper's "Data Layout of Chunks/Blocks".
//
//   bits  0..55  address (byte offset of the chunk in the archive, or a device offset)
//   bit   56     CPU write lock
//   bit   57     GPU write lock
//   bit   58     I/O lock (a load is in flight)
//   bit   59     resident on the device
//   bits 60..63  reserved for the procedure using the descriptor (4 bits)
//
// A wire format, so shifts and masks, never bitfields. On disk only the address is set; the
// reader rejects descriptors whose state bits are set (docs/format.md).
#pragma once

#include <cstdint>

namespace ooc {

class Descriptor {
 public:
  static constexpr int kAddressBits = 56;
  static constexpr std::uint64_t kAddressMask = (std::uint64_t{1} << kAddressBits) - 1;
  static constexpr int kCpuWriteLockBit = 56;
  static constexpr int kGpuWriteLockBit = 57;
  static constexpr int kIoLockBit = 58;
  static constexpr int kResidentBit = 59;
  static constexpr int kReservedShift = 60;
  static constexpr std::uint64_t kReservedMask = std::uint64_t{0xF} << kReservedShift;
  static constexpr std::uint64_t kMaxAddress = kAddressMask;
  static constexpr std::uint64_t kStateMask = ~kAddressMask;

  constexpr Descriptor() = default;
  constexpr explicit Descriptor(std::uint64_t bits) : bits_(bits) {}
  // Precondition: address <= kMaxAddress (checked by the archive writer before it calls this).
  static constexpr Descriptor FromAddress(std::uint64_t address) {
    return Descriptor(address & kAddressMask);
  }

  constexpr std::uint64_t bits() const { return bits_; }
  constexpr std::uint64_t address() const { return bits_ & kAddressMask; }
  constexpr void set_address(std::uint64_t a) { bits_ = (bits_ & ~kAddressMask) | (a & kAddressMask); }

  constexpr bool cpu_write_locked() const { return Get(kCpuWriteLockBit); }
  constexpr bool gpu_write_locked() const { return Get(kGpuWriteLockBit); }
  constexpr bool io_locked() const { return Get(kIoLockBit); }
  constexpr bool resident() const { return Get(kResidentBit); }
  constexpr void set_cpu_write_locked(bool v) { Set(kCpuWriteLockBit, v); }
  constexpr void set_gpu_write_locked(bool v) { Set(kGpuWriteLockBit, v); }
  constexpr void set_io_locked(bool v) { Set(kIoLockBit, v); }
  constexpr void set_resident(bool v) { Set(kResidentBit, v); }

  // The four bits reserved for computation in different procedures, as a value 0..15.
  constexpr unsigned reserved() const { return unsigned((bits_ & kReservedMask) >> kReservedShift); }
  constexpr void set_reserved(unsigned v) {
    bits_ = (bits_ & ~kReservedMask) | ((std::uint64_t{v} << kReservedShift) & kReservedMask);
  }

  constexpr bool operator==(const Descriptor&) const = default;

 private:
  constexpr bool Get(int bit) const { return (bits_ >> bit) & 1u; }
  constexpr void Set(int bit, bool v) {
    bits_ = v ? (bits_ | (std::uint64_t{1} << bit)) : (bits_ & ~(std::uint64_t{1} << bit));
  }
  std::uint64_t bits_ = 0;
};

static_assert(sizeof(Descriptor) == 8);

}  // namespace ooc
