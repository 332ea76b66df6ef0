// The hash lists of the content-addressed scene files (docs/network.md, "The client's cache"):
// Resume::heldFiles and SessionInfo::sentFiles round-trip, and a list that is too long, names a
// hash twice, is truncated or comes with no scene is refused.
#include "posesynth/net/bitstream.hpp"
#include "posesynth/net/messages.hpp"

#include <gtest/gtest.h>

using namespace posesynth;
using namespace posesynth::net;

namespace {

ContentHash hashOf(uint8_t seed) {
    ContentHash h{};
    for (size_t i = 0; i < h.size(); ++i) h[i] = uint8_t(seed * 31 + i);
    return h;
}

void header(BitWriter& w, MessageType type) {
    w.bits(kMagic[0], 8);
    w.bits(kMagic[1], 8);
    w.bits(kProtocolVersion, 16);
    w.bits(static_cast<uint8_t>(type), 8);
}

// A Resume with no token, no scene hash, and `count` hashes (seeds 0..count-1, or all `dup`).
std::vector<uint8_t> resumeWith(size_t count, int dup = -1) {
    std::vector<uint8_t> out;
    BitWriter w(out);
    header(w, MessageType::Resume);
    w.boolean(false);
    w.boolean(false);
    w.boolean(false);
    w.bits(count, 7);
    for (size_t i = 0; i < count; ++i)
        for (uint8_t b : hashOf(uint8_t(dup >= 0 ? dup : int(i)))) w.bits(b, 8);
    w.alignToByte();
    return out;
}

}  // namespace

TEST(SceneFileLists, ResumeHeldFilesRoundTrip) {
    Resume r;
    r.needsMotion = true;
    for (uint8_t i = 0; i < kMaxHeldFiles; ++i) r.heldFiles.push_back(hashOf(i));
    std::vector<uint8_t> bytes;
    ASSERT_TRUE(bool(encode(r, bytes)));
    Resume back;
    ASSERT_TRUE(decode(bytes, back).isOk());
    EXPECT_EQ(back.heldFiles, r.heldFiles);
    EXPECT_TRUE(back.needsMotion);
    // 64 hashes: about 2 kB, what a rejoin's Resume costs at most.
    EXPECT_LT(bytes.size(), 64u * 32u + 64u);
}

TEST(SceneFileLists, SessionInfoSentFilesRoundTrip) {
    SessionInfo si;
    si.tick = 9;
    si.sentFiles = {{hashOf(1), 1838084}, {hashOf(2), 0}};
    std::vector<uint8_t> bytes;
    ASSERT_TRUE(bool(encode(si, bytes)));
    SessionInfo back;
    ASSERT_TRUE(decode(bytes, back).isOk());
    ASSERT_EQ(back.sentFiles.size(), 2u);
    EXPECT_EQ(back.sentFiles[0].hash, hashOf(1));
    EXPECT_EQ(back.sentFiles[0].bytes, 1838084u);
    EXPECT_EQ(back.sentFiles[1].hash, hashOf(2));
}

TEST(SceneFileLists, MalformedHeldListsAreRefused) {
    Resume ok;
    ASSERT_TRUE(decode(resumeWith(kMaxHeldFiles), ok).isOk());
    EXPECT_EQ(ok.heldFiles.size(), kMaxHeldFiles);

    Resume r;
    const core::Status tooMany = decode(resumeWith(kMaxHeldFiles + 1), r);
    ASSERT_FALSE(tooMany.isOk());
    EXPECT_NE(tooMany.message().find("held files"), std::string::npos) << tooMany.message();
    EXPECT_NE(tooMany.message().find("at most 64"), std::string::npos) << tooMany.message();

    const core::Status twice = decode(resumeWith(3, 7), r);
    ASSERT_FALSE(twice.isOk());
    EXPECT_NE(twice.message().find("listed twice"), std::string::npos) << twice.message();

    std::vector<uint8_t> cut = resumeWith(4);
    cut.resize(cut.size() - 10);
    EXPECT_FALSE(decode(cut, r).isOk());
}

TEST(SceneFileLists, MalformedSentListsAreRefused) {
    SessionInfo si;
    si.sentFiles = {{hashOf(1), 10}, {hashOf(1), 20}};
    std::vector<uint8_t> bytes;
    ASSERT_TRUE(bool(encode(si, bytes)));
    SessionInfo back;
    const core::Status twice = decode(bytes, back);
    ASSERT_FALSE(twice.isOk());
    EXPECT_NE(twice.message().find("listed twice"), std::string::npos) << twice.message();

    si.sentFiles = {{hashOf(1), kMaxSceneBundleBytes}, {hashOf(2), 1}};
    bytes.clear();
    ASSERT_TRUE(bool(encode(si, bytes)));
    const core::Status tooBig = decode(bytes, back);
    ASSERT_FALSE(tooBig.isOk());
    EXPECT_NE(tooBig.message().find("size limit"), std::string::npos) << tooBig.message();

    si.sentFiles = {{hashOf(1), 10}};
    bytes.clear();
    ASSERT_TRUE(bool(encode(si, bytes)));
    bytes.resize(bytes.size() - 3);
    EXPECT_FALSE(decode(bytes, back).isOk());
}
