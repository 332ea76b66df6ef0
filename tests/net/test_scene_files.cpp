// Content-addressed scene files (docs/network.md, "The client's cache"): a model file goes to a
// client only when its cache lacks it, checked against its hash on the way and in the cache.
#include "session_fixtures.hpp"

#include "posesynth/app/join_cache.hpp"
#include "posesynth/app/scene_bundle.hpp"

#include <gtest/gtest.h>

#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <string>

using namespace posesynth;
using namespace posesynth::test;

namespace {

namespace fs = std::filesystem;
// A 1.8 MB binary glTF of the Debian assimp test models (what the live examples' clips come with).
constexpr const char* kModel = "/usr/share/assimp/models/glTF2/2CylinderEngine-glTF-Binary/2CylinderEngine.glb";

std::vector<uint8_t> bytesOf(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    return std::vector<uint8_t>(std::istreambuf_iterator<char>(in), {});
}

// The live experiment with the model file on its first avatar; `tint`: that avatar's alpha.
config::Experiment withModel(float tint) {
    config::Experiment e = loadLiveExperiment();
    e.avatars.at(0).model = kModel;
    e.avatars.at(0).modelPath = kModel;
    e.avatars.at(1).tint[3] = tint;
    return e;
}

std::unique_ptr<net::Server> serverFor(const config::Experiment& e, const net::SessionKey& key) {
    net::ServerOptions o = liveServerOptions(e, key, false);
    for (int u = 0; u < 2; ++u) {
        auto parts = app::makeSceneParts(e, std::string());
        EXPECT_TRUE(parts) << parts.message();
        if (!parts) return nullptr;
        o.userScenes.push_back({parts->bundle, parts->bundle});
        o.userSceneFiles.push_back({parts->files, parts->files});
    }
    return startLiveServer(o);
}

struct Joined {
    std::unique_ptr<net::Client> client;
    std::unique_ptr<config::Experiment> scene;
    std::string error;
};

// What `join` does with its cache: the held files in the Resume, the sent ones kept, the scene
// read with its files from the cache.
Joined joinWithCache(net::Server& s, const net::SessionKey& key, const app::JoinCache& cache,
                     const std::vector<uint8_t>& cachedScene) {
    Joined out;
    net::ClientOptions co = liveClientOptions(s.port(), key, "A");
    co.connectTimeoutSeconds = 10.0;
    co.reconnect = false;
    co.cachedScene = cachedScene;
    co.heldFiles = cache.heldFiles();
    auto c = connectWhileServing(s, co);
    if (!c) {
        out.error = c.message();
        return out;
    }
    out.client = std::move(c.value());
    const net::ContentHash hash = net::contentHash(out.client->sceneBundle());
    const fs::path folder = cache.keep(out.client->sceneBundle(), hash, &out.error);
    for (const auto& f : out.client->sceneFiles()) cache.keepFile(f.hash, f.bytes, &out.error);
    const app::SceneFileSource source = [&](const std::string& h, const std::string& name, uint64_t bytes,
                                            size_t index) { return cache.linkFile(h, name, bytes, index, folder); };
    auto scene = app::readSceneBundle(out.client->sceneBundle(), "A", folder.string(), nullptr, &source);
    if (!scene)
        out.error = scene.message();
    else
        out.scene = std::move(scene.value());
    return out;
}

// What `join` does (app::readJoinedScene): the scene read with the cache, a damaged cached file
// fetched again within the join. `log`: the client's log lines.
Joined joinLikeJoin(net::Server& s, const net::SessionKey& key, const app::JoinCache& cache,
                    const std::vector<uint8_t>& cachedScene, std::vector<std::string>& log) {
    Joined out;
    net::ClientOptions co = liveClientOptions(s.port(), key, "A");
    co.connectTimeoutSeconds = 10.0;
    co.reconnect = false;
    co.cachedScene = cachedScene;
    co.heldFiles = cache.heldFiles();
    co.log = [&log](const std::string& l) { log.push_back(l); };
    ServerThread serving(s);  // also while the scene is read: a refetch connects again
    auto c = net::Client::connect(co);
    if (!c) {
        out.error = c.message();
        return out;
    }
    out.client = std::move(c.value());
    const net::ContentHash hash = net::contentHash(out.client->sceneBundle());
    const fs::path folder = cache.keep(out.client->sceneBundle(), hash, &out.error);
    std::map<std::string, std::vector<std::string>> userPoses;
    auto scene =
        app::readJoinedScene(*out.client, cache, out.client->sceneBundle(), hash, folder, "A", userPoses, co.log);
    if (!scene)
        out.error = scene.message();
    else
        out.scene = std::move(scene.value());
    return out;
}

bool logHas(const std::vector<std::string>& log, const std::string& a, const std::string& b = {}) {
    for (const std::string& l : log)
        if (l.find(a) != std::string::npos && l.find(b) != std::string::npos) return true;
    return false;
}

}  // namespace

