// The converter registry takes each type's name and input count from its class
// (core::ConverterType), and the tests that must cover every type iterate the registry.

#include "../../support/every_converter_graph.hpp"

#include "posesynth/config/experiment.hpp"
#include "posesynth/core/converter.hpp"
#include "posesynth/ik/ik_mapper.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

using namespace posesynth;

namespace {

class TwoToFour final : public core::ConverterType<TwoToFour> {
public:
    static constexpr std::string_view kTypeName = "test_two_to_four";
    static constexpr InputCount kInputCount{2, 4};
    using ConverterType::ConverterType;

protected:
    core::Status doBind(const core::BindContext&, core::WriteMask& writes) override {
        writes.writeAll();
        return core::Status::ok();
    }
    void doRun(const core::EvalContext&, std::span<const core::Pose* const>, core::Pose&) override {}
};

}  // namespace

TEST(ConverterRegistry, AddOfAClassTakesItsTypeNameAndInputCount) {
    config::ConverterRegistry registry;
    ASSERT_TRUE(registry.add<TwoToFour>("two to four inputs", [](config::ConverterSpec& s) {
        return std::make_unique<TwoToFour>(s.name(), s.inputs(), s.output());
    }));
    const auto* entry = registry.find("test_two_to_four");
    ASSERT_NE(entry, nullptr);
    EXPECT_EQ(entry->minInputs, 2u);
    EXPECT_EQ(entry->maxInputs, 4u);
    EXPECT_EQ(entry->summary, "two to four inputs");
    // The class reports the same through the virtual interface the graph uses.
    TwoToFour c("c", {"a", "b"}, "out");
    EXPECT_EQ(c.typeName(), "test_two_to_four");
    // A name is taken once.
    EXPECT_FALSE(registry.add<TwoToFour>("again", [](config::ConverterSpec&) { return nullptr; }));
}

TEST(ConverterRegistry, BuiltinHoldsOnlyTheBuiltinTypesAndGlobalStartsWithThem) {
    const auto builtin = config::ConverterRegistry::builtin().entries();
    ASSERT_FALSE(builtin.empty());
    for (const auto* e : builtin) {
        const auto* g = config::ConverterRegistry::global().find(e->type);
        ASSERT_NE(g, nullptr) << e->type;
        EXPECT_EQ(g->minInputs, e->minInputs) << e->type;
        EXPECT_EQ(g->maxInputs, e->maxInputs) << e->type;
    }
    EXPECT_NE(config::ConverterRegistry::builtin().find("mixer"), nullptr);
    EXPECT_NE(config::ConverterRegistry::builtin().find(ik::IkMapper::kTypeName), nullptr);
    EXPECT_EQ(config::ConverterRegistry::builtin().find("test_two_to_four"), nullptr);
}

// Every built-in type of runtime/core is run by the zero-allocation test (its graph is shared
// with tests/unit/core/test_allocations.cpp), so a new converter cannot skip it. The ik type is
// the one built-in outside core: its zero-allocation test is FullBodyIk.ZeroHeapAllocationsPerSolve.
TEST(BuiltinConverters, EveryCoreTypeIsInTheAllocationTestGraph) {
    const core::Graph graph = test::everyConverterGraph();
    std::vector<std::string> inGraph;
    for (size_t i = 0; i < graph.converterCount(); ++i) {
        const core::Converter& c = graph.converter(i);
        inGraph.emplace_back(c.typeName());
        // What the registry says about the type agrees with the bound instance.
        const auto* entry = config::ConverterRegistry::builtin().find(c.typeName());
        ASSERT_NE(entry, nullptr) << c.typeName();
        EXPECT_GE(c.inputs().size(), entry->minInputs) << c.typeName();
        EXPECT_LE(c.inputs().size(), entry->maxInputs) << c.typeName();
    }
    size_t checked = 0;
    for (const auto* e : config::ConverterRegistry::builtin().entries()) {
        if (e->type == ik::IkMapper::kTypeName) continue;
        EXPECT_NE(std::find(inGraph.begin(), inGraph.end(), e->type), inGraph.end())
            << "built-in type '" << e->type << "' is missing from tests/support/every_converter_graph.cpp";
        ++checked;
    }
    EXPECT_GE(checked, 9u);
}
