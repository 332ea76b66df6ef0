// Shared by every shader of the renderer: the per-frame buffer and the push constants.
// Layouts must match FrameHeader / DrawPush / MirrorPush in src/renderer.cpp.

// Per frame in flight: scene lighting, then every avatar instance's skinning palette.
layout(std430, set = 0, binding = 0) readonly buffer FrameData {
    vec4 lightDirection;  // xyz: direction the light travels (world), w unused
    vec4 lightColor;      // rgb
    vec4 ambientColor;    // rgb
    vec4 floorColor;      // rgb: lit floor colour, a: grid line strength
    mat4 palette[];       // world-from-bind skinning matrices, instance after instance
} frame;

// Avatar and floor draws.
layout(push_constant) uniform DrawPush {
    mat4 viewProj;        // clip-from-world (for a mirror pass: clip-from-world * reflection)
    vec4 clipPlane;       // keep world points p with dot(p, xyz) + w >= 0
    vec4 color;           // material base colour x instance tint (linear)
    uint paletteOffset;   // first palette matrix of this instance
    uint flags;
} draw;
