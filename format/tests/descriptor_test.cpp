// The paper's 64-bit chunk/block descriptor ("Data Layout of Chunks/Blocks"): every field owns
// exactly its bits.
#include "ooc/format/descriptor.h"

#include <gtest/gtest.h>

#include <cstdint>

namespace ooc {
namespace {

constexpr std::uint64_t Bit(int b) { return std::uint64_t{1} << b; }

// Distinct patterns over the address bits and the state bits.
const std::uint64_t kPatterns[] = {0,
                                   ~std::uint64_t{0},
                                   0x0123456789ABCDEFull,
                                   0xFEDCBA9876543210ull,
                                   0xAAAAAAAAAAAAAAAAull,
                                   0x5555555555555555ull};

TEST(Descriptor, LayoutConstantsMatchThePaper) {
  EXPECT_EQ(Descriptor::kAddressBits, 56);
  EXPECT_EQ(Descriptor::kAddressMask, 0x00FFFFFFFFFFFFFFull);
  EXPECT_EQ(Descriptor::kCpuWriteLockBit, 56);
  EXPECT_EQ(Descriptor::kGpuWriteLockBit, 57);
  EXPECT_EQ(Descriptor::kIoLockBit, 58);
  EXPECT_EQ(Descriptor::kResidentBit, 59);
  EXPECT_EQ(Descriptor::kReservedMask, 0xF000000000000000ull);
  EXPECT_EQ(Descriptor::kStateMask, 0xFF00000000000000ull);
  EXPECT_EQ(sizeof(Descriptor), 8u);
  EXPECT_EQ(Descriptor().bits(), 0u);
}

TEST(Descriptor, EachFlagSetterChangesOnlyItsBit) {
  struct Flag {
    int bit;
    void (Descriptor::*set)(bool);
    bool (Descriptor::*get)() const;
  };
  const Flag flags[] = {
      {56, &Descriptor::set_cpu_write_locked, &Descriptor::cpu_write_locked},
      {57, &Descriptor::set_gpu_write_locked, &Descriptor::gpu_write_locked},
      {58, &Descriptor::set_io_locked, &Descriptor::io_locked},
      {59, &Descriptor::set_resident, &Descriptor::resident},
  };
  for (const Flag& f : flags) {
    for (std::uint64_t p : kPatterns) {
      Descriptor d(p);
      (d.*f.set)(true);
      EXPECT_EQ(d.bits(), p | Bit(f.bit)) << "bit " << f.bit;
      EXPECT_TRUE((d.*f.get)());
      (d.*f.set)(false);
      EXPECT_EQ(d.bits(), p & ~Bit(f.bit)) << "bit " << f.bit;
      EXPECT_FALSE((d.*f.get)());
      // The getter reads exactly its bit.
      EXPECT_EQ((Descriptor(Bit(f.bit)).*f.get)(), true);
      EXPECT_EQ((Descriptor(~Bit(f.bit)).*f.get)(), false);
    }
  }
}

TEST(Descriptor, AllSixteenReservedValues) {
  for (std::uint64_t p : kPatterns) {
    for (unsigned v = 0; v < 16; ++v) {
      Descriptor d(p);
      d.set_reserved(v);
      EXPECT_EQ(d.reserved(), v);
      EXPECT_EQ(d.bits() & ~Descriptor::kReservedMask, p & ~Descriptor::kReservedMask) << "value " << v;
      EXPECT_EQ(d.bits() >> 60, v);
    }
  }
  Descriptor d;
  d.set_reserved(0x1F);  // only the low four bits are kept
  EXPECT_EQ(d.reserved(), 0xFu);
  EXPECT_EQ(d.bits(), 0xF000000000000000ull);
}

TEST(Descriptor, AddressMaxAndMasking) {
  const std::uint64_t max = (std::uint64_t{1} << 56) - 1;
  EXPECT_EQ(Descriptor::kMaxAddress, max);
  EXPECT_EQ(Descriptor::FromAddress(max).address(), max);
  EXPECT_EQ(Descriptor::FromAddress(max).bits(), max);
  EXPECT_EQ(Descriptor::FromAddress(max + 1).address(), 0u);  // bit 56 is masked off
  EXPECT_EQ(Descriptor::FromAddress(~std::uint64_t{0}).bits(), max);
  for (std::uint64_t p : kPatterns) {
    Descriptor d(p);
    d.set_address(0x123456789ABCull);
    EXPECT_EQ(d.address(), 0x123456789ABCull);
    EXPECT_EQ(d.bits() & Descriptor::kStateMask, p & Descriptor::kStateMask);  // state untouched
    d.set_address(~std::uint64_t{0});
    EXPECT_EQ(d.address(), max);
    EXPECT_EQ(d.bits() & Descriptor::kStateMask, p & Descriptor::kStateMask);
    EXPECT_EQ(Descriptor(p).address(), p & max);
  }
}

TEST(Descriptor, EveryBitBelongsToExactlyOneField) {
  for (int b = 0; b < 64; ++b) {
    const Descriptor d(Bit(b));
    const int owners = (d.address() != 0) + d.cpu_write_locked() + d.gpu_write_locked() + d.io_locked() +
                       d.resident() + (d.reserved() != 0);
    EXPECT_EQ(owners, 1) << "bit " << b;
  }
}

TEST(Descriptor, EqualityIsBitwise) {
  Descriptor a = Descriptor::FromAddress(4032), b = Descriptor::FromAddress(4032);
  EXPECT_EQ(a, b);
  b.set_io_locked(true);
  EXPECT_NE(a, b);
}

}  // namespace
}  // namespace ooc
