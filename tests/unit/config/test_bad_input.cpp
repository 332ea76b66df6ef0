// Issue 12, experiment files: every number goes through one range check (NaN, infinity, beyond a
// float, a fraction where a whole number is due), each error says what was written, and files
// that are not regular files are named as such.
#include "posesynth/config/experiment.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string>

using namespace posesynth;
using config::Diagnostic;

namespace {

std::string messages(const config::LoadResult& r) {
    std::string out;
    for (const Diagnostic& d : r.diagnostics) out += d.format() + "\n";
    return out;
}

// Exactly one error, at `line`, containing `needle`.
void expectError(const std::string& text, int line, const std::string& needle) {
    const auto r = config::loadExperimentString(text, "exp.toml");
    ASSERT_FALSE(r.ok()) << "expected an error containing '" << needle << "'\n" << text;
    size_t errors = 0;
    const Diagnostic* first = nullptr;
    for (const Diagnostic& d : r.diagnostics)
        if (d.severity == Diagnostic::Severity::Error && (++errors, !first)) first = &d;
    EXPECT_EQ(errors, 1u) << messages(r);
    ASSERT_NE(first, nullptr);
    EXPECT_EQ(first->where.line, line) << messages(r);
    EXPECT_NE(first->message.find(needle), std::string::npos) << messages(r);
}

const std::string kTwoPoses = "version = 1\n[poses]\na = \"humanoid\"\nb = \"humanoid\"\n";  // 4 lines

std::string converter(const std::string& type, const std::string& fields) {
    return kTwoPoses + "[[converters]]\nname = \"c\"\ntype = \"" + type + "\"\ninput = \"a\"\noutput = \"b\"\n" +
           fields;
}  // the fields start on line 10

}  // namespace

TEST(BadInput, VersionIsShownAsWrittenNeverThroughAnIntegerCast) {
    const std::string rest = "\n[poses]\na = \"humanoid\"\n";
    expectError("version = 1e308" + rest, 1, "unsupported version 1e+308");
    expectError("version = 1e20" + rest, 1, "unsupported version 1e+20");
    expectError("version = 1.5" + rest, 1, "unsupported version 1.5");
    expectError("version = inf" + rest, 1, "unsupported version inf");
    expectError("version = nan" + rest, 1, "unsupported version nan");
}

TEST(BadInput, NonFiniteNumbersSaySoInsteadOfNamingTheType) {
    expectError(converter("delay", "ms = nan\n"), 10, "must be a finite number, found nan");
    expectError(converter("delay", "ms = inf\n"), 10, "must be a finite number, found inf");
    const std::string mixer = kTwoPoses +
                              "fused = \"humanoid\"\n[[converters]]\nname = \"m\"\ntype = \"mixer\"\n"
                              "inputs = [\"a\", \"b\"]\noutput = \"fused\"\nweights = { a = inf, b = 0.5 }\n";
    expectError(mixer, 11, "must be a finite number, found inf");
}

TEST(BadInput, WholeNumbersAreRangeCheckedBeforeConversion) {
    expectError(converter("delay", "frames = 1e308\n"), 10, "found 1e+308");
    expectError(converter("delay", "frames = 2.5\n"), 10, "must be a whole number, found 2.5");
    const std::string layout =
        "version = 1\n[layouts.t]\ngroups = [ { label = \"T\", count = -4, joints = [ { name = \"J\" } ] } ]\n"
        "[poses]\na = \"t\"\n";
    expectError(layout, 3, "count must be a whole number in [0, 1000000], found -4");
}

