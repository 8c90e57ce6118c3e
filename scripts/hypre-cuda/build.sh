#!/usr/bin/env bash
# Build the CUDA hypre eisph's GPU solve loads: hypre 2.32.0 (pinned below by its checksum)
# with the patches listed below, for the GPU's compute capability, into
# PREFIX/lib/eisph/libHYPRE-cuda.so, where eisph looks for it (docs/gpu.md). One library:
# the row-block Galerkin product of rap-chunks.patch acts only where a profile asks for it
# (solver.galerkin_row_blocks), else hypre's own product runs.
#
#   bash scripts/hypre-cuda/build.sh [--prefix DIR] [--source TARBALL] [--arch SM]
#                                    [--jobs N] [--work DIR]
#
#   --prefix   where lib/eisph/ goes (default $HOME/.local)
#   --source   hypre_2.32.0.orig.tar.gz already fetched (a node without network); else it
#              is taken from $XDG_CACHE_HOME/eisph (default ~/.cache/eisph), or downloaded
#              there from Debian's archive
#   --arch     compute capability without the dot (default: the first GPU's, else 90)
#   --jobs     parallel compile jobs (default: every core)
#
# The toolkit: the node's own CUDA (nvcc on PATH, $CUDA_HOME, /usr/local/cuda) where there
# is one; else NVIDIA's pip wheels of CUDA 13.0 (nvcc, headers, CCCL, cuSPARSE), so that a
# machine without a GPU can build it too. What went in is written beside the library, in
# libHYPRE-cuda.build.txt. The result is checked by loading it.
#
# Patches, each for a reason of the pinned versions:
# - compat.h (forced include): what CCCL 3 (CUDA 13) removed and hypre 2.32 still uses
#   (thrust::unary_function, binary_function, identity, not1) and the (ptr, size, device,
#   stream) cudaMemPrefetchAsync that CUDA 13 dropped.
# - IJ_mv calls make_reverse_iterator unqualified, which CCCL 3 makes ambiguous between
#   thrust:: and cuda::std::; the calls are qualified with thrust:: (sed below).
# - cuBLAS and cuRAND are left out (the solve needs neither; their wheels are large);
#   hypre 2.32 still calls hypre_CurandUniform from Cohen's SpGEMM row estimate and FSAI,
#   so curand_compat.cu supplies it (a counter-based splitmix64 generator).
# - rap-chunks.patch: the Galerkin product R·A·P in row blocks of R, on request.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
version=2.32.0
sha256=2277b6f01de4a7d0b01cfe12615255d9640eaa02268565a7ce1a769beab25fa1
url=https://deb.debian.org/debian/pool/main/h/hypre/hypre_${version}.orig.tar.gz
prefix=$HOME/.local
source=
arch=
# nproc alone honours OMP_NUM_THREADS, which a batch environment may set to 1.
jobs=$(env -u OMP_NUM_THREADS -u OMP_THREAD_LIMIT nproc)
work=
while [ $# -gt 0 ]; do
  case $1 in
    --prefix) prefix=$2; shift 2 ;;
    --source) source=$2; shift 2 ;;
    --arch) arch=$2; shift 2 ;;
    --jobs) jobs=$2; shift 2 ;;
    --work) work=$2; shift 2 ;;
    *) echo "build.sh: unknown option $1 (see the script's head)" >&2; exit 2 ;;
  esac
done
say() { echo "hypre-cuda: $*" >&2; }
t0=$(date +%s)

# The source, checked against the pinned checksum.
cache=${XDG_CACHE_HOME:-$HOME/.cache}/eisph
if [ -n "$source" ]; then
  # Absolute: the build unpacks it from inside its work directory.
  source=$(readlink -f "$source")
fi
if [ -z "$source" ]; then
  source=$cache/hypre_${version}.orig.tar.gz
  if [ ! -f "$source" ]; then
    mkdir -p "$cache"
    say "downloading $url"
    curl -sSfL -o "$source.part" "$url" || {
      say "cannot download hypre's source: fetch $url on a machine with network and pass --source FILE"
      exit 1
    }
    mv "$source.part" "$source"
  fi
fi
echo "$sha256  $source" | sha256sum -c --quiet - || {
  say "$source is not hypre $version's source (sha256 differs)"
  exit 1
}

# The toolkit: the node's, else the pip wheels.
nvcc=$(command -v nvcc || true)
for d in "${CUDA_HOME:-}" /usr/local/cuda; do
  [ -z "$nvcc" ] && [ -n "$d" ] && [ -x "$d/bin/nvcc" ] && nvcc=$d/bin/nvcc
done
work=${work:-$(mktemp -d /tmp/hypre-cuda.XXXXXX)}
mkdir -p "$work"
if [ -n "$nvcc" ]; then
  home=$(cd "$(dirname "$nvcc")/.." && pwd)
  toolkit="the node's CUDA toolkit ($home)"
  libs="$home/lib64:$home/targets/x86_64-linux/lib"
