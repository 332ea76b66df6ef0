#pragma once
// What control.cpp (requests), control_serve.cpp (sockets, workers) and control_json.cpp (the
// messages for bad JSON) share: the connection state and the error codes.
#include "posesynth/app/control.hpp"

#include <chrono>
#include <deque>
#include <set>
#include <string>

namespace posesynth::app {

namespace control_detail {

inline constexpr int kParseError = -32700;
inline constexpr int kInvalidRequest = -32600;
inline constexpr int kMethodNotFound = -32601;
inline constexpr int kInvalidParams = -32602;
inline constexpr int kInternalError = -32603;
inline constexpr int kUnauthorized = -32001;
inline constexpr int kFrameLoopBusy = -32002;
inline constexpr int kRecordingError = -32003;
inline constexpr int kStudyError = -32006;  // study.*: no study runs, or the command does not fit its state
inline constexpr int kLimit = -32004;
inline constexpr int kTooManyWrongTokens = -32005;

struct RpcError {
    int code;
    std::string message;
};

// {"jsonrpc": "2.0", "id": null, "error": {...}} as one line of text, without the line end.
std::string errorLine(int code, const std::string& message);
// Why `text` (which nlohmann::json refused) is not a request, naming the field where it can:
// "params.value: NaN is not a number the API accepts ...", "[2].params.value: 1e309 is beyond ...".
std::string describeBadJson(const std::string& text);

}  // namespace control_detail

using Clock = std::chrono::steady_clock;

// One connection. The socket thread owns the first group; mutex_ guards the second; the worker
// serving the connection (at most one at a time: `busy`) owns the third.
struct ControlServer::Client {
    int fd = -1;
    // socket thread
    std::string in;           // received after the last complete line
    bool discarding = false;  // inside a line over the size limit: skipped up to its end
    bool eof = false;         // the client closed its side
    bool dead = false;        // a socket error: closed without further ado
    bool shutdownSent = false;
    Clock::time_point closeBy{};
    // guarded by mutex_
    struct Line {
        std::string text;
        bool oversized = false;  // answered with the size-limit error
    };
    std::deque<Line> lines;  // complete lines waiting to be served
    size_t pendingBytes = 0;
    std::string out;  // answers and notifications not yet sent
    bool queued = false, busy = false;
    bool closing = false;  // close once everything is answered and sent
    bool trusted = false;  // a request of it showed the right token
    Clock::time_point lastActive{};
    std::set<std::string> events;
    uint64_t frameEvery = 90;
    uint64_t count = 0;
    double sumMs = 0.0, maxMs = 0.0;
    // the serving worker
    bool authed = false;
    bool proved = false;  // a params.token was right
    bool inBatch = false;
    nlohmann::json batch, batchOut;
    size_t batchNext = 0;
};

}  // namespace posesynth::app
