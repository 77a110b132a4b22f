// A serve job's JSON (schemas/job.json) to RenderOptions and back: the one mapping of its fields.
//
// `serve` reads a POSTed job with ReadJobFields and `ooc-shade submit` writes one with JobJson, so
// a field means at the daemon what the flag of the same name means to `render`: view, strategy,
// eviction, device_budget (--device-budget), error, exact, aovs, shard.
#pragma once

#include <functional>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <string_view>

#include "ooc/shade/render/render_options.h"

namespace ooc::shade {

// Why a job that the schema accepted still cannot run.
struct JobFieldError {
  std::string pointer;  // RFC 6901 pointer to the field: "/device_budget"
  std::string message;  // "/device_budget is not a size"
};

// Sets the options that `job` (valid against schemas/job.json) names, leaving render's defaults
// for the fields it leaves out, and options.archive to the caller, who resolves it under its
// root. Returns the error for a device_budget string that ParseSize refuses (the schema's
// pattern lets through sizes beyond 64 bits), nullopt otherwise.
std::optional<JobFieldError> ReadJobFields(const nlohmann::json& job, RenderOptions& options);

// The job for `options`: "archive" (options.archive, relative to the daemon's --root) and each
// other field for which `given(name)` holds, except an empty string or a false boolean, which
// say no more than the field left out (`submit --view ''` asks for the default view).
// device_budget is `device_budget_text` where that is set (`submit` passes the size as the user
// wrote it, for the daemon to parse as it parses any client's), else options.device_budget in
// bytes. The error goes as the shortest decimal that reads back as the float.
nlohmann::json JobJson(const RenderOptions& options, const std::function<bool(std::string_view)>& given,
                       std::optional<std::string_view> device_budget_text = std::nullopt);

}  // namespace ooc::shade
