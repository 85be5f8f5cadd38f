// One macro marks code that runs on both the CPU and the GPU.
#pragma once

#if defined(__CUDACC__)
#define VDBM_HOSTDEV __host__ __device__
#define VDBM_FORCEINLINE __forceinline__
#else
#define VDBM_HOSTDEV
#define VDBM_FORCEINLINE inline
#endif
