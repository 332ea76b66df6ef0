#include "posesynth/avatars/bvh.hpp"

#include "posesynth/core/file_read.hpp"

#include <algorithm>
#include <array>
#include <cassert>
#include <charconv>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <system_error>

namespace posesynth::avatars {

namespace {

constexpr std::array<std::string_view, 7> kChannelNames = {
    "Invalid", "Xposition", "Yposition", "Zposition", "Xrotation", "Yrotation", "Zrotation",
};

// Larger files are refused before reading them; BvhClip::kMaxValues bounds what parsing keeps.
constexpr std::uintmax_t kMaxFileBytes = core::kMaxAssetBytes;
constexpr double kMinFrameTime = 1e-5;
constexpr double kMaxFrameTime = 3600.0;

bool isBlank(char c) {
    return c == ' ' || c == '\t' || c == '\v' || c == '\f';
}

char asciiLower(char c) {
    return (c >= 'A' && c <= 'Z') ? static_cast<char>(c - 'A' + 'a') : c;
}

bool equalsIgnoreCase(std::string_view a, std::string_view b) {
    if (a.size() != b.size()) return false;
    for (size_t i = 0; i < a.size(); ++i)
        if (asciiLower(a[i]) != asciiLower(b[i])) return false;
    return true;
}

// A token for an error message: at most 40 characters, non-printable bytes shown as '?'.
std::string shown(std::string_view s) {
    constexpr size_t kMax = 40;
    std::string out = "'";
    for (size_t i = 0; i < std::min(s.size(), kMax); ++i) {
        const auto c = static_cast<unsigned char>(s[i]);
        out += (c >= 0x20 && c < 0x7f) ? static_cast<char>(c) : '?';
    }
    if (s.size() > kMax) out += "...";
    out += "'";
    return out;
}

// from_chars does not take a leading '+', which some exporters write.
std::string_view stripPlus(std::string_view s) {
    if (s.size() >= 2 && s[0] == '+' && s[1] != '+' && s[1] != '-') s.remove_prefix(1);
    return s;
}

bool parseDouble(std::string_view s, double& out) {
    s = stripPlus(s);
    double d = 0.0;
    const char* end = s.data() + s.size();
    const auto [ptr, ec] = std::from_chars(s.data(), end, d);
    if (ec != std::errc() || ptr != end || !std::isfinite(d)) return false;
    out = d;
    return true;
}

bool parseFloat(std::string_view s, float& out) {
    double d = 0.0;
    if (!parseDouble(s, d) || std::fabs(d) > static_cast<double>(std::numeric_limits<float>::max())) return false;
    out = static_cast<float>(d);
    return true;
}

bool parseInteger(std::string_view s, long long& out) {
    s = stripPlus(s);
    long long v = 0;
    const char* end = s.data() + s.size();
    const auto [ptr, ec] = std::from_chars(s.data(), end, v);
    if (ec != std::errc() || ptr != end) return false;
    out = v;
    return true;
}

// Walks the text line by line ('\n', "\r\n" or '\r'), and token by token within a line. Braces are
// tokens of their own even when written against a name ("Hips{").
class Reader {
public:
    explicit Reader(std::string_view text) : text_(text) {}

    // Moves to the next line; false at the end of the text. A final line break opens no new line.
    bool nextLine() {
        if (pos_ >= text_.size()) return false;
        size_t end = pos_;
        while (end < text_.size() && text_[end] != '\n' && text_[end] != '\r') ++end;
        line_ = text_.substr(pos_, end - pos_);
        col_ = 0;
        ++lineNumber_;
        if (end < text_.size()) end += (text_[end] == '\r' && end + 1 < text_.size() && text_[end + 1] == '\n') ? 2 : 1;
        pos_ = end;
        return true;
    }

    // The next token on the current line, if any.
    std::optional<std::string_view> tokenOnLine() {
        while (col_ < line_.size() && isBlank(line_[col_])) ++col_;
        if (col_ >= line_.size()) return std::nullopt;
        const size_t start = col_;
        if (line_[col_] == '{' || line_[col_] == '}') {
            ++col_;
        } else {
            while (col_ < line_.size() && !isBlank(line_[col_]) && line_[col_] != '{' && line_[col_] != '}') ++col_;
        }
        return line_.substr(start, col_ - start);
    }

    std::optional<std::string_view> peekOnLine() {
        const size_t saved = col_;
        auto t = tokenOnLine();
        col_ = saved;
        return t;
    }

