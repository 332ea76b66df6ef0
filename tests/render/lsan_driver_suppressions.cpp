// LeakSanitizer (sanitizer build) and the Vulkan driver stack. Mesa's lavapipe keeps its LLVM JIT
// state and some driver allocations alive at exit; the Vulkan loader and the validation layer keep
// their own records. None of these libraries is ours or instrumented, so their leftovers are
// suppressed here; a leak whose stack has none of them (our code) still fails the test.
//
// The loader unloads the driver and the layer when an instance is destroyed, and LSan, which runs
// at exit, could then no longer name the library that allocated. Loading both once more with
// RTLD_NODELETE keeps them mapped until the process ends (same library, same handle; nothing else
// changes).
#include <dlfcn.h>

#include <initializer_list>

extern "C" const char* __lsan_default_suppressions();
extern "C" const char* __lsan_default_suppressions() {
    return "leak:libLLVM-15.so\n"
           "leak:libvulkan_lvp.so\n"
           "leak:libvulkan.so\n"
           "leak:libVkLayer_khronos_validation.so\n"
           "leak:libglfw.so\n"
           "leak:libX11.so\n"
           "leak:libxcb.so\n";
}

namespace {
struct KeepDriversLoaded {
    KeepDriversLoaded() {
        for (const char* name : {"libvulkan_lvp.so", "libVkLayer_khronos_validation.so"})
            (void)dlopen(name, RTLD_NOW | RTLD_NODELETE);
    }
} keepDriversLoaded;
}  // namespace
