#!/usr/bin/env bash
# Configures and builds the project into ${OOC_BUILD_DIR:-build} (Ninja, RelWithDebInfo).
set -euo pipefail
cd "$(dirname "$0")/.."
build_dir="${OOC_BUILD_DIR:-build}"
if [ ! -f "$build_dir/build.ninja" ]; then
  launcher=()
  # ccache, where installed, makes rebuilds of unchanged sources (other build folders, CI) cheap.
  if command -v ccache >/dev/null; then launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache -DCMAKE_C_COMPILER_LAUNCHER=ccache); fi
  cmake -S . -B "$build_dir" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo "${launcher[@]}"
fi
cmake --build "$build_dir" -j "$(nproc)"
