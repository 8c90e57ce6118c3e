#!/usr/bin/env bash
# Source on a GPU machine from the repository root, after scripts/device/pack.sh here and
# `carry: [".dist"]`: the carried binaries go where the documented commands expect them
# (target/release/), the carried libraries the system lacks (the CPU hypre's) on
# LD_LIBRARY_PATH. The CUDA hypre is not carried: `scripts/setup.sh --gpu` builds it there.
mkdir -p target/release /tmp/eisph-lib
cp -f .dist/bin/eisph target/release/eisph
cp -f .dist/bin/test-cuda target/release/test-cuda
cp -f .dist/bin/test-partitions target/release/test-partitions
for f in .dist/lib/*; do
  name=$(basename "$f")
  if ! ldconfig -p | grep -q "/$name\$"; then cp -f "$f" /tmp/eisph-lib/; fi
done
export LD_LIBRARY_PATH=/tmp/eisph-lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}
export PATH=$PWD/target/release:$PATH
export OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1
# Open MPI as root, in a container without a resource manager.
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
missing=$(ldd target/release/eisph | grep "not found" || true)
if [ -n "$missing" ]; then echo "env: missing libraries: $missing" >&2; fi
