#version 450

// The mirror quad: a rectangle centre +- halfU +- halfV, as a 4-vertex triangle strip.
layout(push_constant) uniform MirrorPush {
    mat4 viewProj;
    vec4 center;
    vec4 halfU;
    vec4 halfV;
    vec4 color;  // surface tint, blended with its alpha over the reflection
} mirror;

void main() {
    vec2 corner = vec2((gl_VertexIndex & 1) != 0 ? 1.0 : -1.0, (gl_VertexIndex & 2) != 0 ? 1.0 : -1.0);
    vec3 world = mirror.center.xyz + corner.x * mirror.halfU.xyz + corner.y * mirror.halfV.xyz;
    gl_Position = mirror.viewProj * vec4(world, 1.0);
}
