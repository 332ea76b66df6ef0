// A faulty server (an in-process double that speaks the protocol by hand, around the real client
// code): it announces a scene file by its hash and sends other bytes. The client refuses it with
// an error naming the file, keeps nothing of it in its cache, and neither crashes nor hangs (it
// does not try again either: the server's scene is wrong, not the link).
#include "session_fixtures.hpp"

#include "posesynth/app/cli.hpp"
#include "posesynth/app/join_cache.hpp"
#include "posesynth/app/net_commands.hpp"
#include "posesynth/app/scene_bundle.hpp"

#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <sstream>

using namespace posesynth;
using namespace posesynth::test;

namespace {

namespace fs = std::filesystem;
constexpr const char* kModel = "/usr/share/assimp/models/glTF2/2CylinderEngine-glTF-Binary/2CylinderEngine.glb";

// Answers every connection's handshake as a real server would, then sends `bundle` followed by
// `sentFile` as the scene, announcing `announcedFile`'s hash and size for the file.
class FaultyServer {
public:
    FaultyServer(const net::SessionKey& key, std::vector<uint8_t> bundle, const std::vector<uint8_t>& announcedFile,
                 std::vector<uint8_t> sentFile)
        : key_(key), bundle_(std::move(bundle)), sentFile_(std::move(sentFile)) {
        announced_ = {net::contentHash(announcedFile), uint32_t(announcedFile.size())};
        ENetAddress a{};
        a.host = ENET_HOST_ANY;
        a.port = 0;
        host_ = enet_host_create(&a, 4, 3, 0, 0);
        thread_ = std::thread([this] { loop(); });
    }
    ~FaultyServer() {
        stop_ = true;
        thread_.join();
        enet_host_destroy(host_);
    }
    uint16_t port() const { return host_->address.port; }
    int connections() const { return connections_; }
    int scenesSent() const { return scenesSent_; }

private:
    template <class Msg>
    void send(ENetPeer* peer, const Msg& msg) {
        std::vector<uint8_t> bytes;
        ASSERT_TRUE(net::encode(msg, bytes));
        enet_peer_send(peer, 0, enet_packet_create(bytes.data(), bytes.size(), ENET_PACKET_FLAG_RELIABLE));
    }
    void onPacket(ENetPeer* peer, std::span<const uint8_t> data) {
        auto header = net::peekHeader(data);
        if (!header) return;
        if (header->type == net::MessageType::Hello) {
            net::Hello hello;
            if (!net::decode(data, hello)) return;
            clientNonce_ = hello.clientNonce;
            serverNonce_ = net::randomNonce();
            send(peer, net::Challenge{serverNonce_});
        } else if (header->type == net::MessageType::Auth) {
            std::vector<uint8_t> payload = bundle_;
            payload.insert(payload.end(), sentFile_.begin(), sentFile_.end());
            net::Welcome w;
            w.userName = "A";
            w.serverMac = net::serverProof(key_, clientNonce_, serverNonce_);
            w.sceneBundleBytes = uint32_t(payload.size());
            send(peer, w);
            net::SessionInfo info;
            info.token = net::randomToken();
            info.sentFiles = {announced_};
            send(peer, info);
            for (size_t off = 0; off < payload.size(); off += net::kMaxSceneChunkBytes) {
                net::SceneChunk chunk;
                chunk.offset = uint32_t(off);
                chunk.total = uint32_t(payload.size());
                const size_t n = std::min(net::kMaxSceneChunkBytes, payload.size() - off);
                chunk.data.assign(payload.begin() + ptrdiff_t(off), payload.begin() + ptrdiff_t(off + n));
                send(peer, chunk);
            }
            ++scenesSent_;
        }
    }
    void loop() {
        while (!stop_) {
            ENetEvent ev;
            while (enet_host_service(host_, &ev, 2) > 0) {
                if (ev.type == ENET_EVENT_TYPE_CONNECT) ++connections_;
                if (ev.type == ENET_EVENT_TYPE_RECEIVE) {
                    onPacket(ev.peer, std::span<const uint8_t>(ev.packet->data, ev.packet->dataLength));
                    enet_packet_destroy(ev.packet);
                }
            }
        }
    }

    net::SessionKey key_;
    std::vector<uint8_t> bundle_;
    std::vector<uint8_t> sentFile_;
    net::SceneFileRef announced_;
    net::Nonce clientNonce_{};
    net::Nonce serverNonce_{};
    ENetHost* host_ = nullptr;
    std::atomic<int> connections_{0};
    std::atomic<int> scenesSent_{0};
    std::atomic<bool> stop_{false};
    std::thread thread_;
};

config::Experiment withModel() {
    config::Experiment e = loadLiveExperiment();
    e.avatars.at(0).model = kModel;
    e.avatars.at(0).modelPath = kModel;
    return e;
}

size_t entriesIn(const fs::path& dir) {
    std::error_code ec;
    size_t n = 0;
    for (auto it = fs::recursive_directory_iterator(dir, ec); !ec && it != fs::recursive_directory_iterator();
         it.increment(ec))
        if (it->is_regular_file(ec)) ++n;
    return n;
}

}  // namespace

