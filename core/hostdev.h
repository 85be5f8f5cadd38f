// One macro marks code that runs on both the CPU and the GPU.
#pragma once

#if defined(__CUDACC__)
#define VDBM_HOSTDEV __host__ __device__
#define VDBM_FORCEINLINE __forceinline__
#define VDBM_ALWAYS_INLINE
// A device function compiled once and called: inlined into every kernel of a translation unit,
// its code would be compiled again for each.
#define VDBM_NOINLINE __noinline__
#define VDBM_UNROLL _Pragma("unroll")
#else
#define VDBM_HOSTDEV
#define VDBM_FORCEINLINE inline
// A function the host compiler must inline where its heuristics would not (the device compiler
// inlines VDBM_FORCEINLINE functions by itself).
#define VDBM_ALWAYS_INLINE __attribute__((always_inline))
#define VDBM_NOINLINE
#define VDBM_UNROLL
#endif