TEST(SceneFiles, ADamagedCachedFileIsFetchedAgainWithinTheSameJoin) {
    if (!fs::exists(kModel)) GTEST_SKIP() << kModel << " is not installed";
    const fs::path root = fs::temp_directory_path() / ("posesynth_scene_refetch_" + std::to_string(::getpid()));
    fs::remove_all(root);
    const app::JoinCache cache(root, uint64_t(1) << 30);
    const net::SessionKey key = net::generateKey();
    const config::Experiment e = withModel(0.35f);
    auto s = serverFor(e, key);
    ASSERT_TRUE(s);
    std::vector<std::string> log1;
    Joined j1 = joinLikeJoin(*s, key, cache, {}, log1);
    ASSERT_TRUE(j1.scene) << j1.error;
    ASSERT_EQ(j1.client->sceneFiles().size(), 1u) << "the first join receives the model";
    const std::vector<uint8_t> sent = j1.client->sceneFiles()[0].bytes;
    const std::string hashHex = app::hexOf(net::contentHash(sent));
    const fs::path cached = root / "files" / hashHex;
    const std::vector<uint8_t> bundle = j1.client->sceneBundle();
    j1.client.reset();
    ASSERT_EQ(bytesOf(cached), sent);

    // Damaged between the joins (same size: only its hash tells).
    {
        std::fstream f(cached, std::ios::binary | std::ios::in | std::ios::out);
        f.seekp(1000);
        f.put(char(sent[1000] ^ 0x5a));
    }
    ASSERT_NE(bytesOf(cached), sent);
    std::vector<std::string> log2;
    Joined j2 = joinLikeJoin(*s, key, cache, bundle, log2);  // the cache still lists the file as held
    ASSERT_TRUE(j2.scene) << "the join succeeds in one go: " << j2.error;
    for (const std::string& l : log2) std::printf("join 2: %s\n", l.c_str());
    EXPECT_TRUE(logHas(log2, "2CylinderEngine.glb", "damaged")) << "a log line names the file";
    EXPECT_TRUE(logHas(log2, hashHex, "fetching it again"));
    EXPECT_TRUE(logHas(log2, hashHex, "replaced in the cache"));
    ASSERT_EQ(j2.client->sceneFiles().size(), 1u) << "the server sent the file again";
    EXPECT_EQ(j2.client->sceneFiles()[0].bytes, sent);
    EXPECT_EQ(bytesOf(cached), sent) << "the cached copy is replaced";
    EXPECT_EQ(bytesOf(j2.scene->avatars.at(0).modelPath), bytesOf(kModel)) << "the scene uses the good model";
    EXPECT_EQ(s->userRecord(0).lastSceneBytes, uint64_t(bundle.size() + sent.size()))
        << "the refetch: the bundle and the damaged file, nothing else";
    j2.client.reset();
    s.reset();
    fs::remove_all(root);
}

