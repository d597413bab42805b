#!/usr/bin/env bash
# Installs exactly the Debian packages fxr needs that are missing; idempotent
# (a second run installs nothing and does not touch apt). Needs root for apt.
set -euo pipefail

packages=(
  build-essential cmake ninja-build ccache pkg-config git xz-utils
  libeigen3-dev libyaml-cpp-dev libtinygltf-dev nlohmann-json3-dev libarchive-dev
  libembree-dev libopencv-dev libhdf5-dev libcli11-dev libspdlog-dev libdlib-dev libdlib-data
  googletest libgtest-dev libgmock-dev
  # OpenMP OpenBLAS: the pthread flavour fights libtorch's threads (design brief).
  libopenblas0-openmp
  # Live input (issue 25): the tests stream a video over UDP with ffmpeg;
  # fxr view's page is checked in headless Chromium.
  ffmpeg chromium
  # Training (issue 4): libtorch, and Debian's PyTorch for the speed reference.
  libtorch-dev python3-torch
  # ONNX export (issue 5): libonnx protobuf classes and checker (Node 20 + npm, on the
  # machine already, run onnxruntime-node in the tests).
  libonnx-dev libprotobuf-dev protobuf-compiler
  # Tests: Blender opens our glTF files; python3 checks CLI outputs (and
  # python3-opencv cuts a face-free clip from real footage).
  blender python3 python3-numpy python3-h5py python3-opencv
  # Live output (issue 15): the VMC protocol is OSC over UDP; liblo sends it.
  liblo-dev
  # Scale-out (issue 12): a one-node Slurm cluster in the tests, and the Gloo
  # headers libtorch's c10d ProcessGroupGloo includes.
  slurm-wlm munge libgloo-dev
)

missing=()
for p in "${packages[@]}"; do
  if [ "$(dpkg-query -W -f='${Status}' "$p" 2>/dev/null)" != "install ok installed" ]; then
    missing+=("$p")
  fi
done
if [ ${#missing[@]} -eq 0 ]; then
  echo "setup: all ${#packages[@]} packages present"
  exit 0
fi
echo "setup: installing ${missing[*]}"
sudo=""
[ "$(id -u)" -eq 0 ] || sudo="sudo"
export DEBIAN_FRONTEND=noninteractive
$sudo apt-get update -qq
$sudo apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
echo "setup: done"
