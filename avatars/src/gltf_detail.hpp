#pragma once
// Shared by the glTF loader's files (gltf_load.cpp: the model; gltf_file.cpp: bytes, images,
// the entry points): the load error, and bounds-checked reading of accessors.
#include "posesynth/avatars/gltf.hpp"

#include <tiny_gltf.h>

#include <glm/vec4.hpp>

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <initializer_list>
#include <string>

namespace posesynth::avatars::gltf_detail {

struct LoadError {
    std::string message;
};

// Throwing is confined to this file's load path (not per frame): it keeps the many validation
// steps readable. Everything is caught in loadAvatarFromMemory.
[[noreturn]] inline void fail(std::string message) {
    throw LoadError{std::move(message)};
}

constexpr int kFloat = TINYGLTF_COMPONENT_TYPE_FLOAT;

// --- accessors ---------------------------------------------------------------------------------

struct AccessorView {
    const uint8_t* data = nullptr;
    size_t stride = 0;
    size_t count = 0;
    int components = 0;
    int componentType = 0;
    bool normalized = false;
};

inline size_t componentSize(int type) {
    switch (type) {
        case TINYGLTF_COMPONENT_TYPE_BYTE:
        case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE:
            return 1;
        case TINYGLTF_COMPONENT_TYPE_SHORT:
        case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT:
            return 2;
        case TINYGLTF_COMPONENT_TYPE_INT:
        case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT:
        case TINYGLTF_COMPONENT_TYPE_FLOAT:
            return 4;
        default:
            return 0;
    }
}

inline int componentsOf(int type) {
    switch (type) {
        case TINYGLTF_TYPE_SCALAR:
            return 1;
        case TINYGLTF_TYPE_VEC2:
            return 2;
        case TINYGLTF_TYPE_VEC3:
            return 3;
        case TINYGLTF_TYPE_VEC4:
            return 4;
        case TINYGLTF_TYPE_MAT2:
            return 4;
        case TINYGLTF_TYPE_MAT3:
            return 9;
        case TINYGLTF_TYPE_MAT4:
            return 16;
        default:
            return 0;
    }
}

class Reader {
public:
    Reader(const tinygltf::Model& g, std::string file) : g_(g), file_(std::move(file)) {}

    const std::string& file() const { return file_; }

    // `what` names the use, e.g. "mesh 0 primitive 1 POSITION".
    AccessorView view(int index, const std::string& what, std::initializer_list<int> types, int components) const {
        if (index < 0 || static_cast<size_t>(index) >= g_.accessors.size())
            fail(file_ + ": " + what + ": accessor index " + std::to_string(index) + " out of range (" +
                 std::to_string(g_.accessors.size()) + " accessors)");
        const tinygltf::Accessor& a = g_.accessors[static_cast<size_t>(index)];
        const std::string where = file_ + ": " + what + " (accessor " + std::to_string(index) + ")";
        if (a.sparse.isSparse) fail(where + ": sparse accessors are not supported");
        if (std::find(types.begin(), types.end(), a.componentType) == types.end())
            fail(where + ": unexpected componentType " + std::to_string(a.componentType));
        const int comps = componentsOf(a.type);
        if (comps != components)
            fail(where + ": expected " + std::to_string(components) + " components, the accessor has " +
                 std::to_string(comps));
        if (a.bufferView < 0 || static_cast<size_t>(a.bufferView) >= g_.bufferViews.size())
            fail(where + ": bufferView " + std::to_string(a.bufferView) + " out of range");
        const tinygltf::BufferView& bv = g_.bufferViews[static_cast<size_t>(a.bufferView)];
        if (bv.buffer < 0 || static_cast<size_t>(bv.buffer) >= g_.buffers.size())
            fail(where + ": buffer " + std::to_string(bv.buffer) + " out of range");
        const tinygltf::Buffer& buf = g_.buffers[static_cast<size_t>(bv.buffer)];
        const uint64_t elem = componentSize(a.componentType) * static_cast<uint64_t>(comps);
        const uint64_t stride = bv.byteStride ? bv.byteStride : elem;
        if (stride < elem)
            fail(where + ": byteStride " + std::to_string(bv.byteStride) + " is smaller than an element");
        if (static_cast<uint64_t>(bv.byteOffset) + bv.byteLength > buf.data.size())
            fail(where + ": bufferView " + std::to_string(a.bufferView) + " exceeds buffer " +
                 std::to_string(bv.buffer) + " (" + std::to_string(buf.data.size()) +
                 " bytes; missing or truncated .bin?)");
        if (a.count == 0) fail(where + ": count is 0");
        // Bounds before multiplying, so that a huge count or stride cannot overflow the check below.
        if (a.count > bv.byteLength || stride > bv.byteLength || a.byteOffset > bv.byteLength)
            fail(where + ": count " + std::to_string(a.count) + ", byteStride " + std::to_string(stride) +
                 " or byteOffset " + std::to_string(a.byteOffset) + " exceeds the bufferView's " +
                 std::to_string(bv.byteLength) + " bytes");
        const uint64_t need = static_cast<uint64_t>(a.byteOffset) + stride * (a.count - 1) + elem;
        if (need > bv.byteLength)
            fail(where + ": " + std::to_string(a.count) + " elements need " + std::to_string(need) +
                 " bytes, the bufferView has " + std::to_string(bv.byteLength));
        AccessorView v;
        v.data = buf.data.data() + bv.byteOffset + a.byteOffset;
        v.stride = static_cast<size_t>(stride);
        v.count = a.count;
        v.components = comps;
        v.componentType = a.componentType;
        v.normalized = a.normalized;
        return v;
    }

