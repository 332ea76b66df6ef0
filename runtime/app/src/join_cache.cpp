#include "posesynth/app/join_cache.hpp"

#include "posesynth/app/scene_bundle.hpp"
#include "posesynth/net/session.hpp"

#include "bundle_deflate.hpp"

#include <signal.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cstdlib>
#include <fstream>
#include <map>
#include <sstream>

namespace posesynth::app {

namespace fs = std::filesystem;

namespace {

constexpr uint64_t kDefaultMaxBytes = uint64_t(1024) << 20;

std::string sessionFileName(const std::string& host, uint16_t port, const std::string& as) {
    std::string name = host + "_" + std::to_string(port) + "_" + (as.empty() ? std::string("any") : as);
    for (char& c : name)
        if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '.' || c == '-' || c == '_')) c = '_';
    return name + ".session";
}

template <size_t N>
bool fromHex(const std::string& text, std::array<uint8_t, N>& out) {
    if (text.size() != 2 * N) return false;
    for (size_t i = 0; i < N; ++i) {
        unsigned v = 0;
        for (int k = 0; k < 2; ++k) {
            const char c = text[2 * i + size_t(k)];
            const int d = c >= '0' && c <= '9' ? c - '0' : (c >= 'a' && c <= 'f' ? c - 'a' + 10 : -1);
            if (d < 0) return false;
            v = v * 16 + unsigned(d);
        }
        out[i] = uint8_t(v);
    }
    return true;
}

template <size_t N>
std::string toHex(const std::array<uint8_t, N>& bytes) {
    static constexpr char kDigits[] = "0123456789abcdef";
    std::string s;
    for (uint8_t b : bytes) {
        s += kDigits[b >> 4];
        s += kDigits[b & 15];
    }
    return s;
}

bool processGone(long pid) {
    return pid > 0 && pid != long(::getpid()) && ::kill(pid_t(pid), 0) != 0 && errno == ESRCH;
}

uint64_t entryBytes(const fs::path& p) {
    std::error_code ec;
    if (fs::is_regular_file(p, ec)) return fs::file_size(p, ec);
    uint64_t sum = 0;
    for (const auto& e : fs::recursive_directory_iterator(p, ec))
        if (!e.is_symlink(ec) && e.is_regular_file(ec)) sum += e.file_size(ec);  // a link is not the cache's
    return sum;
}

// Writes bytes under a temporary name, then renames it into place: a reader sees all or nothing.
bool writeWhole(const fs::path& path, const char* data, size_t size) {
    const fs::path part = path.string() + ".part-" + std::to_string(::getpid());
    {
        std::ofstream out(part, std::ios::binary | std::ios::trunc);
        out.write(data, std::streamsize(size));
        if (!out) return false;
    }
    std::error_code ec;
    fs::rename(part, path, ec);
    if (ec) fs::remove(part, ec);
    return !ec;
}

}  // namespace

std::string hexOf(const net::ContentHash& hash) {
    return toHex(hash);
}

JoinCache JoinCache::fromEnvironment() {
    fs::path root;
    if (const char* d = std::getenv("POSESYNTH_CACHE_DIR"); d && *d)
        root = d;
    else if (const char* x = std::getenv("XDG_CACHE_HOME"); x && *x)
        root = fs::path(x) / "posesynth";
    else if (const char* h = std::getenv("HOME"); h && *h)
        root = fs::path(h) / ".cache" / "posesynth";
    else
        root = fs::temp_directory_path() / ("posesynth-cache-" + std::to_string(::getuid()));
    uint64_t maxBytes = kDefaultMaxBytes;
    if (const char* m = std::getenv("POSESYNTH_CACHE_MAX_MB"); m && *m) {
        char* end = nullptr;
        const double mb = std::strtod(m, &end);
        if (end && *end == '\0' && mb >= 0 && mb < 1e9) maxBytes = uint64_t(mb * 1024 * 1024);
    }
    return JoinCache(root, maxBytes);
}

