// Runtime discovery against fake manifests in a temporary HOME / XDG tree.
#include "posesynth/xr/runtimes.hpp"

#include <gtest/gtest.h>

#include <unistd.h>
#include <algorithm>
#include <cstdlib>
#include <fstream>

namespace fs = std::filesystem;
using namespace posesynth;

namespace {

void writeFile(const fs::path& p, const std::string& text) {
    fs::create_directories(p.parent_path());
    std::ofstream(p) << text;
}

std::string manifestJson(const std::string& name, const std::string& lib) {
    std::string s = "{\n  \"file_format_version\": \"1.0.0\",\n  \"runtime\": {\n";
    if (!name.empty()) s += "    \"name\": \"" + name + "\",\n";
    return s + "    \"library_path\": \"" + lib + "\"\n  }\n}\n";
}

const xr::RuntimeInfo* byName(const std::vector<xr::RuntimeInfo>& list, const std::string& name) {
    auto it = std::find_if(list.begin(), list.end(), [&](const xr::RuntimeInfo& r) { return r.name == name; });
    return it == list.end() ? nullptr : &*it;
}

class RuntimeDiscovery : public ::testing::Test {
protected:
    void SetUp() override {
        root = fs::temp_directory_path() / ("posesynth_xr_rt_" + std::to_string(::getpid()) + "_" +
                                            ::testing::UnitTest::GetInstance()->current_test_info()->name());
        fs::remove_all(root);
        home = root / "home";
        config = root / "config";
        sysConfig = root / "etcxdg";
        data = root / "data";
        fs::create_directories(home);
        ::setenv("HOME", home.c_str(), 1);
        ::setenv("XDG_CONFIG_HOME", config.c_str(), 1);
        ::setenv("XDG_CONFIG_DIRS", sysConfig.c_str(), 1);
        ::setenv("XDG_DATA_DIRS", data.c_str(), 1);
        ::setenv("XDG_DATA_HOME", (home / ".local/share").c_str(), 1);
        ::unsetenv("XR_RUNTIME_JSON");

        // Two installed runtimes, one active through a symlinked active_runtime.json.
        writeFile(data / "openxr/1/fake_a.json", manifestJson("Fake A", "./libfake_a.so"));
        writeFile(data / "openxr/1/libfake_a.so", "not really a library");
        writeFile(data / "openxr/1/fake_b.json", manifestJson("", (root / "nowhere/libfake_b.so").string()));
        writeFile(data / "openxr/1/broken.json",
                  "{\n  \"file_format_version\": \"1.0.0\",\n  \"runtime\": { oops }\n}\n");
        fs::create_directories(config / "openxr/1");
        fs::create_symlink(data / "openxr/1/fake_a.json", config / "openxr/1/active_runtime.json");
        // A system-wide active runtime that loses to the user's one.
        writeFile(sysConfig / "openxr/1/active_runtime.json", manifestJson("System Default", "libsystem_default.so"));
        // Monado's manifest among the installed ones.
        writeFile(data / "openxr/1/openxr_monado.json", manifestJson("Monado", "../../lib/libopenxr_monado.so"));
        // SteamVR where Steam installs it.
        writeFile(home / ".steam/steam/steamapps/common/SteamVR/steamxr_linux64.json",
                  manifestJson("SteamVR", "bin/linux64/vrclient.so"));
    }
    void TearDown() override { fs::remove_all(root); }

    fs::path root, home, config, sysConfig, data;
};

}  // namespace

TEST_F(RuntimeDiscovery, SearchPathsFollowTheLoaderOrderAndTheEnvironment) {
    const xr::RuntimeSearchPaths p = xr::defaultSearchPaths();
    ASSERT_GE(p.activeRuntimeFiles.size(), 3u);
    EXPECT_EQ(p.activeRuntimeFiles[0], config / "openxr/1/active_runtime.json");
    EXPECT_EQ(p.activeRuntimeFiles[1], sysConfig / "openxr/1/active_runtime.json");
    EXPECT_EQ(p.activeRuntimeFiles.back(), fs::path("/etc/openxr/1/active_runtime.json"));
    auto has = [](const std::vector<fs::path>& v, const fs::path& x) {
        return std::find(v.begin(), v.end(), x) != v.end();
    };
    EXPECT_TRUE(has(p.manifestDirs, data / "openxr/1"));
    EXPECT_TRUE(has(p.manifestDirs, "/usr/share/openxr/1"));
    EXPECT_TRUE(has(p.manifestDirs, "/usr/local/share/openxr/1"));
    EXPECT_TRUE(has(p.steamVrManifests, home / ".local/share/Steam/steamapps/common/SteamVR/steamxr_linux64.json"));
    EXPECT_TRUE(has(p.monadoManifests, data / "openxr/1/openxr_monado.json"));
    EXPECT_TRUE(has(p.simManifests, fs::path(POSESYNTH_SIM_MANIFEST_PATH)));
}

