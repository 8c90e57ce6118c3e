#!/usr/bin/env bash
# Run a command (typically `mpirun -np N eisph run ...`) under the CUDA Multi-Process
# Service, so that several ranks share one GPU: starts nvidia-cuda-mps-control with private
# pipe and log folders, runs the command, and stops MPS afterwards even when it fails.
# Usage: scripts/mps-run.sh mpirun -np 4 eisph run profiles/tgv2d.json --backend cuda
set -u
dir=$(mktemp -d /tmp/eisph-mps.XXXXXX)
export CUDA_MPS_PIPE_DIRECTORY=$dir/pipe CUDA_MPS_LOG_DIRECTORY=$dir/log
mkdir -p "$CUDA_MPS_PIPE_DIRECTORY" "$CUDA_MPS_LOG_DIRECTORY"
stop() {
  echo quit | nvidia-cuda-mps-control >/dev/null 2>&1
  for _ in $(seq 50); do pgrep -f nvidia-cuda-mps-server >/dev/null || break; sleep 0.1; done
  rm -rf "$dir"
}
trap stop EXIT INT TERM
if ! nvidia-cuda-mps-control -d; then
  echo "mps-run: could not start nvidia-cuda-mps-control (log: $CUDA_MPS_LOG_DIRECTORY)" >&2
  exit 1
fi
"$@"
