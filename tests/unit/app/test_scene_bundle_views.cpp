// The scene a server sends its clients keeps each avatar's views ([[avatars]] views), so a
// client's participant does not see the ghosts meant for the experimenter either.
#include "posesynth/app/scene_bundle.hpp"
#include "posesynth/config/experiment.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <unistd.h>

using namespace posesynth;

TEST(SceneBundle, AvatarViewsSurviveTheTripToAClient) {
    const auto loaded = config::loadExperimentString(R"(version = 1
[poses]
a = "humanoid"
b = "humanoid"
[[converters]]
name = "ikA"
type = "ik"
user = "A"
output = "a"
[[converters]]
name = "copy"
type = "copy"
input = "a"
output = "b"
[[avatars]]
pose = "a"
views = ["spectator"]
[[avatars]]
pose = "b"
views = ["eyes", "mirror"]
)",
                                                     "/lab/e.toml");
    ASSERT_TRUE(loaded.ok());
    auto bundle = app::makeSceneBundle(*loaded.experiment);
    ASSERT_TRUE(bundle) << bundle.message();
    const std::string cache = (std::filesystem::temp_directory_path() / ("posesynth_bundle_views_" + std::to_string(getpid()))).string();
    auto client = app::readSceneBundle(bundle.value(), "A", cache);
    std::filesystem::remove_all(cache);
    ASSERT_TRUE(client) << client.message();
    const auto& av = client.value()->avatars;
    ASSERT_EQ(av.size(), 2u);
    EXPECT_FALSE(av[0].views.eyes);
    EXPECT_FALSE(av[0].views.mirror);
    EXPECT_TRUE(av[0].views.spectator);
    EXPECT_TRUE(av[1].views.eyes);
    EXPECT_TRUE(av[1].views.mirror);
    EXPECT_FALSE(av[1].views.spectator);
}
