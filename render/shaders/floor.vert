#version 450
#extension GL_GOOGLE_include_directive : require
#include "common.glsl"

// A square of floor at y = 0 centred on the origin, drawn as two triangles without a vertex buffer.
const float kHalfSize = 30.0;
const vec2 kCorners[6] = vec2[](vec2(-1, -1), vec2(-1, 1), vec2(1, 1), vec2(-1, -1), vec2(1, 1), vec2(1, -1));

layout(location = 0) out vec2 outXz;

out gl_PerVertex {
    vec4 gl_Position;
    float gl_ClipDistance[1];
};

void main() {
    vec3 world = vec3(kCorners[gl_VertexIndex].x * kHalfSize, 0.0, kCorners[gl_VertexIndex].y * kHalfSize);
    gl_Position = draw.viewProj * vec4(world, 1.0);
    gl_ClipDistance[0] = dot(world, draw.clipPlane.xyz) + draw.clipPlane.w;
    outXz = world.xz;
}
