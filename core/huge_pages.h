// Host memory for large buffers on transparent huge pages, where the kernel gives them on
// request (madvise mode): a fresh 4 KiB page costs a fault, and filling a grid of hundreds of MB
// that way took most of its load (docs/results/load.md). Buffers under 2 MiB come from malloc.
#pragma once

#include <cstddef>
#include <memory>
#include <new>
#include <vector>

namespace vdbm {

/// `bytes` of memory aligned to 64 bytes: from 2 MiB on mapped afresh, aligned to 2 MiB and
/// asked to lie on huge pages (unless VDBMARCH_SMALL_PAGES is set, as benchmarks of small pages
/// do). Throws std::bad_alloc. Given back with releaseLarge and the same size.
void* allocateLarge(size_t bytes);
void releaseLarge(void* p, size_t bytes) noexcept;

/// allocateLarge's memory owned by a shared pointer (its deleter releases it).
std::shared_ptr<void> sharedLarge(size_t bytes);

/// A std::allocator that takes its memory from allocateLarge.
template <class T>
struct LargeAllocator {
    using value_type = T;
    LargeAllocator() = default;
    template <class U>
    LargeAllocator(const LargeAllocator<U>&) noexcept  // NOLINT: allocators convert
    {
    }
    T* allocate(size_t n)
    {
        if (n > size_t(-1) / sizeof(T)) throw std::bad_array_new_length();
        return static_cast<T*>(allocateLarge(n * sizeof(T)));
    }
    void deallocate(T* p, size_t n) noexcept { releaseLarge(p, n * sizeof(T)); }
    template <class U>
    bool operator==(const LargeAllocator<U>&) const noexcept
    {
        return true;
    }
    template <class U>
    bool operator!=(const LargeAllocator<U>&) const noexcept
    {
        return false;
    }
};

/// A vector whose storage, where it is large, lies on huge pages.
template <class T>
using LargeVector = std::vector<T, LargeAllocator<T>>;

}  // namespace vdbm
