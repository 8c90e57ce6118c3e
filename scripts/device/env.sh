#!/usr/bin/env bash
# Source on the GPU machine from the repository root: puts the carried libraries that the
# system lacks on LD_LIBRARY_PATH and the carried binary on PATH.
mkdir -p /tmp/eisph-lib
for f in .dist/lib/*; do
  name=$(basename "$f")
  if ! ldconfig -p | grep -q "/$name\$"; then cp -f "$f" /tmp/eisph-lib/; fi
done
export LD_LIBRARY_PATH=/tmp/eisph-lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}
export PATH=$PWD/.dist/bin:$PATH
export OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1
# Open MPI as root, in a container without a resource manager.
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
missing=$(ldd .dist/bin/eisph | grep "not found" || true)
if [ -n "$missing" ]; then echo "env: missing libraries: $missing" >&2; fi
# The CUDA hypre, when carried: its CUDA libraries (cudart 13, cuSPARSE 12) are the
# machine's toolkit's.
if [ -f .dist/libHYPRE-cuda.so.xz ]; then
  [ -f /tmp/eisph-lib/libHYPRE-cuda.so ] || xz -dc .dist/libHYPRE-cuda.so.xz > /tmp/eisph-lib/libHYPRE-cuda.so
  export EISPH_HYPRE_CUDA=/tmp/eisph-lib/libHYPRE-cuda.so
  for d in /usr/local/cuda/lib64 /usr/local/cuda/targets/x86_64-linux/lib; do
    [ -d "$d" ] && export LD_LIBRARY_PATH=$LD_LIBRARY_PATH:$d
  done
fi
# The CUDA hypre with the Galerkin product in row blocks (scripts/hypre-cuda/
# rap-chunks.patch), when carried: EISPH_HYPRE_CUDA_RAPCHUNKS. RAP_CHUNKS=K puts it in
# EISPH_HYPRE_CUDA's place, with K for it.
if [ -f .dist/libHYPRE-cuda-rapchunks.so.xz ]; then
  [ -f /tmp/eisph-lib/libHYPRE-cuda-rapchunks.so ] ||
    xz -dc .dist/libHYPRE-cuda-rapchunks.so.xz > /tmp/eisph-lib/libHYPRE-cuda-rapchunks.so
  export EISPH_HYPRE_CUDA_RAPCHUNKS=/tmp/eisph-lib/libHYPRE-cuda-rapchunks.so
fi
if [ -n "${RAP_CHUNKS:-}" ]; then
  if [ -n "${EISPH_HYPRE_CUDA_RAPCHUNKS:-}" ]; then
    export EISPH_HYPRE_CUDA=$EISPH_HYPRE_CUDA_RAPCHUNKS EISPH_RAP_CHUNKS=$RAP_CHUNKS
  else
    echo "env: RAP_CHUNKS set but no .dist/libHYPRE-cuda-rapchunks.so.xz" >&2
  fi
fi
