#include "every_converter_graph.hpp"

#include "../unit/core/test_helpers.hpp"

#include "posesynth/core/mixer.hpp"
#include "posesynth/core/remappers.hpp"

#include <memory>
#include <stdexcept>
#include <string>
#include <variant>
#include <vector>

namespace posesynth::test {

using namespace posesynth::core;

namespace {

KeyframeSource::Options motion(float phase) {
    KeyframeSource::Options o;
    o.loop = true;
    o.timeOffset = phase;
    o.keys = {{0.0,
               {0, 0, 0},
               kIdentityQuat,
               {0, 0, 0},
               {{"LeftUpperArm", axisAngle({0, 0, 1}, 0.3f)}, {"RightLowerArm", axisAngle({0, 1, 0}, 0.2f)}}},
              {1.0,
               {0.2f, 0, 0.1f},
               axisAngle({0, 1, 0}, 0.4f),
               {0, -0.1f, 0},
               {{"LeftUpperArm", axisAngle({0, 0, 1}, -0.5f)}, {"Head", axisAngle({1, 0, 0}, 0.3f)}}},
              {2.0, {0, 0, 0}, kIdentityQuat, {0, 0, 0}, {{"LeftUpperArm", axisAngle({0, 0, 1}, 0.3f)}}}};
    return o;
}

}  // namespace

Graph everyConverterGraph() {
    std::vector<PoseDecl> poses;
    for (const char* name : {"userA", "userB", "userC", "fused", "mirrored", "delayedFrames", "delayedMs", "shifted",
                             "rotated", "smoothed"})
        poses.push_back({name, humanoidLayout()});
    poses.push_back({"arm", leftArmLayout()});

    std::vector<std::unique_ptr<Converter>> c;
    c.push_back(std::make_unique<KeyframeSource>("motionA", "userA", motion(0.0f)));
    c.push_back(std::make_unique<KeyframeSource>("motionB", "userB", motion(0.4f)));
    c.push_back(std::make_unique<KeyframeSource>("motionC", "userC", motion(1.1f)));
    auto mix = std::make_unique<PoseMixer>("mix", std::vector<std::string>{"userA", "userB", "userC"}, "fused");
    EXPECT_TRUE(mix->setInputWeight("userA", 0.6));
    EXPECT_TRUE(mix->setWeight("userB", "Left Arm", 0.3));
    c.push_back(std::move(mix));
    PoseMirror::Options mirror;
    mirror.mirrorAnchor = true;
    mirror.planePoint = {0, 0, 1};
    mirror.planeNormal = {0, 0, 1};
    c.push_back(std::make_unique<PoseMirror>("mirror", "fused", "mirrored", mirror));
    PoseDelayer::Options frames;
    frames.frames = 4;
    c.push_back(std::make_unique<PoseDelayer>("delayFrames", "mirrored", "delayedFrames", frames));
    PoseDelayer::Options ms;
    ms.mode = PoseDelayer::Mode::Milliseconds;
    ms.milliseconds = 45.0;
    c.push_back(std::make_unique<PoseDelayer>("delayMs", "fused", "delayedMs", ms));
    PoseOffset::Options offset;
    offset.position = {1, 0, 0};
    offset.rotationDegrees = {0, 90, 0};
    offset.pivot = {0, 0, 1};
    c.push_back(std::make_unique<PoseOffset>("offset", "delayedFrames", "shifted", offset));
    RotationTransform::Rule rule;
    rule.groups = {"Left Arm"};
    rule.a = axisAngle({0, 0, 1}, 0.5f);
    rule.b = axisAngle({1, 0, 0}, 0.1f);
    c.push_back(std::make_unique<RotationTransform>("rotate", "delayedMs", "rotated", std::vector{rule}));
    c.push_back(std::make_unique<PoseSmoother>("smooth", "rotated", "smoothed", PoseSmoother::Options{}));
    PoseCopy::Options copy;
    copy.groups = {"Left Arm", "Left Finger"};
    c.push_back(std::make_unique<PoseCopy>("copy", "smoothed", "arm", copy));
    PoseAttach::Options attach;
    attach.joint = "UpperChest";
    attach.position = {0, 0.1f, 0.1f};
    c.push_back(std::make_unique<PoseAttach>("attach", "shifted", "arm", attach));

    auto built = Graph::build(std::move(poses), std::move(c));
    if (auto* errors = std::get_if<std::vector<GraphError>>(&built)) {
        std::string all;
        for (const auto& e : *errors) all += e.message + "\n";
        throw std::runtime_error(all);
    }
    return std::move(std::get<Graph>(built));
}

}  // namespace posesynth::test