else
  say "no nvcc on this machine: CUDA 13.0 from NVIDIA's pip wheels"
  python3 -m pip install -q "nvidia-cuda-nvcc==13.0.*" "nvidia-nvvm==13.0.*" \
    "nvidia-cuda-crt==13.0.*" "nvidia-cuda-runtime==13.0.*" "nvidia-cuda-cccl==13.0.*" \
    "nvidia-cuda-profiler-api==13.0.*" "nvidia-cusparse==12.6.*"
  cu=$(python3 -c 'import nvidia, os; print(os.path.join(list(nvidia.__path__)[0], "cu13"))')
  # A CUDA home as hypre's configure expects it (lib64 with the unversioned names).
  home=$work/cudahome
  mkdir -p "$home/lib64"
  ln -sfn "$cu/bin" "$home/bin"
  ln -sfn "$cu/nvvm" "$home/nvvm"
  ln -sfn "$cu/include" "$home/include"
  ln -sf "$cu/lib/libcudart.so.13" "$home/lib64/libcudart.so"
  ln -sf "$cu/lib/libcusparse.so.12" "$home/lib64/libcusparse.so"
  toolkit="NVIDIA's pip wheels of CUDA 13.0"
  libs="$cu/lib"
fi
nvcc_version=$("$home/bin/nvcc" --version | grep -o 'release [0-9.]*' | head -1)
if [ -z "$arch" ]; then
  arch=$(nvidia-smi --query-gpu=compute_cap --format=csv,noheader 2>/dev/null | head -1 | tr -d '.' || true)
  arch=${arch:-90}
fi
say "hypre $version, $toolkit ($nvcc_version), sm_$arch, $jobs jobs, in $work"

cd "$work"
rm -rf "hypre-$version" && tar xzf "$source"
cd "hypre-$version"
if command -v patch > /dev/null; then patch -p1 -s < "$here/rap-chunks.patch"; else git apply "$here/rap-chunks.patch"; fi
cd src
sed -i 's/\([^:a-z_]\)make_reverse_iterator(/\1thrust::make_reverse_iterator(/g' \
  IJ_mv/IJMatrix_parcsr_device.c IJ_mv/IJVector_parcsr_device.c
./configure --with-cuda --with-gpu-arch="$arch" --with-cuda-home="$home" \
  --disable-cublas --disable-curand --enable-shared --disable-fortran \
  CC=mpicc CXX=mpicxx --with-extra-CUFLAGS="-std=c++17 -include $here/compat.h" \
  > "$work/configure.log" 2>&1 || { say "configure failed: $work/configure.log"; tail -20 "$work/configure.log" >&2; exit 1; }
# -k: the library's own link fails on hypre_CurandUniform; it is linked below.
make -k -j"$jobs" > "$work/make.log" 2>&1 || true
"$home/bin/nvcc" -ccbin=mpicxx -gencode "arch=compute_$arch,code=sm_$arch" -O2 -Xcompiler -fPIC \
  -c "$here/curand_compat.cu" -o "$work/curand_compat.o"
cd lib
link=$(make -n libHYPRE.so | grep -- '-shared' | head -1)
[ -n "$link" ] || { say "no link line: the compile failed, see $work/make.log"; grep -m5 -i error "$work/make.log" >&2; exit 1; }
# The toolkit's libraries on the library's run path, so that eisph loads it as it is.
eval "${link/-o libHYPRE-$version.so/-o libHYPRE-$version.so $work/curand_compat.o} -Wl,-rpath,$libs" \
  > "$work/link.log" 2>&1 || { say "link failed: $work/link.log"; tail -20 "$work/link.log" >&2; exit 1; }
dest=$prefix/lib/eisph
mkdir -p "$dest"
strip --strip-unneeded -o "$dest/libHYPRE-cuda.so.part" "libHYPRE-$version.so"
mv "$dest/libHYPRE-cuda.so.part" "$dest/libHYPRE-cuda.so"
t1=$(date +%s)
{
  echo "hypre $version (sha256 $sha256, $url)"
  for f in rap-chunks.patch compat.h curand_compat.cu; do
    echo "patch $f sha256 $(sha256sum "$here/$f" | cut -d' ' -f1)"
  done
  echo "patch make_reverse_iterator qualified with thrust:: in IJ_mv"
  echo "toolkit $toolkit, nvcc $nvcc_version, sm_$arch, --disable-cublas --disable-curand"
  echo "built $(date -u +%Y-%m-%dT%H:%M:%SZ) on $(hostname) with $jobs jobs in $((t1 - t0)) s"
} > "$dest/libHYPRE-cuda.build.txt"

# The check: the library loads (its CUDA runtime and cuSPARSE found) and is this build.
LD_LIBRARY_PATH=$libs${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH} python3 "$here/check.py" "$dest/libHYPRE-cuda.so" ||
  { say "$dest/libHYPRE-cuda.so does not load (above)"; exit 1; }
rm -rf "$work"
say "done in $((t1 - t0)) s: $dest/libHYPRE-cuda.so ($(du -h "$dest/libHYPRE-cuda.so" | cut -f1))"
echo "$dest/libHYPRE-cuda.so"