TEST_F(RuntimeDiscovery, DefaultsWithoutXdgVariables) {
    ::unsetenv("XDG_CONFIG_HOME");
    ::unsetenv("XDG_CONFIG_DIRS");
    const xr::RuntimeSearchPaths p = xr::defaultSearchPaths();
    ASSERT_GE(p.activeRuntimeFiles.size(), 3u);
    EXPECT_EQ(p.activeRuntimeFiles[0], home / ".config/openxr/1/active_runtime.json");
    EXPECT_EQ(p.activeRuntimeFiles[1], fs::path("/etc/xdg/openxr/1/active_runtime.json"));
}

TEST_F(RuntimeDiscovery, ListsEachRuntimeOnceWithTheActiveOneFirst) {
    const std::vector<xr::RuntimeInfo> list = xr::listRuntimes();
    ASSERT_FALSE(list.empty());
    EXPECT_EQ(list[0].name, "Fake A");  // reached through the symlinked active_runtime.json
    EXPECT_TRUE(list[0].active);
    EXPECT_EQ(std::count_if(list.begin(), list.end(), [](const xr::RuntimeInfo& r) { return r.name == "Fake A"; }), 1);
    EXPECT_EQ(std::count_if(list.begin(), list.end(), [](const xr::RuntimeInfo& r) { return r.active; }), 1);
    // The library path is relative to the manifest's real folder.
    EXPECT_EQ(list[0].library, data / "openxr/1/libfake_a.so");
    EXPECT_TRUE(list[0].libraryExists);

    const xr::RuntimeInfo* b = byName(list, "fake_b");  // no runtime.name: the file stem
    ASSERT_NE(b, nullptr);
    EXPECT_FALSE(b->libraryExists);
    EXPECT_FALSE(b->active);
    EXPECT_EQ(b->origin, "installed");

    const xr::RuntimeInfo* sys = byName(list, "System Default");
    ASSERT_NE(sys, nullptr);
    EXPECT_FALSE(sys->active);  // the user's active_runtime.json comes first

    const xr::RuntimeInfo* steam = byName(list, "SteamVR");
    ASSERT_NE(steam, nullptr);
    EXPECT_EQ(steam->origin, "SteamVR");
    EXPECT_EQ(steam->library, home / ".steam/steam/steamapps/common/SteamVR/bin/linux64/vrclient.so");

    const xr::RuntimeInfo* monado = byName(list, "Monado");
    ASSERT_NE(monado, nullptr);
    EXPECT_EQ(monado->origin, "Monado");
    EXPECT_EQ(monado->library, data / "lib/libopenxr_monado.so");
    EXPECT_EQ(std::count_if(list.begin(), list.end(), [](const xr::RuntimeInfo& r) { return r.name == "Monado"; }), 1);

    const xr::RuntimeInfo* broken = byName(list, "broken");
    ASSERT_NE(broken, nullptr);
    EXPECT_NE(broken->error.find((data / "openxr/1/broken.json").string() + ":3:"), std::string::npos) << broken->error;
}

TEST_F(RuntimeDiscovery, XrRuntimeJsonOverridesActiveRuntimeJson) {
    ::setenv("XR_RUNTIME_JSON", (data / "openxr/1/fake_b.json").c_str(), 1);
    const std::vector<xr::RuntimeInfo> list = xr::listRuntimes();
    ASSERT_FALSE(list.empty());
    EXPECT_EQ(list[0].name, "fake_b");
    EXPECT_TRUE(list[0].active);
    EXPECT_EQ(list[0].origin, "XR_RUNTIME_JSON");
    const xr::RuntimeInfo* a = byName(list, "Fake A");
    ASSERT_NE(a, nullptr);
    EXPECT_FALSE(a->active);
    EXPECT_EQ(xr::activeRuntimeManifest(), data / "openxr/1/fake_b.json");
}

