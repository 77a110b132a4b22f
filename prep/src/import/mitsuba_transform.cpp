// The transform operations of Mitsuba's <transform> (mitsuba_xml.h): each builds the matrix
// Mitsuba's Transform4f builds, and the XML reader composes them in document order (each new
// operation multiplies from the left, so the first one written is applied first).
#include <cmath>
#include <glm/geometric.hpp>

#include "mitsuba_xml.h"

namespace ooc::prep::detail::mitsuba {

glm::dmat4 Translate(const glm::dvec3& v) {
  glm::dmat4 m(1.0);
  m[3] = glm::dvec4(v, 1.0);
  return m;
}

glm::dmat4 Scale(const glm::dvec3& v) {
  glm::dmat4 m(1.0);
  m[0][0] = v.x;
  m[1][1] = v.y;
  m[2][2] = v.z;
  return m;
}

// Rodrigues' rotation matrix. Mitsuba 3.9.1 uses the axis as given, without normalising it (a
// longer axis scales as well), and so does this: the scene renders as its author saw it.
glm::dmat4 Rotate(const glm::dvec3& axis, double angle_deg) {
  constexpr double kPi = 3.14159265358979323846;
  const glm::dvec3 a = axis;
  const double s = std::sin(angle_deg * kPi / 180.0), c = std::cos(angle_deg * kPi / 180.0), t = 1.0 - c;
  glm::dmat4 m(1.0);  // m[column][row]
  m[0][0] = a.x * a.x * t + c;
  m[1][0] = a.x * a.y * t - a.z * s;
  m[2][0] = a.x * a.z * t + a.y * s;
  m[0][1] = a.x * a.y * t + a.z * s;
  m[1][1] = a.y * a.y * t + c;
  m[2][1] = a.y * a.z * t - a.x * s;
  m[0][2] = a.x * a.z * t - a.y * s;
  m[1][2] = a.y * a.z * t + a.x * s;
  m[2][2] = a.z * a.z * t + c;
  return m;
}

bool LookAt(const glm::dvec3& origin, const glm::dvec3& target, glm::dvec3 up, glm::dmat4* out) {
  const glm::dvec3 d = target - origin;
  const double len = glm::length(d);
  if (!(len > 0) || !std::isfinite(len)) return false;
  const glm::dvec3 dir = d / len;
  if (up == glm::dvec3(0.0)) {
    // The first vector of the orthonormal basis of Duff et al. 2017 ("Building an Orthonormal
    // Basis, Revisited", JCGT 6(1)) around dir.
    const double sign = std::copysign(1.0, dir.z);
    const double a = -1.0 / (sign + dir.z), b = dir.x * dir.y * a;
    up = glm::dvec3(1.0 + sign * dir.x * dir.x * a, sign * b, -sign * dir.x);
  }
  const glm::dvec3 left_unnormalized = glm::cross(up, dir);
  const double left_len = glm::length(left_unnormalized);
  if (!(left_len > 0) || !std::isfinite(left_len)) return false;
  const glm::dvec3 left = left_unnormalized / left_len;
  const glm::dvec3 new_up = glm::cross(dir, left);
  glm::dmat4 m(1.0);
  m[0] = glm::dvec4(left, 0.0);
  m[1] = glm::dvec4(new_up, 0.0);
  m[2] = glm::dvec4(dir, 0.0);
  m[3] = glm::dvec4(origin, 1.0);
  *out = m;
  return true;
}

}  // namespace ooc::prep::detail::mitsuba
