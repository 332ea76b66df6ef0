#include "alloc_attribution.hpp"

#include <dlfcn.h>
#include <execinfo.h>

#include <atomic>
#include <cstdlib>
#include <cstring>
#include <new>

namespace {

std::atomic<bool> gCounting{false};
std::atomic<uint64_t> gTotal{0};
std::atomic<uint64_t> gInsideRuntime{0};
thread_local bool tInHook = false;

bool runtimeOnStack() {
    void* frames[48];
    const int n = backtrace(frames, 48);
    for (int i = 0; i < n; ++i) {
        Dl_info info{};
        if (dladdr(frames[i], &info) != 0 && info.dli_fname != nullptr && std::strstr(info.dli_fname, "libposesynth_xr_sim") != nullptr)
            return true;
    }
    return false;
}

void note() {
    if (!gCounting.load(std::memory_order_relaxed) || tInHook) return;
    tInHook = true;
    gTotal.fetch_add(1, std::memory_order_relaxed);
    if (runtimeOnStack()) gInsideRuntime.fetch_add(1, std::memory_order_relaxed);
    tInHook = false;
}

void* allocate(std::size_t size) {
    note();
    return std::malloc(size == 0 ? 1 : size);
}

void* allocateAligned(std::size_t size, std::align_val_t alignment) {
    note();
    const auto align = static_cast<std::size_t>(alignment);
    const std::size_t rounded = (size + align - 1) / align * align;
    return std::aligned_alloc(align, rounded == 0 ? align : rounded);
}

[[gnu::noinline]] void release(void* p) noexcept { std::free(p); }

}  // namespace

namespace xrtest {

void startCountingAllocations() {
    void* warm[4];
    backtrace(warm, 4);  // the first call loads the unwinder (malloc, not operator new)
    gTotal = 0;
    gInsideRuntime = 0;
    gCounting = true;
}

AllocationTally stopCountingAllocations() {
    gCounting = false;
    return {gTotal.load(), gInsideRuntime.load()};
}

}  // namespace xrtest

void* operator new(std::size_t size) {
    if (void* p = allocate(size)) return p;
    throw std::bad_alloc();
}
void* operator new[](std::size_t size) {
    if (void* p = allocate(size)) return p;
    throw std::bad_alloc();
}
void* operator new(std::size_t size, const std::nothrow_t&) noexcept { return allocate(size); }
void* operator new[](std::size_t size, const std::nothrow_t&) noexcept { return allocate(size); }
void* operator new(std::size_t size, std::align_val_t a) {
    if (void* p = allocateAligned(size, a)) return p;
    throw std::bad_alloc();
}
void* operator new[](std::size_t size, std::align_val_t a) {
    if (void* p = allocateAligned(size, a)) return p;
    throw std::bad_alloc();
}
void operator delete(void* p) noexcept { release(p); }
void operator delete[](void* p) noexcept { release(p); }
void operator delete(void* p, std::size_t) noexcept { release(p); }
void operator delete[](void* p, std::size_t) noexcept { release(p); }
void operator delete(void* p, std::align_val_t) noexcept { release(p); }
void operator delete[](void* p, std::align_val_t) noexcept { release(p); }
void operator delete(void* p, std::size_t, std::align_val_t) noexcept { release(p); }
void operator delete[](void* p, std::size_t, std::align_val_t) noexcept { release(p); }
