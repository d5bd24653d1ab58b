#!/usr/bin/env bash
# Installs the Debian packages Penumbra needs (idempotent). Run as root, or
# with sudo available. The list is every package the CMake build finds, plus
# Chromium and Blender for the walkthrough and bridge tests; then the viewer's npm packages (three.js,
# the Khronos glTF validator, playwright-core) into tools/viewer/node_modules.
set -euo pipefail

PACKAGES=(
  build-essential cmake ccache pkg-config
  libcgal-dev libembree-dev libopenmesh-dev libopenexr-dev libtbb-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  libcli11-dev nlohmann-json3-dev libtinyobjloader-dev libpng-dev libfmt-dev
  chromium blender
)
command -v npm > /dev/null || PACKAGES+=(nodejs npm)

# The viewer's packages, exactly as package-lock.json pins them.
npm_packages() {
  local viewer
  viewer="$(cd "$(dirname "${BASH_SOURCE[0]}")/viewer" && pwd)"
  if [ "$viewer/package-lock.json" -nt "$viewer/node_modules/.package-lock.json" ] || \
     [ ! -d "$viewer/node_modules/three" ]; then
    echo "setup: npm ci in $viewer"
    npm ci --prefix "$viewer" --no-audit --no-fund --loglevel=error
  fi
}

missing=()
for p in "${PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  echo "setup: all ${#PACKAGES[@]} packages present"
  npm_packages
  exit 0
fi

SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
echo "setup: installing ${missing[*]}"
$SUDO apt-get -o DPkg::Lock::Timeout=300 update -qq
DEBIAN_FRONTEND=noninteractive $SUDO apt-get -o DPkg::Lock::Timeout=300 install -y -qq \
  --no-install-recommends "${missing[@]}"
npm_packages
