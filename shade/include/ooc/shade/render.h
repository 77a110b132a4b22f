// `ooc-shade render`: seed Algorithm 3 (OUTOFCORESHADING) for one view of an archive.
#pragma once

#include <nlohmann/json.hpp>

#include "ooc/shade/render_options.h"

namespace ooc::shade {

// Renders options.view of options.archive through the out-of-core scheduler and writes the
// EXR (and PNG/stats when asked). Returns the stats record (DESIGN §10). Throws ooc::Error:
// kBadInput for a bad archive or graph, kResourceLimit when the budget cannot hold the largest
// block, kUnsupported when no usable Vulkan device exists, kWriteFailure for outputs.
nlohmann::json Render(const RenderOptions& options);

}  // namespace ooc::shade