    // The next token, moving on to later lines when the current one is used up.
    std::optional<std::string_view> token() {
        for (;;) {
            if (auto t = tokenOnLine()) return t;
            if (!nextLine()) return std::nullopt;
        }
    }

    // Number of the current line (the last one read); 1 before anything was read, so that errors
    // about an empty text still name a line.
    size_t line() const { return std::max<size_t>(lineNumber_, 1); }
    size_t bytesLeft() const { return text_.size() - pos_; }

private:
    std::string_view text_;
    std::string_view line_;
    size_t pos_ = 0;
    size_t col_ = 0;
    size_t lineNumber_ = 0;
};

class Parser {
public:
    Parser(std::string_view text, const std::string& sourceName) : reader_(text), source_(sourceName) {}

    core::Result<BvhClip> run() {
        if (core::Status s = parseHierarchy(); !s) return s;
        if (core::Status s = parseMotion(); !s) return s;
        return std::move(clip_);
    }

private:
    struct OpenBlock {
        size_t joint = 0;
        size_t line = 0;
        bool hasOffset = false;
        bool hasChannels = false;
    };

    core::Status fail(size_t line, const std::string& message) const {
        return core::Status::error(source_ + ":" + std::to_string(line) + ": " + message);
    }

    // Joint names run to the end of the line or to a brace, so names with spaces survive.
    std::string readName() {
        std::string name;
        while (auto t = reader_.peekOnLine()) {
            if (*t == "{" || *t == "}") break;
            reader_.tokenOnLine();
            if (!name.empty()) name += ' ';
            name.append(t->data(), t->size());
        }
        return name;
    }

    core::Status openBlock(std::string name, bool endSite, size_t line, std::vector<OpenBlock>& stack) {
        if (clip_.joints.size() >= BvhClip::kMaxJoints)
            return fail(line, "more than " + std::to_string(BvhClip::kMaxJoints) + " joints");
        BvhJoint joint;
        joint.name = std::move(name);
        joint.parent = stack.empty() ? -1 : static_cast<int>(stack.back().joint);
        joint.endSite = endSite;
        const std::string what =
            (endSite ? "End Site of " + shown(clip_.joints[stack.back().joint].name) : shown(joint.name));
        clip_.joints.push_back(std::move(joint));
        stack.push_back({clip_.joints.size() - 1, line, false, false});

        const auto brace = reader_.token();
        if (!brace) return fail(reader_.line(), "hierarchy truncated: file ends before '{' of " + what);
        if (*brace != "{") return fail(reader_.line(), "expected '{' after " + what + ", found " + shown(*brace));
        return core::Status::ok();
    }

    core::Status parseOffset(size_t line, OpenBlock& block) {
        if (block.hasOffset) return fail(line, "second OFFSET in " + shown(clip_.joints[block.joint].name));
        float v[3] = {0.0f, 0.0f, 0.0f};
        for (float& component : v) {
            const auto t = reader_.tokenOnLine();
            if (!t) return fail(line, "expected 3 numbers after OFFSET");
            if (!parseFloat(*t, component))
                return fail(line, "expected 3 numbers after OFFSET, found " + shown(*t) + " (numbers must be finite)");
        }
        float extra = 0.0f;
        if (auto t = reader_.peekOnLine(); t && parseFloat(*t, extra))
            return fail(line, "expected 3 numbers after OFFSET, found more");
        clip_.joints[block.joint].offset = core::Vec3{v[0], v[1], v[2]};
        block.hasOffset = true;
        return core::Status::ok();
    }

    core::Status parseChannels(size_t line, OpenBlock& block) {
        BvhJoint& joint = clip_.joints[block.joint];
        if (joint.endSite) return fail(line, "an End Site has no CHANNELS");
        if (block.hasChannels) return fail(line, "second CHANNELS in " + shown(joint.name));
        const auto countToken = reader_.tokenOnLine();
        if (!countToken) return fail(line, "expected a channel count after CHANNELS");
        long long count = 0;
        if (!parseInteger(*countToken, count))
            return fail(line, "expected a channel count after CHANNELS, found " + shown(*countToken));
        if (count < 1 || count > 6)
            return fail(line, "channel count must be between 1 and 6 (3 or 6 usually), found " + std::to_string(count));
        for (long long i = 0; i < count; ++i) {
            const auto t = reader_.tokenOnLine();
            if (!t)
                return fail(line,
                            "CHANNELS declares " + std::to_string(count) + " channels but names " + std::to_string(i));
            const Channel c = channelFromName(*t);
            if (c == Channel::Invalid)
                return fail(line, "unknown channel name " + shown(*t) +
                                      " (expected Xposition, Yposition, Zposition, Xrotation, Yrotation or Zrotation)");
            if (std::find(joint.channels.begin(), joint.channels.end(), c) != joint.channels.end())
                return fail(line, "channel " + shown(*t) + " listed twice");
            joint.channels.push_back(c);
        }
        if (auto t = reader_.peekOnLine(); t && channelFromName(*t) != Channel::Invalid)
            return fail(line, "CHANNELS declares " + std::to_string(count) + " channels but names more");
        clip_.channelCount += joint.channels.size();
        block.hasChannels = true;
        return core::Status::ok();
    }

