#pragma once
// Heap allocations counted by who made them: this test binary replaces the global allocation
// functions; while counting, each allocation's call stack is inspected and allocations with the
// simulated runtime's library (libposesynth_xr_sim.so) on the stack are tallied apart, so a test
// can hold the xr layer to zero allocations whatever the runtime underneath does.
#include <cstdint>

namespace xrtest {

struct AllocationTally {
    uint64_t total = 0;
    uint64_t insideRuntime = 0;  // the simulated runtime's code was on the stack
    uint64_t outsideRuntime() const { return total - insideRuntime; }
};

void startCountingAllocations();
AllocationTally stopCountingAllocations();

}  // namespace xrtest
