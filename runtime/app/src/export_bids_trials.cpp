// BIDS events from a study's trials.csv (docs/study.md): a recording made by `posesynth study`
// lies in OUT/sub-ID/ses-N/recording[-K]/, beside the session's trials.csv; each trial recorded in
// this recording becomes one event of trial_type "trial" with its onset and duration.
#include "export_data.hpp"

#include <charconv>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

#include <nlohmann/json.hpp>

namespace posesynth::app {

namespace fs = std::filesystem;

namespace {

double onsetOfFrame(const recording::Recording& rec, uint64_t frame) {
    auto it = std::lower_bound(rec.frames.begin(), rec.frames.end(), frame,
                               [](const recording::RecordedFrame& f, uint64_t n) { return f.frame < n; });
    if (it == rec.frames.end()) --it;
    return it->timeSeconds - rec.frames.front().timeSeconds;
}

std::string tsvCell(const std::string& text) {
    if (text.empty()) return "n/a";
    std::string out = text;
    for (char& c : out)
        if (c == '\t' || c == '\n' || c == '\r') c = ' ';
    return out;
}

std::string decimal(double v) {
    char buf[32];
    const auto r = std::to_chars(buf, buf + sizeof buf, v);
    return std::string(buf, r.ptr);
}

}  // namespace

std::vector<std::pair<double, std::string>> studyTrialEvents(const recording::Recording& rec) {
    std::vector<std::pair<double, std::string>> rows;
    if (rec.frames.empty()) return rows;
    fs::path dir = fs::path(rec.dir).lexically_normal();
    if (dir.filename().empty()) dir = dir.parent_path();  // "DIR/" names DIR
    const fs::path trials = dir.parent_path() / "trials.csv";
    std::error_code ec;
    if (!fs::exists(trials, ec)) return rows;
    std::ifstream in(trials, std::ios::binary);
    std::string line;
    std::vector<std::string> header, fields;
    const std::string name = dir.filename().string();
    while (std::getline(in, line)) {
        if (!recording::splitCsvRow(line, header.empty() ? header : fields)) return rows;
        if (fields.empty()) continue;
        std::map<std::string, std::string> row;
        for (size_t i = 0; i < header.size() && i < fields.size(); ++i) row[header[i]] = fields[i];
        if (row["recording"] != name || row["ended"].empty()) continue;
        uint64_t start = 0;
        const std::string& f = row["start_frame"];
        if (std::from_chars(f.data(), f.data() + f.size(), start).ec != std::errc()) continue;
        const double duration = std::max(
            0.0, std::strtod(row["end_time_s"].c_str(), nullptr) - std::strtod(row["start_time_s"].c_str(), nullptr));
        const double onset = onsetOfFrame(rec, start);
        const nlohmann::json payload = {{"block", row["block_name"]},      {"trial", row["trial"]},
                                        {"plan_index", row["plan_index"]}, {"kind", row["kind"]},
                                        {"ended", row["ended"]},           {"parameters", row["parameters"]}};
        rows.emplace_back(onset, decimal(onset) + "\t" + decimal(duration) + "\ttrial\tn/a\t" +
                                     tsvCell(row["condition"]) + "\tn/a\tstudy\t" + tsvCell(payload.dump()) + "\n");
    }
    return rows;
}

}  // namespace posesynth::app
