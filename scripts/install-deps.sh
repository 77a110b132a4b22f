#!/usr/bin/env bash
# Installs the Debian 12 packages the build, the tests and the renderer need, if missing.
# Idempotent: does nothing (and needs no root) when everything is present.
set -euo pipefail

packages=(
  build-essential cmake ninja-build pkg-config git
  libembree-dev libcgal-dev libgmp-dev libmpfr-dev libboost-dev
  libopenexr-dev libglm-dev
  libvulkan-dev mesa-vulkan-drivers vulkan-validationlayers glslang-tools glslang-dev
  nlohmann-json3-dev libcli11-dev libtinygltf-dev libstb-dev libpugixml-dev libxxhash-dev liburing-dev libpng-dev
  libcpp-httplib-dev libgtest-dev ccache clang-format
)

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done
if [ ${#missing[@]} -eq 0 ]; then
  exit 0
fi

echo "install-deps: installing ${missing[*]}" >&2
sudo=""
if [ "$(id -u)" -ne 0 ]; then
  if command -v sudo >/dev/null 2>&1; then sudo="sudo"; else
    echo "install-deps: need root (or sudo) to apt-get install: ${missing[*]}" >&2
    exit 1
  fi
fi
export DEBIAN_FRONTEND=noninteractive
$sudo apt-get update -qq
$sudo apt-get install -y -qq --no-install-recommends "${missing[@]}"