    size_t count(int index) const {
        return index >= 0 && static_cast<size_t>(index) < g_.accessors.size()
                   ? g_.accessors[static_cast<size_t>(index)].count
                   : 0;
    }

private:
    const tinygltf::Model& g_;
    std::string file_;
};

inline float component(const AccessorView& v, size_t i, int c) {
    const uint8_t* p = v.data + i * v.stride + static_cast<size_t>(c) * componentSize(v.componentType);
    switch (v.componentType) {
        case TINYGLTF_COMPONENT_TYPE_FLOAT: {
            float f;
            std::memcpy(&f, p, 4);
            return f;
        }
        case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE:
            return v.normalized ? static_cast<float>(*p) / 255.0f : static_cast<float>(*p);
        case TINYGLTF_COMPONENT_TYPE_BYTE: {
            const float f = static_cast<float>(static_cast<int8_t>(*p));
            return v.normalized ? std::max(f / 127.0f, -1.0f) : f;
        }
        case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: {
            uint16_t s;
            std::memcpy(&s, p, 2);
            return v.normalized ? static_cast<float>(s) / 65535.0f : static_cast<float>(s);
        }
        case TINYGLTF_COMPONENT_TYPE_SHORT: {
            int16_t s;
            std::memcpy(&s, p, 2);
            return v.normalized ? std::max(static_cast<float>(s) / 32767.0f, -1.0f) : static_cast<float>(s);
        }
        default:
            return 0.0f;
    }
}

inline uint32_t unsignedComponent(const AccessorView& v, size_t i, int c) {
    const uint8_t* p = v.data + i * v.stride + static_cast<size_t>(c) * componentSize(v.componentType);
    switch (v.componentType) {
        case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE:
            return *p;
        case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: {
            uint16_t s;
            std::memcpy(&s, p, 2);
            return s;
        }
        case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT: {
            uint32_t u;
            std::memcpy(&u, p, 4);
            return u;
        }
        default:
            return 0;
    }
}

inline glm::vec4 element(const AccessorView& v, size_t i) {
    glm::vec4 out{0.0f};
    for (int c = 0; c < std::min(v.components, 4); ++c) out[c] = component(v, i, c);
    return out;
}

// The model from a parsed glTF (gltf_load.cpp); throws LoadError with a message naming `file`.
AvatarModel buildAvatarModel(const tinygltf::Model& g, const std::string& file, const LoadOptions& options);

}  // namespace posesynth::avatars::gltf_detail
