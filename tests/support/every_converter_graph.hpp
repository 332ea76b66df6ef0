#pragma once
// A graph with every built-in converter type of runtime/core, driven by scripted motion: the
// allocation test runs it, and the config tests check that it holds every core type the
// converter registry lists, so a new converter cannot skip the allocation test.

#include "posesynth/core/graph.hpp"

namespace posesynth::test {

core::Graph everyConverterGraph();

}  // namespace posesynth::test
