// Error metrics between two RGB float images (see image_metrics.h) and their JSON record.
#include "ooc/shade/output/image_metrics.h"

#include <cmath>

#include "ooc/format/error.h"

namespace ooc::shade {

ImageMetrics CompareImages(std::span<const float> test, std::span<const float> ref) {
  OOC_CHECK(test.size() == ref.size() && test.size() % 3 == 0);
  ImageMetrics m;
  if (test.empty()) return m;
  double sum_test = 0, sum_ref = 0, d2 = 0, rel = 0, lum = 0;
  for (std::size_t i = 0; i < test.size(); ++i) {
    if (!std::isfinite(test[i])) {
      ++m.nonfinite;
      continue;
    }
    const double d = double(test[i]) - double(ref[i]);
    d2 += d * d;
    rel += d * d / (double(ref[i]) * ref[i] + 0.01);
    sum_test += test[i];
    sum_ref += ref[i];
    m.max_abs = std::max(m.max_abs, std::abs(d));
  }
  for (std::size_t p = 0; p < test.size(); p += 3) {
    auto l = [](std::span<const float> v, std::size_t p) {
      return 0.2126 * v[p] + 0.7152 * v[p + 1] + 0.0722 * v[p + 2];
    };
    lum += std::abs(l(test, p) - l(ref, p)) / (l(ref, p) + 0.01);
  }
  const double n = double(test.size());
  m.mse = d2 / n;
  m.rmse = std::sqrt(m.mse);
  m.relmse = rel / n;
  m.mean_rel_bias = sum_ref != 0 ? (sum_test - sum_ref) / sum_ref : 0;
  m.lum_mape = lum / (n / 3);
  return m;
}

nlohmann::json ToJson(const ImageMetrics& m) {
  return {{"mse", m.mse},
          {"rmse", m.rmse},
          {"relmse", m.relmse},
          {"mean_rel_bias", m.mean_rel_bias},
          {"lum_mape", m.lum_mape},
          {"max_abs", m.max_abs},
          {"nonfinite", m.nonfinite}};
}

}  // namespace ooc::shade