TEST(SceneFiles, AChangedSceneIsSentWithoutTheModelTheClientHolds) {
    if (!fs::exists(kModel)) GTEST_SKIP() << kModel << " is not installed";
    const uint64_t modelBytes = fs::file_size(kModel);
    const fs::path root = fs::temp_directory_path() / ("posesynth_scene_files_" + std::to_string(::getpid()));
    fs::remove_all(root);
    const app::JoinCache cache(root, uint64_t(1) << 30);
    const net::SessionKey key = net::generateKey();

    // First join: an empty cache, the model goes along.
    const config::Experiment first = withModel(0.35f);
    auto s1 = serverFor(first, key);
    ASSERT_TRUE(s1);
    Joined j1 = joinWithCache(*s1, key, cache, {});
    ASSERT_TRUE(j1.scene) << j1.error;
    ASSERT_EQ(j1.client->sceneFiles().size(), 1u);
    EXPECT_GE(j1.client->sceneBytes(), j1.client->sceneFiles()[0].bytes.size()) << "the model, deflated";
    EXPECT_EQ(bytesOf(j1.scene->avatars.at(0).modelPath), bytesOf(kModel));
    const std::vector<uint8_t> firstBundle = j1.client->sceneBundle();
    const uint64_t firstBytes = j1.client->sceneBytes();
    j1.client.reset();
    s1.reset();

    // The scene changed in one parameter (an avatar's tint): a new bundle, the same model file.
    const config::Experiment second = withModel(0.5f);
    auto s2 = serverFor(second, key);
    ASSERT_TRUE(s2);
    Joined j2 = joinWithCache(*s2, key, cache, firstBundle);
    ASSERT_TRUE(j2.scene) << j2.error;
    EXPECT_TRUE(j2.client->sceneFiles().empty());
    EXPECT_GT(j2.client->sceneBytes(), 0u) << "the changed bundle is sent";
    EXPECT_LT(j2.client->sceneBytes(), firstBytes / 20) << "but none of the model's bytes";
    EXPECT_LT(j2.client->sceneBytes(), modelBytes);
    EXPECT_LT(j2.client->sceneBytes(), 64u * 1024u);
    EXPECT_LT(s2->userRecord(0).lastSceneBytes, modelBytes);
    // The client's view is the one a whole bundle (every file inline) gives.
    auto whole = app::makeSceneBundle(second, std::string());
    ASSERT_TRUE(whole);
    // Before content-addressed files a changed scene was sent whole: the inline bundle.
    std::printf(
        "rejoin after one parameter changed: %llu scene bytes; the whole bundle (what was sent before) "
        "%zu B; first join %llu B; model %llu B\n",
        (unsigned long long)j2.client->sceneBytes(), whole.value().size(), (unsigned long long)firstBytes,
        (unsigned long long)modelBytes);
    auto reference = app::readSceneBundle(whole.value(), "A", (root / "reference").string());
    ASSERT_TRUE(reference) << reference.message();
    ASSERT_EQ(j2.scene->avatars.size(), reference.value()->avatars.size());
    for (size_t i = 0; i < j2.scene->avatars.size(); ++i) {
        const config::AvatarSpec& a = j2.scene->avatars[i];
        const config::AvatarSpec& b = reference.value()->avatars[i];
        EXPECT_EQ(a.pose, b.pose);
        EXPECT_EQ(a.tint, b.tint);
        EXPECT_EQ(a.modelPath.empty(), b.modelPath.empty());
        if (!a.modelPath.empty()) {
            EXPECT_EQ(bytesOf(a.modelPath), bytesOf(b.modelPath));
        }
        EXPECT_EQ(fs::path(a.modelPath).extension(), fs::path(b.modelPath).extension());
    }
    EXPECT_EQ(j2.scene->graph.poseCount(), reference.value()->graph.poseCount());
    const std::vector<uint8_t> secondBundle = j2.client->sceneBundle();
    j2.client.reset();

    // The same scene again: the whole-scene shortcut, nothing sent.
    Joined j3 = joinWithCache(*s2, key, cache, secondBundle);
    ASSERT_TRUE(j3.scene) << j3.error;
    EXPECT_EQ(j3.client->sceneBytes(), 0u);
    j3.client.reset();

    // A damaged cached file: found by its hash, removed, and sent again on the next join.
    auto parts = app::makeSceneParts(second, std::string());  // the model as sent: deflated
    ASSERT_TRUE(parts && parts->files.size() == 1u);
    const std::vector<uint8_t> sent = *parts->files[0];
    const fs::path cached = root / "files" / app::hexOf(net::contentHash(sent));
    ASSERT_TRUE(fs::exists(cached));
    {
        std::fstream f(cached, std::ios::binary | std::ios::in | std::ios::out);
        f.seekp(1000);
        f.put('\x5a');
    }
    Joined j4 = joinWithCache(*s2, key, cache, secondBundle);
    EXPECT_FALSE(j4.scene);
    EXPECT_NE(j4.error.find("damaged"), std::string::npos) << j4.error;
    EXPECT_FALSE(fs::exists(cached)) << "the damaged copy is not kept";
    j4.client.reset();
    Joined j5 = joinWithCache(*s2, key, cache, secondBundle);
    ASSERT_TRUE(j5.scene) << j5.error;
    EXPECT_EQ(j5.client->sceneFiles().size(), 1u) << "fetched again";
    EXPECT_EQ(bytesOf(cached), sent);
    EXPECT_EQ(bytesOf(j5.scene->avatars.at(0).modelPath), bytesOf(kModel));
    j5.client.reset();
    s2.reset();
    fs::remove_all(root);
}

TEST(SceneFiles, ABundleNamingAFileNeitherSentNorCachedIsAnErrorNamingIt) {
    if (!fs::exists(kModel)) GTEST_SKIP() << kModel << " is not installed";
    auto parts = app::makeSceneParts(withModel(0.35f), std::string());
    ASSERT_TRUE(parts) << parts.message();
    const fs::path root = fs::temp_directory_path() / ("posesynth_scene_files_none_" + std::to_string(::getpid()));
    fs::remove_all(root);
    auto noSource = app::readSceneBundle(parts->bundle, "A", root.string());
    ASSERT_FALSE(noSource);
    EXPECT_NE(noSource.message().find("2CylinderEngine.glb"), std::string::npos) << noSource.message();
    const app::JoinCache cache(root, uint64_t(1) << 30);
    const app::SceneFileSource source = [&](const std::string& h, const std::string& name, uint64_t bytes,
                                            size_t index) { return cache.linkFile(h, name, bytes, index, root); };
    auto empty = app::readSceneBundle(parts->bundle, "A", root.string(), nullptr, &source);
    ASSERT_FALSE(empty);
    EXPECT_NE(empty.message().find("neither sent"), std::string::npos) << empty.message();
    EXPECT_NE(empty.message().find("2CylinderEngine.glb"), std::string::npos) << empty.message();
    fs::remove_all(root);
}
