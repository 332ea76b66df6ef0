#pragma once
// Private bridge between the opaque Node and toml++; only config/src includes it.
#include "posesynth/config/experiment.hpp"

#include <toml++/toml.h>

namespace posesynth::config {

class NodeAccess {
public:
    static Node make(const toml::node* node, std::shared_ptr<const std::string> file);
    static const toml::node* get(const Node& node);
};

}  // namespace posesynth::config
