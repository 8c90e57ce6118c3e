/* Who holds the device memory: an LD_PRELOAD library that records every cudaMalloc,
 * cudaMallocAsync, cudaMallocManaged and their frees made through the CUDA runtime (that
 * is, hypre's: eisph's own buffers go through the driver API, dlopen'd by cudarc, and are
 * not seen), with the first functions above the allocator that asked for it.
 *
 *   gcc -O2 -shared -fPIC -o cuda-alloc-trace.so cuda-alloc-trace.c -ldl -lpthread
 *   CUDA_ALLOC_TRACE=/tmp/trace LD_PRELOAD=$PWD/cuda-alloc-trace.so eisph run ...
 *
 * Writes $CUDA_ALLOC_TRACE.<pid>.log: one line per allocation or free of at least
 * CUDA_ALLOC_TRACE_MIN bytes (default 1 MiB; smaller ones are summed into the running
 * total but not listed):
 *   a <seconds> <ptr> <bytes> <live total> <caller chain>
 *   f <seconds> <ptr> <bytes> <live total>
 * scripts/device/alloc-report.py turns it into the live set at its highest and at the
 * main loop, by caller.
 *
 * Written by hand: a few dozen lines of dlsym(RTLD_NEXT) interposition; no crate or
 * package does this for the CUDA runtime (compute-sanitizer's memcheck reports leaks, not
 * a live set by caller; nsys records cudaMalloc calls but is not on the GPU machine). */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <execinfo.h>
#include <pthread.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

typedef int cudaError_t;
typedef void *cudaStream_t;

static pthread_mutex_t lock = PTHREAD_MUTEX_INITIALIZER;
static FILE *out;
static size_t min_bytes = 1 << 20;
static long long live;
static struct timespec t0;

/* Open addressing: pointer -> size; 2^22 slots (64 MiB of table) are more than hypre
 * holds at once. */
#define SLOTS (1u << 22)
static uintptr_t *keys;
static size_t *sizes;

static void init(void) {
  static int done;
  if (done) return;
  done = 1;
  const char *base = getenv("CUDA_ALLOC_TRACE");
  const char *m = getenv("CUDA_ALLOC_TRACE_MIN");
  if (m) min_bytes = (size_t)atoll(m);
  keys = calloc(SLOTS, sizeof *keys);
  sizes = calloc(SLOTS, sizeof *sizes);
  clock_gettime(CLOCK_MONOTONIC, &t0);
  if (base && keys && sizes) {
    char path[4096];
    snprintf(path, sizeof path, "%s.%d.log", base, (int)getpid());
    out = fopen(path, "w");
  }
}

static double now(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return (double)(t.tv_sec - t0.tv_sec) + 1e-9 * (double)(t.tv_nsec - t0.tv_nsec);
}

static size_t slot(uintptr_t p) {
  size_t h = (size_t)((p >> 8) * 0x9E3779B97F4A7C15ull) & (SLOTS - 1);
  while (keys[h] != 0 && keys[h] != p) h = (h + 1) & (SLOTS - 1);
  return h;
}

/* Backward-shift deletion keeps the probe chains whole. */
static size_t take(uintptr_t p) {
  size_t h = slot(p);
  if (keys[h] == 0) return 0;
  size_t s = sizes[h];
  keys[h] = 0;
  size_t j = h;
  for (;;) {
    j = (j + 1) & (SLOTS - 1);
    if (keys[j] == 0) break;
    size_t home = (size_t)((keys[j] >> 8) * 0x9E3779B97F4A7C15ull) & (SLOTS - 1);
    if (((j - home) & (SLOTS - 1)) >= ((j - h) & (SLOTS - 1))) {
      keys[h] = keys[j];
      sizes[h] = sizes[j];
      keys[j] = 0;
      h = j;
    }
  }
  return s;
}

static int allocator_frame(const char *s) {
  return strstr(s, "lloc") || strstr(s, "Memcpy") || strstr(s, "cuda_alloc_trace") ||
         strstr(s, "allocate") || strstr(s, "cudaMalloc") || strstr(s, "TAlloc") ||
         strstr(s, "CTAlloc");
}