TEST_F(RuntimeDiscovery, FindsByNameCaseInsensitivelyAndByPath) {
    core::Result<xr::RuntimeInfo> monado = xr::findRuntime("monado");
    ASSERT_TRUE(monado) << monado.message();
    EXPECT_EQ(monado->manifest, data / "openxr/1/openxr_monado.json");
    core::Result<xr::RuntimeInfo> steam = xr::findRuntime("steamvr");
    ASSERT_TRUE(steam) << steam.message();
    EXPECT_EQ(steam->name, "SteamVR");

    const fs::path other = root / "elsewhere/custom.json";
    writeFile(other, manifestJson("Custom", "./libcustom.so"));
    core::Result<xr::RuntimeInfo> byPath = xr::findRuntime(other.string());
    ASSERT_TRUE(byPath) << byPath.message();
    EXPECT_EQ(byPath->name, "Custom");
    EXPECT_EQ(byPath->library, root / "elsewhere/libcustom.so");
}

TEST_F(RuntimeDiscovery, UnknownNameListsTheKnownOnes) {
    core::Result<xr::RuntimeInfo> r = xr::findRuntime("vendorx");
    ASSERT_FALSE(r);
    EXPECT_NE(r.message().find("unknown OpenXR runtime 'vendorx'"), std::string::npos) << r.message();
    EXPECT_NE(r.message().find("Fake A"), std::string::npos) << r.message();
    EXPECT_NE(r.message().find("SteamVR"), std::string::npos) << r.message();

    core::Result<xr::RuntimeInfo> missing = xr::findRuntime((root / "no/such.json").string());
    ASSERT_FALSE(missing);
    EXPECT_NE(missing.message().find("does not exist"), std::string::npos);
}

// Issue 17: the runtime is chosen at start-up (posesynth's main() sets XR_RUNTIME_JSON once, to
// loaderSetting); requireRuntime only reads the environment and says when it names another one.
TEST_F(RuntimeDiscovery, RequireRuntimeChecksTheLoadersChoiceAndNeverSetsIt) {
    // The active_runtime.json (a link to Fake A) is what the loader reads: Fake A is loaded, fake_b is not.
    EXPECT_TRUE(xr::requireRuntime("Fake A"));
    core::Result<xr::RuntimeInfo> notActive = xr::requireRuntime("fake_b");
    ASSERT_FALSE(notActive);
    EXPECT_NE(notActive.message().find("runtime 'fake_b'"), std::string::npos) << notActive.message();
    EXPECT_NE(notActive.message().find("active_runtime.json (active_runtime.json)"), std::string::npos)
        << notActive.message();
    EXPECT_NE(notActive.message().find("XR_RUNTIME_JSON=" + (data / "openxr/1/fake_b.json").string()),
              std::string::npos)
        << notActive.message();
    EXPECT_EQ(std::getenv("XR_RUNTIME_JSON"), nullptr);  // not set behind the caller's back
    // Nothing configured at all: the loader would load none.
    fs::remove(config / "openxr/1/active_runtime.json");
    fs::remove(sysConfig / "openxr/1/active_runtime.json");
    if (!fs::exists("/etc/openxr/1/active_runtime.json")) {
        core::Result<xr::RuntimeInfo> none = xr::requireRuntime("fake_b");
        ASSERT_FALSE(none);
        EXPECT_NE(none.message().find("will load no runtime"), std::string::npos) << none.message();
    }

    // Another runtime named by the environment: an error naming it.
    ::setenv("XR_RUNTIME_JSON", (data / "openxr/1/fake_a.json").c_str(), 1);
    core::Result<xr::RuntimeInfo> other = xr::requireRuntime("fake_b");
    ASSERT_FALSE(other);
    EXPECT_NE(other.message().find((data / "openxr/1/fake_a.json").string() + " (XR_RUNTIME_JSON)"), std::string::npos)
        << other.message();
    EXPECT_EQ(fs::path(std::getenv("XR_RUNTIME_JSON")), data / "openxr/1/fake_a.json");

    // The start-up's setting: the same runtime, found by name.
    core::Result<xr::RuntimeInfo> b = xr::findRuntime("fake_b");
    ASSERT_TRUE(b) << b.message();
    ::setenv("XR_RUNTIME_JSON", xr::loaderSetting(b.value()).c_str(), 1);
    core::Result<xr::RuntimeInfo> r = xr::requireRuntime("fake_b");
    ASSERT_TRUE(r) << r.message();
    EXPECT_TRUE(r->active);
    EXPECT_EQ(xr::listRuntimes()[0].name, "fake_b");

    ::unsetenv("XR_RUNTIME_JSON");
    EXPECT_FALSE(xr::requireRuntime("nope"));
    EXPECT_EQ(std::getenv("XR_RUNTIME_JSON"), nullptr);
}