TEST(BadInput, ValuesBeyondAFloatAreRejectedInEveryField) {
    // Quaternions: 1e308 and 1e39 are finite doubles but infinite floats (the rotation became NaN).
    const std::string keyframes = kTwoPoses + "[[converters]]\nname = \"k\"\ntype = \"keyframes\"\noutput = \"a\"\n";
    expectError(keyframes + "keys = [ { t = 0, joints = { Head = [1e308, 0, 0, 0] } } ]\n", 9, "element 1 must lie in");
    expectError(keyframes + "keys = [ { t = 0, joints = { Head = [1e39, 1e39, 0, 0] } } ]\n", 9,
                "element 1 must lie in");
    // Vectors in the scene, the users and the converters share the check.
    expectError(kTwoPoses + "[scene]\nspectator_position = [1e39, 1.4, 1.5]\n", 6,
                "element 1 must lie in [-1000000, 1000000], found 1e+39");
    expectError(converter("offset", "position = [1e39, 0, 0]\n"), 10, "element 1 must lie in");
    const std::string users = kTwoPoses +
                              "[[converters]]\nname = \"ik\"\ntype = \"ik\"\nuser = \"B\"\noutput = \"a\"\n"
                              "[users.B]\nsource = \"none\"\noffset = [1e39, 0, 0]\n";
    expectError(users, 12, "'offset' must be [x, y, z]");
    // A normal quaternion still loads, normalised.
    EXPECT_TRUE(
        config::loadExperimentString(keyframes + "keys = [ { t = 0, joints = { Head = [2, 0, 0, 0] } } ]\n", "e").ok());
}

TEST(BadInput, AConverterListingTheSameInputTwiceIsAnError) {
    const std::string mixer = kTwoPoses +
                              "fused = \"humanoid\"\n[[converters]]\nname = \"m\"\ntype = \"mixer\"\n"
                              "inputs = [\"a\", \"a\"]\noutput = \"fused\"\n";
    expectError(mixer, 9, "lists input 'a' twice");
}

TEST(BadInput, MixerWarnsAboutAGroupWithTheOutputsLabelButAnotherJointCount) {
    const std::string text = R"(version = 1
[layouts.two]
groups = [ { label = "Body", joints = [ { name = "Root" } ] }, { label = "Left Arm", joints = [ { name = "LA1", parent = "Root" }, { name = "LA2", parent = "LA1" } ] } ]
[layouts.one]
groups = [ { label = "Body", joints = [ { name = "Root" } ] }, { label = "Left Arm", joints = [ { name = "LA1", parent = "Root" } ] } ]
[poses]
a = "two"
b = "one"
fused = "two"
[[converters]]
name = "m"
type = "mixer"
inputs = ["a", "b"]
output = "fused"
)";
    const auto r = config::loadExperimentString(text, "exp.toml");
    ASSERT_TRUE(r.ok()) << messages(r);
    bool warned = false;
    for (const Diagnostic& d : r.diagnostics)
        warned = warned || (d.severity == Diagnostic::Severity::Warning && d.where.line == 13 &&
                            d.message.find("group \"Left Arm\" of input 'b' has 1 joints, the output's has 2") !=
                                std::string::npos);
    EXPECT_TRUE(warned) << messages(r);
}

TEST(BadInput, ExperimentPathThatIsADirectoryOrDeviceIsNamedAsSuch) {
    const auto dir = std::filesystem::temp_directory_path() / "posesynth_bad_input_dir.toml";
    std::filesystem::create_directories(dir);
    const auto r = config::loadExperimentFile(dir.string());
    ASSERT_EQ(r.diagnostics.size(), 1u);
    EXPECT_NE(r.diagnostics[0].message.find("is a directory"), std::string::npos) << messages(r);
    const auto zero = config::loadExperimentFile("/dev/zero");  // must not read without end
    ASSERT_EQ(zero.diagnostics.size(), 1u);
    EXPECT_NE(zero.diagnostics[0].message.find("is not a regular file"), std::string::npos) << messages(zero);
}

TEST(BadInput, ExperimentFilesHaveASizeCap) {
    const auto path = std::filesystem::temp_directory_path() / "posesynth_bad_input_big.toml";
    {
        std::ofstream out(path, std::ios::binary);
        const std::string line(1023, '#');
        for (int i = 0; i < 17 * 1024; ++i) out << line << '\n';  // 17 MiB of comments
    }
    const auto r = config::loadExperimentFile(path.string());
    std::filesystem::remove(path);
    ASSERT_EQ(r.diagnostics.size(), 1u);
    EXPECT_NE(r.diagnostics[0].message.find("larger than 16 MiB"), std::string::npos) << messages(r);
}
