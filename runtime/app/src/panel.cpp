#include "posesynth/app/panel.hpp"

#include <imgui.h>

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace posesynth::app {

namespace {

const ImVec4 kGreen(0.35f, 0.85f, 0.35f, 1.0f);
const ImVec4 kYellow(0.95f, 0.80f, 0.25f, 1.0f);
const ImVec4 kRed(0.95f, 0.35f, 0.30f, 1.0f);
const ImVec4 kGrey(0.60f, 0.60f, 0.60f, 1.0f);

// Every value is dragged from where it is (a click without movement changes nothing). Wide ranges
// (offsets of ±1000 m, cut-offs up to 1000 Hz) move 0.01 per pixel; narrower ones cross their range
// in kDragPixels pixels.
constexpr double kSliderSpan = 10.0;
constexpr double kDragPixels = 100.0;
// The drag keeps at least this width when its value text beside it is wide.
constexpr float kMinDragWidth = 24.0f;

}  // namespace

uint32_t panelColumnWidth(float fontScale) {
    return uint32_t(std::lround(440.0f * std::clamp(fontScale, 0.5f, 3.0f)));
}

std::string soloAbbreviation(std::span<const std::string> inputs, size_t i) {
    const std::string& name = inputs[i];
    size_t length = std::min<size_t>(name.size(), 4);
    auto shared = [&](size_t l) {
        for (size_t j = 0; j < inputs.size(); ++j)
            if (j != i && inputs[j].compare(0, l, name, 0, l) == 0) return true;
        return false;
    };
    while (length < name.size() && shared(length)) ++length;
    return name.substr(0, length);
}

void mixerShares(std::span<const double> weights, std::span<const uint8_t> hasGroup, std::span<double> shares) {
    double sum = 0.0;
    size_t having = 0;
    for (size_t i = 0; i < weights.size(); ++i)
        if (hasGroup[i]) {
            sum += weights[i];
            ++having;
        }
    for (size_t i = 0; i < weights.size(); ++i)
        shares[i] = !hasGroup[i] ? 0.0 : sum > 0.0 ? weights[i] / sum : 1.0 / double(having);
}

ControlPanel::ControlPanel(core::Graph& graph, core::ParameterPath& parameters, PanelClientsFn clients)
    : graph_(graph), parameters_(parameters), clients_(std::move(clients)) {
    for (size_t c = 0; c < graph.converterCount(); ++c) entries_.push_back(makeEntry(c));
    for (size_t r = 0; r < graph.rigCount(); ++r) {
        User u;
        u.rig = r;
        u.name = graph.rigName(r);
        u.header = "user " + u.name + "###user" + std::to_string(r);
        for (size_t c = 0; c < graph.converterCount(); ++c) {
            const core::Converter& conv = graph.converter(c);
            if (conv.rigName() == u.name && conv.parameter(core::kCalibrateParameter)) u.calibrating.push_back(c);
        }
        u.calibrateWidget = addWidget("calibrate/" + u.name);
        u.confirmWidget = addWidget("calibrate/" + u.name + "/confirm");
        u.cancelWidget = addWidget("calibrate/" + u.name + "/cancel");
        users_.push_back(std::move(u));
    }
    clientRows_.reserve(16);
    items_.reserve(kMaxItems);
}

ControlPanel::Entry ControlPanel::makeEntry(size_t c) {
    const core::Converter& conv = graph_.converter(c);
    Entry e;
    e.converter = c;
    e.header = conv.name() + " (" + std::string(conv.typeName()) + ")###conv" + std::to_string(c);
    e.enabledWidget = addWidget(conv.name() + "/enabled");
    std::vector<core::WeightCell> cells;  // per slider; empty input: not a grid cell
    for (const core::ParameterInfo& p : conv.parameters()) {
        if (p.name == core::kCalibrateParameter.name) continue;  // an action: the user's calibrate button
        Slider s;
        s.name = p.name;
        s.label = "##" + p.name;
        s.minValue = p.minValue;
        s.maxValue = p.maxValue;
        s.description = p.description;
        s.widget = addWidget(conv.name() + "/" + p.name);
        s.valueWidget = addWidget(conv.name() + "/" + p.name + ":value");
        e.sliders.push_back(std::move(s));
        cells.push_back(p.weight.value_or(core::WeightCell{{}, {}, false}));
    }
    // Parameters declared as cells of a weight grid (a mixer's) become the grid; the rest a list.
    WeightGrid m;
    for (size_t s = 0; s < e.sliders.size(); ++s) {
        const core::WeightCell& cell = cells[s];
        if (cell.input.empty()) {
            e.others.push_back(s);
            continue;
        }
        auto in = std::find(m.inputs.begin(), m.inputs.end(), cell.input);
        if (in == m.inputs.end()) {
            m.inputs.push_back(cell.input);
            for (auto& row : m.cell) row.push_back(-1);
            for (auto& row : m.contributes) row.push_back(0);
            in = m.inputs.end() - 1;
        }
        auto g = std::find(m.groups.begin(), m.groups.end(), cell.group);
        if (g == m.groups.end()) {
            m.groups.push_back(cell.group);
            m.cell.emplace_back(m.inputs.size(), -1);
            m.contributes.emplace_back(m.inputs.size(), 0);
            g = m.groups.end() - 1;
        }
        const size_t gi = size_t(g - m.groups.begin()), ii = size_t(in - m.inputs.begin());
        m.cell[gi][ii] = int32_t(s);
        m.contributes[gi][ii] = cell.contributes ? 1 : 0;
    }
    if (m.groups.empty()) return e;
    const size_t inputs = m.inputs.size();
    for (size_t g = 0; g < m.groups.size(); ++g) {
        m.soloGroup.emplace_back();
        for (size_t i = 0; i < inputs; ++i)
            m.soloGroup[g].push_back(addWidget(conv.name() + "/solo/" + m.inputs[i] + "/" + m.groups[g]));
    }
    for (size_t i = 0; i < inputs; ++i) {
        m.soloInput.push_back(addWidget(conv.name() + "/solo/" + m.inputs[i]));
        m.soloLabels.push_back("solo " + m.inputs[i] + "##solo" + std::to_string(i));
        m.inputLabels.push_back(soloAbbreviation(m.inputs, i) + "##in" + std::to_string(i));
    }
    for (size_t g = 0; g < m.groups.size(); ++g)
        m.groupWidget.push_back(addWidget(conv.name() + "/group/" + m.groups[g]));
    weights_.resize(std::max(weights_.size(), inputs));
    shares_.resize(std::max(shares_.size(), inputs));
    e.grid = std::move(m);
    return e;
}

size_t ControlPanel::addWidget(std::string id) {
    widgets_.push_back({std::move(id), {}, false});
    return widgets_.size() - 1;
}

void ControlPanel::place(size_t widget) {
    Widget& w = widgets_[widget];
    const ImVec2 lo = ImGui::GetItemRectMin(), hi = ImGui::GetItemRectMax();
    w.rect = {lo.x, lo.y, hi.x, hi.y};
    w.visible = ImGui::IsItemVisible();
    note(w.id.c_str());
}

void ControlPanel::note(const char* what) {
    const ImVec2 lo = ImGui::GetItemRectMin(), hi = ImGui::GetItemRectMax();
    noteRect(what, {lo.x, lo.y, hi.x, hi.y});
}

void ControlPanel::noteRect(const char* what, PanelRect rect) {
    if (items_.size() == kMaxItems) {
        ++itemsLeftOut_;
        return;
    }
    ImDrawList* list = ImGui::GetWindowDrawList();
    const ImVec2 lo = list->GetClipRectMin(), hi = list->GetClipRectMax();
    PanelItem item;
    item.what = what;
    item.rect = rect;
    item.clip = {lo.x, lo.y, hi.x, hi.y};
    item.visible = ImGui::IsRectVisible(ImVec2(rect.x0, rect.y0), ImVec2(rect.x1, rect.y1));
    items_.push_back(item);
}

std::optional<PanelRect> ControlPanel::widget(std::string_view id) const {
    for (const Widget& w : widgets_)
        if (w.id == id) return w.visible ? std::optional<PanelRect>(w.rect) : std::nullopt;
    return std::nullopt;
}

void ControlPanel::submit(std::vector<core::ParameterChange> batch) {
    if (core::Status s = parameters_.submit(std::move(batch), {}, "panel"); !s) {
        lastError_ = s.message();
        return;
    }
    lastError_.clear();
    ++submitted_;
}

void ControlPanel::addFrameTime(float ms) {
    frameTimes_[frameHead_] = ms;
    frameHead_ = (frameHead_ + 1) % frameTimes_.size();
    frameCount_ = std::min(frameCount_ + 1, frameTimes_.size());
}

void ControlPanel::draw(const PanelStatus& status, float x, float y, float width, float height) {
    for (Widget& w : widgets_) w.visible = false;
    items_.clear();
    itemsLeftOut_ = 0;
    ImGui::GetIO().FontGlobalScale = fontScale_;  // read when the next UI frame starts
    ImGui::SetNextWindowPos(ImVec2(x, y));
    ImGui::SetNextWindowSize(ImVec2(width, height));
    const ImGuiWindowFlags flags = ImGuiWindowFlags_NoMove | ImGuiWindowFlags_NoResize | ImGuiWindowFlags_NoCollapse |
                                   ImGuiWindowFlags_NoSavedSettings;
    if (ImGui::Begin("PoseSynth control panel", nullptr, flags)) {
        if (!lastError_.empty()) {
            ImGui::TextColored(kRed, "rejected: %s", lastError_.c_str());
            note("rejected");
        }
        drawStatus(status);
        if (status.study) drawStudySection(*status.study);
        for (Entry& e : entries_)
            if (e.grid) drawGrid(e);
        drawUsers();
        for (Entry& e : entries_)
            if (!e.grid) drawConverter(e);
        drawClients();
    }
    ImGui::End();
}

void ControlPanel::drawStatus(const PanelStatus& status) {
    ImGui::TextWrapped("%s", status.experiment);
    note("status/experiment");
    ImGui::TextWrapped("runtime: %s   session: %s", status.runtime[0] ? status.runtime : "none", status.session);
    note("status/runtime");
    ImGui::Text("frame %llu   t = %.2f s", static_cast<unsigned long long>(status.frame), status.experimentTime);
    note("status/frame");
    float worst = 0.0f;
    for (size_t i = 0; i < frameCount_; ++i) worst = std::max(worst, frameTimes_[i]);
    drawFrameTimes(worst);
}

float ControlPanel::frameTimeScale(float worstMs) {
    const float worst = worstMs <= 1e6f ? worstMs : 1e6f;  // NaN and the absurd: the largest scale
    float step = 10.0f;
    for (;;) {
        for (float m : {2.0f, 5.0f, 10.0f})
            if (step * m >= worst) return step * m;
        step *= 10.0f;
    }
}

// The last frame times as a line graph with a ms axis: labels (0, half, top) in a column at its
// left, each at the height of a scale line drawn across the graph.
void ControlPanel::drawFrameTimes(float worst) {
    const float last = frameCount_ > 0 ? frameTimes_[(frameHead_ + frameTimes_.size() - 1) % frameTimes_.size()] : 0.0f;
    const float top = frameTimeScale(worst);
    std::snprintf(text_.data(), text_.size(), "frame %.1f ms (max %.1f)", double(last), double(worst));
    std::snprintf(axis_[0].data(), axis_[0].size(), "0");
    std::snprintf(axis_[1].data(), axis_[1].size(), "%g", double(top) / 2.0);
    std::snprintf(axis_[2].data(), axis_[2].size(), "%g ms", double(top));
    const ImGuiStyle& style = ImGui::GetStyle();
    const float lineHeight = ImGui::GetTextLineHeight();
    const float gutter = ImGui::CalcTextSize(axis_[2].data()).x + style.ItemInnerSpacing.x;
    const float height = std::max(48.0f, 3.0f * lineHeight + 2.0f * style.FramePadding.y + 8.0f);
    const ImVec2 origin = ImGui::GetCursorScreenPos();
    ImGui::SetCursorScreenPos(ImVec2(origin.x + gutter, origin.y));
    // Oldest first: the ring starts at the head once it is full.
    const int offset = frameCount_ == frameTimes_.size() ? int(frameHead_) : 0;
    ImGui::PlotLines("##frametimes", frameTimes_.data(), int(frameCount_), offset, text_.data(), 0.0f, top,
                     ImVec2(ImGui::GetContentRegionAvail().x - gutter, height));
    note("frametime/plot");
    // The plot's values span its frame less the frame padding.
    const ImVec2 lo = ImGui::GetItemRectMin(), hi = ImGui::GetItemRectMax();
    const float y0 = lo.y + style.FramePadding.y, y1 = hi.y - style.FramePadding.y;
    ImDrawList* list = ImGui::GetWindowDrawList();
    const ImU32 lineColour = ImGui::GetColorU32(ImVec4(1.0f, 1.0f, 1.0f, 0.25f));
    const ImU32 textColour = ImGui::GetColorU32(ImGuiCol_Text);
    static const char* const kAxisIds[3] = {"frametime/axis/0", "frametime/axis/half", "frametime/axis/top"};
    for (int i = 0; i < 3; ++i) {
        const float y = y1 - (y1 - y0) * float(i) / 2.0f;
        list->AddLine(ImVec2(lo.x, y), ImVec2(hi.x, y), lineColour);
        const ImVec2 size = ImGui::CalcTextSize(axis_[size_t(i)].data());
        // Centred on its line, kept within the plot's height.
        const float ty = std::clamp(y - 0.5f * size.y, lo.y, hi.y - size.y);
        const float tx = lo.x - style.ItemInnerSpacing.x - size.x;
        list->AddText(ImVec2(tx, ty), textColour, axis_[size_t(i)].data());
        noteRect(kAxisIds[i], {tx, ty, tx + size.x, ty + size.y});
    }
}

bool ControlPanel::beginEntry(Entry& e) {
    core::Converter& conv = graph_.converter(e.converter);
    const bool open = ImGui::CollapsingHeader(e.header.c_str(), ImGuiTreeNodeFlags_DefaultOpen);
    note(e.header.c_str());
    if (!open) return false;
    ImGui::PushID(int(e.converter));
    bool enabled = conv.enabled();
    if (ImGui::Checkbox("enabled", &enabled))
        submit({{core::ParameterChange::Kind::Enable, conv.name(), {}, enabled ? 1.0 : 0.0}});
    place(e.enabledWidget);
    return true;
}

bool ControlPanel::drawSlider(const core::Converter& conv, Slider& s, const char* format) {
    float v = float(conv.parameter(s.name).value_or(0.0));
    // The value is text to the right of the drag, never under its grab.
    std::snprintf(value_.data(), value_.size(), format, double(v));
    const ImGuiStyle& style = ImGui::GetStyle();
    const float textWidth = ImGui::CalcTextSize(value_.data()).x;
    ImGui::SetNextItemWidth(
        std::max(kMinDragWidth, ImGui::GetContentRegionAvail().x - textWidth - style.ItemInnerSpacing.x));
    const bool wide = s.maxValue - s.minValue > kSliderSpan;
    const float speed = wide ? 0.01f : float((s.maxValue - s.minValue) / kDragPixels);
    const bool changed = ImGui::DragFloat(s.label.c_str(), &v, speed, float(s.minValue), float(s.maxValue), "",
                                          ImGuiSliderFlags_AlwaysClamp);
    if (changed) submit({{core::ParameterChange::Kind::Parameter, conv.name(), s.name, double(v)}});
    place(s.widget);
    if (ImGui::IsItemHovered()) ImGui::SetTooltip("%s [%g, %g]", s.description.c_str(), s.minValue, s.maxValue);
    ImGui::SameLine(0.0f, style.ItemInnerSpacing.x);
    ImGui::TextUnformatted(value_.data());
    place(s.valueWidget);
    return changed;
}

void ControlPanel::drawList(Entry& e) {
    const core::Converter& conv = graph_.converter(e.converter);
    // The names in a column as wide as the widest (at least 140 px at scale 1, so lists line up).
    float nameColumn = 140.0f * fontScale_;
    for (size_t s : e.others)
        nameColumn = std::max(nameColumn, ImGui::CalcTextSize(e.sliders[s].name.c_str()).x +
                                              ImGui::GetStyle().ItemSpacing.x + ImGui::GetStyle().WindowPadding.x);
    for (size_t s : e.others) {
        Slider& sl = e.sliders[s];
        ImGui::TextUnformatted(sl.name.c_str());
        note(sl.name.c_str());
        ImGui::SameLine(nameColumn);
        drawSlider(conv, sl, "%.3f");
    }
}

void ControlPanel::soloButton(const core::Converter& conv, const Entry& e, size_t input, std::optional<size_t> group) {
    const WeightGrid& m = *e.grid;
    std::vector<core::ParameterChange> batch;
    for (size_t g = 0; g < m.groups.size(); ++g) {
        if (group && *group != g) continue;
        for (size_t k = 0; k < m.inputs.size(); ++k)
            if (m.cell[g][k] >= 0)
                batch.push_back({core::ParameterChange::Kind::Parameter, conv.name(),
                                 e.sliders[size_t(m.cell[g][k])].name, k == input ? 1.0 : 0.0});
    }
    submit(std::move(batch));
}

void ControlPanel::drawGrid(Entry& e) {
    if (!beginEntry(e)) return;
    core::Converter& conv = graph_.converter(e.converter);
    WeightGrid& m = *e.grid;
    const size_t inputs = m.inputs.size();
    // Solo an input in every group: it 1, the others 0.
    for (size_t i = 0; i < inputs; ++i) {
        if (i) ImGui::SameLine();
        if (ImGui::SmallButton(m.soloLabels[i].c_str())) soloButton(conv, e, i, std::nullopt);
        place(m.soloInput[i]);
    }
    // The group column as wide as its widest label; the solo column as wide as its buttons, each
    // labelled with its input's name.
    const ImGuiStyle& style = ImGui::GetStyle();
    float groupWidth = ImGui::CalcTextSize("group").x, soloWidth = 0.0f;
    for (const std::string& g : m.groups) groupWidth = std::max(groupWidth, ImGui::CalcTextSize(g.c_str()).x);
    for (size_t i = 0; i < inputs; ++i)
        soloWidth += ImGui::CalcTextSize(m.inputLabels[i].c_str(), nullptr, true).x + 2.0f * style.FramePadding.x +
                     (i ? 2.0f : 0.0f);
    const ImGuiTableFlags tableFlags =
        ImGuiTableFlags_Borders | ImGuiTableFlags_RowBg | ImGuiTableFlags_SizingStretchProp;
    if (ImGui::BeginTable("weights", int(inputs) + 2, tableFlags)) {
        ImGui::TableSetupColumn("group", ImGuiTableColumnFlags_WidthFixed, groupWidth);
        for (size_t i = 0; i < inputs; ++i)
            ImGui::TableSetupColumn(m.inputs[i].c_str(), ImGuiTableColumnFlags_WidthStretch);
        ImGui::TableSetupColumn("solo", ImGuiTableColumnFlags_WidthFixed, soloWidth);
        // The header row cell by cell (as TableHeadersRow does) so that each label is recorded.
        ImGui::TableNextRow(ImGuiTableRowFlags_Headers);
        for (int column = 0; column < int(inputs) + 2; ++column) {
            ImGui::TableSetColumnIndex(column);
            const char* name = column == 0                 ? "group"
                               : column == int(inputs) + 1 ? "solo"
                                                           : m.inputs[size_t(column - 1)].c_str();
            // The label's own rectangle: the header item spans the whole cell.
            const ImVec2 at = ImGui::GetCursorScreenPos(), size = ImGui::CalcTextSize(name);
            ImGui::PushID(column);
            ImGui::TableHeader(name);
            ImGui::PopID();
            noteRect(name, {at.x, at.y, at.x + size.x, at.y + size.y});
        }
        for (size_t g = 0; g < m.groups.size(); ++g) {
            ImGui::PushID(int(g));
            ImGui::TableNextRow();
            ImGui::TableNextColumn();
            ImGui::TextUnformatted(m.groups[g].c_str());
            place(m.groupWidget[g]);
            for (size_t i = 0; i < inputs; ++i)
                weights_[i] =
                    m.cell[g][i] < 0 ? 0.0 : conv.parameter(e.sliders[size_t(m.cell[g][i])].name).value_or(0.0);
            mixerShares({weights_.data(), inputs}, m.contributes[g], {shares_.data(), inputs});
            for (size_t i = 0; i < inputs; ++i) {
                ImGui::TableNextColumn();
                if (m.cell[g][i] < 0) continue;
                if (m.contributes[g][i]) {
                    std::snprintf(text_.data(), text_.size(), "%%.2f  %.0f%%%%", shares_[i] * 100.0);
                } else {
                    std::snprintf(text_.data(), text_.size(), "%%.2f  unused");
                }
                drawSlider(conv, e.sliders[size_t(m.cell[g][i])], text_.data());
                if (!m.contributes[g][i] && ImGui::IsItemHovered())
                    ImGui::SetTooltip("%s has no group '%s': this weight is not mixed", m.inputs[i].c_str(),
                                      m.groups[g].c_str());
            }
            // Solo an input in this group only.
            ImGui::TableNextColumn();
            for (size_t i = 0; i < inputs; ++i) {
                if (i) ImGui::SameLine(0.0f, 2.0f);
                ImGui::PushID(int(i));
                if (ImGui::SmallButton(m.inputLabels[i].c_str())) soloButton(conv, e, i, g);
                place(m.soloGroup[g][i]);
                if (ImGui::IsItemHovered())
                    ImGui::SetTooltip("solo %s in %s", m.inputs[i].c_str(), m.groups[g].c_str());
                ImGui::PopID();
            }
            ImGui::PopID();
        }
        ImGui::EndTable();
    }
    drawList(e);
    ImGui::PopID();
}

void ControlPanel::drawConverter(Entry& e) {
    if (!beginEntry(e)) return;
    drawList(e);
    if (e.others.empty()) {
        ImGui::TextColored(kGrey, "no run-time parameters");
        note("no run-time parameters");
    }
    ImGui::PopID();
}

void ControlPanel::drawUsers() {
    for (User& u : users_) {
        const bool open = ImGui::CollapsingHeader(u.header.c_str(), ImGuiTreeNodeFlags_DefaultOpen);
        note(u.header.c_str());
        if (!open) continue;
        ImGui::PushID(u.header.c_str());
        const core::Rig& rig = graph_.rig(u.rig);
        if (!u.calibrating.empty()) drawCalibrate(u);
        // Binds that were never usable are not the user's devices: they are left out, not "lost".
        size_t shown = 0;
        if (ImGui::BeginTable("binds", 4, ImGuiTableFlags_SizingStretchSame)) {
            for (size_t b = 1; b < core::kBindPointCount; ++b) {
                const core::TrackedPose& p = rig.points[b];
                if (p.usable()) u.seen[b] = 1;
                if (!u.seen[b]) continue;
                ImGui::TableNextColumn();
                ImGui::TextUnformatted(core::bindName(core::BindPoint(b)).data());
                note(core::bindName(core::BindPoint(b)).data());
                ImGui::TableNextColumn();
                if (p.usable() && p.tracked)
                    ImGui::TextColored(kGreen, "tracked");
                else if (p.usable())
                    ImGui::TextColored(kYellow, "valid");
                else
                    ImGui::TextColored(kRed, "lost");
                note("bind state");
                ++shown;
            }
            ImGui::EndTable();
        }
        if (shown == 0) {
            ImGui::TextColored(kGrey, "no bind seen yet");
            note("no bind seen yet");
        }
        ImGui::PopID();
    }
}

// Calibrating re-measures the user's T-pose: the first click asks, only the confirm submits.
void ControlPanel::drawCalibrate(User& u) {
    if (!u.confirming) {
        if (ImGui::Button("calibrate (T-pose)")) u.confirming = true;
        place(u.calibrateWidget);
        return;
    }
    ImGui::TextColored(kYellow, "calibrate %s now?", u.name.c_str());
    note("calibrate now?");
    ImGui::SameLine();
    if (ImGui::Button("confirm")) {
        u.confirming = false;
        std::vector<core::ParameterChange> batch;
        for (size_t c : u.calibrating)
            batch.push_back({core::ParameterChange::Kind::Parameter, graph_.converter(c).name(),
                             std::string(core::kCalibrateParameter.name), 1.0});
        submit(std::move(batch));
    }
    place(u.confirmWidget);
    ImGui::SameLine();
    if (ImGui::Button("cancel")) u.confirming = false;
    place(u.cancelWidget);
}

void ControlPanel::drawClients() {
    if (!clients_) return;  // single-user session
    clientRows_.clear();
    clients_(clientRows_);
    const bool open = ImGui::CollapsingHeader("clients", ImGuiTreeNodeFlags_DefaultOpen);
    note("clients");
    if (!open) return;
    if (clientRows_.empty()) {
        ImGui::TextColored(kGrey, "no client connected");
        note("no client connected");
        return;
    }
    if (ImGui::BeginTable("clients", 3, ImGuiTableFlags_Borders | ImGuiTableFlags_RowBg)) {
        ImGui::TableSetupColumn("client");
        ImGui::TableSetupColumn("round trip");
        ImGui::TableSetupColumn("loss");
        ImGui::TableHeadersRow();
        for (const PanelClientRow& row : clientRows_) {
            ImGui::TableNextColumn();
            ImGui::TextUnformatted(row.name.c_str());
            note("client");
            ImGui::TableNextColumn();
            ImGui::Text("%.1f ms", row.roundTripMs);
            note("client round trip");
            ImGui::TableNextColumn();
            ImGui::Text("%.1f %%", row.lossPercent);
            note("client loss");
        }
        ImGui::EndTable();
    }
}

}  // namespace posesynth::app
