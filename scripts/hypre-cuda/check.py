"""Load a CUDA hypre as eisph will (its CUDA runtime and cuSPARSE found through its run
path) and check that it is this project's build: the CUDA entry point, BoomerAMG and the
row-block Galerkin product of rap-chunks.patch must all resolve.

    python3 scripts/hypre-cuda/check.py LIB
"""
import ctypes
import sys

lib = ctypes.CDLL(sys.argv[1])
for name in ("cudaSetDevice", "HYPRE_BoomerAMGCreate", "eisph_HYPRE_SetRapChunks"):
    getattr(lib, name)
print("hypre-cuda: loaded", sys.argv[1], file=sys.stderr)
