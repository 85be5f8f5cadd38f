// One macro marks code that runs on both the CPU and the GPU.
#pragma once

#if defined(__CUDACC__)
#define VDBM_HOSTDEV __host__ __device__
#define VDBM_FORCEINLINE __forceinline__
#define VDBM_INLINE_LAMBDA
#else
#define VDBM_HOSTDEV
#define VDBM_FORCEINLINE inline
// A lambda the host compiler must inline (the device compiler inlines them by itself).
#define VDBM_INLINE_LAMBDA __attribute__((always_inline))
#endif
