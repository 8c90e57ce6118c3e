#!/usr/bin/env bash
# Install what eisph needs on Debian 12 (as root): Open MPI, hypre, libclang for rsmpi's
# bindgen, and a Rust toolchain if none is there. Safe to run again.
set -euo pipefail
pkgs=(libhypre-dev libopenmpi-dev openmpi-bin libclang-dev pkg-config build-essential)
missing=()
for p in "${pkgs[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  apt-get install -y -qq "${missing[@]}"
fi
# nvcc for the CUDA kernels (compiled to PTX at build time; no GPU needed), from the pip
# wheels pinned to the GPU machine's CUDA 13.0.
wheels=("nvidia-cuda-nvcc==13.0.*" "nvidia-nvvm==13.0.*" "nvidia-cuda-crt==13.0.*" "nvidia-cuda-runtime==13.0.*")
if ! python3 -c 'import nvidia, os, sys; sys.exit(0 if os.path.exists(list(nvidia.__path__)[0] + "/cu13/bin/nvcc") else 1)' 2>/dev/null; then
  python3 -m pip install -q "${wheels[@]}" || {
    echo "setup: could not install the nvcc wheels; eisph builds without CUDA kernels" >&2
  }
fi
if ! command -v cargo >/dev/null 2>&1; then
  if [ -x "$HOME/.cargo/bin/cargo" ]; then
    export PATH="$HOME/.cargo/bin:$PATH"
  else
    echo "setup: no Rust toolchain found: install Rust 1.85 or newer (rustup) first" >&2
    exit 1
  fi
fi
