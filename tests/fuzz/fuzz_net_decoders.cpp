// libFuzzer entry point for every runtime/net decoder (built only with clang; see
// tests/CMakeLists.txt). The seeded mutation test in tests/unit/net/test_fuzz.cpp runs in CI; this
// target is for longer, coverage-guided runs:
//   build-clang/tests/posesynth_net_fuzzer -max_total_time=300

#include "posesynth/net/messages.hpp"
#include "posesynth/net/pose_codec.hpp"

#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <vector>

using namespace posesynth;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    const std::span<const uint8_t> packet(data, size);
    net::Message msg;
    if (net::decodeMessage(packet, msg)) {
        // Whatever decodes must be sendable again.
        std::vector<uint8_t> again;
        std::visit(
            [&](const auto& m) {
                if (!net::encode(m, again)) std::abort();
            },
            msg);
    }

    static net::PoseFrameDecoder decoder({core::humanoidLayout(), core::leftArmLayout()});
    static std::vector<core::Pose> poses{core::Pose::rest(core::humanoidLayout()),
                                         core::Pose::rest(core::leftArmLayout())};
    static const std::vector<core::Pose*> out{&poses[0], &poses[1]};
    net::PoseFrameInfo info;
    if (decoder.decode(packet, info, out)) {
        for (const core::Pose& p : poses)
            for (const core::Quat& q : p.joints)
                if (!core::isFinite(q) || std::fabs(glm::dot(q, q) - 1.0f) > 1e-4f) std::abort();
    }
    return 0;
}