TEST_F(RuntimeDiscovery, ManifestErrorsNameTheFileAndField) {
    const fs::path noLib = root / "m/nolib.json";
    writeFile(noLib, "{ \"file_format_version\": \"1.0.0\", \"runtime\": { \"name\": \"x\" } }");
    core::Result<xr::RuntimeInfo> r = xr::readRuntimeManifest(noLib);
    ASSERT_FALSE(r);
    EXPECT_NE(r.message().find(noLib.string()), std::string::npos);
    EXPECT_NE(r.message().find("runtime.library_path"), std::string::npos) << r.message();

    const fs::path noVersion = root / "m/noversion.json";
    writeFile(noVersion, "{ \"runtime\": { \"library_path\": \"x.so\" } }");
    r = xr::readRuntimeManifest(noVersion);
    ASSERT_FALSE(r);
    EXPECT_NE(r.message().find("file_format_version"), std::string::npos) << r.message();

    r = xr::readRuntimeManifest(root / "m/absent.json");
    ASSERT_FALSE(r);
    EXPECT_NE(r.message().find("cannot open"), std::string::npos);
}

TEST_F(RuntimeDiscovery, SimulatedRuntimeIsFoundWithoutInstallWhenBuilt) {
    const fs::path manifest = POSESYNTH_SIM_MANIFEST_PATH;
    if (!fs::exists(manifest) || !fs::exists(manifest.parent_path() / "libposesynth_xr_sim.so"))
        GTEST_SKIP() << "xr/sim not built next to " << manifest;
    const std::vector<xr::RuntimeInfo> list = xr::listRuntimes();
    const xr::RuntimeInfo* sim = byName(list, "sim");
    ASSERT_NE(sim, nullptr);
    EXPECT_TRUE(sim->libraryExists) << sim->library;
    EXPECT_TRUE(xr::simRuntimeManifest().has_value());
    core::Result<xr::RuntimeInfo> found = xr::findRuntime("sim");
    ASSERT_TRUE(found) << found.message();
    EXPECT_TRUE(fs::equivalent(xr::loaderSetting(found.value()), POSESYNTH_SIM_MANIFEST_PATH));
    ::setenv("XR_RUNTIME_JSON", POSESYNTH_SIM_MANIFEST_PATH, 1);  // what posesynth's start-up does
    core::Result<xr::RuntimeInfo> sel = xr::requireRuntime("sim");
    ASSERT_TRUE(sel) << sel.message();
    EXPECT_EQ(sel->name, "sim");
}

TEST_F(RuntimeDiscovery, FormattedListMarksTheActiveRuntimeAndMissingLibraries) {
    const std::string text = xr::formatRuntimeList(xr::listRuntimes());
    EXPECT_NE(text.find("* Fake A"), std::string::npos) << text;
    EXPECT_NE(text.find("[missing]"), std::string::npos) << text;
}

// Issue 12: a third-party manifest with a number beyond a double (nlohmann throws out_of_range,
// not parse_error) aborted every run and `posesynth runtimes`; it is listed with its error.
TEST_F(RuntimeDiscovery, ManifestWithANumberBeyondADoubleIsListedWithItsError) {
    writeFile(data / "openxr/1/huge.json",
              "{\"file_format_version\": \"1.0.0\", \"x\": 1e999, \"runtime\": {\"library_path\": \"libhuge.so\"}}");
    const auto direct = xr::readRuntimeManifest(data / "openxr/1/huge.json");
    ASSERT_FALSE(direct.isOk());
    EXPECT_NE(direct.message().find("huge.json"), std::string::npos) << direct.message();
    const auto list = xr::listRuntimes(xr::defaultSearchPaths());
    const xr::RuntimeInfo* huge = byName(list, "huge");
    ASSERT_NE(huge, nullptr);
    EXPECT_NE(huge->error.find("invalid JSON"), std::string::npos) << huge->error;
    EXPECT_NE(byName(list, "Fake A"), nullptr);  // the others are still listed
}

