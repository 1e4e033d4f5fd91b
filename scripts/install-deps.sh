#!/usr/bin/env bash
# Installs every build and test dependency of kinemo from Debian 12 packages.
# Idempotent: packages already present are left alone. Run as root or with sudo.
set -euo pipefail

packages=(
  build-essential cmake ninja-build pkg-config clang   # toolchain; clang for libFuzzer
  lld                            # faster linking (CMake falls back to GNU ld without it)
  libeigen3-dev                  # core, optim, fit: linear algebra
  nlohmann-json3-dev             # io: native JSON, OpenPose, KERAAL; server bodies
  libcli11-dev                   # apps/kinemo: command line
  libfmt-dev                     # messages and text output
  libgtest-dev libgmock-dev      # tests
  libbenchmark-dev               # bench/
  zlib1g-dev                     # io: gzip'd UI-PRMD files
  libceres-dev                   # optim tests (reference solver), fit batch mode
  libpagmo-dev                   # bench/optim_benchmark: PSO reference (optional)
  libopencv-dev                  # depth: PNG/JPEG images, calibration YAML
  libcpp-httplib-dev             # server
  libopenni2-dev                 # depth: optional OpenNI2 capture
  chromium ffmpeg opencv-doc     # browser test of the web coach
)

missing=()
# The web front end needs Node.js and npm; use the machine's if it has them (a newer Node.js
# from outside Debian conflicts with Debian's npm package).
command -v npm >/dev/null 2>&1 || packages+=(nodejs npm)
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]})); then
  SUDO=""
  [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  export DEBIAN_FRONTEND=noninteractive
  $SUDO apt-get update -q
  $SUDO apt-get install -y -q --no-install-recommends "${missing[@]}"
fi
echo "kinemo dependencies installed."
