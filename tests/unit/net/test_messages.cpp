// Every message: round trips, the 3-point rig's size, header and version handling, every
// truncation, trailing bytes, out-of-range fields and texts, each with the error it must give.

#include "../../support/allocation_counter.hpp"
#include "../../support/pose_compare.hpp"
#include "net_samples.hpp"

#include "posesynth/net/bitstream.hpp"
#include "posesynth/net/messages.hpp"
#include "posesynth/net/quantise.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <string>

using namespace posesynth;
using namespace posesynth::net;
using posesynth::test::angleDegrees;
using posesynth::test::fullRig;
using posesynth::test::patternBytes;
using posesynth::test::threePointRig;

namespace {

template <class T>
std::vector<uint8_t> packetOf(const T& msg) {
    std::vector<uint8_t> out;
    const Encoded e = encode(msg, out);
    EXPECT_TRUE(e) << e.status.message();
    EXPECT_EQ(e.bytes, out.size());
    return out;
}

template <class T>
T roundTrip(const T& msg) {
    const auto packet = packetOf(msg);
    T back{};
    const core::Status st = decode(packet, back);
    EXPECT_TRUE(st) << st.message();
    return back;
}

// A raw packet: header with the given version and type, then the body written by `body`.
template <class F>
std::vector<uint8_t> rawPacket(uint16_t version, uint8_t type, F&& body) {
    std::vector<uint8_t> out;
    BitWriter w(out);
    w.bits(kMagic[0], 8);
    w.bits(kMagic[1], 8);
    w.bits(version, 16);
    w.bits(type, 8);
    body(w);
    return out;
}

void writeText(BitWriter& w, const std::string& s, unsigned lengthBits) {
    w.bits(s.size(), lengthBits);
    for (char c : s) w.bits(static_cast<unsigned char>(c), 8);
}

void expectRigNear(const core::Rig& got, const core::Rig& want) {
    for (size_t i = 1; i < core::kBindPointCount; ++i) {
        const core::TrackedPose& g = got.points[i];
        const core::TrackedPose& w = want.points[i];
        SCOPED_TRACE(std::string(core::bindName(static_cast<core::BindPoint>(i))));
        EXPECT_EQ(g.positionValid, w.positionValid);
        EXPECT_EQ(g.orientationValid, w.orientationValid);
        EXPECT_EQ(g.tracked, w.tracked);
        if (w.positionValid) {
            for (int k = 0; k < 3; ++k) EXPECT_NEAR(g.pose.position[k], w.pose.position[k], 0.001f);
        }
        if (w.orientationValid) {
            EXPECT_LT(angleDegrees(g.pose.rotation, w.pose.rotation), 0.1f);
        }
    }
    for (size_t s = 0; s < 2; ++s) {
        EXPECT_NEAR(got.controllers[s].trigger, want.controllers[s].trigger, 0.5f / 255.0f + 1e-6f);
        EXPECT_NEAR(got.controllers[s].grip, want.controllers[s].grip, 0.5f / 255.0f + 1e-6f);
        EXPECT_NEAR(got.controllers[s].thumbstickX, want.controllers[s].thumbstickX, 0.5f / 127.0f + 1e-6f);
        EXPECT_NEAR(got.controllers[s].thumbstickY, want.controllers[s].thumbstickY, 0.5f / 127.0f + 1e-6f);
        EXPECT_EQ(got.controllers[s].primaryButton, want.controllers[s].primaryButton);
        EXPECT_EQ(got.controllers[s].secondaryButton, want.controllers[s].secondaryButton);
        EXPECT_EQ(got.hands[s].valid, want.hands[s].valid);
        if (!want.hands[s].valid) continue;
        for (size_t j = 0; j < core::kHandJointCount; ++j) {
            for (int k = 0; k < 3; ++k)
                EXPECT_NEAR(got.hands[s].joints[j].position[k], want.hands[s].joints[j].position[k], 0.001f);
            EXPECT_LT(angleDegrees(got.hands[s].joints[j].rotation, want.hands[s].joints[j].rotation), 0.1f);
        }
    }
}

}  // namespace

