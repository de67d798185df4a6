#version 450
// The environment behind the model: the specular cube's sharpest level (256² faces, as the
// Khronos sample viewer's skybox) along each pixel's view ray, times the environment's
// intensity and the exposure, through the frame's tone curve.

#include "frame_block.glsl"

layout(set = 2, binding = 0) uniform sampler environmentSampler;
layout(set = 2, binding = 1) uniform textureCube environmentSpecular;

layout(location = 0) in vec2 clipPosition;
layout(location = 0) out vec4 outColor;

#include "tone.glsl"

void main() {
    // Vulkan's clip y points down the frame, view space's y up; the camera looks along -z.
    vec3 ray = vec3(clipPosition.x * frame.viewTangents.x, -clipPosition.y * frame.viewTangents.y,
        -1.0);
    vec3 d = vec3(dot(frame.environmentAxes[0].xyz, ray), dot(frame.environmentAxes[1].xyz, ray),
        dot(frame.environmentAxes[2].xyz, ray));
    vec3 color = textureLod(samplerCube(environmentSpecular, environmentSampler), d, 0.0).rgb;
    color *= frame.environmentAxes[0].w * frame.ambientColor.w;
#if TONE_CURVE != 0
    color = toneCurve(color);
#endif
    outColor = vec4(color, 1.0);
}
