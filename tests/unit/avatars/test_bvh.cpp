// BVH importer: hand-computed forward kinematics, channel order, malformed files with the line
// they fail on, a bounded mutation fuzz loop, and (when installed) a real CMU clip.

#include "posesynth/avatars/bvh.hpp"
#include "posesynth/avatars/bvh_humanoid.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <memory>
#include <random>
#include <sstream>
#include <string>
#include <vector>

namespace {

using posesynth::avatars::BvhClip;
using posesynth::avatars::Channel;
using posesynth::avatars::loadBvhFile;
using posesynth::avatars::parseBvh;
using posesynth::core::Transform;
using posesynth::core::Vec3;

// 3 joints + an End Site. Root at the origin with 6 channels, Spine 1 along +X, Head 2 along +Y,
// head top 3 along +Z. 12 channels per frame; line numbers are referred to by the tests below.
const std::vector<std::string> kBaseLines = {
    "HIERARCHY",                                                                 // 1
    "ROOT Hips",                                                                 // 2
    "{",                                                                         // 3
    "  OFFSET 0 0 0",                                                            // 4
    "  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation",  // 5
    "  JOINT Spine",                                                             // 6
    "  {",                                                                       // 7
    "    OFFSET 1 0 0",                                                          // 8
    "    CHANNELS 3 Zrotation Xrotation Yrotation",                              // 9
    "    JOINT Head",                                                            // 10
    "    {",                                                                     // 11
    "      OFFSET 0 2 0",                                                        // 12
    "      CHANNELS 3 Zrotation Xrotation Yrotation",                            // 13
    "      End Site",                                                            // 14
    "      {",                                                                   // 15
    "        OFFSET 0 0 3",                                                      // 16
    "      }",                                                                   // 17
    "    }",                                                                     // 18
    "  }",                                                                       // 19
    "}",                                                                         // 20
    "MOTION",                                                                    // 21
    "Frames: 3",                                                                 // 22
    "Frame Time: 0.0333333",                                                     // 23
    "0 0 0 0 0 0 0 0 0 0 0 0",                                                   // 24: rest
    "0 0 0 90 0 0 0 0 0 0 0 0",                                                  // 25: root Z 90
    "10 20 30 0 0 0 90 0 0 0 0 0",                                               // 26: root moved, Spine Z 90
};

std::string join(const std::vector<std::string>& lines) {
    std::string text;
    for (const auto& l : lines) text += l + "\n";
    return text;
}

// kBaseLines with its 1-based line `line` replaced.
std::string withLine(size_t line, const std::string& replacement) {
    auto lines = kBaseLines;
    lines.at(line - 1) = replacement;
    return join(lines);
}

// The first `count` lines of kBaseLines.
std::string firstLines(size_t count) {
    return join(std::vector<std::string>(kBaseLines.begin(), kBaseLines.begin() + static_cast<long>(count)));
}

BvhClip parseOk(const std::string& text) {
    auto r = parseBvh(text, "test.bvh");
    EXPECT_TRUE(r.isOk()) << r.message();
    if (!r.isOk()) return {};
    return std::move(r.value());
}

std::vector<Transform> world(const BvhClip& clip, size_t frame) {
    std::vector<Transform> out(clip.joints.size());
    clip.worldTransforms(frame, out);
    return out;
}

#define EXPECT_VEC3_NEAR(actual, ex, ey, ez)               \
    do {                                                   \
        const Vec3 a_ = (actual);                          \
        EXPECT_NEAR(a_.x, (ex), 1e-5f) << "x of " #actual; \
        EXPECT_NEAR(a_.y, (ey), 1e-5f) << "y of " #actual; \
        EXPECT_NEAR(a_.z, (ez), 1e-5f) << "z of " #actual; \
    } while (0)

TEST(Bvh, ParsesHierarchyChannelsAndMotion) {
    const BvhClip clip = parseOk(join(kBaseLines));
    ASSERT_EQ(clip.joints.size(), 4u);
    EXPECT_EQ(clip.joints[0].name, "Hips");
    EXPECT_EQ(clip.joints[1].name, "Spine");
    EXPECT_EQ(clip.joints[2].name, "Head");
    EXPECT_EQ(clip.joints[3].name, "Head_End");
    EXPECT_EQ(clip.joints[0].parent, -1);
    EXPECT_EQ(clip.joints[1].parent, 0);
    EXPECT_EQ(clip.joints[2].parent, 1);
    EXPECT_EQ(clip.joints[3].parent, 2);
    EXPECT_FALSE(clip.joints[2].endSite);
    EXPECT_TRUE(clip.joints[3].endSite);
    EXPECT_TRUE(clip.joints[3].channels.empty());
    EXPECT_VEC3_NEAR(clip.joints[1].offset, 1.0f, 0.0f, 0.0f);
    EXPECT_VEC3_NEAR(clip.joints[3].offset, 0.0f, 0.0f, 3.0f);
    const std::vector<Channel> rootChannels = {Channel::Xposition, Channel::Yposition, Channel::Zposition,
                                               Channel::Zrotation, Channel::Xrotation, Channel::Yrotation};
    EXPECT_EQ(clip.joints[0].channels, rootChannels);
    EXPECT_EQ(clip.channelCount, 12u);
    EXPECT_EQ(clip.frameCount, 3u);
    EXPECT_DOUBLE_EQ(clip.frameTime, 0.0333333);
    ASSERT_EQ(clip.values.size(), 36u);
    EXPECT_FLOAT_EQ(clip.values[12 + 3], 90.0f);
    EXPECT_FLOAT_EQ(clip.values[24 + 0], 10.0f);
    EXPECT_FLOAT_EQ(clip.unitsToMetres, 1.0f);
    EXPECT_EQ(clip.findJoint("Head"), std::optional<size_t>(2));
    EXPECT_EQ(clip.findJoint("Tail"), std::nullopt);
}

TEST(Bvh, RestFramePositionsAreSumsOfOffsets) {
    const auto w = world(parseOk(join(kBaseLines)), 0);
    EXPECT_VEC3_NEAR(w[0].position, 0, 0, 0);
    EXPECT_VEC3_NEAR(w[1].position, 1, 0, 0);
    EXPECT_VEC3_NEAR(w[2].position, 1, 2, 0);
    EXPECT_VEC3_NEAR(w[3].position, 1, 2, 3);
}

TEST(Bvh, RootZRotationOf90DegreesTurnsXIntoY) {
    const auto w = world(parseOk(join(kBaseLines)), 1);
    EXPECT_VEC3_NEAR(w[0].position, 0, 0, 0);
    // Rz(90): (1,0,0) -> (0,1,0), (0,2,0) -> (-2,0,0); Z offsets are unchanged.
    EXPECT_VEC3_NEAR(w[1].position, 0, 1, 0);
    EXPECT_VEC3_NEAR(w[2].position, -2, 1, 0);
    EXPECT_VEC3_NEAR(w[3].position, -2, 1, 3);
    // Every descendant inherits the root's rotation.
    EXPECT_VEC3_NEAR(w[3].rotation * Vec3(1, 0, 0), 0, 1, 0);
}

TEST(Bvh, PositionChannelsMoveTheRootAndChildRotationMovesOnlyDescendants) {
    const auto w = world(parseOk(join(kBaseLines)), 2);
    EXPECT_VEC3_NEAR(w[0].position, 10, 20, 30);
    EXPECT_VEC3_NEAR(w[1].position, 11, 20, 30);  // Spine's own rotation does not move Spine
    EXPECT_VEC3_NEAR(w[2].position, 9, 20, 30);   // (11,20,30) + Rz(90)(0,2,0)
    EXPECT_VEC3_NEAR(w[3].position, 9, 20, 33);
}

TEST(Bvh, PositionChannelsAddToTheOffsetByNameNotByPosition) {
    const std::string text =
        "HIERARCHY\nROOT R\n{\n OFFSET 1 2 3\n CHANNELS 3 Zposition Xposition Yposition\n"
        " End Site\n {\n  OFFSET 0 1 0\n }\n}\nMOTION\nFrames: 1\nFrame Time: 0.01\n300 100 200\n";
    const auto w = world(parseOk(text), 0);
    EXPECT_VEC3_NEAR(w[0].position, 101, 202, 303);
    EXPECT_VEC3_NEAR(w[1].position, 101, 203, 303);
}

// A root with three rotation channels in `order` and one child at `childOffset`; returns the
// child's world position for the given angles (degrees, listed in the same order).
Vec3 childPosition(const std::string& order, const std::string& angles, const std::string& childOffset) {
    const std::string text = "HIERARCHY\nROOT R\n{\n OFFSET 0 0 0\n CHANNELS 3 " + order + "\n JOINT C\n {\n  OFFSET " +
                             childOffset + "\n  CHANNELS 3 Zrotation Xrotation Yrotation\n }\n}\nMOTION\n" +
                             "Frames: 1\nFrame Time: 0.01\n" + angles + " 0 0 0\n";
    const auto w = world(parseOk(text), 0);
    return w.size() == 2 ? w[1].position : Vec3(NAN);
}

TEST(Bvh, RotationChannelsMultiplyInTheOrderListed) {
    // Z = 90, X = 90, Y = 0 in both cases; child at (0,1,0).
    // ZXY: R = Rz * Rx * Ry; Rx(90)(0,1,0) = (0,0,1); Rz(90)(0,0,1) = (0,0,1).
    EXPECT_VEC3_NEAR(childPosition("Zrotation Xrotation Yrotation", "90 90 0", "0 1 0"), 0, 0, 1);
    // XYZ: R = Rx * Ry * Rz; Rz(90)(0,1,0) = (-1,0,0); Rx(90)(-1,0,0) = (-1,0,0).
    EXPECT_VEC3_NEAR(childPosition("Xrotation Yrotation Zrotation", "90 0 90", "0 1 0"), -1, 0, 0);
    // YXZ with Y = 90, X = 90: R = Ry * Rx; Rx(90)(0,1,0) = (0,0,1); Ry(90)(0,0,1) = (1,0,0).
    EXPECT_VEC3_NEAR(childPosition("Yrotation Xrotation Zrotation", "90 90 0", "0 1 0"), 1, 0, 0);
    // Negative angles: Zrotation -90 takes (1,0,0) to (0,-1,0).
    EXPECT_VEC3_NEAR(childPosition("Zrotation Xrotation Yrotation", "-90 0 0", "1 0 0"), 0, -1, 0);
}

TEST(Bvh, UnitsToMetresScalesTranslationsOnly) {
    BvhClip clip = parseOk(join(kBaseLines));
    clip.unitsToMetres = 0.01f;
    const auto w = world(clip, 2);
    EXPECT_VEC3_NEAR(w[0].position, 0.1f, 0.2f, 0.3f);
    EXPECT_VEC3_NEAR(w[2].position, 0.09f, 0.2f, 0.3f);
    EXPECT_VEC3_NEAR(w[3].position, 0.09f, 0.2f, 0.33f);
}

TEST(Bvh, AcceptsCommonLayoutVariations) {
    // CRLF line ends, tabs, braces against names, a leading '+', ".5" numbers, lower-case channel
    // names, a name with a space, blank lines, a channel count other than 3 or 6.
    const std::string text =
        "HIERARCHY\r\nROOT Hips{\r\n\tOFFSET +0 .5 -.5\r\n\tCHANNELS 4 Xposition yrotation ZROTATION Xrotation\r\n"
        "\tJOINT Left Arm\r\n\t{\r\n\t\tOFFSET 1 0 0\r\n\t\tCHANNELS 1 Zrotation\r\n\t\tEnd Site { OFFSET 1 0 0 }\r\n"
        "\t}\r\n}\r\nMOTION\r\nFrames:\t2\r\nFrame Time: .0083333\r\n1 0 0 0 0\r\n\r\n2 0 90 0 0\r\n\r\n";
    const BvhClip clip = parseOk(text);
    ASSERT_EQ(clip.joints.size(), 3u);
    EXPECT_EQ(clip.joints[1].name, "Left Arm");
    EXPECT_EQ(clip.joints[2].name, "Left Arm_End");
    EXPECT_EQ(clip.channelCount, 5u);
    EXPECT_EQ(clip.frameCount, 2u);
    EXPECT_NEAR(clip.frameTime, 0.0083333, 1e-12);
    const auto w = world(clip, 1);
    EXPECT_VEC3_NEAR(w[0].position, 2, 0.5f, -0.5f);
    EXPECT_VEC3_NEAR(w[1].position, 2, 1.5f, -0.5f);  // Rz(90)(1,0,0) = (0,1,0)
}

TEST(Bvh, ZeroFramesIsAValidHierarchyOnlyClip) {
    std::vector<std::string> lines(kBaseLines.begin(), kBaseLines.begin() + 23);
    lines[21] = "Frames: 0";
    const BvhClip clip = parseOk(join(lines));
    EXPECT_EQ(clip.frameCount, 0u);
    EXPECT_TRUE(clip.values.empty());
}

TEST(Bvh, SurplusMotionLinesAreCountedAndDropped) {
    // Real exporters sometimes write one line more than "Frames:" declares.
    const BvhClip clip = parseOk(withLine(22, "Frames: 2") + "\n");
    EXPECT_EQ(clip.frameCount, 2u);
    EXPECT_EQ(clip.extraMotionLines, 1u);
    EXPECT_EQ(clip.values.size(), 24u);
    EXPECT_EQ(parseOk(join(kBaseLines)).extraMotionLines, 0u);
}

struct BadCase {
    const char* what;
    std::string text;
    int line;            // the line the error must name
    const char* phrase;  // a part of the message, or nullptr
};

std::string chainOfJoints(size_t count) {
    std::string text = "HIERARCHY\n";
    for (size_t i = 0; i < count; ++i)
        text += std::string(i == 0 ? "ROOT" : "JOINT") + " J" + std::to_string(i) +
                "\n{\nOFFSET 0 1 0\nCHANNELS 3 Zrotation Xrotation Yrotation\n";
    return text;  // never closed: the joint limit must trip first
}

TEST(Bvh, MalformedFilesNameTheSourceAndLine) {
    const std::vector<BadCase> cases = {
        {"empty file", "", 1, "HIERARCHY"},
        {"no HIERARCHY", withLine(1, "HIERARCH"), 1, "expected HIERARCHY"},
        {"OFFSET with 2 numbers", withLine(8, "OFFSET 1 0"), 8, "expected 3 numbers after OFFSET"},
        {"OFFSET with 4 numbers", withLine(8, "OFFSET 1 0 0 0"), 8, "expected 3 numbers after OFFSET"},
        {"OFFSET with a word", withLine(8, "OFFSET 1 0 abc"), 8, "expected 3 numbers after OFFSET"},
        {"OFFSET with nan", withLine(8, "OFFSET 1 nan 0"), 8, "expected 3 numbers after OFFSET"},
        {"OFFSET with inf", withLine(8, "OFFSET inf 0 0"), 8, "expected 3 numbers after OFFSET"},
        {"second OFFSET", withLine(9, "OFFSET 1 0 0"), 9, "second OFFSET"},
        {"missing OFFSET", withLine(8, ""), 19, "has no OFFSET"},
        {"missing CHANNELS", withLine(9, ""), 19, "has no CHANNELS"},
        {"unknown keyword", withLine(8, "OFSET 1 0 0"), 8, "unexpected 'OFSET'"},
        {"unknown channel", withLine(9, "CHANNELS 3 Zrotation Wrotation Yrotation"), 9,
         "unknown channel name 'Wrotation'"},
        {"channel count 7", withLine(9, "CHANNELS 7 Zrotation Xrotation Yrotation"), 9, "between 1 and 6"},
        {"channel count 0", withLine(9, "CHANNELS 0"), 9, "between 1 and 6"},
        {"channel count negative", withLine(9, "CHANNELS -3 Zrotation Xrotation Yrotation"), 9, "between 1 and 6"},
        {"channel count word", withLine(9, "CHANNELS three Zrotation"), 9, "channel count"},
        {"fewer channels than declared", withLine(9, "CHANNELS 3 Zrotation Xrotation"), 9, "names 2"},
        {"more channels than declared", withLine(9, "CHANNELS 2 Zrotation Xrotation Yrotation"), 9, "names more"},
        {"duplicate channel", withLine(9, "CHANNELS 3 Zrotation Zrotation Yrotation"), 9, "listed twice"},
        {"End Site with channels", withLine(16, "OFFSET 0 0 3 CHANNELS 1 Xrotation"), 16, "End Site has no CHANNELS"},
        {"JOINT without name", withLine(10, "JOINT"), 10, "expected a name after JOINT"},
        {"JOINT without brace", withLine(11, ""), 12, "expected '{'"},
        {"JOINT outside ROOT", withLine(21, "JOINT Extra"), 21, "JOINT outside a ROOT block"},
        {"End without Site", withLine(14, "End"), 14, "expected 'Site'"},
        {"missing closing brace", withLine(19, ""), 21, "unbalanced braces"},
        {"extra closing brace", withLine(20, "} }"), 20, "unbalanced braces"},
        {"stray opening brace", withLine(20, "} {"), 20, "unbalanced braces"},
        {"truncated inside a joint", firstLines(12), 12, "hierarchy truncated"},
        {"truncated after ROOT name", firstLines(2), 2, "hierarchy truncated"},
        {"truncated before MOTION", firstLines(20), 20, "file ends before MOTION"},
        {"text after MOTION", withLine(21, "MOTION 3"), 21, "after MOTION"},
        {"no Frames line", firstLines(21), 21, "Frames:"},
        {"Frames misspelt", withLine(22, "Frame: 3"), 22, "expected 'Frames:'"},
        {"Frames without count", withLine(22, "Frames:"), 22, "frame count"},
        {"Frames negative", withLine(22, "Frames: -1"), 22, "must not be negative"},
        {"Frames fractional", withLine(22, "Frames: 2.5"), 22, "whole number"},
        {"Frames word", withLine(22, "Frames: abc"), 22, "whole number"},
        {"Frames overflow", withLine(22, "Frames: 99999999999999999999999"), 22, "whole number"},
        {"absurd frame count", withLine(22, "Frames: 10000000"), 22, "too large"},
        {"no Frame Time line", firstLines(22), 22, "Frame Time:"},
        {"Frame Time zero", withLine(23, "Frame Time: 0"), 23, "greater than 0"},
        {"Frame Time negative", withLine(23, "Frame Time: -0.01"), 23, "greater than 0"},
        {"Frame Time word", withLine(23, "Frame Time: fast"), 23, "finite number"},
        {"Frame Time nan", withLine(23, "Frame Time: nan"), 23, "finite number"},
        {"Frame Time inf", withLine(23, "Frame Time: inf"), 23, "finite number"},
        {"Frame Time missing", withLine(23, "Frame Time:"), 23, "Frame Time"},
        {"motion line too short", withLine(25, "0 0 0 90 0 0 0 0 0 0 0"), 25, "has 11 numbers, expected 12"},
        {"motion line too long", withLine(25, "0 0 0 90 0 0 0 0 0 0 0 0 0"), 25, "more than 12 numbers"},
        {"motion word", withLine(24, "0 0 0 0 abc 0 0 0 0 0 0 0"), 24, "'abc' is not a finite number"},
        {"motion nan", withLine(24, "0 0 0 0 nan 0 0 0 0 0 0 0"), 24, "'nan' is not a finite number"},
        {"motion inf", withLine(24, "0 0 0 0 0 0 0 -inf 0 0 0 0"), 24, "'-inf' is not a finite number"},
        {"motion float overflow", withLine(24, "0 0 0 0 0 1e39 0 0 0 0 0 0"), 24, "not a finite number"},
        {"motion number with junk", withLine(26, "10 20 30x 0 0 0 90 0 0 0 0 0"), 26, "'30x'"},
        {"fewer frames than declared", withLine(22, "Frames: 4"), 26, "file ends after 3 of 4 frames"},
        {"malformed surplus motion line", join([] {
             auto lines = kBaseLines;
             lines[21] = "Frames: 2";
             lines[25] = "10 20 abc 0 0 0 90 0 0 0 0 0";
             return lines;
         }()),
         26, "'abc' is not a finite number"},
        {"short surplus motion line", withLine(22, "Frames: 2") + "1 2 3\n", 27, "has 3 numbers, expected 12"},
        {"too many joints", chainOfJoints(1100), 2 + 4 * 1024, "more than 1024 joints"},
    };
    for (const BadCase& c : cases) {
        SCOPED_TRACE(c.what);
        const auto r = parseBvh(c.text, "walk.bvh");
        ASSERT_FALSE(r.isOk()) << "accepted: " << c.what;
        const std::string prefix = "walk.bvh:" + std::to_string(c.line) + ":";
        EXPECT_EQ(r.message().rfind(prefix, 0), 0u) << r.message();
        if (c.phrase) {
            EXPECT_NE(r.message().find(c.phrase), std::string::npos) << r.message();
        }
    }
}

TEST(Bvh, TruncationAtEveryLengthFailsCleanlyOrParsesAPrefixClip) {
    const std::string base = join(kBaseLines);
    for (size_t n = 0; n < base.size(); ++n) {
        // Exact-size heap copy so AddressSanitizer sees any read past the end.
        std::unique_ptr<char[]> buf(new char[n == 0 ? 1 : n]);
        std::memcpy(buf.get(), base.data(), n);
        const auto r = parseBvh(std::string_view(buf.get(), n), "cut.bvh");
        // The last number is a single "0" followed by the final newline, so every cut before it
        // loses data and must be refused.
        if (n + 1 < base.size()) {
            EXPECT_FALSE(r.isOk()) << "accepted a file cut at " << n;
        }
        if (!r.isOk()) {
            EXPECT_EQ(r.message().rfind("cut.bvh:", 0), 0u) << r.message();
        }
    }
    EXPECT_TRUE(parseBvh(base.substr(0, base.size() - 1), "cut.bvh").isOk());  // without the final newline
}

TEST(Bvh, RandomMutationsNeverCrash) {
    const std::string base = join(kBaseLines);
    std::mt19937 rng(12345);
    const std::string interesting = "{}\n\r \t-+.e0123456789:EHIMNORST\x7f";
    std::vector<Transform> out;
    size_t accepted = 0;
    for (int iteration = 0; iteration < 20000; ++iteration) {
        std::string text = base;
        const int edits = 1 + static_cast<int>(rng() % 4);
        for (int e = 0; e < edits && !text.empty(); ++e) {
            const size_t pos = rng() % text.size();
            const size_t lineStart = text.rfind('\n', pos) == std::string::npos ? 0 : text.rfind('\n', pos) + 1;
            const size_t lineEnd = std::min(text.find('\n', pos), text.size() - 1) + 1;
            switch (rng() % 8) {
                case 0:
                    text[pos] = static_cast<char>(rng() % 256);
                    break;  // random byte
                case 1:
                    text[pos] = interesting[rng() % interesting.size()];
                    break;  // structural byte
                case 2:
                    text.erase(pos, 1 + rng() % 8);
                    break;  // deletion
                case 3:
                    text.insert(pos, 1, interesting[rng() % interesting.size()]);
                    break;  // insertion
                case 4:
                    text.insert(pos, text.substr(rng() % text.size(), 1 + rng() % 16));
                    break;  // duplication
                case 5:
                    text.resize(pos);
                    break;  // truncation
                case 6:
                    text.erase(lineStart, lineEnd - lineStart);
                    break;  // drop a line
                case 7:
                    text.insert(lineStart, text.substr(lineStart, lineEnd - lineStart));
                    break;  // repeat a line
            }
        }
        std::unique_ptr<char[]> buf(new char[text.empty() ? 1 : text.size()]);
        std::memcpy(buf.get(), text.data(), text.size());
        const auto r = parseBvh(std::string_view(buf.get(), text.size()), "fuzz.bvh");
        if (!r.isOk()) {
            ASSERT_FALSE(r.message().empty());
            ASSERT_EQ(r.message().rfind("fuzz.bvh:", 0), 0u) << r.message();
            continue;
        }
        ++accepted;
        const BvhClip& clip = r.value();
        ASSERT_EQ(clip.values.size(), clip.frameCount * clip.channelCount);
        out.resize(clip.joints.size());
        for (size_t f = 0; f < clip.frameCount; ++f) clip.worldTransforms(f, out);
    }
    // Some mutations (e.g. a digit changed inside a number) keep the file valid.
    EXPECT_GT(accepted, 0u);
}

TEST(Bvh, LoadBvhFileReportsMissingFiles) {
    const auto r = loadBvhFile("/nonexistent/dir/walk.bvh");
    ASSERT_FALSE(r.isOk());
    EXPECT_NE(r.message().find("/nonexistent/dir/walk.bvh"), std::string::npos) << r.message();
    const auto dir = loadBvhFile(std::filesystem::temp_directory_path().string());
    EXPECT_FALSE(dir.isOk());
}

TEST(Bvh, LoadBvhFileReadsWhatParseBvhParses) {
    const auto path = std::filesystem::temp_directory_path() / "posesynth_test_bvh_roundtrip.bvh";
    {
        std::ofstream f(path, std::ios::binary);
        f << join(kBaseLines);
    }
    const auto r = loadBvhFile(path.string());
    std::filesystem::remove(path);
    ASSERT_TRUE(r.isOk()) << r.message();
    EXPECT_EQ(r->joints.size(), 4u);
    EXPECT_EQ(r->frameCount, 3u);
}

TEST(Bvh, EveryClipInAssimpTestModelsParses) {
    const std::filesystem::path dir = "/usr/share/assimp/models/BVH";
    if (!std::filesystem::is_directory(dir)) GTEST_SKIP() << dir << " not installed (Debian package assimp-testmodels)";
    for (const auto& entry : std::filesystem::directory_iterator(dir)) {
        if (entry.path().extension() != ".bvh") continue;
        const auto r = loadBvhFile(entry.path().string());
        EXPECT_TRUE(r.isOk()) << r.message();
    }
}

TEST(Bvh, RealCmuClipFromAssimpTestModels) {
    const std::string path = "/usr/share/assimp/models/BVH/01_01.bvh";
    if (!std::filesystem::exists(path)) GTEST_SKIP() << path << " not installed (Debian package assimp-testmodels)";
    const auto r = loadBvhFile(path);
    ASSERT_TRUE(r.isOk()) << r.message();
    const BvhClip& clip = r.value();
    EXPECT_GT(clip.joints.size(), 20u);
    EXPECT_GT(clip.frameCount, 100u);
    EXPECT_GT(clip.frameTime, 0.0);
    EXPECT_EQ(clip.joints[0].name, "Hips");
    EXPECT_EQ(clip.joints[0].channels.size(), 6u);
    std::vector<Transform> out(clip.joints.size());
    for (size_t f = 0; f < clip.frameCount; f += 50) {
        clip.worldTransforms(f, out);
        for (size_t j = 0; j < out.size(); ++j) {
            ASSERT_TRUE(posesynth::core::isFinite(out[j].position))
                << "frame " << f << " joint " << clip.joints[j].name;
            ASSERT_TRUE(posesynth::core::isFinite(out[j].rotation))
                << "frame " << f << " joint " << clip.joints[j].name;
        }
    }
}

}  // namespace