TEST(Messages, HandshakeMessagesRoundTrip) {
    const Hello hello = roundTrip(Hello{kProtocolVersion, "Ärztin B", patternBytes(1)});
    EXPECT_EQ(hello.protocolVersion, kProtocolVersion);
    EXPECT_EQ(hello.userName, "Ärztin B");
    EXPECT_EQ(hello.clientNonce, patternBytes(1));
    EXPECT_EQ(roundTrip(Hello{kProtocolVersion, "", patternBytes(9)}).userName, "");

    EXPECT_EQ(roundTrip(Challenge{patternBytes(2)}).serverNonce, patternBytes(2));
    EXPECT_EQ(roundTrip(Auth{patternBytes(3)}).mac, patternBytes(3));

    const Welcome welcome = roundTrip(Welcome{5, "B", 72.5, true, patternBytes(4), 123456789});
    EXPECT_EQ(welcome.userIndex, 5);
    EXPECT_EQ(welcome.userName, "B");
    EXPECT_EQ(welcome.tickRateHz, 72.5);
    EXPECT_TRUE(welcome.lockstep);
    EXPECT_EQ(welcome.serverMac, patternBytes(4));
    EXPECT_EQ(welcome.sceneBundleBytes, 123456789u);

    const Refuse refuse = roundTrip(Refuse{RefuseReason::ServerFull, "the experiment takes 2 users", kProtocolVersion});
    EXPECT_EQ(refuse.reason, RefuseReason::ServerFull);
    EXPECT_EQ(refuse.text, "the experiment takes 2 users");
    EXPECT_EQ(refuse.serverVersion, kProtocolVersion);
}

TEST(Messages, StreamAndControlMessagesRoundTrip) {
    std::vector<uint8_t> data(kMaxSceneChunkBytes);
    for (size_t i = 0; i < data.size(); ++i) data[i] = static_cast<uint8_t>(i * 31);
    const SceneChunk chunk = roundTrip(SceneChunk{1000, 1000 + kMaxSceneChunkBytes, data});
    EXPECT_EQ(chunk.offset, 1000u);
    EXPECT_EQ(chunk.total, 1000u + kMaxSceneChunkBytes);
    EXPECT_EQ(chunk.data, data);
    EXPECT_TRUE(roundTrip(SceneChunk{0, 0, {}}).data.empty());

    Params params;
    params.frame = 0x1234567890abcdefull;
    params.changes.push_back({core::ParameterChange::Kind::Parameter, "mix", "weights.userA", -0.125});
    params.changes.push_back({core::ParameterChange::Kind::Enable, "trackB", "", 1.0});
    const Params p = roundTrip(params);
    EXPECT_EQ(p.frame, params.frame);
    ASSERT_EQ(p.changes.size(), 2u);
    EXPECT_EQ(p.changes[0].kind, core::ParameterChange::Kind::Parameter);
    EXPECT_EQ(p.changes[0].converter, "mix");
    EXPECT_EQ(p.changes[0].name, "weights.userA");
    EXPECT_EQ(p.changes[0].value, -0.125);
    EXPECT_EQ(p.changes[1].kind, core::ParameterChange::Kind::Enable);
    EXPECT_EQ(p.changes[1].converter, "trackB");
    EXPECT_EQ(p.changes[1].value, 1.0);

    const UserEvent ev = roundTrip(UserEvent{UserEventKind::Left, 3, "D", OnLeave::Rest});
    EXPECT_EQ(ev.kind, UserEventKind::Left);
    EXPECT_EQ(ev.userIndex, 3);
    EXPECT_EQ(ev.userName, "D");
    EXPECT_EQ(ev.onLeave, OnLeave::Rest);

    const Ping ping = roundTrip(Ping{INT64_MIN + 1, 0xffffffffu});
    EXPECT_EQ(ping.clientSendNs, INT64_MIN + 1);
    EXPECT_EQ(ping.sequence, 0xffffffffu);
    const Pong pong = roundTrip(Pong{-1, 9, INT64_MAX, 42});
    EXPECT_EQ(pong.clientSendNs, -1);
    EXPECT_EQ(pong.sequence, 9u);
    EXPECT_EQ(pong.serverReceiveNs, INT64_MAX);
    EXPECT_EQ(pong.serverSendNs, 42);

    const auto leave = packetOf(Leave{});
    EXPECT_EQ(leave.size(), kHeaderBytes);
    Leave l;
    EXPECT_TRUE(decode(leave, l));
}

