#!/usr/bin/env bash
# The README's first command: install what is missing, build, prep the bundled Cornell box
# and render it to out/cornell-box.exr and out/cornell-box.png.
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/install-deps.sh
./scripts/build.sh
export XDG_RUNTIME_DIR="${XDG_RUNTIME_DIR:-/tmp}"
mkdir -p out
build_dir="${OOC_BUILD_DIR:-build}"
"$build_dir/ooc-prep" build examples/cornell-box/scene.obj -o out/cornell-box.ooc \
  --eye 0,0,3.9 --target 0,0,2.9 --up 0,1,0 --fov 39.3077 --fov-axis smaller \
  --resolution 256x256 --spp 1 --vpls 20000 --bounces 1
"$build_dir/ooc-prep" inspect out/cornell-box.ooc
"$build_dir/ooc-shade" render out/cornell-box.ooc -o out/cornell-box.exr --png out/cornell-box.png \
  --stats out/cornell-box.stats.json
echo "quickstart: wrote out/cornell-box.exr and out/cornell-box.png" >&2