    core::Status closeBlock(size_t line, std::vector<OpenBlock>& stack) {
        if (stack.empty()) return fail(line, "unbalanced braces: '}' without a matching '{'");
        const OpenBlock& block = stack.back();
        const BvhJoint& joint = clip_.joints[block.joint];
        const std::string what = joint.endSite ? "End Site" : "joint " + shown(joint.name);
        if (!block.hasOffset) return fail(line, what + " (line " + std::to_string(block.line) + ") has no OFFSET");
        if (!joint.endSite && !block.hasChannels)
            return fail(line, what + " (line " + std::to_string(block.line) + ") has no CHANNELS");
        stack.pop_back();
        return core::Status::ok();
    }

    core::Status parseHierarchy() {
        const auto first = reader_.token();
        if (!first) return fail(reader_.line(), "empty file, expected HIERARCHY");
        if (*first != "HIERARCHY") return fail(reader_.line(), "expected HIERARCHY, found " + shown(*first));

        std::vector<OpenBlock> stack;
        for (;;) {
            const auto t = reader_.token();
            const size_t line = reader_.line();
            if (!t) {
                if (!stack.empty()) {
                    const BvhJoint& open = clip_.joints[stack.back().joint];
                    return fail(line, "hierarchy truncated: file ends inside " +
                                          (open.endSite ? std::string("an End Site") : "joint " + shown(open.name)) +
                                          " opened at line " + std::to_string(stack.back().line));
                }
                return fail(line, clip_.joints.empty() ? "hierarchy truncated: file ends before ROOT"
                                                       : "file ends before MOTION");
            }
            const std::string_view word = *t;

            if (word == "MOTION") {
                if (!stack.empty())
                    return fail(line, "unbalanced braces: MOTION reached with " + std::to_string(stack.size()) +
                                          " block(s) still open, the innermost opened at line " +
                                          std::to_string(stack.back().line));
                if (clip_.joints.empty()) return fail(line, "MOTION before any ROOT");
                if (auto extra = reader_.peekOnLine())
                    return fail(line, "unexpected " + shown(*extra) + " after MOTION");
                return core::Status::ok();
            }
            if (word == "ROOT" || word == "JOINT") {
                if (word == "ROOT" && !stack.empty()) return fail(line, "ROOT inside another joint's block");
                if (word == "JOINT" && stack.empty()) return fail(line, "JOINT outside a ROOT block");
                if (word == "JOINT" && clip_.joints[stack.back().joint].endSite)
                    return fail(line, "an End Site cannot have child joints");
                std::string name = readName();
                if (name.empty()) return fail(line, "expected a name after " + std::string(word));
                if (core::Status s = openBlock(std::move(name), false, line, stack); !s) return s;
                continue;
            }
            if (word == "End") {
                const auto site = reader_.tokenOnLine();
                if (!site || *site != "Site") return fail(line, "expected 'Site' after 'End'");
                if (stack.empty()) return fail(line, "End Site outside a joint block");
                const BvhJoint& parent = clip_.joints[stack.back().joint];
                if (parent.endSite) return fail(line, "an End Site cannot contain another End Site");
                if (core::Status s = openBlock(parent.name + "_End", true, line, stack); !s) return s;
                continue;
            }
            if (word == "}") {
                if (core::Status s = closeBlock(line, stack); !s) return s;
                continue;
            }
            if (word == "{") return fail(line, "unbalanced braces: '{' that opens no ROOT, JOINT or End Site");
            if (stack.empty()) return fail(line, "unexpected " + shown(word) + ", expected ROOT or MOTION");
            if (word == "OFFSET") {
                if (core::Status s = parseOffset(line, stack.back()); !s) return s;
                continue;
            }
            if (word == "CHANNELS") {
                if (core::Status s = parseChannels(line, stack.back()); !s) return s;
                continue;
            }
            return fail(line, "unexpected " + shown(word) + " in the block of " +
                                  shown(clip_.joints[stack.back().joint].name) +
                                  " (expected OFFSET, CHANNELS, JOINT, End Site or '}')");
        }
    }