JoinCache::Previous JoinCache::previous(const std::string& host, uint16_t port, const std::string& as) const {
    Previous out;
    std::ifstream in(root_ / "sessions" / sessionFileName(host, port, as));
    long pid = 0;
    std::string tokenHex, sceneHex, word;
    while (in >> word) {
        if (word == "pid") in >> pid;
        if (word == "token") in >> tokenHex;
        if (word == "scene") in >> sceneHex;
    }
    net::SessionToken token{};
    if (processGone(pid) && fromHex(tokenHex, token)) out.token = token;
    net::ContentHash hash{};
    if (!fromHex(sceneHex, hash)) return out;
    const fs::path bundle = root_ / "scenes" / (sceneHex + ".bundle");
    std::error_code ec;
    const auto size = fs::file_size(bundle, ec);
    if (ec || size > (uint64_t(1) << 30)) return out;
    std::ifstream b(bundle, std::ios::binary);
    out.scene.resize(size);
    if (!b.read(reinterpret_cast<char*>(out.scene.data()), std::streamsize(size)) ||
        net::contentHash(out.scene) != hash)
        out.scene.clear();  // damaged: the server sends the scene again
    return out;
}

void JoinCache::remember(const std::string& host, uint16_t port, const std::string& as, const net::SessionToken& token,
                         const net::ContentHash& scene) const {
    std::error_code ec;
    fs::create_directories(root_ / "sessions", ec);
    std::ostringstream text;
    text << "pid " << ::getpid() << "\ntoken " << toHex(token) << "\nscene " << toHex(scene) << '\n';
    const std::string s = text.str();
    writeWhole(root_ / "sessions" / sessionFileName(host, port, as), s.data(), s.size());
}

fs::path JoinCache::keep(const std::vector<uint8_t>& bundle, const net::ContentHash& hash, std::string* error) const {
    const std::string name = toHex(hash);
    const fs::path scenes = root_ / "scenes";
    std::error_code ec;
    fs::create_directories(scenes / name, ec);
    if (ec) {
        if (error) *error = (scenes / name).string() + ": cannot create the scene cache: " + ec.message();
        return {};
    }
    const fs::path file = scenes / (name + ".bundle");
    if (!fs::exists(file, ec) || fs::file_size(file, ec) != bundle.size()) {
        if (!writeWhole(file, reinterpret_cast<const char*>(bundle.data()), bundle.size())) {
            if (error) *error = file.string() + ": cannot write the scene cache";
            return {};
        }
    }
    // Used now: the eviction order is by last use.
    fs::last_write_time(file, fs::file_time_type::clock::now(), ec);
    return scenes / name;
}

bool JoinCache::keepFile(const net::ContentHash& hash, const std::vector<uint8_t>& bytes, std::string* error) const {
    const fs::path dir = root_ / "files";
    std::error_code ec;
    fs::create_directories(dir, ec);
    const fs::path file = dir / toHex(hash);
    if (ec || !writeWhole(file, reinterpret_cast<const char*>(bytes.data()), bytes.size())) {
        if (error) *error = file.string() + ": cannot write the scene cache";
        return false;
    }
    return true;
}

std::vector<net::ContentHash> JoinCache::heldFiles() const {
    std::vector<std::pair<fs::file_time_type, net::ContentHash>> found;
    std::error_code ec;
    for (const auto& e : fs::directory_iterator(root_ / "files", ec)) {
        net::ContentHash h{};
        if (e.is_regular_file(ec) && fromHex(e.path().filename().string(), h))
            found.emplace_back(fs::last_write_time(e.path(), ec), h);
    }
    std::sort(found.begin(), found.end(), [](const auto& a, const auto& b) { return a.first > b.first; });
    std::vector<net::ContentHash> out;
    for (size_t i = 0; i < found.size() && i < net::kMaxHeldFiles; ++i) out.push_back(found[i].second);
    return out;
}

