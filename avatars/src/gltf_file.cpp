// glTF / VRM files: the byte-level guards before tinygltf parses (container header, JSON depth,
// image sizes, file access), the loader's entry points, and baking a root transform.
#include "gltf_detail.hpp"

#include "posesynth/avatars/gltf.hpp"
#include "posesynth/avatars/poser.hpp"
#include "posesynth/avatars/procedural.hpp"
#include "posesynth/core/file_read.hpp"

#include <tiny_gltf.h>

#include <glm/gtc/matrix_transform.hpp>
#include <glm/gtc/quaternion.hpp>

#include <cctype>
#include <cstring>
#include <filesystem>
#include <span>
#include <sstream>
#include <system_error>

namespace posesynth::avatars {
namespace {

using namespace gltf_detail;
using core::Vec3;

// The largest texture side decoded. A PNG header can claim any size; decoding 30000x30000 would
// allocate gigabytes for one avatar's skin colour.
constexpr uint32_t kMaxImageSide = 8192;

uint32_t readBe32(const uint8_t* p) {
    return uint32_t(p[0]) << 24 | uint32_t(p[1]) << 16 | uint32_t(p[2]) << 8 | uint32_t(p[3]);
}

// tinygltf fails the whole model when one image does not decode; a bad texture should only cost
// that texture. The image stays empty (the material colour is used) and the reason is a warning.
bool guardedImageLoader(tinygltf::Image* image, const int index, std::string* err, std::string* warn, int reqWidth,
                        int reqHeight, const unsigned char* bytes, int size, void* user) {
    const std::string what =
        "image " + std::to_string(index) + " ('" + (image->uri.empty() ? image->name : image->uri) + "')";
    static constexpr uint8_t kPng[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
    if (size >= 24 && std::memcmp(bytes, kPng, 8) == 0) {
        const uint32_t w = readBe32(bytes + 16), h = readBe32(bytes + 20);
        if (w > kMaxImageSide || h > kMaxImageSide) {
            if (warn)
                *warn += what + ": PNG claims " + std::to_string(w) + "x" + std::to_string(h) + ", larger than " +
                         std::to_string(kMaxImageSide) + "x" + std::to_string(kMaxImageSide) + "; not decoded\n";
            return true;
        }
    }
    std::string decodeError;
    try {
        if (tinygltf::LoadImageData(image, index, &decodeError, warn, reqWidth, reqHeight, bytes, size, user))
            return true;
    } catch (const std::bad_alloc&) {
        decodeError = "out of memory";
    }
    (void)err;
    while (!decodeError.empty() && decodeError.back() == '\n') decodeError.pop_back();
    if (warn)
        *warn += what + ": not a decodable PNG or JPEG (" + (decodeError.empty() ? "unknown" : decodeError) + ")\n";
    image->image.clear();
    return true;
}

// --- JSON guards ----------------------------------------------------------------------------

constexpr size_t kMaxJsonDepth = 256;

uint32_t readLe32(const uint8_t* p) {
    return uint32_t(p[0]) | uint32_t(p[1]) << 8 | uint32_t(p[2]) << 16 | uint32_t(p[3]) << 24;
}

// The deepest nesting of arrays and objects, ignoring brackets inside strings. Stops counting
// once past the limit so that the scan stays linear and cheap.
size_t jsonNestingDepth(std::span<const uint8_t> text) {
    size_t depth = 0, deepest = 0;
    bool inString = false, escaped = false;
    for (const uint8_t c : text) {
        if (inString) {
            if (escaped)
                escaped = false;
            else if (c == '\\')
                escaped = true;
            else if (c == '"')
                inString = false;
            continue;
        }
        if (c == '"')
            inString = true;
        else if (c == '[' || c == '{') {
            deepest = std::max(deepest, ++depth);
            if (deepest > kMaxJsonDepth) return deepest;
        } else if ((c == ']' || c == '}') && depth > 0)
            --depth;
    }
    return deepest;
}

// --- filesystem: only regular files, bounded size (a mutated uri must not read /dev/zero) ------

bool fsFileExists(const std::string& path, void*) {
    std::error_code ec;
    return std::filesystem::is_regular_file(path, ec);
}
std::string fsExpand(const std::string& path, void*) {
    return path;
}
bool fsRead(std::vector<unsigned char>* out, std::string* err, const std::string& path, void*) {
    auto bytes = core::readFileBounded(path, core::kMaxAssetBytes, "glTF file or image");
    if (!bytes) {
        if (err) *err += bytes.message() + "\n";
        return false;
    }
    out->assign(bytes.value().begin(), bytes.value().end());
    return true;
}
bool fsWrite(std::string* err, const std::string&, const std::vector<unsigned char>&, void*) {
    if (err) *err += "writing is disabled while loading\n";
    return false;
}

void splitLines(const std::string& text, const std::string& prefix, std::vector<std::string>& out) {
    std::istringstream in(text);
    std::string line;
    while (std::getline(in, line))
        if (!line.empty()) out.push_back(prefix + line);
}

}  // namespace

void bakeRootTransform(AvatarModel& model, const core::Quat& rotation, float scale) {
    bakeRootTransform(model, rotation, scale, Vec3{0.0f});
}

void bakeRootTransform(AvatarModel& model, const core::Quat& rotation, float scale, const core::Vec3& offset) {
    glm::mat4 c = glm::mat4_cast(rotation) * scale;
    c[3] = glm::vec4(offset, 1);
    const glm::mat4 inv = glm::inverse(c);
    for (Node& n : model.nodes)
        if (n.parent < 0) {
            n.restLocal.position = offset + rotation * n.restLocal.position * scale;
            n.restLocal.rotation = rotation * n.restLocal.rotation;
            n.restScale *= scale;
        }
    for (SkinJoint& s : model.skinJoints) s.inverseBind = s.inverseBind * inv;
    for (Primitive& p : model.primitives)
        for (Vertex& v : p.vertices) {
            v.position = offset + rotation * v.position * scale;
            v.normal = rotation * v.normal;
        }
    updateRestBounds(model);
}

core::Result<AvatarModel> loadAvatarFromMemory(std::span<const uint8_t> bytes, std::string_view name,
                                               const LoadOptions& options, const std::filesystem::path& baseDir) {
    const std::string file(name);
    if (bytes.empty()) return core::Result<AvatarModel>::failure(file + ": empty file");
    const bool glb = bytes.size() >= 4 && std::memcmp(bytes.data(), "glTF", 4) == 0;
    if (!glb) {
        size_t i = 0;
        while (i < bytes.size() && std::isspace(bytes[i])) ++i;
        if (i == bytes.size() || bytes[i] != '{')
            return core::Result<AvatarModel>::failure(file + ": not a glTF file (neither a .glb header nor JSON)");
    }
    // tinygltf parses JSON recursively: a deeply nested value (extras) would overflow the stack.
    std::span<const uint8_t> json = bytes;
    if (glb) {
        if (bytes.size() < 20)
            return core::Result<AvatarModel>::failure(file + ": glTF parse error: truncated .glb header");
        const uint32_t version = readLe32(bytes.data() + 4);
        if (version != 2)
            return core::Result<AvatarModel>::failure(file + ": glTF parse error: .glb container version " +
                                                      std::to_string(version) + " (only glTF 2.0 is supported)");
        const uint32_t chunk = readLe32(bytes.data() + 12);
        json = bytes.subspan(20, std::min<size_t>(chunk, bytes.size() - 20));
    }
    if (const size_t depth = jsonNestingDepth(json); depth > kMaxJsonDepth)
        return core::Result<AvatarModel>::failure(file + ": glTF parse error: JSON nested more than " +
                                                  std::to_string(kMaxJsonDepth) + " levels deep (" +
                                                  std::to_string(depth) + "); not a usable glTF");
    tinygltf::TinyGLTF loader;
    loader.SetFsCallbacks(tinygltf::FsCallbacks{&fsFileExists, &fsExpand, &fsRead, &fsWrite, nullptr});
    loader.SetImageLoader(&guardedImageLoader, nullptr);
    tinygltf::Model g;
    std::string err, warn;
    bool ok = false;
    try {
        if (glb) {
            if (bytes.size() > 0xffffffffu) return core::Result<AvatarModel>::failure(file + ": larger than 4 GiB");
            ok = loader.LoadBinaryFromMemory(&g, &err, &warn, bytes.data(), static_cast<unsigned int>(bytes.size()),
                                             baseDir.string());
        } else {
            ok = loader.LoadASCIIFromString(&g, &err, &warn, reinterpret_cast<const char*>(bytes.data()),
                                            static_cast<unsigned int>(bytes.size()), baseDir.string());
        }
    } catch (const std::exception& e) {
        return core::Result<AvatarModel>::failure(file + ": glTF parse error: " + e.what());
    }
    if (!ok) {
        while (!err.empty() && (err.back() == '\n' || err.back() == '\r')) err.pop_back();
        for (char& c : err)
            if (c == '\n') c = ';';
        return core::Result<AvatarModel>::failure(file + ": glTF parse error: " + (err.empty() ? "unknown" : err));
    }
    try {
        AvatarModel m = buildAvatarModel(g, file, options);
        std::vector<std::string> early;
        splitLines(warn, file + ": ", early);
        m.warnings.insert(m.warnings.begin(), early.begin(), early.end());
        return m;
    } catch (const LoadError& e) {
        return core::Result<AvatarModel>::failure(e.message);
    } catch (const std::bad_alloc&) {
        return core::Result<AvatarModel>::failure(file + ": out of memory while loading (corrupt sizes?)");
    } catch (const std::exception& e) {
        return core::Result<AvatarModel>::failure(file + ": " + e.what());
    }
}

core::Result<AvatarModel> loadAvatar(const std::filesystem::path& path, const LoadOptions& options) {
    auto bytes = core::readFileBounded(path, core::kMaxAssetBytes, "glTF/VRM model");
    if (!bytes) return core::Result<AvatarModel>::failure(bytes.message());
    const std::string& text = bytes.value();
    return loadAvatarFromMemory(std::span(reinterpret_cast<const uint8_t*>(text.data()), text.size()), path.string(),
                                options, path.parent_path());
}

LoadedAvatar loadAvatarOrMannequin(const std::filesystem::path& path, const LoadOptions& options) {
    core::Result<AvatarModel> r = loadAvatar(path, options);
    LoadedAvatar out;
    if (r.isOk()) {
        out.model = std::move(r.value());
        return out;
    }
    out.fallback = true;
    out.message = r.message() + " (using the mannequin instead)";
    out.model = makeMannequin(options.layout ? options.layout : core::humanoidLayout());
    return out;
}

}  // namespace posesynth::avatars
