// A render's images: the EXR (with the --aovs layers) and the --png preview.
#pragma once

#include "ooc/shade/render/render_options.h"
#include "prepared_view.h"
#include "resolve.h"

namespace ooc::shade::detail {

// Writes options.output and, when asked, options.png. Throws kWriteFailure naming the path.
void WriteImages(const RenderOptions& options, const PreparedView& p, const ResolvedView& resolved);

}  // namespace ooc::shade::detail
