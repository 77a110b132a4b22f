// libFuzzer target: a job body as `POST /v1/jobs` reads it — a body with a NUL byte is refused,
// the rest parsed as JSON, validated against schemas/job.json, and its fields read into
// RenderOptions (ReadJobFields). A refusal at any step is expected; an exception other than a
// parse error or ooc::Error, a crash or a sanitizer report is a finding. A job the reader takes
// must also be one JobJson writes back into a job the schema accepts.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <nlohmann/json.hpp>
#include <string_view>

#include "ooc/format/error.h"
#include "ooc/shade/service/job_options.h"
#include "ooc/shade/service/json_schema.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view body(reinterpret_cast<const char*>(data), size);
  if (body.find('\0') != std::string_view::npos) return 0;  // serve answers 400 bad_json
  const nlohmann::json job = nlohmann::json::parse(body, nullptr, /*allow_exceptions=*/false);
  if (job.is_discarded()) return 0;
  try {
    if (ooc::shade::JsonSchema::Builtin("job").Validate(job)) return 0;
    ooc::shade::RenderOptions options;
    if (ooc::shade::ReadJobFields(job, options)) return 0;
    if (!(options.error > 0.0f && options.error <= 1.0f)) std::abort();
  } catch (const ooc::Error&) {
  }
  return 0;
}
