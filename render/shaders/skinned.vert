#version 450
#extension GL_GOOGLE_include_directive : require
#include "common.glsl"

layout(location = 0) in vec3 inPosition;
layout(location = 1) in vec3 inNormal;
layout(location = 2) in vec2 inUv;
layout(location = 3) in uvec4 inJoints;
layout(location = 4) in vec4 inWeights;

layout(location = 0) out vec3 outNormal;
layout(location = 1) out vec2 outUv;

out gl_PerVertex {
    vec4 gl_Position;
    float gl_ClipDistance[1];
};

void main() {
    // Linear-blend skinning with four influences.
    const uint base = draw.paletteOffset;
    mat4 skin = inWeights.x * frame.palette[base + inJoints.x]
              + inWeights.y * frame.palette[base + inJoints.y]
              + inWeights.z * frame.palette[base + inJoints.z]
              + inWeights.w * frame.palette[base + inJoints.w];
    vec4 world = skin * vec4(inPosition, 1.0);
    gl_Position = draw.viewProj * world;
    gl_ClipDistance[0] = dot(world.xyz, draw.clipPlane.xyz) + draw.clipPlane.w;
    outNormal = mat3(skin) * inNormal;
    outUv = inUv;
}
