// Error metrics between two RGB float images, as ../shared/scenes/README.md defines them (over
// every pixel and all three channels, emitter pixels included, d = test - ref).
#pragma once

#include <nlohmann/json.hpp>
#include <span>

namespace ooc::shade {

struct ImageMetrics {
  double mse = 0;             // mean(d²)
  double rmse = 0;            // sqrt(mse)
  double relmse = 0;          // mean(d² / (ref² + 0.01))
  double mean_rel_bias = 0;   // (mean(test) - mean(ref)) / mean(ref)
  double lum_mape = 0;        // mean(|lum(d)| / (lum(ref) + 0.01))
  double max_abs = 0;         // max |d|
  std::size_t nonfinite = 0;  // NaN or Inf values in test
};

// Precondition: test.size() == ref.size(), a multiple of 3 (OOC_CHECK).
ImageMetrics CompareImages(std::span<const float> test, std::span<const float> ref);
nlohmann::json ToJson(const ImageMetrics& m);

}  // namespace ooc::shade
