#pragma once
// Tests that run the real posesynth binary: start it with its output in a log file and wait for
// it with a deadline (killed when it is over). Header-only; POSIX.
#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <string>
#include <thread>
#include <vector>

extern char** environ;

namespace posesynth::testing {

// `binary args...` with stdout and stderr in `log`; `env`: NAME=VALUE entries put before this
// process's environment for the child. -1 when it could not be started.
inline pid_t spawnLogged(const std::string& binary, const std::vector<std::string>& args,
                         const std::filesystem::path& log, const std::vector<std::string>& env) {
    std::vector<std::string> envStrings(env);
    for (char** e = environ; *e; ++e) envStrings.emplace_back(*e);
    std::vector<char*> envp;
    for (auto& s : envStrings) envp.push_back(s.data());
    envp.push_back(nullptr);
    std::vector<std::string> argStrings{binary};
    argStrings.insert(argStrings.end(), args.begin(), args.end());
    std::vector<char*> argv;
    for (auto& s : argStrings) argv.push_back(s.data());
    argv.push_back(nullptr);
    posix_spawn_file_actions_t actions;
    posix_spawn_file_actions_init(&actions);
    posix_spawn_file_actions_addopen(&actions, 1, log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    posix_spawn_file_actions_adddup2(&actions, 1, 2);
    pid_t pid = -1;
    const int rc = posix_spawn(&pid, binary.c_str(), &actions, nullptr, argv.data(), envp.data());
    posix_spawn_file_actions_destroy(&actions);
    return rc == 0 ? pid : -1;
}

// The child's exit code; -2 when the deadline passed (it is then killed), -1 when it did not exit.
inline int waitFor(pid_t pid, int timeoutSeconds, int pollMs = 10) {
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(timeoutSeconds);
    int status = 0;
    while (waitpid(pid, &status, WNOHANG) == 0) {
        if (std::chrono::steady_clock::now() > deadline) {
            kill(pid, SIGKILL);
            waitpid(pid, &status, 0);
            return -2;
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(pollMs));
    }
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

}  // namespace posesynth::testing
