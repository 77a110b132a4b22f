// Spectra to linear sRGB (mitsuba_xml.h), as Mitsuba 3's RGB modes reduce a <spectrum> of
// wavelength:value pairs: the pairs are interpolated linearly (zero outside their range),
// integrated over 360-830 nm against the CIE 1931 2° colour matching functions, and XYZ goes to
// linear sRGB (Rec. 709 primaries, D65 white).
//
// Two approximations, both measured against Mitsuba 3.9.1 (docs/mitsuba.md):
// * The matching functions are the multi-lobe Gaussian fit of Wyman, Sloan and Shirley, "Simple
//   Analytic Approximations to the CIE XYZ Color Matching Functions", JCGT 2(2), 2013, not the
//   tabulated CIE data: emitter spectra come out within 1 % of Mitsuba's RGB.
// * Mitsuba weights a reflectance spectrum by the D65 illuminant; here a 6504 K blackbody stands
//   in for D65 and the result is divided by the RGB of a constant 1 (so a flat spectrum is exactly
//   grey, as in Mitsuba): within about 0.01 of Mitsuba's RGB on the spectra of the tests.
#include <algorithm>
#include <cmath>
#include <glm/common.hpp>

#include "mitsuba_xml.h"

namespace ooc::prep::detail::mitsuba {
namespace {

constexpr double kLambdaMin = 360.0, kLambdaMax = 830.0;
constexpr int kSteps = 4700;  // 0.1 nm

double Lobe(double x, double mu, double sigma_below, double sigma_above) {
  const double t = (x - mu) / (x < mu ? sigma_below : sigma_above);
  return std::exp(-0.5 * t * t);
}

glm::dvec3 Cie1931(double lambda) {
  return {1.056 * Lobe(lambda, 599.8, 37.9, 31.0) + 0.362 * Lobe(lambda, 442.0, 16.0, 26.7) -
              0.065 * Lobe(lambda, 501.1, 20.4, 26.2),
          0.821 * Lobe(lambda, 568.8, 46.9, 40.5) + 0.286 * Lobe(lambda, 530.9, 16.3, 31.1),
          1.217 * Lobe(lambda, 437.0, 11.8, 36.0) + 0.681 * Lobe(lambda, 459.0, 26.0, 13.8)};
}

// Planck's law at 6504 K (relative): the stand-in for D65 in reflectance spectra.
double Illuminant(double lambda_nm) {
  const double l = lambda_nm * 1e-9;
  return 1.0 / (l * l * l * l * l * std::expm1(1.438777e-2 / (l * 6504.0)));
}

glm::dvec3 XyzToLinearSrgb(const glm::dvec3& c) {
  return {3.240479 * c.x - 1.537150 * c.y - 0.498535 * c.z, -0.969256 * c.x + 1.875991 * c.y + 0.041556 * c.z,
          0.055648 * c.x - 0.204043 * c.y + 1.057311 * c.z};
}

// XYZ of the spectrum over [360, 830] nm, weighted, with Y of a constant 1 (same weight) = 1.
glm::dvec3 Integrate(const std::vector<double>& w, const std::vector<double>& v, bool illuminant) {
  glm::dvec3 xyz(0.0);
  double y_norm = 0;
  std::size_t j = 0;
  for (int i = 0; i < kSteps; ++i) {
    const double lambda = kLambdaMin + (i + 0.5) * (kLambdaMax - kLambdaMin) / kSteps;
    const glm::dvec3 cmf = Cie1931(lambda) * (illuminant ? Illuminant(lambda) : 1.0);
    y_norm += cmf.y;
    if (lambda < w.front() || lambda > w.back()) continue;
    while (j + 2 < w.size() && w[j + 1] < lambda) ++j;
    const double span = w[j + 1] - w[j];
    const double t = span > 0 ? (lambda - w[j]) / span : 0.0;
    xyz += cmf * (v[j] * (1.0 - t) + v[j + 1] * t);
  }
  return xyz / y_norm;
}

}  // namespace

glm::dvec3 SpectrumToRgb(const std::vector<double>& wavelengths, const std::vector<double>& values,
                         bool reflectance) {
  if (wavelengths.size() < 2) {
    const double v = values.empty() ? 0.0 : values.front();
    return glm::dvec3(reflectance ? std::clamp(v, 0.0, 1.0) : std::max(v, 0.0));
  }
  glm::dvec3 rgb = XyzToLinearSrgb(Integrate(wavelengths, values, reflectance));
  if (reflectance) {
    static const glm::dvec3 white = XyzToLinearSrgb(Integrate({kLambdaMin, kLambdaMax}, {1.0, 1.0}, true));
    rgb /= white;
    return glm::clamp(rgb, 0.0, 1.0);
  }
  return glm::max(rgb, 0.0);
}

}  // namespace ooc::prep::detail::mitsuba
