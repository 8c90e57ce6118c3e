#!/usr/bin/env bash
# Install a CUDA hypre packed by pack.sh (or a bare libHYPRE-cuda.so) into DEST, where
# eisph finds it, and check it by loading it. FILE is the .tar.xz, or its name when it
# came in parts (FILE.00, FILE.01, …); a .sha256 beside it is checked.
#
#   bash scripts/hypre-cuda/install.sh FILE [DEST]     (DEST default ~/.local/lib/eisph)
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
file=$1
dest=${2:-$HOME/.local/lib/eisph}
say() { echo "hypre-cuda: $*" >&2; }
mkdir -p "$dest"
tmp=$(mktemp -d /tmp/hypre-cuda-install.XXXXXX)
trap 'rm -rf "$tmp"' EXIT
case $file in
  *.so)
    [ -f "$file" ] || { say "no such file: $file"; exit 2; }
    cp -L "$file" "$tmp/libHYPRE-cuda.so"
    echo "installed from $file" > "$tmp/libHYPRE-cuda.build.txt"
    ;;
  *)
    if [ -f "$file" ]; then
      cp "$file" "$tmp/pack.tar.xz"
    elif compgen -G "$file.[0-9][0-9]" > /dev/null; then
      cat "$file".[0-9][0-9] > "$tmp/pack.tar.xz"
    else
      say "no such file: $file (nor its parts $file.00, …)"
      exit 2
    fi
    if [ -f "$file.sha256" ]; then
      [ "$(sha256sum "$tmp/pack.tar.xz" | cut -d' ' -f1)" = "$(cat "$file.sha256")" ] ||
        { say "$file: the checksum differs from $file.sha256 (a part missing or damaged)"; exit 2; }
    fi
    xz -dc "$tmp/pack.tar.xz" | tar -C "$tmp" -xf - libHYPRE-cuda.so libHYPRE-cuda.build.txt ||
      { say "$file is not a packed CUDA hypre (scripts/hypre-cuda/pack.sh makes one)"; exit 2; }
    ;;
esac
python3 "$here/check.py" "$tmp/libHYPRE-cuda.so" ||
  { say "$file does not load here (above): build it with scripts/setup.sh --gpu"; exit 1; }
mv "$tmp/libHYPRE-cuda.so" "$dest/libHYPRE-cuda.so.part"
mv "$dest/libHYPRE-cuda.so.part" "$dest/libHYPRE-cuda.so"
mv "$tmp/libHYPRE-cuda.build.txt" "$dest/libHYPRE-cuda.build.txt"
say "installed $dest/libHYPRE-cuda.so from $file"
