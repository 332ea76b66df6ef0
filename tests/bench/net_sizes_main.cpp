// posesynth_net_sizes LISTEN_PORT SERVER_PORT SECONDS [--after S] [--report FILE]
//
// What a real session's messages weigh on the wire: a loss-free UDP forwarder between one ENet
// client (connecting to 127.0.0.1:LISTEN_PORT) and the server (127.0.0.1:SERVER_PORT) that reads
// the ENet commands of every datagram it forwards and counts the PoseSynth messages inside them
// by type (the header's type byte), from --after S seconds on (RigRelays also by kind, decoded). For PoseFrames it also
// reads the Pose count, so it reports bytes per Pose. ENet's framing, from its protocol: a 2-byte header
// (+2 with the sent time), then commands of a 4-byte header and a fixed body by command type, the
// data of a send command after it (no checksum, no compression: PoseSynth uses neither).
//
// Used for docs/network.md ("Pose frames", on the wire); the relay (posesynth_net_relay) counts
// datagrams only.

#include "posesynth/net/bitstream.hpp"
#include "posesynth/net/messages.hpp"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iostream>
#include <map>
#include <optional>
#include <span>
#include <string>
#include <vector>

namespace {

using namespace posesynth;

uint16_t be16(const uint8_t* p) {
    return static_cast<uint16_t>((p[0] << 8) | p[1]);
}

// The fixed size of an ENet command (header included) and where its data length is, by type.
struct CommandShape {
    size_t fixed = 0;
    size_t lengthAt = 0;  // 0: no data
};

std::optional<CommandShape> shapeOf(uint8_t command) {
    switch (command & 0x0f) {
        case 1:
            return CommandShape{8, 0};  // acknowledge
        case 2:
            return CommandShape{48, 0};  // connect
        case 3:
            return CommandShape{44, 0};  // verify connect
        case 4:
            return CommandShape{8, 0};  // disconnect
        case 5:
            return CommandShape{4, 0};  // ping
        case 6:
            return CommandShape{6, 4};  // send reliable
        case 7:
            return CommandShape{8, 6};  // send unreliable
        case 8:
            return CommandShape{24, 6};  // send fragment
        case 9:
            return CommandShape{8, 6};  // send unsequenced
        case 10:
            return CommandShape{12, 0};  // bandwidth limit
        case 11:
            return CommandShape{16, 0};  // throttle configure
        case 12:
            return CommandShape{24, 6};  // send unreliable fragment
        default:
            return std::nullopt;
    }
}

// The Pose count of a PoseFrame packet (docs/network.md, "Pose frames"), or none.
std::optional<size_t> poseCount(const uint8_t* data, size_t size) {
    net::BitReader r(std::span(data, size));
    r.bits(40);  // header
    r.bits(32);  // tick
    if (r.boolean()) r.bits(8);
    r.bits(64);
    const unsigned widths[4] = {12, 20, 28, 64};
    r.bits(widths[r.bits(2)]);
    const auto count = r.bits(8);
    if (r.failed()) return std::nullopt;
    return static_cast<size_t>(count);
}

struct Tally {
    std::map<uint8_t, std::vector<size_t>> messages;  // by PoseSynth type: each message's bytes
    std::vector<size_t> datagrams;                    // every datagram's bytes
    std::vector<size_t> frameDatagrams;               // those carrying a PoseFrame
    size_t poses = 0;                                 // Poses in the PoseFrames counted
    size_t unparsed = 0;
    std::map<std::string, std::vector<size_t>> relays;  // RigRelays by kind (forwarded, tick with rigs, ages only)
};

// A RigRelay's kind, decoded: "forwarded", "tick with rigs", "tick, ages only" or "malformed".
std::string relayKind(const uint8_t* data, size_t length) {
    static net::RigRelay relay;
    if (!net::decode(std::span<const uint8_t>(data, length), relay)) return "malformed";
    if (relay.forwarded) return "forwarded";
    for (const net::RelayedRig& r : relay.rigs)
        if (r.rig) return "tick with rigs";
    return "tick, ages only";
}

// Counts one datagram; false when its ENet framing does not parse (counted as unparsed).
bool parse(Tally& t, const uint8_t* p, size_t n) {
    if (n < 2) return false;
    const uint16_t header = be16(p);
    if (header & 0x4000) return false;  // compressed: not used by PoseSynth
    size_t at = (header & 0x8000) ? 4 : 2;
    bool frame = false;
    while (at + 4 <= n) {
        const auto shape = shapeOf(p[at]);
        if (!shape || at + shape->fixed > n) return false;
        const size_t length = shape->lengthAt ? be16(p + at + shape->lengthAt) : 0;
        if (at + shape->fixed + length > n) return false;
        const uint8_t command = p[at] & 0x0f;
        const uint8_t* data = p + at + shape->fixed;
        if ((command == 6 || command == 7 || command == 9) && length >= 5 && data[0] == 'P' && data[1] == 'S') {
            t.messages[data[4]].push_back(length);
            if (data[4] == static_cast<uint8_t>(net::MessageType::RigRelay))
                t.relays[relayKind(data, length)].push_back(length);
            if (data[4] == static_cast<uint8_t>(net::MessageType::PoseFrame)) {
                frame = true;
                t.poses += poseCount(data, length).value_or(0);
            }
        }
        at += shape->fixed + length;
    }
    if (frame) t.frameDatagrams.push_back(n);
    return true;
}

void count(Tally& t, const uint8_t* p, size_t n) {
    t.datagrams.push_back(n);
    if (!parse(t, p, n)) ++t.unparsed;
}

double mean(const std::vector<size_t>& v) {
    double s = 0.0;
    for (size_t x : v) s += double(x);
    return v.empty() ? 0.0 : s / double(v.size());
}

size_t median(std::vector<size_t> v) {
    if (v.empty()) return 0;
    std::sort(v.begin(), v.end());
    return v[v.size() / 2];
}

const char* typeName(uint8_t type) {
    switch (static_cast<net::MessageType>(type)) {
        case net::MessageType::PoseFrame:
            return "PoseFrame";
        case net::MessageType::Rig:
            return "Rig";
        case net::MessageType::RigShort:
            return "RigShort";
        case net::MessageType::RigRelay:
            return "RigRelay";
        case net::MessageType::Ping:
            return "Ping";
        case net::MessageType::Pong:
            return "Pong";
        case net::MessageType::Params:
            return "Params";
        case net::MessageType::SceneChunk:
            return "SceneChunk";
        default:
            return "other";
    }
}

void report(std::ostream& out, const char* direction, const Tally& t) {
    out << direction << " datagrams " << t.datagrams.size() << " mean " << mean(t.datagrams) << " median "
        << median(t.datagrams) << " unparsed " << t.unparsed << "\n";
    for (const auto& [type, sizes] : t.messages)
        out << direction << " " << typeName(type) << " (0x" << std::hex << int(type) << std::dec << ") count "
            << sizes.size() << " mean " << mean(sizes) << " median " << median(sizes) << "\n";
    for (const auto& [kind, sizes] : t.relays)
        out << direction << " RigRelay, " << kind << ": count " << sizes.size() << " mean " << mean(sizes) << " median "
            << median(sizes) << "\n";
    const auto frames = t.messages.find(static_cast<uint8_t>(net::MessageType::PoseFrame));
    if (frames != t.messages.end() && t.poses > 0) {
        const double perFrame = double(t.poses) / double(frames->second.size());
        out << direction << " PoseFrame per Pose: mean " << mean(frames->second) / perFrame << " (" << perFrame
            << " Poses a frame); datagrams carrying one: mean " << mean(t.frameDatagrams) << " median "
            << median(t.frameDatagrams) << ", per Pose " << mean(t.frameDatagrams) / perFrame << "\n";
    }
}

sockaddr_in loopback(uint16_t port) {
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(port);
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    return a;
}

}  // namespace

