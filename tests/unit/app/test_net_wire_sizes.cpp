// The wire format's size targets on the default experiment's real motion (deterministic sizes,
// not timings): one humanoid Pose <= 150 bytes on average with acknowledgements 2 ticks late, and
// a 3-point rig message with controller inputs <= 64 bytes. Also checks that the receiver rebuilds
// every tick of that motion bit for bit.

#include "../../support/experiment_motion.hpp"

#include "posesynth/net/messages.hpp"
#include "posesynth/net/pose_codec.hpp"

#include <gtest/gtest.h>

#include <cstring>
#include <deque>

using namespace posesynth;

namespace {

const test::ExperimentMotion& defaultMotion() {
    static const test::ExperimentMotion m = test::experimentMotion(
        std::string(POSESYNTH_SOURCE_DIR) + "/config/experiments/coembodiment_weighted.toml", 20.0);
    return m;
}

bool sameBits(const core::Pose& a, const core::Pose& b) {
    if (std::memcmp(&a.anchorPosition, &b.anchorPosition, sizeof a.anchorPosition) != 0 ||
        std::memcmp(&a.anchorRotation, &b.anchorRotation, sizeof a.anchorRotation) != 0 ||
        std::memcmp(&a.pelvisOffset, &b.pelvisOffset, sizeof a.pelvisOffset) != 0)
        return false;
    return std::memcmp(a.joints.data(), b.joints.data(), a.joints.size() * sizeof(core::Quat)) == 0;
}

}  // namespace

TEST(NetWireSizes, DefaultExperimentHumanoidPoseAverages150BytesOrLess) {
    const auto& m = defaultMotion();
    ASSERT_TRUE(m.error.empty()) << m.error;
    ASSERT_EQ(m.ticks.size(), 1800u);
    for (size_t index = 0; index < m.names.size(); ++index) {
        SCOPED_TRACE(m.names[index]);
        const std::vector<core::LayoutPtr> layouts{m.ticks[0][index].layout};
        ASSERT_EQ(layouts[0]->jointCount(), 65u);
        net::PoseFrameEncoder enc(layouts);
        net::PoseFrameDecoder dec(layouts);
        core::Pose got = core::Pose::rest(layouts[0]);
        core::Pose want = core::Pose::rest(layouts[0]);
        core::Pose* gotPtr = &got;
        std::deque<std::optional<uint32_t>> acks(2);  // acknowledgements 2 ticks late
        size_t total = 0, deltas = 0;
        std::vector<uint8_t> packet;
        for (uint32_t t = 0; t < m.ticks.size(); ++t) {
            const core::Pose* pose = &m.ticks[t][index];
            enc.setFrame(t, std::span(&pose, 1));
            enc.reconstruct(0, want);
            packet.clear();
            ASSERT_TRUE(enc.encode({0, 0}, acks.front(), packet));
            acks.pop_front();
            net::PoseFrameInfo info;
            ASSERT_TRUE(dec.decode(packet, info, std::span(&gotPtr, 1)));
            ASSERT_TRUE(sameBits(got, want)) << "tick " << t;
            acks.push_back(dec.newestTick());
            total += packet.size();
            deltas += info.baselineTick ? 1 : 0;
        }
        EXPECT_EQ(deltas, m.ticks.size() - 2);  // only the two ticks before the first ack are full
        EXPECT_LE(double(total) / double(m.ticks.size()), 150.0);
    }
}

TEST(NetWireSizes, DefaultExperimentThreePointRigMessageIs64BytesOrLess) {
    const auto& m = defaultMotion();
    ASSERT_TRUE(m.error.empty()) << m.error;
    std::vector<uint8_t> packet;
    for (size_t t = 0; t < m.firstUserRigs.size(); t += 7) {
        net::RigMessage msg;
        msg.sequence = static_cast<uint32_t>(t);
        msg.sampleHostNs = 5'000'000'000'000 + int64_t(t) * 11'111'111;
        msg.displayHostNs = msg.sampleHostNs + 40'000'000;
        msg.poseAck = static_cast<uint32_t>(t);
        msg.rig = m.firstUserRigs[t];
        ASSERT_TRUE(msg.rig[core::BindPoint::Head].usable());
        ASSERT_TRUE(msg.rig[core::BindPoint::LeftHand].usable());
        ASSERT_TRUE(msg.rig[core::BindPoint::RightHand].usable());
        for (core::ControllerInput& c : msg.rig.controllers) c = {0.7f, 1.0f, -0.4f, 0.9f, true, true};
        packet.clear();
        ASSERT_TRUE(net::encode(msg, packet));
        ASSERT_LE(packet.size(), 64u) << "tick " << t;
    }
}