TEST(Messages, RigRoundTripsWithinTheQuantisation) {
    for (const RigMessage& msg : {threePointRig(), fullRig()}) {
        const RigMessage back = roundTrip(msg);
        EXPECT_EQ(back.sequence, msg.sequence);
        EXPECT_EQ(back.lockstepTick, msg.lockstepTick);
        EXPECT_EQ(back.sampleHostNs, msg.sampleHostNs);
        EXPECT_EQ(back.displayHostNs, msg.displayHostNs);
        EXPECT_EQ(back.poseAck, msg.poseAck);
        EXPECT_EQ(back.calibrate, msg.calibrate);
        expectRigNear(back.rig, msg.rig);
    }
    // Unsent parts decode as defaults; the chest's orientation was not valid, so not sent.
    const RigMessage back = roundTrip(fullRig());
    EXPECT_EQ(back.rig[core::BindPoint::Chest].pose.rotation, core::kIdentityQuat);
    EXPECT_FALSE(back.rig[core::BindPoint::LeftAim].positionValid);
    EXPECT_FALSE(roundTrip(threePointRig()).rig.hands[0].valid);

    // Extreme times: the display time goes as a wrapping difference and comes back exactly.
    RigMessage times = threePointRig();
    times.sampleHostNs = INT64_MAX;
    times.displayHostNs = INT64_MIN;
    const RigMessage t = roundTrip(times);
    EXPECT_EQ(t.sampleHostNs, INT64_MAX);
    EXPECT_EQ(t.displayHostNs, INT64_MIN);
}

TEST(Messages, ThreePointRigFitsIn64Bytes) {
    const auto packet = packetOf(threePointRig());
    RigMessage lockstep = threePointRig();
    lockstep.lockstepTick = 1000;
    const auto withTick = packetOf(lockstep);
    std::printf("3-point rig message: %zu bytes (%zu with a lockstep tick)\n", packet.size(), withTick.size());
    EXPECT_LE(packet.size(), 64u);
    EXPECT_EQ(withTick.size(), packet.size() + 4);
}

TEST(Messages, RigEncodeAndDecodeAllocateNothing) {
    const RigMessage msg = fullRig();
    std::vector<uint8_t> out;
    out.reserve(2048);
    RigMessage back;
    test::AllocationCounter counter;
    for (int i = 0; i < 10; ++i) {
        out.clear();
        encode(msg, out);
        ASSERT_TRUE(decode(out, back));
    }
    EXPECT_EQ(counter.stop(), 0u);
}

TEST(Messages, RigOutOfRangeValuesAreClampedAndCounted) {
    RigMessage msg = threePointRig();
    msg.rig.set(core::BindPoint::Head, {{100.0f, 1.6f, 0.0f}, core::kIdentityQuat});  // beyond 32 m
    msg.rig.controllers[0].trigger = 2.0f;
    msg.rig.controllers[1].thumbstickX = NAN;
    std::vector<uint8_t> out;
    const Encoded e = encode(msg, out);
    ASSERT_TRUE(e);
    EXPECT_EQ(e.clamped, 3u);
    RigMessage back;
    ASSERT_TRUE(decode(out, back));
    EXPECT_NEAR(back.rig[core::BindPoint::Head].pose.position.x, 32.0f, 0.002f);
    EXPECT_EQ(back.rig.controllers[0].trigger, 1.0f);
    EXPECT_EQ(back.rig.controllers[1].thumbstickX, 0.0f);
    EXPECT_EQ(encode(threePointRig(), out).clamped, 0u);
}

