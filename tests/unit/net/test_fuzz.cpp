// Seeded random-mutation fuzzing of every decoder (deterministic, bounded: 100k mutated packets;
// POSESYNTH_FUZZ_ITERATIONS raises it). The decoders must never crash, hang or read out of bounds
// (CI runs this under ASan + UBSan), and whatever they accept must be sane: finite values, unit
// rotations, printable texts, and re-encodable by the encoders.

#include "net_samples.hpp"

#include "posesynth/net/messages.hpp"
#include "posesynth/net/pose_codec.hpp"

#include <gtest/gtest.h>

#include <glm/gtc/quaternion.hpp>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <string>

using namespace posesynth;
using namespace posesynth::net;

namespace {

bool unit(const core::Quat& q) {
    return core::isFinite(q) && std::fabs(q.w * q.w + q.x * q.x + q.y * q.y + q.z * q.z - 1.0f) < 1e-4f;
}

std::vector<core::LayoutPtr> frameLayouts() {
    return {core::humanoidLayout(), core::rightArmLayout()};
}

// A short motion's PoseFrame packets: the first full, the rest deltas against the tick before
// (one of them with a joint whose dropped component changes).
std::vector<std::vector<uint8_t>> poseFramePackets() {
    PoseFrameEncoder enc(frameLayouts());
    std::vector<core::Pose> poses{core::Pose::rest(core::humanoidLayout()), core::Pose::rest(core::rightArmLayout())};
    std::vector<std::vector<uint8_t>> packets;
    for (uint32_t t = 1; t <= 6; ++t) {
        for (core::Pose& p : poses) {
            p.anchorPosition = {0.01f * float(t), 0.0f, -0.02f * float(t)};
            p.anchorRotation = glm::angleAxis(0.1f * float(t), glm::vec3(0, 1, 0));
            p.pelvisOffset = {0.0f, -0.01f * float(t), 0.0f};
            for (size_t j = 0; j < p.joints.size(); j += 2)
                p.joints[j] =
                    glm::angleAxis(0.05f * float(t * (j % 7)), glm::normalize(glm::vec3(1, float(j % 3), 0.5f)));
            // One joint turns far enough at tick 4 for its dropped component to change, and back at 5.
            p.joints[1] = t == 4 ? glm::angleAxis(2.5f, glm::vec3(1, 0, 0)) : core::kIdentityQuat;
        }
        const std::vector<const core::Pose*> ptrs{&poses[0], &poses[1]};
        enc.setFrame(t, ptrs);
        packets.emplace_back();
        enc.encode({int64_t(t) * 1000, int64_t(t) * 900}, t > 1 ? std::optional<uint32_t>(t - 1) : std::nullopt,
                   packets.back());
    }
    return packets;
}

void mutate(std::vector<uint8_t>& p, std::mt19937_64& rng) {
    const int count = 1 + static_cast<int>(rng() % 4);
    for (int k = 0; k < count; ++k) {
        const auto pick = [&](size_t n) { return n == 0 ? 0 : static_cast<size_t>(rng() % n); };
        switch (rng() % 8) {
            case 0:
            case 1:  // flip a bit (the most common: bodies are bit-packed)
                if (!p.empty()) p[pick(p.size())] ^= static_cast<uint8_t>(1u << (rng() % 8));
                break;
            case 2: {  // an interesting byte
                static const uint8_t values[] = {0x00, 0xff, 0x7f, 0x80, 0x01, 0xfe, 0x40};
                if (!p.empty()) p[pick(p.size())] = values[rng() % sizeof values];
                break;
            }
            case 3:  // truncate
                p.resize(pick(p.size() + 1));
                break;
            case 4:  // append random bytes
                for (size_t n = 1 + pick(8); n > 0; --n) p.push_back(static_cast<uint8_t>(rng()));
                break;
            case 5:  // insert a byte
                p.insert(p.begin() + static_cast<std::ptrdiff_t>(pick(p.size() + 1)), static_cast<uint8_t>(rng()));
                break;
            case 6:  // delete a byte
                if (!p.empty()) p.erase(p.begin() + static_cast<std::ptrdiff_t>(pick(p.size())));
                break;
            default:  // another message type with this body
                if (p.size() >= kHeaderBytes) p[4] = static_cast<uint8_t>(1 + rng() % 13);
                break;
        }
    }
    // Mostly keep a valid magic and version so the mutations reach the bodies.
    if (p.size() >= 4 && rng() % 8 != 0) {
        p[0] = kMagic[0];
        p[1] = kMagic[1];
        p[2] = kProtocolVersion & 0xff;
        p[3] = kProtocolVersion >> 8;
    }
}

void checkRig(const core::Rig& rig) {
    for (const core::TrackedPose& p : rig.points) {
        ASSERT_TRUE(core::isFinite(p.pose.position));
        ASSERT_TRUE(unit(p.pose.rotation));
    }
    for (const core::ControllerInput& c : rig.controllers) {
        ASSERT_TRUE(c.trigger >= 0.0f && c.trigger <= 1.0f && c.grip >= 0.0f && c.grip <= 1.0f);
        ASSERT_TRUE(c.thumbstickX >= -1.0f && c.thumbstickX <= 1.0f && c.thumbstickY >= -1.0f && c.thumbstickY <= 1.0f);
    }
    for (const core::HandJoints& h : rig.hands)
        for (const core::Transform& j : h.joints) {
            ASSERT_TRUE(core::isFinite(j.position));
            ASSERT_TRUE(unit(j.rotation));
        }
}

// Whatever decoded must be sane and sendable again.
void checkAccepted(const Message& m) {
    std::vector<uint8_t> again;
    std::visit(
        [&](const auto& msg) {
            const Encoded e = encode(msg, again);
            ASSERT_TRUE(e) << e.status.message();
        },
        m);
    Message back;
    ASSERT_TRUE(decodeMessage(again, back));
    if (const auto* rig = std::get_if<RigMessage>(&m)) checkRig(rig->rig);
    if (const auto* relay = std::get_if<RigRelay>(&m)) {
        ASSERT_LE(relay->rigs.size(), size_t(kMaxUsers));
        for (const RelayedRig& r : relay->rigs)
            if (r.rig) checkRig(r.rig->rig);
    }
    if (const auto* hello = std::get_if<Hello>(&m)) {
        ASSERT_TRUE(checkText(hello->userName, kMaxNameBytes));
    }
    if (const auto* params = std::get_if<Params>(&m)) {
        ASSERT_LE(params->changes.size(), kMaxParamChanges);
        for (const auto& c : params->changes) ASSERT_TRUE(std::isfinite(c.value));
    }
}

size_t iterations() {
    if (const char* env = std::getenv("POSESYNTH_FUZZ_ITERATIONS")) return std::strtoull(env, nullptr, 10);
    return 100000;
}

}  // namespace

