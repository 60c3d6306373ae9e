#!/usr/bin/env bash
# Installs everything splitray needs to build, test and run, from Debian's packages.
# Idempotent: packages already present are left alone and apt is not touched.
# Works as root on a fresh Debian bookworm machine (or with sudo).
set -euo pipefail

# What the build and the tests use today; each later part adds its own here.
packages=(
  build-essential cmake ninja-build pkg-config git
  libembree-dev libtbb-dev libglm-dev
  libopenexr-dev libpng-dev
  libtinygltf-dev libtinyobjloader-dev nlohmann-json3-dev
  libflatbuffers-dev flatbuffers-compiler libcli11-dev
  libzmq3-dev cppzmq-dev
  liblz4-dev libzstd-dev
  libgtest-dev
  libglfw3-dev libgl-dev libgl1-mesa-dri libimgui-dev libstb-dev libdraco-dev libmeshoptimizer-dev
  xvfb xauth
  python3-flatbuffers python3-zmq
  iproute2
  assimp-testmodels  # real glTF and OBJ files no one here wrote, for the tests of real files
)

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q 'install ok installed' || missing+=("$p")
done

if ((${#missing[@]} == 0)); then
  exit 0
fi

sudo=()
if [[ $(id -u) -ne 0 ]]; then sudo=(sudo); fi
echo "installing: ${missing[*]}" >&2
export DEBIAN_FRONTEND=noninteractive
"${sudo[@]}" apt-get update -q
"${sudo[@]}" apt-get install -y -q --no-install-recommends "${missing[@]}"
