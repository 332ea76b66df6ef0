// core::kBodySites is the one list of tracked body sites; the xr layer's tracker roles and the
// simulated runtime's devices are views of it. These tests walk the table and each view, so a
// site missing from a view, a name changed by accident or a lookup that does not round-trip fails.
#include "motion.hpp"
#include "posesynth/core/rig.hpp"
#include "posesynth/xr/binds.hpp"

#include <gtest/gtest.h>

#include <string>
#include <vector>

using namespace posesynth;
using core::BindPoint;

namespace {

// The names as experiment files, motion files, rigs.csv and the HTCX role paths have always
// spelt them: byte-identical, or existing files stop loading.
struct Expected {
    BindPoint point;
    const char* bindName;
    const char* snakeName;
};
const std::vector<Expected> kExpected = {
    {BindPoint::Head, "HMD", "head"},
    {BindPoint::LeftHand, "Left Hand", "left_hand"},
    {BindPoint::RightHand, "Right Hand", "right_hand"},
    {BindPoint::LeftAim, "Left Aim", "left_aim"},
    {BindPoint::RightAim, "Right Aim", "right_aim"},
    {BindPoint::Waist, "Waist", "waist"},
    {BindPoint::Chest, "Chest", "chest"},
    {BindPoint::LeftFoot, "Left Foot", "left_foot"},
    {BindPoint::RightFoot, "Right Foot", "right_foot"},
    {BindPoint::LeftKnee, "Left Knee", "left_knee"},
    {BindPoint::RightKnee, "Right Knee", "right_knee"},
    {BindPoint::LeftElbow, "Left Elbow", "left_elbow"},
    {BindPoint::RightElbow, "Right Elbow", "right_elbow"},
    {BindPoint::LeftShoulder, "Left Shoulder", "left_shoulder"},
    {BindPoint::RightShoulder, "Right Shoulder", "right_shoulder"},
};

}  // namespace

TEST(BodySites, NamesAreTheShippedOnesAndRoundTrip) {
    ASSERT_EQ(core::kBodySites.size(), kExpected.size());
    ASSERT_EQ(core::kBodySites.size(), core::kBindPointCount - 1);
    for (const Expected& e : kExpected) {
        SCOPED_TRACE(e.bindName);
        EXPECT_EQ(core::bodySite(e.point).point, e.point);
        EXPECT_EQ(core::bindName(e.point), e.bindName);
        EXPECT_EQ(core::snakeName(e.point), e.snakeName);
        EXPECT_EQ(core::bindFromName(e.bindName), e.point);
        EXPECT_EQ(core::bindFromSnakeName(e.snakeName), e.point);
        // One convention's name is never accepted as the other's.
        if (std::string(e.bindName) != e.snakeName) {
            EXPECT_FALSE(core::bindFromName(e.snakeName));
            EXPECT_FALSE(core::bindFromSnakeName(e.bindName));
        }
    }
    EXPECT_EQ(core::bindName(BindPoint::Invalid), "");
    EXPECT_EQ(core::snakeName(BindPoint::Count), "");
    EXPECT_FALSE(core::bindFromName(""));
    EXPECT_FALSE(core::bindFromSnakeName(""));
    EXPECT_EQ(core::gripSite(0), BindPoint::LeftHand);
    EXPECT_EQ(core::gripSite(1), BindPoint::RightHand);
    EXPECT_EQ(core::gripSite(2), BindPoint::Invalid);
}

TEST(BodySites, TrackerRolesAreTheTrackerSites) {
    // The HTCX role names in the order the xr layer has always bound them (the first role wins
    // when several feed one bind point).
    const std::vector<std::string> roles = {"waist",         "chest",         "left_foot",  "right_foot",
                                            "left_knee",     "right_knee",    "left_elbow", "right_elbow",
                                            "left_shoulder", "right_shoulder"};
    ASSERT_EQ(xr::kTrackerRoleCount, roles.size());
    for (size_t i = 0; i < roles.size(); ++i) {
        const auto role = static_cast<xr::TrackerRole>(i);
        EXPECT_EQ(xr::trackerRoleName(role), roles[i]);
        EXPECT_EQ(xr::trackerRoleFromName(roles[i]), role);
    }
    size_t trackers = 0;
    const xr::BindConfig defaults;
    for (const core::BodySite& site : core::kBodySites) {
        SCOPED_TRACE(std::string(site.bindName));
        const auto role = xr::trackerRoleOf(site.point);
        EXPECT_EQ(role.has_value(), site.isTracker());
        EXPECT_EQ(xr::trackerRoleFromName(site.snakeName).has_value(), site.isTracker());
        if (!role) continue;
        ++trackers;
        EXPECT_EQ(xr::trackerRoleName(*role), site.snakeName);
        EXPECT_EQ(xr::trackerRoleFromName(site.snakeName), role);
        EXPECT_EQ(xr::defaultBindPoint(*role), site.point);
        EXPECT_EQ(defaults.trackerBinds[static_cast<size_t>(*role)], site.point);
    }
    EXPECT_EQ(trackers, xr::kTrackerRoleCount);
    EXPECT_FALSE(xr::trackerRoleFromName("head"));
    EXPECT_EQ(xr::trackerRoleName(static_cast<xr::TrackerRole>(xr::kTrackerRoleCount)), "");
}

TEST(BodySites, SimulatedDevicesAreEverySiteButTheAims) {
    const std::vector<std::string> devices = {
        "head",      "left_hand",  "right_hand", "waist",       "chest",         "left_foot",     "right_foot",
        "left_knee", "right_knee", "left_elbow", "right_elbow", "left_shoulder", "right_shoulder"};
    std::vector<std::string> fromTable;
    for (const core::BodySite& site : core::kBodySites) {
        SCOPED_TRACE(std::string(site.bindName));
        EXPECT_EQ(site.hasOwnDevice(), site.kind != core::SiteKind::Aim);
        const auto device = xrsim::deviceFromName(site.snakeName);
        EXPECT_EQ(device.has_value(), site.hasOwnDevice());
        if (!device) continue;
        EXPECT_EQ(*device, site.point);
        fromTable.emplace_back(site.snakeName);
    }
    EXPECT_EQ(fromTable, devices);
    EXPECT_FALSE(xrsim::deviceFromName("left_aim"));
    EXPECT_FALSE(xrsim::deviceFromName("HMD"));
}
