#pragma once
// Private bridge between the opaque Node / Document and toml++; only tomlread/src includes it.
#include "posesynth/tomlread/reader.hpp"

#include <toml++/toml.h>

namespace posesynth::tomlread {

class NodeAccess {
public:
    static Node make(const toml::node* node, std::shared_ptr<const std::string> file) {
        return Node(node, std::move(file));
    }
    static Document makeDocument(toml::table root, std::shared_ptr<const std::string> file);
};

}  // namespace posesynth::tomlread
