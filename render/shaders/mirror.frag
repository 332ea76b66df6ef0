#version 450

layout(push_constant) uniform MirrorPush {
    mat4 viewProj;
    vec4 center;
    vec4 halfU;
    vec4 halfV;
    vec4 color;
} mirror;

layout(location = 0) out vec4 outColor;

void main() { outColor = mirror.color; }
