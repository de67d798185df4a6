// The frame block every stage reads, included by build.rs where a shader says
// `#include "frame_block.glsl"` (naga's front end has no #include). It must match
// FrameUniforms in src/renderer/uniforms.rs; build.rs measures it and the Rust side asserts
// the size.

const uint MAX_LIGHTS = 8u;

struct LightUniform {
    vec4 position;   // view space; w = 0: a direction towards the light, w = 1: a point light
    vec4 radiance;   // linear colour times intensity; w = range of a point light (0: unlimited)
    vec4 cone;       // a spot's axis times its cone scale, w its offset; (0, 0, 0, 1) otherwise
};

// Per frame: the lights, shared by every draw. A storage buffer, not a uniform block: lavapipe
// (Mesa 22.3) bakes the uniform-block values that branches read (a light count, a kind) into the
// shader and compiles it again each time the block is bound, every frame. Measured on the
// cube at 512²: one compile and 150 page faults a frame, 3.2 against 1.7 ms. Every member but
// viewTangents is a vec4 or a uint, and it sits at an offset of 8, so std430 lays the block out
// as std140 would.
layout(set = 0, binding = 0, std430) readonly buffer FrameUniforms {
    LightUniform lights[MAX_LIGHTS];
    vec4 ambientColor;
    uint lightCount;
    uint shadingMethod;     // read only by the variant without FIXED_METHOD
    // tan(fov_y / 2) times the aspect ratio, and tan(fov_y / 2): a pixel's view ray (sky.frag).
    vec2 viewTangents;
    // The environment (PBR frames lit by one): the rows of the rotation from view space to
    // the panorama's axes, row 0's w its intensity.
    vec4 environmentAxes[3];
} frame;
