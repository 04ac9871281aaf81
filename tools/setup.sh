#!/usr/bin/env bash
# Installs whatever handsplat needs and the machine lacks: Debian 12 packages, and the viewer's npm packages
# as viewer/package-lock.json pins them. Idempotent: when everything is present it only runs dpkg queries and
# a file comparison (well under a second) and never touches the network.
set -euo pipefail

packages=(
  build-essential cmake pkg-config clang-format # clang-format: the style.clang_format test
  opencl-headers opencl-clhpp-headers ocl-icd-opencl-dev pocl-opencl-icd clinfo clpeak oclgrind mesa-opencl-icd
  libeigen3-dev
  libopencv-core-dev libopencv-imgproc-dev libopencv-imgcodecs-dev libopencv-videoio-dev
  libpng-dev # PNG written through libpng, so the program need not map imgcodecs (docs/startup.md)
  libopenexr-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  libcli11-dev nlohmann-json3-dev libfmt-dev libnanoflann-dev
  libcpp-httplib-dev chromium
  python3 python3-numpy python3-scipy python3-torch
  slurm-wlm munge # tests/batch/test_slurm_array.py starts a single-node SLURM of its own (tools/slurm/)
)

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

# Node.js and npm for the viewer's packages: Debian's npm only where no npm is on the PATH (a machine
# may carry another Node.js build, which Debian's npm would conflict with).
if ! command -v npm >/dev/null; then
  missing+=(npm)
fi

if [ ${#missing[@]} -gt 0 ]; then
  echo "setup: installing ${missing[*]}"
  if [ "$(id -u)" -ne 0 ]; then
    echo "setup: these Debian packages are missing and installing them needs root: ${missing[*]}" >&2
    exit 1
  fi
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

# The page's JavaScript packages (three.js, Spark, and playwright-core for its browser test), exactly as
# viewer/package-lock.json pins them; again only when the installed tree is not that lock's.
viewer="$(dirname "$0")/../viewer"
if ! cmp -s "$viewer/package-lock.json" "$viewer/node_modules/.package-lock.json.installed"; then
  echo "setup: npm ci in viewer/"
  (cd "$viewer" && npm ci --no-audit --no-fund --loglevel=error)
  cp "$viewer/package-lock.json" "$viewer/node_modules/.package-lock.json.installed"
fi
