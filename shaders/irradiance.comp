#version 450
// The panorama projected on the real spherical harmonics of bands 0 to 2, one invocation a
// row: each row's sum of radiance times the basis at its texels' centres. The CPU weighs the
// rows by their solid angle and adds them in double precision (Environment::irradiance_sh
// does the same sums on the CPU).

layout(local_size_x = 64) in;

// The panorama (the chain's level 0), rows top to bottom, RGB packed.
layout(std430, set = 0, binding = 0) readonly buffer Chain {
    float chainTexels[];
};
// Per row, nine RGB sums in the order of PrefilteredEnvironment::irradiance.
layout(std430, set = 0, binding = 1) buffer Rows {
    float rowSums[];
};

layout(push_constant) uniform Panorama {
    uint width;
    uint height;
} panorama;

const float PI = 3.14159265358979;
const float TAU = 6.28318530717959;

void main() {
    uint row = gl_GlobalInvocationID.x;
    if (row >= panorama.height) {
        return;
    }
    float theta = (float(row) + 0.5) / float(panorama.height) * PI;
    float sinTheta = sin(theta);
    float y = cos(theta);
    vec3 sums[9];
    for (uint i = 0u; i < 9u; i++) {
        sums[i] = vec3(0.0);
    }
    for (uint column = 0u; column < panorama.width; column++) {
        float phi = ((float(column) + 0.5) / float(panorama.width) - 0.5) * TAU;
        float x = sinTheta * cos(phi);
        float z = sinTheta * sin(phi);
        uint at = 3u * (row * panorama.width + column);
        vec3 c = vec3(chainTexels[at], chainTexels[at + 1u], chainTexels[at + 2u]);
        sums[0] += c * 0.282095;
        sums[1] += c * (0.488603 * y);
        sums[2] += c * (0.488603 * z);
        sums[3] += c * (0.488603 * x);
        sums[4] += c * (1.092548 * x * y);
        sums[5] += c * (1.092548 * y * z);
        sums[6] += c * (0.315392 * (3.0 * z * z - 1.0));
        sums[7] += c * (1.092548 * x * z);
        sums[8] += c * (0.546274 * (x * x - y * y));
    }
    for (uint i = 0u; i < 9u; i++) {
        uint at = 27u * row + 3u * i;
        rowSums[at] = sums[i].x;
        rowSums[at + 1u] = sums[i].y;
        rowSums[at + 2u] = sums[i].z;
    }
}
