// hypre 2.32 built with --disable-curand still calls these (Cohen's SpGEMM row estimate,
// FSAI). A counter-based generator (splitmix64) in their place: uniform in [0, 1).
#include <cuda_runtime.h>
typedef unsigned long long u64;
__device__ __forceinline__ u64 mix(u64 z) {
  z += 0x9e3779b97f4a7c15ULL;
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}
template <typename T>
__global__ void fill(int n, T* out, u64 seed, u64 offset) {
  int i = blockIdx.x * blockDim.x + threadIdx.x;
  if (i < n) out[i] = (T)((mix(seed * 0x632be59bd9b4e019ULL + offset + (u64)i) >> 11) * (1.0 / 9007199254740992.0));
}
static u64 g_seed = 1234ULL, g_offset = 0ULL;
template <typename T>
static int uniform(int n, T* u, int set_seed, u64 seed, int set_offset, u64 offset) {
  if (n <= 0) return 0;
  if (set_seed) g_seed = seed;
  if (set_offset) g_offset = offset;
  fill<T><<<(n + 255) / 256, 256>>>(n, u, g_seed, g_offset);
  g_offset += (u64)n;
  return cudaDeviceSynchronize() == cudaSuccess ? 0 : 1;
}
extern "C" int hypre_CurandUniform(int n, double* u, int set_seed, u64 seed, int set_offset, u64 offset) {
  return uniform<double>(n, u, set_seed, seed, set_offset, offset);
}
extern "C" int hypre_CurandUniformSingle(int n, float* u, int set_seed, u64 seed, int set_offset, u64 offset) {
  return uniform<float>(n, u, set_seed, seed, set_offset, offset);
}
