#pragma once
// Counts heap allocations in a test binary that links tests/support/allocation_counter.cpp, which
// replaces the global allocation functions (forwarding to malloc/free, so sanitizer builds work).
#include <cstdint>

namespace posesynth::test {

// Counts allocations between construction and stop().
class AllocationCounter {
public:
    AllocationCounter();
    ~AllocationCounter();
    uint64_t stop();
};

// The raw counter (it only moves while an AllocationCounter counts).
uint64_t allocationCount();

}  // namespace posesynth::test
