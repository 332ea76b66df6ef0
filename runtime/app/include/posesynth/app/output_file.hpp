#pragma once
// The files a run writes (--record, --summary, --capture DIR, evaluate --csv). Each is checked
// before any work starts (the folder can be created, the path is not a directory, the file can be
// opened for writing), and every failed write is kept so that the run ends with a message naming
// the file and a non-zero exit instead of losing data silently.
#include "posesynth/core/result.hpp"

#include <string>
#include <string_view>
#include <vector>

namespace posesynth::app {

// Creates the parent folders, refuses a directory, and opens the file for writing (creating it,
// leaving an existing file's content alone). `flag` names the option in messages ("--summary").
core::Status checkOutputFile(const std::string& path, std::string_view flag);
// Creates the folder and checks that a file can be created in it.
core::Status checkOutputDirectory(const std::string& dir, std::string_view flag);
// Writes `text` as the whole file: every byte written and the close succeeded, or an error with
// the reason (e.g. "No space left on device").
core::Status writeWholeFile(const std::string& path, std::string_view text);

// Failed writes collected during a run, reported together at its end.
class OutputFailures {
public:
    void add(std::string message);
    bool any() const { return !messages_.empty(); }
    const std::vector<std::string>& messages() const { return messages_; }

private:
    std::vector<std::string> messages_;
};

}  // namespace posesynth::app
