#include "posesynth/net/session_key.hpp"

#include <sodium.h>

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cstdio>
#include <cstring>
#include <fstream>
#include <string_view>

namespace posesynth::net {

namespace {

Bytes32 proof(const SessionKey& key, std::string_view label, const Bytes32& first, const Bytes32& second) {
    static_assert(crypto_auth_KEYBYTES == kKeyBytes && crypto_auth_BYTES == 32);
    crypto_auth_hmacsha512256_state state;
    crypto_auth_hmacsha512256_init(&state, key.data(), key.size());
    crypto_auth_hmacsha512256_update(&state, reinterpret_cast<const unsigned char*>(label.data()), label.size());
    crypto_auth_hmacsha512256_update(&state, first.data(), first.size());
    crypto_auth_hmacsha512256_update(&state, second.data(), second.size());
    Bytes32 out{};
    crypto_auth_hmacsha512256_final(&state, out.data());
    return out;
}

}  // namespace

bool cryptoReady() {
    static const bool ready = sodium_init() >= 0;
    return ready;
}

SessionKey generateKey() {
    cryptoReady();
    SessionKey key{};
    crypto_auth_keygen(key.data());
    return key;
}

Bytes32 randomNonce() {
    cryptoReady();
    Bytes32 n{};
    randombytes_buf(n.data(), n.size());
    return n;
}

std::array<uint8_t, 16> randomToken() {
    cryptoReady();
    std::array<uint8_t, 16> t{};
    randombytes_buf(t.data(), t.size());
    return t;
}

Bytes32 contentHash(std::span<const uint8_t> bytes) {
    static_assert(crypto_generichash_BYTES == 32);
    cryptoReady();
    Bytes32 out{};
    crypto_generichash(out.data(), out.size(), bytes.data(), bytes.size(), nullptr, 0);
    return out;
}

core::Result<SessionKey> loadKeyFile(const std::string& path) {
    struct stat st {};
    if (::stat(path.c_str(), &st) != 0)
        return core::Status::error(path + ": cannot read the key file: " + std::strerror(errno));
    if (!S_ISREG(st.st_mode)) return core::Status::error(path + ": the key file is not a regular file");
    if (st.st_size > 4096)
        return core::Status::error(path + ": not a key file (" + std::to_string(st.st_size) + " bytes)");
    std::ifstream in(path);
    std::string line;
    std::getline(in, line);
    while (!line.empty() && (line.back() == '\r' || line.back() == ' ')) line.pop_back();
    SessionKey key{};
    size_t written = 0;
    if (line.size() != 2 * kKeyBytes ||
        sodium_hex2bin(key.data(), key.size(), line.data(), line.size(), nullptr, &written, nullptr) != 0 ||
        written != kKeyBytes)
        return core::Status::error(
            path + ":1: a key file holds 64 hex digits (make one with 'posesynth serve --new-key FILE')");
    return key;
}

core::Status writeKeyFile(const std::string& path, const SessionKey& key) {
    // Written whole under a temporary name, then linked to `path` (which fails if it exists): a
    // reader never sees a half-written key, and an existing file is never overwritten.
    struct stat st {};
    if (::lstat(path.c_str(), &st) == 0)
        return core::Status::error(path +
                                   ": cannot create the key file: it exists (it is not overwritten; remove it first)");
    const std::string tmp = path + ".tmp-" + std::to_string(::getpid());
    const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_EXCL, 0600);
    if (fd < 0) return core::Status::error(path + ": cannot create the key file: " + std::strerror(errno));
    char hex[2 * kKeyBytes + 1];
    sodium_bin2hex(hex, sizeof hex, key.data(), key.size());
    std::string text(hex);
    text += '\n';
    const bool ok = ::write(fd, text.data(), text.size()) == ssize_t(text.size()) && ::fsync(fd) == 0;
    const bool closed = ::close(fd) == 0;
    const int writeErrno = errno;
    if (!ok || !closed) {
        ::unlink(tmp.c_str());
        return core::Status::error(path + ": cannot write the key file: " + std::strerror(writeErrno));
    }
    const bool linked = ::link(tmp.c_str(), path.c_str()) == 0;
    const int linkErrno = errno;
    ::unlink(tmp.c_str());
    if (!linked)
        return core::Status::error(path + ": cannot create the key file: " + std::strerror(linkErrno) +
                                   (linkErrno == EEXIST ? " (it is not overwritten; remove it first)" : ""));
    return core::Status::ok();
}

Bytes32 clientProof(const SessionKey& key, const Bytes32& serverNonce, const Bytes32& clientNonce) {
    return proof(key, "posesynth client", serverNonce, clientNonce);
}

Bytes32 serverProof(const SessionKey& key, const Bytes32& clientNonce, const Bytes32& serverNonce) {
    return proof(key, "posesynth server", clientNonce, serverNonce);
}

bool sameProof(const Bytes32& a, const Bytes32& b) {
    return sodium_memcmp(a.data(), b.data(), a.size()) == 0;
}

}  // namespace posesynth::net
