#!/usr/bin/env bash
# Installs, from Debian 12 packages, whatever handsplat needs and the machine lacks. Idempotent: when
# everything is present it only runs dpkg queries (well under a second) and never touches the network.
set -euo pipefail

packages=(
  build-essential cmake pkg-config
  opencl-headers opencl-clhpp-headers ocl-icd-opencl-dev pocl-opencl-icd clinfo clpeak oclgrind mesa-opencl-icd
  libeigen3-dev
  libopencv-core-dev libopencv-imgproc-dev libopencv-imgcodecs-dev libopencv-videoio-dev
  libopenexr-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  libcli11-dev nlohmann-json3-dev libfmt-dev libnanoflann-dev
  python3 python3-numpy python3-scipy python3-torch
  slurm-wlm munge # tests/batch/test_slurm_array.py starts a single-node SLURM of its own (tools/slurm/)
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

echo "setup: installing ${missing[*]}"
if [ "$(id -u)" -ne 0 ]; then
  echo "setup: these Debian packages are missing and installing them needs root: ${missing[*]}" >&2
  exit 1
fi
export DEBIAN_FRONTEND=noninteractive
apt-get update -qq
apt-get install -y -qq --no-install-recommends "${missing[@]}"