core::Result<std::string> JoinCache::linkFile(const std::string& hashHex, const std::string& name, uint64_t bytes,
                                              size_t index, const fs::path& sceneFolder, bool* damaged) const {
    const fs::path file = root_ / "files" / hashHex;
    const std::string what = "scene file '" + name + "' (" + hashHex + ")";
    std::error_code ec;
    if (!fs::is_regular_file(file, ec) || fs::file_size(file, ec) != bytes || ec)
        return core::Status::error("scene from the server: " + what + " was neither sent nor is it in the cache (" +
                                   file.string() + ")");
    std::vector<uint8_t> content(size_t(bytes), 0);
    std::ifstream in(file, std::ios::binary);
    if (!in.read(reinterpret_cast<char*>(content.data()), std::streamsize(bytes)) ||
        toHex(net::contentHash(content)) != hashHex) {
        in.close();
        fs::remove(file, ec);
        if (damaged) *damaged = true;
        return core::Status::error(file.string() + ": the cached " + what +
                                   " is damaged (its hash does not match): removed");
    }
    fs::last_write_time(file, fs::file_time_type::clock::now(), ec);  // used now
    std::string safe = name;
    for (char& c : safe)
        if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '.' || c == '-' || c == '_')) c = '_';
    const fs::path unpacked = sceneFolder / (std::to_string(index) + "_" + safe);
    // Sent deflated (scene_bundle.cpp): unpacked into the scene's folder, once.
    std::vector<uint8_t> inflated;
    if (isDeflatedBundle(content)) {
        auto raw = inflateBundle(content, size_t(1) << 30);
        if (!raw) return core::Status::error(file.string() + ": the cached " + what + ": " + raw.message());
        inflated = std::move(raw.value());
    } else {
        inflated = std::move(content);
    }
    const bool held = fs::is_regular_file(unpacked, ec) && fs::file_size(unpacked, ec) == inflated.size() && !ec;
    if (!held && !writeWhole(unpacked, reinterpret_cast<const char*>(inflated.data()), inflated.size()))
        return core::Status::error(unpacked.string() + ": cannot write the scene cache");
    return unpacked.string();
}

uint64_t JoinCache::sizeBytes() const {
    return entryBytes(root_ / "scenes") + entryBytes(root_ / "files");
}

void JoinCache::trim(const net::ContentHash& current, const std::vector<std::string>& currentFiles) const {
    const std::string keepName = toHex(current);
    const fs::path scenes = root_ / "scenes";
    const fs::path files = root_ / "files";
    std::error_code ec;
    // Which files each scene names (scenes/HASH.files), so that a scene goes with its own files.
    std::string list;
    for (const std::string& f : currentFiles) list += f + "\n";
    writeWhole(scenes / (keepName + ".files"), list.data(), list.size());
    struct Scene {
        std::string name;
        fs::file_time_type used;
        uint64_t bytes;
        std::vector<std::string> files;
    };
    std::vector<Scene> kept;
    uint64_t total = 0;
    for (const auto& e : fs::directory_iterator(scenes, ec)) {
        const fs::path p = e.path();
        if (p.extension() != ".bundle") continue;
        Scene sc{p.stem().string(), fs::last_write_time(p, ec), 0, {}};
        const fs::path listed = scenes / (sc.name + ".files");
        sc.bytes = entryBytes(p) + entryBytes(scenes / sc.name) + entryBytes(listed);
        std::ifstream in(listed);
        for (std::string f; std::getline(in, f);)
            if (!f.empty()) sc.files.push_back(f);
        total += sc.bytes;
        kept.push_back(std::move(sc));
    }
    std::map<std::string, uint64_t> fileBytes;
    for (const auto& e : fs::directory_iterator(files, ec)) {
        net::ContentHash h{};
        if (!e.is_regular_file(ec) || !fromHex(e.path().filename().string(), h)) continue;
        fileBytes[e.path().filename().string()] = entryBytes(e.path());
        total += fileBytes[e.path().filename().string()];
    }
    std::map<std::string, int> refs;
    for (const Scene& sc : kept)
        for (const std::string& f : sc.files) refs[f]++;
    auto dropFile = [&](const std::string& name) {
        if (std::find(currentFiles.begin(), currentFiles.end(), name) != currentFiles.end()) return;
        auto it = fileBytes.find(name);
        if (it == fileBytes.end()) return;
        fs::remove(files / name, ec);
        total -= it->second;
        fileBytes.erase(it);
    };
    // Files no kept scene names go first; then whole scenes, least recently used first, each with
    // the files no other kept scene names.
    std::vector<std::string> orphans;
    for (const auto& [name, bytes] : fileBytes)
        if (!refs.count(name)) orphans.push_back(name);
    for (const std::string& name : orphans)
        if (total > maxBytes_) dropFile(name);
    std::sort(kept.begin(), kept.end(), [](const Scene& a, const Scene& b) { return a.used < b.used; });
    for (const Scene& sc : kept) {
        if (total <= maxBytes_) break;
        if (sc.name == keepName) continue;
        fs::remove(scenes / (sc.name + ".bundle"), ec);
        fs::remove(scenes / (sc.name + ".files"), ec);
        fs::remove_all(scenes / sc.name, ec);
        total -= sc.bytes;
        for (const std::string& f : sc.files)
            if (--refs[f] == 0) dropFile(f);
    }
}