TEST(FaultyServer, AFileThatDoesNotMatchItsAnnouncedHashIsRefusedNamingItAndNotKept) {
    if (!fs::exists(kModel)) GTEST_SKIP() << kModel << " is not installed";
    auto parts = app::makeSceneParts(withModel(), std::string());
    ASSERT_TRUE(parts) << parts.message();
    ASSERT_EQ(parts->files.size(), 1u);
    const std::vector<uint8_t> good = *parts->files[0];
    std::vector<uint8_t> bad = good;  // the same size: only its hash tells
    bad[bad.size() / 2] ^= 0x5a;
    const std::string announcedHex = app::hexOf(net::contentHash(good));
    const std::string sentHex = app::hexOf(net::contentHash(bad));
    const net::SessionKey key = net::generateKey();
    FaultyServer server(key, parts->bundle, good, bad);

    // The client alone: a protocol error that names the file, at once (no retry).
    net::ClientOptions co = liveClientOptions(server.port(), key, "A");
    co.connectTimeoutSeconds = 10.0;
    co.fileName = app::sceneFileName;
    net::JoinError why{};
    auto c = net::Client::connect(co, &why);
    ASSERT_FALSE(c) << "a file that does not match its hash is not accepted";
    EXPECT_EQ(why, net::JoinError::Protocol);
    EXPECT_NE(c.message().find("'2CylinderEngine.glb'"), std::string::npos) << c.message();
    EXPECT_NE(c.message().find(announcedHex), std::string::npos) << c.message();
    EXPECT_NE(c.message().find("does not match its hash"), std::string::npos) << c.message();
    EXPECT_EQ(server.connections(), 1) << "the scene is wrong, not the link: not tried again";

    // `posesynth join` against it: the error names the file, and the cache keeps nothing.
    const fs::path root = fs::temp_directory_path() / ("posesynth_faulty_server_" + std::to_string(::getpid()));
    fs::remove_all(root);
    fs::create_directories(root);
    ASSERT_TRUE(net::writeKeyFile((root / "session.key").string(), key));
    const fs::path cacheDir = root / "cache";
    ::setenv("POSESYNTH_CACHE_DIR", cacheDir.c_str(), 1);
    app::JoinOptions o;
    o.address = "127.0.0.1:" + std::to_string(server.port());
    o.keyFile = (root / "session.key").string();
    o.as = "A";
    o.connectTimeoutSeconds = 10.0;
    o.reconnect = false;
    o.run.headless = true;
    std::ostringstream out, err;
    const int rc = app::join(o, out, err);
    ::unsetenv("POSESYNTH_CACHE_DIR");
    EXPECT_EQ(rc, app::kExitNetwork) << err.str();
    EXPECT_NE(err.str().find("'2CylinderEngine.glb'"), std::string::npos) << err.str();
    EXPECT_NE(err.str().find(announcedHex), std::string::npos) << err.str();
    EXPECT_FALSE(fs::exists(cacheDir / "files" / announcedHex));
    EXPECT_FALSE(fs::exists(cacheDir / "files" / sentHex));
    EXPECT_EQ(entriesIn(cacheDir), 0u) << "nothing of the faulty scene is kept";
    EXPECT_EQ(server.scenesSent(), 2) << "one join each, none tried again";
    std::printf("join: %s", err.str().c_str());
    fs::remove_all(root);
}

TEST(FaultyServer, TheSameDoubleSendingTheAnnouncedBytesIsJoined) {
    // The control: the double speaks the protocol well enough that only the bytes made it fail.
    if (!fs::exists(kModel)) GTEST_SKIP() << kModel << " is not installed";
    auto parts = app::makeSceneParts(withModel(), std::string());
    ASSERT_TRUE(parts) << parts.message();
    ASSERT_EQ(parts->files.size(), 1u);
    const net::SessionKey key = net::generateKey();
    FaultyServer server(key, parts->bundle, *parts->files[0], *parts->files[0]);
    net::ClientOptions co = liveClientOptions(server.port(), key, "A");
    co.connectTimeoutSeconds = 10.0;
    co.reconnect = false;
    auto c = net::Client::connect(co);
    ASSERT_TRUE(c) << c.message();
    ASSERT_EQ(c.value()->sceneFiles().size(), 1u);
    EXPECT_EQ(c.value()->sceneFiles()[0].bytes, *parts->files[0]);
    EXPECT_EQ(c.value()->sceneBundle(), parts->bundle);
}
