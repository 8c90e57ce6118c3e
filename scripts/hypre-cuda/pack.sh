#!/usr/bin/env bash
# Pack a CUDA hypre built by build.sh so that a fresh node of the same kind installs it
# instead of building it again (`scripts/setup.sh --gpu --hypre-cuda FILE`): the library
# and its build record in OUTDIR/hypre-cuda-sm<N>.tar.xz, split into parts of at most
# 15 MB (FILE.00, FILE.01, …) when it is larger. Prints the parts.
#
#   bash scripts/hypre-cuda/pack.sh [LIBDIR] [OUTDIR]
#
# LIBDIR holds libHYPRE-cuda.so and libHYPRE-cuda.build.txt (default ~/.local/lib/eisph);
# OUTDIR defaults to the current folder.
set -euo pipefail
dir=${1:-$HOME/.local/lib/eisph}
out=${2:-.}
[ -f "$dir/libHYPRE-cuda.so" ] || { echo "hypre-cuda pack: no $dir/libHYPRE-cuda.so" >&2; exit 1; }
arch=$(grep -o 'sm_[0-9]*' "$dir/libHYPRE-cuda.build.txt" | head -1 || true)
name=hypre-cuda-${arch:-sm}.tar.xz
mkdir -p "$out"
tar -C "$dir" -cf - libHYPRE-cuda.so libHYPRE-cuda.build.txt | xz -T0 -9 > "$out/$name"
sha256sum "$out/$name" | cut -d' ' -f1 > "$out/$name.sha256"
size=$(stat -c %s "$out/$name")
if [ "$size" -gt 15000000 ]; then
  split -b 15000000 -d "$out/$name" "$out/$name."
  rm "$out/$name"
fi
ls -l "$out/$name"* >&2
