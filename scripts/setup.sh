#!/usr/bin/env bash
# Install what eisph needs and build it, on Debian 12 or Ubuntu (as root). Safe to run
# again: what is already there is kept.
#
#   bash scripts/setup.sh          Open MPI, hypre, libclang (rsmpi's bindgen), nvcc's pip
#                                  wheels where the machine has no nvcc (the kernels' PTX;
#                                  no GPU needed), then `cargo build --release`
#   bash scripts/setup.sh --gpu    also the CUDA hypre of the GPU solve (about 5 minutes on
#                                  16 cores), with the node's CUDA toolkit where it has one
#                                  (scripts/hypre-cuda/build.sh), then `eisph info`
#
# Options with --gpu: --prefix DIR (the CUDA hypre goes to DIR/lib/eisph; default
# $HOME/.local, where eisph looks first), --hypre-source FILE (hypre's source tarball, on a
# node without network), --rebuild (build it again although it is there), --hypre-cuda
# FILE (a CUDA hypre built before on a node of the same kind, installed instead of built:
# libHYPRE-cuda.so itself, or the hypre-cuda-sm<N>.tar.xz that scripts/device/campaign.sh
# packs, whole or as its parts FILE.00, FILE.01, …; checked by loading it).
# A node without cargo but with a built eisph (target/release/eisph) skips the packages
# and the build: only the CUDA hypre is made there.
set -euo pipefail
cd "$(dirname "$0")/.."
gpu=0
rebuild=0
hypre_args=()
while [ $# -gt 0 ]; do
  case $1 in
    --gpu) gpu=1; shift ;;
    --rebuild) rebuild=1; shift ;;
    --prefix) hypre_args+=(--prefix "$2"); prefix=$2; shift 2 ;;
    --hypre-source) hypre_args+=(--source "$2"); shift 2 ;;
    --hypre-cuda) prebuilt=$2; shift 2 ;;
    *) echo "setup: unknown option $1 (see the script's head)" >&2; exit 2 ;;
  esac
done
prefix=${prefix:-$HOME/.local}
t0=$(date +%s)
[ -x "$HOME/.cargo/bin/cargo" ] && export PATH="$HOME/.cargo/bin:$PATH"
eisph=target/release/eisph
if command -v cargo > /dev/null 2>&1; then
  pkgs=(libhypre-dev libopenmpi-dev openmpi-bin libclang-dev pkg-config build-essential curl)
  missing=()
  for p in "${pkgs[@]}"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
  done
  if [ ${#missing[@]} -gt 0 ]; then
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq
    apt-get install -y -qq "${missing[@]}"
  fi
  # nvcc for the CUDA kernels (compiled to PTX at build time), where the machine has none:
  # the pip wheels of CUDA 13.0.
  if ! command -v nvcc > /dev/null 2>&1 && [ ! -x /usr/local/cuda/bin/nvcc ] &&
    ! python3 -c 'import nvidia, os, sys; sys.exit(0 if os.path.exists(list(nvidia.__path__)[0] + "/cu13/bin/nvcc") else 1)' 2>/dev/null; then
    python3 -m pip install -q "nvidia-cuda-nvcc==13.0.*" "nvidia-nvvm==13.0.*" \
      "nvidia-cuda-crt==13.0.*" "nvidia-cuda-runtime==13.0.*" ||
      echo "setup: could not install the nvcc wheels; eisph builds without CUDA kernels" >&2
  fi
  [ -x /usr/local/cuda/bin/nvcc ] && ! command -v nvcc > /dev/null && export NVCC=/usr/local/cuda/bin/nvcc
  cargo build --release
elif [ -x "$eisph" ]; then
  echo "setup: no cargo here: using the built $eisph" >&2
else
  echo "setup: no Rust toolchain (install Rust 1.89 or newer with rustup) and no built $eisph" >&2
  exit 1
fi
if [ "$gpu" = 1 ]; then
  lib=$prefix/lib/eisph/libHYPRE-cuda.so
  if [ -n "${prebuilt:-}" ]; then
    bash scripts/hypre-cuda/install.sh "$prebuilt" "$prefix/lib/eisph"
  elif [ -f "$lib" ] && [ "$rebuild" = 0 ]; then
    echo "setup: $lib is there (--rebuild builds it again)" >&2
  else
    bash scripts/hypre-cuda/build.sh "${hypre_args[@]}"
  fi
  # eisph looks under $HOME/.local, beside its binary and under /usr/local; another
  # prefix must be named for it.
  case $prefix in
    "$HOME/.local" | /usr/local) ;;
    *) echo "setup: set EISPH_HYPRE_CUDA=$lib (a prefix eisph does not search)" >&2 ;;
  esac
  EISPH_HYPRE_CUDA=${EISPH_HYPRE_CUDA:-$lib} "$eisph" info
fi
echo "setup: done in $(($(date +%s) - t0)) s" >&2
