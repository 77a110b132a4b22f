// An axis-aligned box of floats, as stored in chunk headers and index entries.
#pragma once

namespace ooc {

// The default box is empty (lo > hi), so Extend() from it gives the box of what was added.
struct Bounds3 {
  float lo[3] = {+3.4e38f, +3.4e38f, +3.4e38f};
  float hi[3] = {-3.4e38f, -3.4e38f, -3.4e38f};
  bool empty() const { return lo[0] > hi[0] || lo[1] > hi[1] || lo[2] > hi[2]; }
  void Extend(const float p[3]) {
    for (int k = 0; k < 3; ++k) {
      lo[k] = p[k] < lo[k] ? p[k] : lo[k];
      hi[k] = p[k] > hi[k] ? p[k] : hi[k];
    }
  }
  void Extend(const Bounds3& b) {
    if (b.empty()) return;  // an empty box's lo/hi are sentinels, not points
    Extend(b.lo);
    Extend(b.hi);
  }
  bool operator==(const Bounds3&) const = default;
};

}  // namespace ooc
