// A render's images: the EXR (with the --aovs layers) and the --png preview.
#pragma once

#include <nlohmann/json.hpp>

#include "ooc/shade/render/render_options.h"
#include "prepared_view.h"
#include "resolve.h"

namespace ooc::shade::detail {

// Writes options.output and, when asked, options.png. A shard's image (p.shard set) carries
// `shard_record` (ShardRecord, shard_image.h) with its channels' checksums added. Throws
// kWriteFailure naming the path.
void WriteImages(const RenderOptions& options, const PreparedView& p, const ResolvedView& resolved,
                 nlohmann::json shard_record = nullptr);

}  // namespace ooc::shade::detail
