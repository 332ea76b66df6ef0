#include "runtime_choice.hpp"

#include "posesynth/core/file_read.hpp"
#include "posesynth/tomlread/reader.hpp"
#include "posesynth/xr/runtimes.hpp"

namespace posesynth::app {

namespace {

// [xr] runtime of an experiment file, or "" (a file that does not parse is reported when it is loaded).
std::string experimentRuntime(const std::string& file) {
    if (file.empty()) return {};
    auto text = core::readFileBounded(file, core::kMaxExperimentBytes, "experiment file");
    if (!text) return {};
    tomlread::Diagnostics ignored;
    const std::optional<tomlread::Document> doc = tomlread::parse(text.value(), file, ignored);
    if (!doc) return {};
    return doc->root()["xr"]["runtime"].asString().value_or("");
}

}  // namespace

RuntimeWish wantedRuntime(const std::string& commandLine, const std::string& experimentRuntime, bool headless) {
    if (!commandLine.empty()) return {commandLine, RuntimeWish::From::CommandLine};
    if (!experimentRuntime.empty()) return {experimentRuntime, RuntimeWish::From::Experiment};
    if (headless) return {"sim", RuntimeWish::From::Headless};
    return {};
}

std::string startupRuntimeSetting(const std::string& commandLine, const std::string& experimentFile, bool headless) {
    const RuntimeWish wish =
        wantedRuntime(commandLine, commandLine.empty() ? experimentRuntime(experimentFile) : std::string(), headless);
    if (wish.nameOrPath.empty()) return {};
    const core::Result<xr::RuntimeInfo> found = xr::findRuntime(wish.nameOrPath);
    return found ? xr::loaderSetting(found.value()) : std::string();
}

}  // namespace posesynth::app