TEST(Messages, HeaderErrorsNameWhatIsWrong) {
    std::vector<uint8_t> packet = packetOf(Ping{1, 2});
    Ping ping;

    std::vector<uint8_t> bad = packet;
    bad[4] = 0x3f;
    EXPECT_EQ(peekHeader(bad).message(), "unknown message type 0x3f");
    EXPECT_NE(decode(bad, ping).message().find("unknown message type 0x3f"), std::string::npos);

    bad = packet;
    bad[0] = 'X';
    EXPECT_NE(peekHeader(bad).message().find("not a PoseSynth packet"), std::string::npos);

    bad = packet;
    bad[2] = 4;  // version 4
    EXPECT_EQ(decode(bad, ping).message(), "protocol version 4, this build speaks 3 (ping message)");

    Pong pong;
    EXPECT_EQ(decode(packet, pong).message(), "expected a pong message, got a ping message (type 0x0b)");
    EXPECT_NE(peekHeader(std::span(packet).first(3)).message().find("shorter than the 5-byte header"),
              std::string::npos);
}

TEST(Messages, HelloAndRefuseDecodeAtAnyVersion) {
    // A client of version 3 must get a readable refusal from a version-1 server, and vice versa.
    const auto hello = packetOf(Hello{3, "A", patternBytes(1)});
    Hello h;
    ASSERT_TRUE(decode(hello, h));
    EXPECT_EQ(h.protocolVersion, 3);
    const auto refuse = packetOf(Refuse{RefuseReason::VersionMismatch, "protocol version 3, this server speaks 1", 7});
    Refuse r;
    ASSERT_TRUE(decode(refuse, r));
    EXPECT_EQ(r.serverVersion, 7);
    EXPECT_EQ(r.reason, RefuseReason::VersionMismatch);
    EXPECT_EQ(peekHeader(hello)->version, 3);
}

TEST(Messages, EveryTruncationOfEveryMessageFailsCleanly) {
    for (const auto& packet : test::samplePackets()) {
        Message full;
        ASSERT_TRUE(decodeMessage(packet, full)) << "type " << int(packet[4]);
        for (size_t n = 0; n < packet.size(); ++n) {
            Message m;
            const core::Status st = decodeMessage(std::span(packet).first(n), m);
            ASSERT_FALSE(st) << "type " << int(packet[4]) << " truncated to " << n << " bytes decoded";
            ASSERT_FALSE(st.message().empty());
        }
    }
    const auto hello = packetOf(Hello{kProtocolVersion, "A", patternBytes(1)});
    Hello h;
    EXPECT_EQ(decode(std::span(hello).first(12), h).message(),
              "hello message: truncated at byte 11 of 12 (client nonce)");
}

TEST(Messages, TrailingBytesAndPaddingBitsAreRejected) {
    for (auto packet : test::samplePackets()) {
        packet.push_back(0);
        Message m;
        const core::Status st = decodeMessage(packet, m);
        ASSERT_FALSE(st) << "type " << int(packet[4]);
        EXPECT_NE(st.message().find("trailing byte"), std::string::npos) << st.message();
    }
    // A user event's body is 33 bits: 7 bits of padding in its last byte.
    auto event = packetOf(UserEvent{UserEventKind::Joined, 1, "B", OnLeave::Freeze});
    event.back() |= 0x80;
    UserEvent ev;
    EXPECT_EQ(decode(event, ev).message(), "user event message: non-zero padding bits in the last byte");
}

