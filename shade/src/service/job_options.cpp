// The fields of a serve job, each read into RenderOptions and written back from them in one row.
#include "ooc/shade/service/job_options.h"

#include <charconv>
#include <cstdint>
#include <cstdlib>
#include <exception>

#include "ooc/format/units.h"
#include "ooc/shade/core/eviction.h"

namespace ooc::shade {
namespace {

using nlohmann::json;

// One field of schemas/job.json besides "archive". read returns nullptr, or what is wrong with a
// value the schema let through; write gets the budget text JobJson was given.
struct JobField {
  const char* name;
  const char* (*read)(const json& value, RenderOptions& o);
  json (*write)(const RenderOptions& o, std::optional<std::string_view> device_budget_text);
};

// The float as the shortest decimal that reads back as it, so 0.05f goes as 0.05.
double ShortestDecimal(float x) {
  char text[32];
  const auto end = std::to_chars(text, text + sizeof text - 1, x).ptr;
  *end = '\0';
  return std::strtod(text, nullptr);
}

using Budget = std::optional<std::string_view>;

constexpr JobField kJobFields[] = {
    {"view",
     [](const json& v, RenderOptions& o) -> const char* {
       o.view = v.get<std::string>();
       return nullptr;
     },
     [](const RenderOptions& o, Budget) { return json(o.view); }},
    // The schema allows only the names of kStrategyChoices; Render parses the name.
    {"strategy",
     [](const json& v, RenderOptions& o) -> const char* {
       o.strategy = v.get<std::string>();
       return nullptr;
     },
     [](const RenderOptions& o, Budget) { return json(o.strategy); }},
    // The schema allows only the names of kEvictionChoices.
    {"eviction",
     [](const json& v, RenderOptions& o) -> const char* {
       o.eviction = ParseEviction(v.get<std::string>());
       return nullptr;
     },
     [](const RenderOptions& o, Budget) { return json(EvictionName(o.eviction)); }},
    {"device_budget",
     [](const json& v, RenderOptions& o) -> const char* {
       // A number beyond 2^64 - 1 parses as a double, which the schema's "integer" lets through
       // and get<std::uint64_t> would convert with undefined behaviour (it gave 2 GiB).
       if (!v.is_string() && !v.is_number_unsigned() &&
           !(v.is_number_integer() && v.get<std::int64_t>() >= 0))
         return "is not a size (at most 2^64 - 1 bytes)";
       try {
         o.device_budget =
             v.is_string() ? ParseSize(v.get<std::string>(), "device_budget") : v.get<std::uint64_t>();
       } catch (const std::exception&) {
         return "is not a size";
       }
       return nullptr;
     },
     [](const RenderOptions& o, Budget text) {
       return text ? json(std::string(*text)) : json(o.device_budget);
     }},
    {"host_budget",
     [](const json& v, RenderOptions& o) -> const char* {
       if (!v.is_string() && !v.is_number_unsigned() &&
           !(v.is_number_integer() && v.get<std::int64_t>() >= 0))
         return "is not a size (at most 2^64 - 1 bytes)";
       try {
         o.host_budget =
             v.is_string() ? ParseSize(v.get<std::string>(), "host_budget") : v.get<std::uint64_t>();
       } catch (const std::exception&) {
         return "is not a size";
       }
       return nullptr;
     },
     [](const RenderOptions& o, Budget) { return o.host_budget ? json(o.host_budget) : json(""); }},
    {"error",
     [](const json& v, RenderOptions& o) -> const char* {
       o.error = v.get<float>();
       return nullptr;
     },
     [](const RenderOptions& o, Budget) { return json(ShortestDecimal(o.error)); }},
    {"min_distance",
     [](const json& v, RenderOptions& o) -> const char* {
       o.min_distance = v.get<float>();
       return nullptr;
     },
     [](const RenderOptions& o, Budget) { return json(ShortestDecimal(o.min_distance)); }},
    // The schema allows only auto, on and off.
    {"clamp_compensation",
     [](const json& v, RenderOptions& o) -> const char* {
       o.clamp_compensation = ParseClampCompensation(v.get<std::string>());
       return nullptr;
     },
     [](const RenderOptions& o, Budget) { return json(ClampCompensationName(o.clamp_compensation)); }},
    {"exact",
     [](const json& v, RenderOptions& o) -> const char* {
       o.exact = v.get<bool>();
       return nullptr;
     },
     [](const RenderOptions& o, Budget) { return json(o.exact); }},
    {"aovs",
     [](const json& v, RenderOptions& o) -> const char* {
       o.aovs = v.get<bool>();
       return nullptr;
     },
     [](const RenderOptions& o, Budget) { return json(o.aovs); }},
    // The schema's pattern lets through I > N and counts beyond kMaxShards.
    {"shard",
     [](const json& v, RenderOptions& o) -> const char* {
       try {
         o.shard = ParseShard(v.get<std::string>(), "shard");
       } catch (const std::exception&) {
         return "is not a shard I/N with 1 <= I <= N <= 1024";
       }
       return nullptr;
     },
     [](const RenderOptions& o, Budget) {
       return o.shard ? json(std::to_string(o.shard->index) + "/" + std::to_string(o.shard->count))
                      : json("");
     }},
};

}  // namespace

std::optional<JobFieldError> ReadJobFields(const json& job, RenderOptions& options) {
  for (const JobField& f : kJobFields) {
    if (!job.contains(f.name)) continue;
    if (const char* wrong = f.read(job[f.name], options)) {
      const std::string pointer = std::string("/") + f.name;
      return JobFieldError{pointer, pointer + " " + wrong};
    }
  }
  return std::nullopt;
}

json JobJson(const RenderOptions& options, const std::function<bool(std::string_view)>& given,
             std::optional<std::string_view> device_budget_text) {
  json job = {{"archive", options.archive.string()}};
  for (const JobField& f : kJobFields) {
    if (!given(f.name)) continue;
    json value = f.write(options, device_budget_text);
    if ((value.is_string() && value.get_ref<const std::string&>().empty()) ||
        (value.is_boolean() && !value.get<bool>()))
      continue;
    job[f.name] = std::move(value);
  }
  return job;
}

}  // namespace ooc::shade
