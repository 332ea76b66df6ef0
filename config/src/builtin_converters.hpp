#pragma once
#include "posesynth/config/experiment.hpp"

namespace posesynth::config {
void registerBuiltinConverters(ConverterRegistry& registry);
}