// Issue 12: a denormal frame time made the clip "inf Hz"; it is refused at its line.
TEST(Bvh, FrameTimeOutsideAUsableRangeIsAnError) {
    for (const char* t : {"Frame Time: 1e-320", "Frame Time: 1e-9", "Frame Time: 1e9"}) {
        const auto r = parseBvh(withLine(23, t), "tiny.bvh");
        ASSERT_FALSE(r.isOk()) << t;
        EXPECT_NE(r.message().find("tiny.bvh:23"), std::string::npos) << r.message();
        EXPECT_NE(r.message().find("must lie in [1e-5, 3600]"), std::string::npos) << r.message();
    }
    EXPECT_TRUE(parseBvh(withLine(23, "Frame Time: 0.001"), "ok.bvh").isOk());
}

// Issue 12: mapping errors after the first lost the clip's name (it was moved from, then used).
TEST(Bvh, LaterMappingErrorsStillNameTheClip) {
    const std::string path = "/usr/share/assimp/models/BVH/01_01.bvh";
    if (!std::filesystem::exists(path)) GTEST_SKIP() << path << " not installed (assimp-testmodels)";
    std::ifstream in(path);
    std::string text, line;
    // Upside down: every bone offset's Y negated, so the head hangs below the hips. The skeleton
    // still maps by name; the upright check that follows the mapping fails.
    while (std::getline(in, line)) {
        const size_t at = line.find("OFFSET");
        if (at != std::string::npos) {
            std::istringstream nums(line.substr(at + 6));
            double x = 0, y = 0, z = 0;
            nums >> x >> y >> z;
            line = line.substr(0, at) + "OFFSET " + std::to_string(x) + " " + std::to_string(-y) + " " + std::to_string(z);
        }
        text += line + "\n";
    }
    auto clip = parseBvh(text, "upside_down.bvh");
    ASSERT_TRUE(clip.isOk()) << clip.message();
    const auto prepared = posesynth::avatars::prepareClip(std::move(clip.value()), "upside_down.bvh", {});
    ASSERT_FALSE(prepared.isOk());
    EXPECT_EQ(prepared.message().rfind("upside_down.bvh: ", 0), 0u) << prepared.message();
    EXPECT_NE(prepared.message().find("not upright"), std::string::npos) << prepared.message();
}