// XR_RUNTIME_JSON naming a directory threw std::ios_failure; /dev/zero was read without end; a
// missing one vanished from the list without a word.
TEST_F(RuntimeDiscovery, BrokenXrRuntimeJsonIsListedWithTheReason) {
    fs::create_directories(root / "adir");
    const std::vector<std::pair<std::string, std::string>> cases = {
        {(root / "adir").string(), "is a directory"},
        {"/dev/zero", "is not a regular file"},
        {(root / "missing.json").string(), "no such file"},
    };
    for (const auto& [path, reason] : cases) {
        ::setenv("XR_RUNTIME_JSON", path.c_str(), 1);
        const auto list = xr::listRuntimes(xr::defaultSearchPaths());
        ASSERT_FALSE(list.empty());
        EXPECT_TRUE(list.front().active);
        EXPECT_EQ(list.front().origin, "XR_RUNTIME_JSON");
        EXPECT_NE(list.front().error.find(reason), std::string::npos) << path << ": " << list.front().error;
        EXPECT_NE(xr::formatRuntimeList(list).find(reason), std::string::npos);
    }
    ::unsetenv("XR_RUNTIME_JSON");
}

TEST_F(RuntimeDiscovery, ActiveRuntimeHasTheNameTheListGivesIt) {
    // Symlinked active_runtime.json: the target's runtime.name, as `posesynth runtimes` prints it.
    const auto active = xr::activeRuntime();
    ASSERT_TRUE(active.has_value());
    EXPECT_EQ(active->name, "Fake A");
    EXPECT_TRUE(active->active);
    EXPECT_EQ(active->manifest, config / "openxr/1/active_runtime.json");
}

TEST_F(RuntimeDiscovery, CopiedActiveRuntimeWithoutANameIsNamedAfterTheRuntimeWithItsLibrary) {
    // A copy of Monado's manifest without runtime.name (older Monado installs write one like this).
    fs::remove(config / "openxr/1/active_runtime.json");
    writeFile(data / "openxr/1/openxr_monado.json",
              manifestJson("Monado", (data / "lib/libopenxr_monado.so").string()));
    writeFile(config / "openxr/1/active_runtime.json", manifestJson("", (data / "lib/libopenxr_monado.so").string()));
    const auto active = xr::activeRuntime();
    ASSERT_TRUE(active.has_value());
    EXPECT_EQ(active->name, "Monado");
    const auto list = xr::listRuntimes();
    ASSERT_FALSE(list.empty());
    EXPECT_TRUE(list[0].active);
    EXPECT_EQ(list[0].name, "Monado");
}

TEST_F(RuntimeDiscovery, NoActiveRuntimeWhenNoneIsConfigured) {
    fs::remove(config / "openxr/1/active_runtime.json");
    fs::remove(sysConfig / "openxr/1/active_runtime.json");
    const xr::RuntimeSearchPaths p = xr::defaultSearchPaths();
    if (std::any_of(p.activeRuntimeFiles.begin(), p.activeRuntimeFiles.end(),
                    [](const fs::path& f) { return fs::exists(f); }))
        GTEST_SKIP() << "this machine has a system-wide active_runtime.json";
    EXPECT_FALSE(xr::activeRuntime().has_value());
}

TEST_F(RuntimeDiscovery, APathToAListedManifestIsThatRuntimeUnderItsName) {
    // The installed Monado manifest by path is "Monado", and the build tree's sim manifest is
    // "sim" (not its runtime.name), so a run treats it exactly as `--runtime sim`.
    core::Result<xr::RuntimeInfo> monado = xr::findRuntime((data / "openxr/1/openxr_monado.json").string());
    ASSERT_TRUE(monado) << monado.message();
    EXPECT_EQ(monado->name, "Monado");
    EXPECT_EQ(monado->origin, "given path");
    const fs::path manifest = POSESYNTH_SIM_MANIFEST_PATH;
    if (!fs::exists(manifest)) GTEST_SKIP() << "xr/sim not built next to " << manifest;
    core::Result<xr::RuntimeInfo> sim = xr::findRuntime(manifest.string());
    ASSERT_TRUE(sim) << sim.message();
    EXPECT_EQ(sim->name, "sim");
    // A manifest nobody lists keeps its own runtime.name.
    writeFile(root / "elsewhere/lab.json", manifestJson("Lab Runtime", "liblab.so"));
    core::Result<xr::RuntimeInfo> lab = xr::findRuntime((root / "elsewhere/lab.json").string());
    ASSERT_TRUE(lab) << lab.message();
    EXPECT_EQ(lab->name, "Lab Runtime");
}