static void caller_chain(char *buf, size_t len) {
  void *frames[16];
  int n = backtrace(frames, 16), used = 0, kept = 0;
  buf[0] = 0;
  for (int i = 2; i < n && kept < 3; i++) {
    Dl_info d;
    const char *s = (dladdr(frames[i], &d) && d.dli_sname) ? d.dli_sname : NULL;
    if (!s) {
      if (d.dli_fname && strstr(d.dli_fname, "HYPRE") == NULL) continue;
      s = "?";
    }
    if (allocator_frame(s)) continue;
    int w = snprintf(buf + used, len - used, "%s%s", kept ? "<" : "", s);
    if (w < 0 || (size_t)(used + w) >= len) break;
    used += w;
    kept++;
  }
  if (!kept) snprintf(buf, len, "-");
}

static void record(void *p, size_t bytes) {
  if (!p) return;
  pthread_mutex_lock(&lock);
  init();
  if (keys) {
    size_t h = slot((uintptr_t)p);
    if (keys[h] == 0) live += (long long)bytes;
    keys[h] = (uintptr_t)p;
    sizes[h] = bytes;
  }
  if (out && bytes >= min_bytes) {
    char chain[512];
    caller_chain(chain, sizeof chain);
    fprintf(out, "a %.6f %p %zu %lld %s\n", now(), p, bytes, live, chain);
    fflush(out);
  }
  pthread_mutex_unlock(&lock);
}

static void forget(void *p) {
  if (!p) return;
  pthread_mutex_lock(&lock);
  init();
  if (keys) {
    size_t bytes = take((uintptr_t)p);
    live -= (long long)bytes;
    if (out && bytes >= min_bytes) {
      fprintf(out, "f %.6f %p %zu %lld\n", now(), p, bytes, live);
      fflush(out);
    }
  }
  pthread_mutex_unlock(&lock);
}

typedef cudaError_t (*malloc_fn)(void **, size_t);
typedef cudaError_t (*malloc_async_fn)(void **, size_t, cudaStream_t);
typedef cudaError_t (*malloc_managed_fn)(void **, size_t, unsigned);
typedef cudaError_t (*free_fn)(void *);
typedef cudaError_t (*free_async_fn)(void *, cudaStream_t);

/* The runtime's own entry point. RTLD_NEXT finds it only where libcudart is in the global
 * scope; a library dlopen'd with RTLD_LOCAL (eisph's hypre) brings it in its own scope,
 * found by its name (CUDA_ALLOC_TRACE_CUDART, default libcudart.so.13). */
static void *runtime(const char *name) {
  void *f = dlsym(RTLD_NEXT, name);
  if (f) return f;
  const char *lib = getenv("CUDA_ALLOC_TRACE_CUDART");
  void *h = dlopen(lib ? lib : "libcudart.so.13", RTLD_LAZY | RTLD_NOLOAD);
  if (!h) h = dlopen(lib ? lib : "libcudart.so.13", RTLD_LAZY | RTLD_LOCAL);
  return h ? dlsym(h, name) : NULL;
}

#define REAL(name, type)                        \
  static type real = NULL;                      \
  if (!real) real = (type)runtime(name);        \
  if (!real) return 1 /* cudaErrorInvalidValue */;

cudaError_t cudaMalloc(void **p, size_t bytes) {
  REAL("cudaMalloc", malloc_fn);
  cudaError_t e = real(p, bytes);
  if (e == 0) record(*p, bytes);
  return e;
}

cudaError_t cudaMallocAsync(void **p, size_t bytes, cudaStream_t s) {
  REAL("cudaMallocAsync", malloc_async_fn);
  cudaError_t e = real(p, bytes, s);
  if (e == 0) record(*p, bytes);
  return e;
}

cudaError_t cudaMallocManaged(void **p, size_t bytes, unsigned flags) {
  REAL("cudaMallocManaged", malloc_managed_fn);
  cudaError_t e = real(p, bytes, flags);
  if (e == 0) record(*p, bytes);
  return e;
}

cudaError_t cudaFree(void *p) {
  REAL("cudaFree", free_fn);
  forget(p);
  return real(p);
}

cudaError_t cudaFreeAsync(void *p, cudaStream_t s) {
  REAL("cudaFreeAsync", free_async_fn);
  forget(p);
  return real(p, s);
}
