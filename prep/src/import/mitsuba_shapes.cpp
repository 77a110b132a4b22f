// Mitsuba's built-in shapes as triangles (mitsuba_xml.h), in object space; the importer's
// placement (SceneBuilder::Place) applies to_world, the BSDF and flip_normals.
//
// rectangle and cube are exact (2 and 12 triangles, faces in the order of Mitsuba's cube mesh:
// -y, +y, +x, +z, -x, -z). disk and sphere are analytic in Mitsuba and tessellated here: the disk
// as a fan of kDiskSegments triangles, the sphere as kSphereSegments × kSphereRings latitude-
// longitude cells (3,968 triangles) with radial shading normals. Both polygons are scaled so their
// area is the exact shape's (π and 4π): an emitter keeps its power, and the silhouette moves by
// under 0.1 % of the radius.
#include <cmath>
#include <glm/geometric.hpp>
#include <glm/vec3.hpp>

#include "import_common.h"
#include "mitsuba_xml.h"

namespace ooc::prep::detail::mitsuba {
namespace {

constexpr double kPi = 3.14159265358979323846;

void Add(SceneBuilder& builder, bool mirrored, glm::vec3 a, glm::vec3 b, glm::vec3 c,
         const glm::vec3* n = nullptr) {
  glm::vec3 p[3] = {a, b, c};
  glm::vec3 normals[3]{};
  if (n) normals[0] = n[0], normals[1] = n[1], normals[2] = n[2];
  if (mirrored) {
    std::swap(p[1], p[2]);
    std::swap(normals[1], normals[2]);
  }
  builder.AddTriangle(p, n ? normals : nullptr, builder.material_override().value_or(0));
}

glm::dvec3 SpherePoint(int ring, int segment) {
  const double theta = kPi * ring / kSphereRings, phi = 2.0 * kPi * segment / kSphereSegments;
  return {std::sin(theta) * std::cos(phi), std::sin(theta) * std::sin(phi), std::cos(theta)};
}

// The area of the unit-radius tessellation below, for the scale that makes it 4π.
double UnitSphereMeshArea() {
  double area = 0;
  for (int j = 0; j < kSphereRings; ++j)
    for (int i = 0; i < kSphereSegments; ++i) {
      const glm::dvec3 a = SpherePoint(j, i), b = SpherePoint(j + 1, i), c = SpherePoint(j + 1, i + 1),
                       d = SpherePoint(j, i + 1);
      if (j + 1 < kSphereRings) area += 0.5 * glm::length(glm::cross(b - a, c - a));
      if (j > 0) area += 0.5 * glm::length(glm::cross(c - a, d - a));
    }
  return area;
}

}  // namespace

void AddRectangle(SceneBuilder& builder, bool mirrored) {
  const glm::vec3 a(-1, -1, 0), b(1, -1, 0), c(1, 1, 0), d(-1, 1, 0);
  Add(builder, mirrored, a, b, c);
  Add(builder, mirrored, a, c, d);
}

void AddCube(SceneBuilder& builder, bool mirrored) {
  // Outward normal n and tangents u, v with u × v = n: the face's corners n ± u ± v run
  // counter-clockwise seen from outside.
  struct Face {
    glm::vec3 n, u, v;
  };
  static const Face kFaces[6] = {{{0, -1, 0}, {1, 0, 0}, {0, 0, 1}}, {{0, 1, 0}, {0, 0, 1}, {1, 0, 0}},
                                 {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}},  {{0, 0, 1}, {1, 0, 0}, {0, 1, 0}},
                                 {{-1, 0, 0}, {0, 0, 1}, {0, 1, 0}}, {{0, 0, -1}, {0, 1, 0}, {1, 0, 0}}};
  for (const Face& f : kFaces) {
    const glm::vec3 a = f.n - f.u - f.v, b = f.n + f.u - f.v, c = f.n + f.u + f.v, d = f.n - f.u + f.v;
    Add(builder, mirrored, a, b, c);
    Add(builder, mirrored, a, c, d);
  }
}

void AddDisk(SceneBuilder& builder, bool mirrored) {
  // N triangles of apex angle 2π/N have area N/2 · r² · sin(2π/N); r makes it π.
  const double step = 2.0 * kPi / kDiskSegments;
  const double r = std::sqrt(2.0 * kPi / (kDiskSegments * std::sin(step)));
  const auto ring = [&](int i) {
    return glm::vec3(float(r * std::cos(step * i)), float(r * std::sin(step * i)), 0.0f);
  };
  for (int i = 0; i < kDiskSegments; ++i) Add(builder, mirrored, glm::vec3(0), ring(i), ring(i + 1));
}

void AddSphere(SceneBuilder& builder, bool mirrored) {
  static const double scale = std::sqrt(4.0 * kPi / UnitSphereMeshArea());
  const auto point = [](int j, int i) { return glm::vec3(SpherePoint(j, i) * scale); };
  const auto normal = [](int j, int i) { return glm::vec3(SpherePoint(j, i)); };
  for (int j = 0; j < kSphereRings; ++j)
    for (int i = 0; i < kSphereSegments; ++i) {
      // Cell corners a (ring j), b, c (ring j + 1), d (ring j): a → b runs south, b → c east, so
      // (b − a) × (c − a) points out. At the north pole a = d, at the south pole b = c: those rows
      // keep the one triangle that is not degenerate.
      if (j + 1 < kSphereRings) {
        const glm::vec3 n[3] = {normal(j, i), normal(j + 1, i), normal(j + 1, i + 1)};
        Add(builder, mirrored, point(j, i), point(j + 1, i), point(j + 1, i + 1), n);
      }
      if (j > 0) {
        const glm::vec3 n[3] = {normal(j, i), normal(j + 1, i + 1), normal(j, i + 1)};
        Add(builder, mirrored, point(j, i), point(j + 1, i + 1), point(j, i + 1), n);
      }
    }
}

}  // namespace ooc::prep::detail::mitsuba
