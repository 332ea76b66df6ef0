#version 450
#extension GL_GOOGLE_include_directive : require
#include "common.glsl"

layout(set = 1, binding = 0) uniform sampler2D baseColorTexture;

layout(location = 0) in vec3 inNormal;
layout(location = 1) in vec2 inUv;
layout(location = 0) out vec4 outColor;

void main() {
    vec4 base = draw.color * texture(baseColorTexture, inUv);
    vec3 n = normalize(inNormal);
    float diffuse = max(dot(n, -frame.lightDirection.xyz), 0.0);
    vec3 lit = base.rgb * (frame.ambientColor.rgb + frame.lightColor.rgb * diffuse);
    outColor = vec4(lit, base.a);
}