int main(int argc, char** argv) {
    if (argc < 4) {
        std::fprintf(stderr,
                     "usage: posesynth_net_sizes LISTEN_PORT SERVER_PORT SECONDS [--after S] [--report FILE]\n");
        return 2;
    }
    const auto listenPort = static_cast<uint16_t>(std::atoi(argv[1]));
    const auto serverPort = static_cast<uint16_t>(std::atoi(argv[2]));
    const double seconds = std::atof(argv[3]);
    double after = 0.0;
    std::string reportFile;
    for (int i = 4; i + 1 < argc; i += 2) {
        const std::string a = argv[i];
        if (a == "--after")
            after = std::atof(argv[i + 1]);
        else if (a == "--report")
            reportFile = argv[i + 1];
        else {
            std::fprintf(stderr, "posesynth_net_sizes: unknown option %s\n", argv[i]);
            return 2;
        }
    }
    const int client = ::socket(AF_INET, SOCK_DGRAM, 0);
    const int server = ::socket(AF_INET, SOCK_DGRAM, 0);
    sockaddr_in listenAt = loopback(listenPort);
    if (client < 0 || server < 0 || ::bind(client, reinterpret_cast<sockaddr*>(&listenAt), sizeof listenAt) != 0) {
        std::fprintf(stderr, "posesynth_net_sizes: cannot listen on port %u\n", unsigned(listenPort));
        return 1;
    }
    const sockaddr_in serverAt = loopback(serverPort);
    std::optional<sockaddr_in> clientAt;
    Tally toServer, toClient;
    std::array<uint8_t, 65536> buffer{};
    const auto start = std::chrono::steady_clock::now();
    auto elapsed = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count(); };
    while (elapsed() < seconds) {
        pollfd fds[2] = {{client, POLLIN, 0}, {server, POLLIN, 0}};
        if (::poll(fds, 2, 20) <= 0) continue;
        const bool counting = elapsed() >= after;
        if (fds[0].revents & POLLIN) {
            sockaddr_in from{};
            socklen_t len = sizeof from;
            const ssize_t n =
                ::recvfrom(client, buffer.data(), buffer.size(), 0, reinterpret_cast<sockaddr*>(&from), &len);
            if (n > 0) {
                clientAt = from;
                ::sendto(server, buffer.data(), size_t(n), 0, reinterpret_cast<const sockaddr*>(&serverAt),
                         sizeof serverAt);
                if (counting) count(toServer, buffer.data(), size_t(n));
            }
        }
        if (fds[1].revents & POLLIN) {
            const ssize_t n = ::recv(server, buffer.data(), buffer.size(), 0);
            if (n > 0 && clientAt) {
                ::sendto(client, buffer.data(), size_t(n), 0, reinterpret_cast<const sockaddr*>(&*clientAt),
                         sizeof *clientAt);
                if (counting) count(toClient, buffer.data(), size_t(n));
            }
        }
    }
    ::close(client);
    ::close(server);
    std::ofstream file;
    if (!reportFile.empty()) file.open(reportFile);
    std::ostream& out = reportFile.empty() ? std::cout : file;
    report(out, "to_server", toServer);
    report(out, "to_client", toClient);
    return 0;
}
