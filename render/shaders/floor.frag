#version 450
#extension GL_GOOGLE_include_directive : require
#include "common.glsl"

layout(location = 0) in vec2 inXz;
layout(location = 0) out vec4 outColor;

// Procedural grid: a line every metre, anti-aliased with screen-space derivatives and faded where
// lines get denser than a pixel (far away), so it does not shimmer.
void main() {
    vec2 width = fwidth(inXz);
    vec2 distanceToLine = abs(fract(inXz - 0.5) - 0.5) / max(width, vec2(1e-6));
    float line = 1.0 - min(min(distanceToLine.x, distanceToLine.y), 1.0);
    float fade = clamp(1.0 - max(width.x, width.y) * 2.0, 0.0, 1.0);
    // floorColor is already lit (ambient + light on an up-facing surface), computed once per frame.
    outColor = vec4(mix(frame.floorColor.rgb, vec3(0.8), line * fade * frame.floorColor.a), 1.0);
}
