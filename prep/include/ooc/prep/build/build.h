// `ooc-prep build`: Algorithm 1 of the paper (OUTOFCOREDATAPREPARATION) end to end.
#pragma once

#include <filesystem>
#include <nlohmann/json.hpp>
#include <vector>

#include "ooc/prep/build/build_options.h"

namespace ooc::prep {

// Converts options.input into the archive options.output (and its graph file), streaming
// chunks as they are made. Returns the JSON summary (counts, bytes, seconds per step).
// Throws ooc::Error on bad input (kBadInput), unsupported features, write failures and
// resource limits; never leaves a file at options.output that looks complete on failure.
nlohmann::json Build(const BuildOptions& options);

// The temporaries Build(options) makes beside the output in this process: the archive's and
// the graph file's "*.tmp-PID" and the sorts' "OUT.sort-tmp-PID/". Build removes them on every
// exit it sees; this is for a signal handler, which stops the process without unwinding.
std::vector<std::filesystem::path> BuildTemporaries(const BuildOptions& options);

}  // namespace ooc::prep