    // The value after a header keyword; tolerates a colon written apart ("Frames : 10").
    std::optional<std::string_view> headerValue() {
        auto t = reader_.tokenOnLine();
        if (t && *t == ":") t = reader_.tokenOnLine();
        return t;
    }

    core::Status parseMotion() {
        // Frames: N
        auto t = reader_.token();
        if (!t) return fail(reader_.line(), "file ends before 'Frames:'");
        size_t line = reader_.line();
        if (*t != "Frames:" && *t != "Frames") return fail(line, "expected 'Frames:' after MOTION, found " + shown(*t));
        const auto framesToken = headerValue();
        if (!framesToken) return fail(line, "expected a frame count after 'Frames:'");
        long long frames = 0;
        if (!parseInteger(*framesToken, frames))
            return fail(line, "'Frames:' must be a whole number, found " + shown(*framesToken));
        if (frames < 0) return fail(line, "'Frames:' must not be negative, found " + std::to_string(frames));
        if (auto extra = reader_.peekOnLine())
            return fail(line, "unexpected " + shown(*extra) + " after the frame count");
        const size_t channels = clip_.channelCount;
        assert(channels > 0);  // every ROOT and JOINT has 1 to 6 channels
        if (static_cast<unsigned long long>(frames) > BvhClip::kMaxValues / channels)
            return fail(line, "clip too large: " + std::to_string(frames) + " frames x " + std::to_string(channels) +
                                  " channels exceeds " + std::to_string(BvhClip::kMaxValues) + " values");
        clip_.frameCount = static_cast<size_t>(frames);

        // Frame Time: dt
        t = reader_.token();
        if (!t) return fail(reader_.line(), "file ends before 'Frame Time:'");
        line = reader_.line();
        if (*t != "Frame") return fail(line, "expected 'Frame Time:' after 'Frames:', found " + shown(*t));
        const auto timeWord = reader_.tokenOnLine();
        if (!timeWord || (*timeWord != "Time:" && *timeWord != "Time"))
            return fail(line, "expected 'Frame Time:' after 'Frames:'");
        const auto timeToken = headerValue();
        if (!timeToken) return fail(line, "expected a number after 'Frame Time:'");
        double frameTime = 0.0;
        if (!parseDouble(*timeToken, frameTime))
            return fail(line, "'Frame Time:' must be a finite number, found " + shown(*timeToken));
        if (!(frameTime > 0.0)) return fail(line, "'Frame Time:' must be greater than 0, found " + shown(*timeToken));
        // A denormal frame time (1e-320) would make the frame rate infinite and every clip time 0.
        if (frameTime < kMinFrameTime || frameTime > kMaxFrameTime)
            return fail(line, "'Frame Time:' must lie in [1e-5, 3600] seconds (at most 100 kHz), found " + shown(*timeToken));
        if (auto extra = reader_.peekOnLine())
            return fail(line, "unexpected " + shown(*extra) + " after the frame time");
        clip_.frameTime = frameTime;

        // One line of `channels` numbers per frame. Reserve no more than the rest of the text could
        // hold (every number takes at least two bytes), so a lying "Frames:" cannot force a huge
        // allocation.
        const size_t declared = clip_.frameCount * channels;
        clip_.values.reserve(std::min(declared, reader_.bytesLeft() / 2 + 1));
        for (size_t frame = 0; frame < clip_.frameCount; ++frame) {
            for (;;) {
                if (!reader_.nextLine())
                    return fail(reader_.line(), "file ends after " + std::to_string(frame) + " of " +
                                                    std::to_string(clip_.frameCount) + " frames (truncated?)");
                if (reader_.peekOnLine()) break;  // blank lines between frames are tolerated
            }
            if (core::Status s = parseMotionLine(frame, true); !s) return s;
        }
        // Some exporters write one more line than they declare (Boxing_Toes.bvh in Debian's
        // assimp-testmodels does). Such lines must still be well-formed motion lines; they are
        // counted and dropped, so that frameCount stays what the file declares.
        while (reader_.nextLine()) {
            if (!reader_.peekOnLine()) continue;
            if (core::Status s = parseMotionLine(clip_.frameCount + clip_.extraMotionLines, false); !s) return s;
            ++clip_.extraMotionLines;
        }
        return core::Status::ok();
    }