TEST(Messages, OutOfRangeFieldsAreRejectedWithTheirNames) {
    auto expectError = [](const std::vector<uint8_t>& packet, const std::string& want) {
        Message m;
        const core::Status st = decodeMessage(packet, m);
        EXPECT_FALSE(st);
        EXPECT_NE(st.message().find(want), std::string::npos) << "got: " << st.message();
    };
    const auto welcomeType = static_cast<uint8_t>(MessageType::Welcome);
    auto welcome = [&](uint8_t index, const std::string& name, double hz, uint32_t bundle) {
        return rawPacket(kProtocolVersion, welcomeType, [&](BitWriter& w) {
            w.bits(index, 8);
            writeText(w, name, 7);
            w.bits(std::bit_cast<uint64_t>(hz), 64);
            w.boolean(false);
            for (int i = 0; i < 32; ++i) w.bits(0, 8);
            w.bits(bundle, 32);
        });
    };
    {
        Message m;
        EXPECT_TRUE(decodeMessage(welcome(1, "B", 90.0, 10), m));
    }
    expectError(welcome(64, "B", 90.0, 10), "welcome message: user index 64 >= 64");
    expectError(welcome(1, "", 90.0, 10), "welcome message: user name is empty");
    expectError(welcome(1, "B\x01", 90.0, 10), "user name: control character 0x01 at byte 1");
    expectError(welcome(1, "B", NAN, 10), "tick rate");
    expectError(welcome(1, "B", 0.0, 10), "is not in (0, 1000]");
    expectError(welcome(1, "B", 90.0, kMaxSceneBundleBytes + 1), "scene bundle of 1073741825 bytes > 1073741824");

    auto longName = rawPacket(kProtocolVersion, static_cast<uint8_t>(MessageType::Hello), [&](BitWriter& w) {
        w.bits(100, 7);  // the field can say 127
        for (int i = 0; i < 100; ++i) w.bits('a', 8);
        for (int i = 0; i < 32; ++i) w.bits(0, 8);
    });
    expectError(longName, "hello message: user name of 100 bytes > 64");

    auto refuse = rawPacket(kProtocolVersion, static_cast<uint8_t>(MessageType::Refuse), [&](BitWriter& w) {
        w.bits(9, 8);
        writeText(w, "", 9);
    });
    expectError(refuse, "refuse message: unknown reason 9");

    auto chunk = [&](uint32_t offset, uint32_t total, uint32_t size) {
        return rawPacket(kProtocolVersion, static_cast<uint8_t>(MessageType::SceneChunk), [&](BitWriter& w) {
            w.bits(offset, 32);
            w.bits(total, 32);
            w.bits(size, 17);
            w.alignToByte();
            for (uint32_t i = 0; i < size; ++i) w.bits(1, 8);
        });
    };
    expectError(chunk(90, 100, 20), "chunk [90, 110) runs past the bundle's 100 bytes");
    expectError(chunk(0, 200000, 70000), "chunk of 70000 bytes > 65536");
    expectError(chunk(0, 100, 0), "empty chunk of a non-empty bundle");
    expectError(chunk(0xffffff00u, 0xffffffffu, 10), "bundle of 4294967295 bytes > 1073741824");

    auto params = [&](unsigned count, unsigned kind, const std::string& conv, double value) {
        return rawPacket(kProtocolVersion, static_cast<uint8_t>(MessageType::Params), [&](BitWriter& w) {
            w.bits(1, 64);
            w.bits(count, 9);
            for (unsigned i = 0; i < std::min(count, 1u); ++i) {
                w.bits(kind, 2);
                writeText(w, conv, 7);
                writeText(w, "p", 7);
                w.bits(std::bit_cast<uint64_t>(value), 64);
            }
        });
    };
    {
        Message m;
        EXPECT_TRUE(decodeMessage(params(1, 1, "mix", 1.0), m));
    }
    expectError(params(257, 1, "mix", 1.0), "params message: 257 changes > 256");
    expectError(params(1, 0, "mix", 1.0), "change 0: unknown change kind 0");
    expectError(params(1, 3, "mix", 1.0), "change 0: unknown change kind 3");
    expectError(params(1, 1, "mix", INFINITY), "change 0: value is not finite");
    expectError(params(1, 1, "", 1.0), "converter name is empty");

    auto event = [&](unsigned kind, unsigned index, unsigned onLeave) {
        return rawPacket(kProtocolVersion, static_cast<uint8_t>(MessageType::UserEvent), [&](BitWriter& w) {
            w.bits(kind, 2);
            w.bits(index, 8);
            writeText(w, "A", 7);
            w.bits(onLeave, 8);
        });
    };
    {
        Message m;
        EXPECT_TRUE(decodeMessage(event(0, 0, 3), m));
    }
    expectError(event(3, 0, 1), "user event message: unknown event kind 3");
    expectError(event(0, 200, 1), "user index 200 >= 64");
    expectError(event(0, 0, 0), "unknown on_leave mode 0");
    expectError(event(0, 0, 4), "unknown on_leave mode 4");
}