TEST(NetFuzz, MutatedPacketsNeverCrashAndWhatDecodesIsSane) {
    std::vector<std::vector<uint8_t>> corpus = test::samplePackets();
    const auto frames = poseFramePackets();
    corpus.insert(corpus.end(), frames.begin(), frames.end());

    PoseFrameDecoder decoder(frameLayouts());
    std::vector<core::Pose> poses{core::Pose::rest(core::humanoidLayout()), core::Pose::rest(core::rightArmLayout())};
    const std::vector<core::Pose*> ptrs{&poses[0], &poses[1]};
    PoseFrameInfo info;
    for (const auto& f : frames) ASSERT_TRUE(decoder.decode(f, info, ptrs));  // baselines for the deltas

    std::mt19937_64 rng(0x5eed2026);
    const size_t n = iterations();
    size_t accepted = 0, frameAccepted = 0;
    std::vector<uint8_t> packet;
    Message msg;
    for (size_t i = 0; i < n; ++i) {
        const size_t seed = static_cast<size_t>(rng() % corpus.size());
        packet = corpus[seed];
        mutate(packet, rng);
        const core::Status st = decodeMessage(packet, msg);
        if (st) {
            ++accepted;
            checkAccepted(msg);
            if (testing::Test::HasFatalFailure()) {
                std::string hex;
                for (uint8_t b : packet) hex += std::to_string(b) + ",";
                FAIL() << "accepted packet fails the checks: {" << hex << "}";
            }
        } else {
            ASSERT_FALSE(st.message().empty());
        }
        if (packet.size() >= kHeaderBytes && packet[4] == static_cast<uint8_t>(MessageType::PoseFrame)) {
            if (decoder.decode(packet, info, ptrs)) {
                ++frameAccepted;
                for (const core::Pose& p : poses) {
                    ASSERT_TRUE(core::isFinite(p.anchorPosition) && core::isFinite(p.pelvisOffset));
                    ASSERT_TRUE(unit(p.anchorRotation));
                    for (const core::Quat& q : p.joints) ASSERT_TRUE(unit(q));
                }
            }
        }
    }
    std::printf("%zu mutated packets: %zu decoded as messages, %zu as Pose frames\n", n, accepted, frameAccepted);
    // The mutations must reach the bodies, not all die at the header.
    EXPECT_GT(accepted, n / 100);
    EXPECT_GT(frameAccepted, 0u);
}
