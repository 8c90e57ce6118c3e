/* CUDA 13 / CCCL 3 compatibility for hypre 2.32 (forced include). */
#pragma once
#if defined(__cplusplus)
#include <functional>
#include <thrust/functional.h>
#include <cuda/std/functional>
namespace thrust {
template <typename A, typename R> struct unary_function { typedef A argument_type; typedef R result_type; };
template <typename A1, typename A2, typename R> struct binary_function { typedef A1 first_argument_type; typedef A2 second_argument_type; typedef R result_type; };
template <typename T = void> struct identity { __host__ __device__ constexpr const T& operator()(const T& x) const { return x; } };
template <> struct identity<void> { template <typename U> __host__ __device__ constexpr U&& operator()(U&& x) const { return static_cast<U&&>(x); } };
template <typename P> struct unary_negate { mutable P p; __host__ __device__ explicit unary_negate(const P& q) : p(q) {} template <typename T> __host__ __device__ bool operator()(const T& x) const { return !p(x); } };
template <typename P> __host__ __device__ unary_negate<P> not1(const P& p) { return unary_negate<P>(p); }
}
#endif
#if defined(__cplusplus)
#include <cuda_runtime.h>
#if CUDART_VERSION >= 13000
/* CUDA 13 dropped the (ptr, size, device, stream) form. */
static inline cudaError_t cudaMemPrefetchAsync(const void* p, size_t n, int dev, cudaStream_t s) {
  cudaMemLocation loc;
  if (dev == cudaCpuDeviceId) { loc.type = cudaMemLocationTypeHost; loc.id = 0; }
  else { loc.type = cudaMemLocationTypeDevice; loc.id = dev; }
  return cudaMemPrefetchAsync(p, n, loc, 0u, s);
}
#endif
#endif
