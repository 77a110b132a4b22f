#!/usr/bin/env bash
# Formats the C++ sources in place with clang-format and the repository's .clang-format
# (the CTest `style.clang_format` checks the same files). GLSL is left alone.
#   scripts/format.sh [FILE...]     default: every tracked .cpp and .h
set -euo pipefail
cd "$(dirname "$0")/.."
if [ $# -eq 0 ]; then
  mapfile -t files < <(git ls-files '*.cpp' '*.h' | grep -v '^cmake/forbid_vulkan/')
  set -- "${files[@]}"
fi
clang-format -i --style=file "$@"
