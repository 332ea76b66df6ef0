#pragma once
// Every OpenXR call goes through PS_XR(expr): it evaluates the call, and when the result is a
// failure it records the call text, the XrResult and file:line in the owner's CallRecord. No
// allocation (string literals only), so it is usable on the per-frame path.

#include "openxr_include.hpp"
#include "posesynth/xr/context.hpp"

namespace posesynth::xr::detail {

const char* resultName(XrResult r);

struct CallLog {
    CallRecord lastFailure;
    uint64_t failures = 0;
    bool lost = false;  // an XR_ERROR_INSTANCE_LOST / XR_ERROR_SESSION_LOST was seen
    bool lossPending = false;  // XR_SESSION_LOSS_PENDING was returned

    XrResult record(XrResult r, const char* call, const char* file, int line) {
        if (XR_FAILED(r)) {
            lastFailure = CallRecord{call, static_cast<int32_t>(r), resultName(r), file, line};
            ++failures;
            if (r == XR_ERROR_INSTANCE_LOST || r == XR_ERROR_SESSION_LOST) lost = true;
        } else if (r == XR_SESSION_LOSS_PENDING) {
            lossPending = true;
        }
        return r;
    }
};

}  // namespace posesynth::xr::detail

#define PS_XR(log, expr) ((log).record((expr), #expr, __FILE__, __LINE__))
