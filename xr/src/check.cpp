#include "check.hpp"

#include <openxr/openxr_reflection.h>

#include <string>

namespace posesynth::xr {

namespace detail {

const char* resultName(XrResult r) {
    switch (r) {
#define PS_XR_RESULT_CASE(name, value) \
    case name:                         \
        return #name;
        XR_LIST_ENUM_XrResult(PS_XR_RESULT_CASE)
#undef PS_XR_RESULT_CASE
        default:
            return "XR_RESULT_UNKNOWN";
    }
}

}  // namespace detail

std::string describe(const CallRecord& r) {
    if (r.call == nullptr) return "no OpenXR call failed";
    return std::string(r.call) + " returned " + r.resultName + " (" + std::to_string(r.result) + ") at " + r.file + ":" +
           std::to_string(r.line);
}

}  // namespace posesynth::xr
