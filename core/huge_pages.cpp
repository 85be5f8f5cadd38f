#include "core/huge_pages.h"

#include <sys/mman.h>

#include <cstdint>
#include <cstdlib>

namespace vdbm {

namespace {

constexpr size_t kHuge = size_t(2) << 20;  // x86-64's huge page
constexpr size_t kSmallAlignment = 64;     // a cache line; NanoVDB's buffers need 32

}  // namespace

void* allocateLarge(size_t bytes)
{
    if (bytes < kHuge) {
        void* p =
            std::aligned_alloc(kSmallAlignment, (bytes / kSmallAlignment + 1) * kSmallAlignment);
        if (!p) throw std::bad_alloc();
        return p;
    }
    // Mapped with a huge page's slack, then cut to start and end on huge-page boundaries, so
    // that every page of it can be huge.
    if (bytes > SIZE_MAX - 2 * kHuge) throw std::bad_alloc();
    const size_t length = (bytes + kHuge - 1) / kHuge * kHuge;
    void* mapped =
        ::mmap(nullptr, length + kHuge, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
    if (mapped == MAP_FAILED) throw std::bad_alloc();
    const uintptr_t start = reinterpret_cast<uintptr_t>(mapped);
    const uintptr_t aligned = (start + kHuge - 1) / kHuge * kHuge;
    if (aligned > start) ::munmap(mapped, aligned - start);
    const size_t tail = start + length + kHuge - (aligned + length);
    if (tail) ::munmap(reinterpret_cast<void*>(aligned + length), tail);
    void* p = reinterpret_cast<void*>(aligned);
    static const bool smallPages = std::getenv("VDBMARCH_SMALL_PAGES") != nullptr;
    if (!smallPages) ::madvise(p, length, MADV_HUGEPAGE);  // none to give: small pages
    return p;
}

void releaseLarge(void* p, size_t bytes) noexcept
{
    if (!p) return;
    if (bytes < kHuge)
        std::free(p);
    else
        ::munmap(p, (bytes + kHuge - 1) / kHuge * kHuge);
}

std::shared_ptr<void> sharedLarge(size_t bytes)
{
    void* p = allocateLarge(bytes);
    return std::shared_ptr<void>(p, [bytes](void* q) { releaseLarge(q, bytes); });
}

}  // namespace vdbm
