#version 450

// The headset panel: a rectangle centre +- halfU (right) +- halfV (up) as a 4-vertex triangle strip,
// textured with the panel's drawing.
layout(push_constant) uniform PanelPush {
    mat4 viewProj;
    vec4 center;
    vec4 halfU;
    vec4 halfV;
    vec4 uv;  // xy: texture uv of the bottom right corner; zw: pointer dot (panel uv), negative: none
} panel;

layout(location = 0) out vec2 outUv;  // panel uv: (0,0) top left, (1,1) bottom right

void main() {
    vec2 corner = vec2((gl_VertexIndex & 1) != 0 ? 1.0 : -1.0, (gl_VertexIndex & 2) != 0 ? 1.0 : -1.0);
    vec3 world = panel.center.xyz + corner.x * panel.halfU.xyz + corner.y * panel.halfV.xyz;
    outUv = vec2(0.5 + 0.5 * corner.x, 0.5 - 0.5 * corner.y);
    gl_Position = panel.viewProj * vec4(world, 1.0);
}