    // The numbers of the current line: exactly channelCount finite numbers, appended to the clip
    // when `keep` is set.
    core::Status parseMotionLine(size_t frame, bool keep) {
        const size_t line = reader_.line();
        const size_t channels = clip_.channelCount;
        size_t count = 0;
        while (auto number = reader_.tokenOnLine()) {
            if (count == channels)
                return fail(line, "frame " + std::to_string(frame + 1) + " has more than " + std::to_string(channels) +
                                      " numbers");
            float value = 0.0f;
            if (!parseFloat(*number, value))
                return fail(line,
                            "frame " + std::to_string(frame + 1) + ": " + shown(*number) + " is not a finite number");
            if (keep) clip_.values.push_back(value);
            ++count;
        }
        if (count < channels)
            return fail(line, "frame " + std::to_string(frame + 1) + " has " + std::to_string(count) +
                                  " numbers, expected " + std::to_string(channels));
        return core::Status::ok();
    }

    Reader reader_;
    const std::string& source_;
    BvhClip clip_;
};

core::Quat axisRotation(Channel axis, float degrees) {
    const float half = 0.5f * glm::radians(degrees);
    const float c = std::cos(half);
    const float s = std::sin(half);
    switch (axis) {
        case Channel::Xrotation:
            return core::Quat{c, s, 0.0f, 0.0f};
        case Channel::Yrotation:
            return core::Quat{c, 0.0f, s, 0.0f};
        case Channel::Zrotation:
            return core::Quat{c, 0.0f, 0.0f, s};
        default:
            return core::kIdentityQuat;
    }
}

}  // namespace

std::string_view channelName(Channel channel) {
    const auto i = static_cast<size_t>(channel);
    return i < kChannelNames.size() ? kChannelNames[i] : kChannelNames[0];
}

Channel channelFromName(std::string_view name) {
    for (size_t i = 1; i < kChannelNames.size(); ++i)
        if (equalsIgnoreCase(name, kChannelNames[i])) return static_cast<Channel>(i);
    return Channel::Invalid;
}

std::optional<size_t> BvhClip::findJoint(std::string_view name) const {
    for (size_t i = 0; i < joints.size(); ++i)
        if (joints[i].name == name) return i;
    return std::nullopt;
}

std::span<const float> BvhClip::frameValues(size_t frame) const {
    assert(frame < frameCount && values.size() >= (frame + 1) * channelCount);
    if (frame >= frameCount || values.size() < (frame + 1) * channelCount) return {};
    return std::span<const float>(values).subspan(frame * channelCount, channelCount);
}

void BvhClip::localTransforms(size_t frame, std::span<core::Transform> out) const {
    assert(out.size() == joints.size());
    const std::span<const float> row = frameValues(frame);
    if (out.size() != joints.size() || row.size() != channelCount) return;
    size_t next = 0;  // index of the joint's first channel in the row
    for (size_t j = 0; j < joints.size(); ++j) {
        const BvhJoint& joint = joints[j];
        assert(next + joint.channels.size() <= row.size());
        if (next + joint.channels.size() > row.size()) return;
        core::Vec3 translation = joint.offset;
        core::Quat rotation = core::kIdentityQuat;
        for (const Channel c : joint.channels) {
            const float v = row[next++];
            switch (c) {
                case Channel::Xposition:
                    translation.x += v;
                    break;
                case Channel::Yposition:
                    translation.y += v;
                    break;
                case Channel::Zposition:
                    translation.z += v;
                    break;
                case Channel::Xrotation:
                case Channel::Yrotation:
                case Channel::Zrotation:
                    rotation = rotation * axisRotation(c, v);
                    break;
                case Channel::Invalid:
                    assert(false && "BvhJoint with an invalid channel");
                    break;
            }
        }
        out[j] = core::Transform{translation * unitsToMetres, rotation};
    }
}

void BvhClip::worldTransforms(size_t frame, std::span<core::Transform> out) const {
    localTransforms(frame, out);
    if (out.size() != joints.size()) return;
    for (size_t j = 0; j < joints.size(); ++j) {
        const int parent = joints[j].parent;
        assert(parent < static_cast<int>(j) && "BVH parents must come before their children");
        if (parent >= 0 && parent < static_cast<int>(j)) out[j] = out[static_cast<size_t>(parent)] * out[j];
    }
}

core::Result<BvhClip> parseBvh(std::string_view text, const std::string& sourceName) {
    return Parser(text, sourceName).run();
}

core::Result<BvhClip> loadBvhFile(const std::string& path) {
    auto text = core::readFileBounded(path, kMaxFileBytes, "BVH clip");
    if (!text) return core::Result<BvhClip>::failure(text.message());
    return parseBvh(text.value(), path);
}

}  // namespace posesynth::avatars