namespace {

// One reading of the joined scene: the sent files kept, the others linked from the cache; the
// hashes of cached files found damaged (and removed) in *damaged.
core::Result<std::unique_ptr<config::Experiment>> readOnce(const net::Client& c, const JoinCache& cache,
                                                           std::span<const uint8_t> sceneBytes, const fs::path& folder,
                                                           const std::string& user,
                                                           std::map<std::string, std::vector<std::string>>& userPoses,
                                                           std::vector<std::string>& files,
                                                           std::vector<net::ContentHash>& damaged) {
    std::string cacheError;
    for (const net::Client::SceneFile& f : c.sceneFiles())
        if (!cache.keepFile(f.hash, f.bytes, &cacheError))
            return core::Status::error(cacheError + " (set POSESYNTH_CACHE_DIR to a writable folder)");
    files.clear();
    damaged.clear();
    userPoses.clear();
    const SceneFileSource fromCache = [&](const std::string& hash, const std::string& name, uint64_t bytes,
                                          size_t index) {
        files.push_back(hash);
        bool bad = false;
        auto path = cache.linkFile(hash, name, bytes, index, folder, &bad);
        net::ContentHash h{};
        if (bad && fromHex(hash, h)) damaged.push_back(h);
        return path;
    };
    return readSceneBundle(sceneBytes, user, folder.string(), &userPoses, &fromCache);
}

}  // namespace

core::Result<std::unique_ptr<config::Experiment>> readJoinedScene(
    net::Client& client, const JoinCache& cache, std::span<const uint8_t> sceneBytes, const net::ContentHash& sceneHash,
    const fs::path& folder, const std::string& user, std::map<std::string, std::vector<std::string>>& userPoses,
    const std::function<void(const std::string&)>& log) {
    std::vector<std::string> files;
    std::vector<net::ContentHash> damaged;
    auto scene = readOnce(client, cache, sceneBytes, folder, user, userPoses, files, damaged);
    // readSceneBundle stops at the first file that fails: fetch the damaged one and read again,
    // as long as each round finds another (each file is fetched again once: one found damaged
    // again after that fails the join).
    std::vector<net::ContentHash> refetched;
    while (!scene && !damaged.empty()) {
        for (const net::ContentHash& h : damaged) {
            if (std::find(refetched.begin(), refetched.end(), h) != refetched.end())
                return core::Status::error(scene.message() + " (again, after it was fetched again)");
            refetched.push_back(h);
        }
        if (log) log(scene.message() + "; fetching it again from the server");
        const size_t bytes = sceneBytes.size();
        if (auto s = client.refetchFiles(damaged); !s)
            return core::Status::error("fetching the damaged scene file again: " + s.message());
        if (net::contentHash(client.sceneBundle()) != sceneHash || client.sceneBundle().size() < bytes)
            return core::Status::error("the server's scene changed while the join fetched a damaged file: join again");
        // The same bundle, received again: the scene's part is at its start, as before.
        sceneBytes = std::span<const uint8_t>(client.sceneBundle().data(), bytes);
        scene = readOnce(client, cache, sceneBytes, folder, user, userPoses, files, damaged);
        if (scene && log)
            for (const net::Client::SceneFile& f : client.sceneFiles())
                log("scene file " + hexOf(f.hash) + " fetched again and replaced in the cache");
    }
    if (scene) cache.trim(sceneHash, files);  // with this scene's files in place
    return scene;
}

}  // namespace posesynth::app
