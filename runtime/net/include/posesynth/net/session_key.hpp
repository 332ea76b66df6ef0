#pragma once
// The session key and the handshake's proofs (libsodium's crypto_auth, HMAC-SHA-512-256).
// A client proves it holds the key by a MAC over the server's fresh nonce and its own; the server
// proves it back with a MAC over the client's nonce. No key ever goes on the wire.
// Key files hold one line: 64 hex digits (32 bytes), written with mode 0600 by `serve --new-key`.

#include "posesynth/core/result.hpp"

#include <array>
#include <cstdint>
#include <span>
#include <string>

namespace posesynth::net {

inline constexpr size_t kKeyBytes = 32;
using SessionKey = std::array<uint8_t, kKeyBytes>;
using Bytes32 = std::array<uint8_t, 32>;

// libsodium's init; false when it cannot start (no entropy source).
bool cryptoReady();
SessionKey generateKey();
Bytes32 randomNonce();
// 16 random bytes: a session token (messages.hpp, SessionInfo).
std::array<uint8_t, 16> randomToken();
// BLAKE2b-256 of `bytes` (libsodium's crypto_generichash): names a scene bundle by its content.
Bytes32 contentHash(std::span<const uint8_t> bytes);
// Reads a key file; errors name the file and what is wrong.
core::Result<SessionKey> loadKeyFile(const std::string& path);
// Writes a new key file (mode 0600); refuses to overwrite an existing file.
core::Status writeKeyFile(const std::string& path, const SessionKey& key);

// The client's proof: MAC(key, "posesynth client" || serverNonce || clientNonce).
Bytes32 clientProof(const SessionKey& key, const Bytes32& serverNonce, const Bytes32& clientNonce);
// The server's proof: MAC(key, "posesynth server" || clientNonce || serverNonce).
Bytes32 serverProof(const SessionKey& key, const Bytes32& clientNonce, const Bytes32& serverNonce);
// Constant-time comparison.
bool sameProof(const Bytes32& a, const Bytes32& b);

}  // namespace posesynth::net
