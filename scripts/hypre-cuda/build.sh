#!/usr/bin/env bash
# Build hypre 2.32.0 with CUDA 13.0 for sm_90 on a Debian 12 machine without a GPU or a
# CUDA toolkit, from pip wheels, into $OUT_DIR/libHYPRE-cuda.so (stripped, ~80 MB). The
# GPU machine runs it with its own CUDA 13.0 runtime and cuSPARSE (scripts/device/env.sh).
#
#   bash scripts/hypre-cuda/build.sh [OUT_DIR]      (default /work/hypre-cuda; ~1 h on 2 cores)
#
# What it takes, and why:
# - hypre 2.32.0's source is Debian trixie's source package (`.orig.tar.gz`; the `.dsc`
#   answers 404, `apt-get source --download-only` still fetches the tarball).
# - nvcc, the CUDA headers, CCCL 3 (thrust/cub), cuSPARSE and the profiler header come
#   from NVIDIA's pip wheels, all CUDA 13.0 (`nvidia-cuda-nvcc` holds the nvcc driver; the
#   cu12 wheel 12.9.86 does not).
# - compat.h (forced include) gives back what CCCL 3 removed and hypre 2.32 uses
#   (thrust::unary_function, binary_function, identity, not1) and the (ptr, size, device,
#   stream) form of cudaMemPrefetchAsync that CUDA 13 dropped.
# - IJ_mv calls make_reverse_iterator unqualified, which CCCL 3 makes ambiguous between
#   thrust:: and cuda::std::; the calls are qualified with thrust:: (sed below).
# - cuBLAS and cuRAND are disabled (their wheels are large and the solve does not need
#   cuBLAS); hypre 2.32 still calls hypre_CurandUniform from Cohen's SpGEMM row estimate
#   and FSAI, so curand_compat.cu supplies it (a counter-based splitmix64 generator).
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
out=${1:-/work/hypre-cuda}
work=${WORK:-/tmp/hypre-cuda-build}
mkdir -p "$out" "$work"
cd "$work"

if [ ! -f hypre_2.32.0.orig.tar.gz ]; then
  echo 'deb-src http://deb.debian.org/debian trixie main' > /etc/apt/sources.list.d/trixie-src.list
  apt-get update -qq
  apt-get source --download-only hypre/trixie || true
  rm -f /etc/apt/sources.list.d/trixie-src.list
  test -f hypre_2.32.0.orig.tar.gz
fi
pip install -q "nvidia-cuda-nvcc==13.0.*" "nvidia-nvvm==13.0.*" "nvidia-cuda-crt==13.0.*" \
  "nvidia-cuda-runtime==13.0.*" "nvidia-cuda-cccl==13.0.*" "nvidia-cuda-profiler-api==13.0.*" \
  "nvidia-cusparse==12.6.*"
cu=$(python3 -c 'import nvidia, os; print(os.path.join(list(nvidia.__path__)[0], "cu13"))')
# A CUDA home as hypre's configure expects it (lib64 with the unversioned names).
home=$work/cudahome
mkdir -p "$home/lib64"
ln -sfn "$cu/bin" "$home/bin"
ln -sfn "$cu/nvvm" "$home/nvvm"
ln -sfn "$cu/include" "$home/include"
ln -sf "$cu/lib/libcudart.so.13" "$home/lib64/libcudart.so"
ln -sf "$cu/lib/libcusparse.so.12" "$home/lib64/libcusparse.so"

rm -rf hypre-2.32.0 && tar xzf hypre_2.32.0.orig.tar.gz
cd hypre-2.32.0/src
sed -i 's/\([^:a-z_]\)make_reverse_iterator(/\1thrust::make_reverse_iterator(/g' \
  IJ_mv/IJMatrix_parcsr_device.c IJ_mv/IJVector_parcsr_device.c
./configure --with-cuda --with-gpu-arch=90 --with-cuda-home="$home" \
  --disable-cublas --disable-curand --enable-shared --disable-fortran \
  CC=mpicc CXX=mpicxx --with-extra-CUFLAGS="-std=c++17 -include $here/compat.h" > configure.log
# -k: the lib directory's link fails on hypre_CurandUniform; it is linked by hand below.
make -k -j"$(nproc)" > make.log 2>&1 || true
"$home/bin/nvcc" -ccbin=mpicxx -gencode arch=compute_90,code=sm_90 -O2 -Xcompiler -fPIC \
  -c "$here/curand_compat.cu" -o "$work/curand_compat.o"
cd lib
link=$(make -n libHYPRE.so | grep -- '-shared' | head -1)
eval "${link/-o libHYPRE-2.32.0.so/-o libHYPRE-2.32.0.so $work/curand_compat.o}"
strip --strip-unneeded -o "$out/libHYPRE-cuda.so" libHYPRE-2.32.0.so
ls -la "$out/libHYPRE-cuda.so"