TEST(Messages, RigRangeErrors) {
    // A rig with one controller whose thumbstick code is 255 (the wire's 8 bits allow it).
    auto rig = [&](unsigned stick, bool pointWithoutFlags, int rotationComponent) {
        return rawPacket(kProtocolVersion, static_cast<uint8_t>(MessageType::Rig), [&](BitWriter& w) {
            w.bits(1, 32);     // sequence
            w.boolean(false);  // no lockstep tick
            w.bits(0, 64);     // sample time
            w.bits(0, 2);      // display delta class 0
            w.bits(0, 12);
            w.boolean(false);                                // no ack
            w.boolean(false);                                // calibrate
            w.boolean(false);                                // not the usual 3-point set: a mask
            for (int i = 0; i < 15; ++i) w.boolean(i == 0);  // the head only
            if (pointWithoutFlags) {
                w.boolean(false);
                w.bits(0, 3);
            } else {
                w.boolean(true);
                w.bits(0, 3 * posesynth::net::kWorldPositionBits);
                w.bits(0, 2);
                w.signedBits(rotationComponent, 11);
                w.bits(0, 22);
            }
            w.boolean(true);  // left controller
            w.bits(10, 8);
            w.bits(0, 8);
            w.bits(stick, 8);
            w.bits(127, 8);
            w.bits(0, 2);
            w.boolean(false);  // right controller
            w.boolean(false);  // hands
            w.boolean(false);
        });
    };
    RigMessage m;
    EXPECT_TRUE(decode(rig(127, false, 0), m)) << decode(rig(127, false, 0), m).message();
    EXPECT_EQ(decode(rig(255, false, 0), m).message(), "rig message: left controller: thumbstick code 255 > 254");
    EXPECT_EQ(decode(rig(127, true, 0), m).message(), "rig message: point HMD is sent with no flag set");
    EXPECT_EQ(decode(rig(127, false, -1024), m).message(), "rig message: HMD: rotation component -1024 < -1023");
}

TEST(Messages, TextsMustBePrintableUtf8WithinTheirLimit) {
    EXPECT_TRUE(checkText("User B (Ärztin) 漢字 🙂", 64));
    EXPECT_FALSE(checkText(std::string(65, 'a'), 64));
    EXPECT_EQ(checkText("a\tb", 64).message(), "control character 0x09 at byte 1");
    EXPECT_EQ(checkText("a\x7f", 64).message(), "control character 0x7f at byte 1");
    EXPECT_EQ(checkText("\xc2\x85", 64).message(), "control character 0x85 at byte 0");  // C1
    EXPECT_EQ(checkText("\xc0\xaf", 64).message(), "invalid UTF-8 at byte 0");           // overlong
    EXPECT_EQ(checkText("\xe0\x80\xaf", 64).message(), "invalid UTF-8 at byte 0");       // overlong
    EXPECT_EQ(checkText("\xed\xa0\x80", 64).message(), "invalid UTF-8 at byte 0");       // surrogate
    EXPECT_EQ(checkText("\xf4\x90\x80\x80", 64).message(), "invalid UTF-8 at byte 0");   // > U+10FFFF
    EXPECT_EQ(checkText("ab\xe2\x82", 64).message(), "truncated UTF-8 sequence at byte 2");
    EXPECT_EQ(checkText("a\x80", 64).message(), "invalid UTF-8 at byte 1");

    // Encoders refuse what decoders would refuse, and append nothing.
    std::vector<uint8_t> out{1, 2, 3};
    const Encoded e = encode(Hello{kProtocolVersion, "bad\nname", {}}, out);
    EXPECT_FALSE(e);
    EXPECT_EQ(e.status.message(), "hello message: user name: control character 0x0a at byte 3");
    EXPECT_EQ(out.size(), 3u);
    EXPECT_FALSE(encode(Welcome{0, "", 90.0, false, {}, 0}, out));
    EXPECT_FALSE(encode(Welcome{64, "A", 90.0, false, {}, 0}, out));
    EXPECT_FALSE(encode(Refuse{RefuseReason::Other, std::string(257, 'x'), kProtocolVersion}, out));
    Params tooMany;
    tooMany.changes.resize(kMaxParamChanges + 1,
                           core::ParameterChange{core::ParameterChange::Kind::Enable, "c", "", 1.0});
    EXPECT_FALSE(encode(tooMany, out));
    EXPECT_FALSE(encode(SceneChunk{0, 10, std::vector<uint8_t>(11)}, out));
    EXPECT_EQ(out.size(), 3u);
}
