// Private to the Mitsuba 3 XML importer (import_mitsuba.cpp): the scene file read into a tree of
// objects with typed properties (mitsuba_xml.cpp), with `$name` parameters, <default>, <include>,
// <ref> / id, <alias> and <path> resolved as Mitsuba's XML parser resolves them; the transform
// operations (mitsuba_transform.cpp), spectra reduced to RGB (mitsuba_spectrum.cpp) and the built-in
// shapes as triangles (mitsuba_shapes.cpp). docs/mitsuba.md says what maps and what is approximated.
#pragma once

#include <cstdint>
#include <filesystem>
#include <glm/mat4x4.hpp>
#include <glm/vec3.hpp>
#include <memory>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace ooc::prep::detail {

class SceneBuilder;

namespace mitsuba {

// Where an element starts: "file:line" in messages.
struct Where {
  std::string file;
  std::uint64_t line = 0;
  std::string str() const { return file + ":" + std::to_string(line); }
};

enum class PropertyKind { kBoolean, kInteger, kFloat, kString, kVector, kColor, kTransform, kObject };

struct Object;

// One property of an object: <float name= value=>, <rgb>, <transform>, a nested object or a <ref>.
struct Property {
  std::string name;  // empty for a nested object or <ref> without a name
  PropertyKind kind = PropertyKind::kFloat;
  std::string element;  // the tag it was written with: "float", "rgb", "spectrum", "point", ...
  Where where;
  bool boolean = false;
  std::int64_t integer = 0;
  double number = 0;       // kFloat, and kInteger as a double
  std::string text;        // kString
  glm::dvec3 vector{0.0};  // kVector: point or vector; kColor: linear RGB
  glm::dmat4 transform{1.0};
  const Object* object = nullptr;  // kObject: the nested object, or the one a <ref> names
  std::string ref_id;              // kObject from a <ref>: the id it names (resolved after parsing)
  mutable bool used = false;       // read by the importer (every property must be)
};

// An object element: <shape type="obj">, <bsdf>, <emitter>, <sensor>, <film>, <integrator>, ...
struct Object {
  std::string tag;   // the element name: "scene", "shape", "bsdf", "emitter", "texture", ...
  std::string type;  // the plugin ("obj", "diffuse", "perspective", ...)
  std::string id;    // empty when it has none
  Where where;
  std::vector<Property> properties;  // in document order
  // "shape 'obj'" (with the id when there is one), for messages.
  std::string Describe() const;
};

// The parsed scene: every object (owned here), the root <scene>, and the folders relative file
// names are looked up in (the scene file's folder, then the <path> elements' folders).
struct Document {
  std::vector<std::unique_ptr<Object>> objects;
  const Object* scene = nullptr;
  std::vector<std::filesystem::path> search_path;
};

// The most nested <include>s (Mitsuba's MI_XML_INCLUDE_MAX_RECURSION) and element levels.
constexpr int kMaxIncludeDepth = 15;
constexpr int kMaxElementDepth = 64;

// Parses a Mitsuba 3 scene file (scene versions before 2.0.0 are upgraded as Mitsuba does:
// camelCase names become snake_case). `defines` are the command line's parameters, which win
// over <default>s. Malformed XML, missing or unexpected attributes, bad numbers, undefined
// parameters, unknown ids, duplicate ids, include cycles and depth limits throw Error kBadInput
// naming file:line; an element Mitsuba knows that ooc cannot map (a volume, a shape group) is left
// for the importer, which throws kUnsupported. Safe on untrusted input.
Document ParseScene(const std::filesystem::path& path,
                    const std::vector<std::pair<std::string, std::string>>& defines);

// A file name from the scene resolved like Mitsuba's file resolver: absolute as given, else the
// first of `search_path` (after `first`, the folder of the file that names it) where it exists,
// else in the scene's folder (which then fails to open with a message naming it).
std::filesystem::path ResolvePath(const Document& doc, const std::filesystem::path& first,
                                  const std::string& name);

// Transform operations (mitsuba_transform.cpp), as Mitsuba's Transform4f builds them.
glm::dmat4 Translate(const glm::dvec3& v);
glm::dmat4 Scale(const glm::dvec3& v);
glm::dmat4 Rotate(const glm::dvec3& axis, double angle_deg);  // right-handed; the axis is not normalised
// Camera-to-world: columns left = normalize(up × dir), up' = dir × left, dir = normalize(target −
// origin), origin. A zero `up` takes the first vector of the Duff et al. basis around dir (as
// Mitsuba does); returns false when up is parallel to dir (no frame).
bool LookAt(const glm::dvec3& origin, const glm::dvec3& target, glm::dvec3 up, glm::dmat4* out);

// Spectra to linear sRGB as Mitsuba's RGB modes reduce them (mitsuba_spectrum.cpp): wavelength
// (nm, increasing) : value pairs, linearly interpolated, zero outside their range, integrated
// over 360-830 nm against the CIE 1931 matching functions. An emitter's (or an index of
// refraction's) spectrum is scaled so that a constant 1 has Y = 1 and only negative channels are
// clamped; a reflectance is weighted by the illuminant and clamped to [0, 1]. See the file for
// the approximations.
glm::dvec3 SpectrumToRgb(const std::vector<double>& wavelengths, const std::vector<double>& values,
                         bool reflectance);

// The built-in shapes of mitsuba_shapes.cpp, added to `builder` in object space (the builder's
// placement maps them): rectangle [-1,1]² at z = 0 facing +z, cube [-1,1]³ facing out, disk of
// radius 1 at z = 0 facing +z, sphere of radius 1 around the origin facing out (the last two
// tessellated with the exact surface area). `mirrored` (a transform with a negative determinant)
// reverses the winding so that the front stays on the side of Mitsuba's normal.
void AddRectangle(SceneBuilder& builder, bool mirrored);
void AddCube(SceneBuilder& builder, bool mirrored);
void AddDisk(SceneBuilder& builder, bool mirrored);
void AddSphere(SceneBuilder& builder, bool mirrored);
constexpr int kDiskSegments = 128;
constexpr int kSphereSegments = 64, kSphereRings = 32;

}  // namespace mitsuba
}  // namespace ooc::prep::detail
