#version 450

layout(push_constant) uniform PanelPush {
    mat4 viewProj;
    vec4 center;
    vec4 halfU;
    vec4 halfV;
    vec4 uv;
} panel;

layout(set = 1, binding = 0) uniform sampler2D drawing;  // sRGB: sampled as linear

layout(location = 0) in vec2 inUv;
layout(location = 0) out vec4 outColor;

const float kTexels = 1024.0;  // panel_layout::kTexels

void main() {
    vec3 color = texture(drawing, inUv * panel.uv.xy).rgb;
    if (panel.uv.z >= 0.0) {
        // The pointer's dot: 18 texels across with a 3-texel dark rim, round whatever the aspect.
        float d = length((inUv - panel.uv.zw) * panel.uv.xy * kTexels);
        if (d < 12.0) color = d < 9.0 ? vec3(0.95, 0.95, 1.0) : vec3(0.02);
    }
    outColor = vec4(color, 1.0);
}
