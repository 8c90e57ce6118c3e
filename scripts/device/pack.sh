#!/usr/bin/env bash
# Build eisph here and gather what the GPU machine lacks into .dist/ (carried by the
# device tool: `carry: [".dist"]`): the binary (debug info stripped) and Debian's hypre
# with the libraries it pulls in that Ubuntu 24.04 does not ship by default. On the
# device, scripts/device/env.sh puts on LD_LIBRARY_PATH only those the system lacks.
set -euo pipefail
cd "$(dirname "$0")/../.."
cargo build --release
rm -rf .dist && mkdir -p .dist/bin .dist/lib
objcopy --strip-debug target/release/eisph .dist/bin/eisph
# eisph loads hypre at run time (src/solver/sys.rs), so hypre and what it needs are found
# from the library itself, not from the binary's own dependencies.
hypre=$(readlink -f /usr/lib/x86_64-linux-gnu/libHYPRE.so)
cp -L "$hypre" .dist/lib/
for pat in 'libsuperlu_dist*' 'libCombBLAS*' 'libmetis*' 'libptscotch*' 'libscotch*' 'libmpi_cxx*'; do
  for f in $(ldd "$hypre" | awk '{print $3}' | grep -F "/${pat%\*}" || true); do
    cp -L "$f" .dist/lib/
  done
done
# Test binaries that run on the GPU machine (EISPH_BIN and EISPH_REPO point them there).
for t in cuda partitions; do
  exe=$(cargo test --release --no-run --test "$t" --message-format=json 2>/dev/null \
    | python3 -c 'import json,sys
for l in sys.stdin:
    m=json.loads(l)
    if m.get("reason")=="compiler-artifact" and m.get("executable") and m["target"]["kind"]==["test"]:
        print(m["executable"])' | tail -1)
  objcopy --strip-debug "$exe" ".dist/bin/test-$t"
done
cp -r scripts/device/*.sh scripts/device/*.py scripts/mps-run.sh .dist/
# The allocation tracer of memory-steps.sh's TRACE=1 (the GPU machine need not have gcc).
gcc -O2 -Wall -shared -fPIC -o .dist/cuda-alloc-trace.so scripts/device/cuda-alloc-trace.c -ldl -lpthread
du -sh .dist .dist/lib/* | sed 's/^/pack: /'
# A CUDA build of hypre (scripts/hypre-cuda/build.sh), if one was made here: carried
# compressed (it is 80 MB stripped); env.sh unpacks it and names it in EISPH_HYPRE_CUDA.
cuda_hypre=${EISPH_HYPRE_CUDA_SO:-/work/hypre-cuda/libHYPRE-cuda.so}
if [ -f "$cuda_hypre" ]; then
  xz -T0 -6 -c "$cuda_hypre" > .dist/libHYPRE-cuda.so.xz
  du -sh .dist/libHYPRE-cuda.so.xz | sed 's/^/pack: /'
fi
# And the one with the Galerkin product in row blocks (build-rapchunks.sh), if made:
# env.sh uses it when RAP_CHUNKS is set.
rap_hypre=$(dirname "$cuda_hypre")/libHYPRE-cuda-rapchunks.so
if [ -f "$rap_hypre" ]; then
  xz -T0 -6 -c "$rap_hypre" > .dist/libHYPRE-cuda-rapchunks.so.xz
  du -sh .dist/libHYPRE-cuda-rapchunks.so.xz | sed 's/^/pack: /'
fi
