#version 450
// One level of the environment's specular cube, GGX-prefiltered from the panorama's mip chain:
// the same sums as the CPU prefilter (src/scene/environment/prefilter.rs), one invocation a
// texel. The chain is read from a storage buffer with a bilinear filter written out here, as
// the CPU does, rather than through a sampler: the same arithmetic on every driver, and no
// format whose linear filtering is optional (RGBA32F).

layout(local_size_x = 64) in;

// The chain's levels, level 0 (the file's) first, each rows top to bottom, RGB packed.
layout(std430, set = 0, binding = 0) readonly buffer Chain {
    float chainTexels[];
};
// Per chain level: width, height, offset of its first texel (in texels), unused.
layout(std430, set = 0, binding = 1) readonly buffer ChainLevels {
    uvec4 chainLevels[];
};
// The cube's levels, level 0 first, each six faces (+X, -X, +Y, -Y, +Z, -Z), rows top to
// bottom, RGBA.
layout(std430, set = 0, binding = 2) buffer Cube {
    vec4 cubeTexels[];
};

layout(push_constant) uniform Level {
    // This level's face side and the index of its first texel in cubeTexels.
    uint size;
    uint firstTexel;
    // The chain's level count; 1 for a mirror level (one filtered read), 0 for GGX sums.
    uint chainCount;
    uint mirror;
    // GGX's alpha (roughness squared), the mean solid angle of a level-0 panorama texel, the
    // chain level a mirror level reads.
    float alpha;
    float texelAngle;
    float mirrorLod;
    uint samples;
} level;

const float PI = 3.14159265358979;
const float TAU = 6.28318530717959;

// Bilinear, wrapping around in longitude and clamped at the poles.
vec3 bilinear(uint chainLevel, vec3 d) {
    uvec4 info = chainLevels[chainLevel];
    float width = float(info.x);
    float height = float(info.y);
    float u = 0.5 + atan(d.z, d.x) / TAU;
    float v = acos(clamp(d.y, -1.0, 1.0)) / PI;
    float x = u * width - 0.5;
    float y = clamp(v * height - 0.5, 0.0, height - 1.0);
    float x0 = floor(x);
    float y0 = floor(y);
    float fx = x - x0;
    float fy = y - y0;
    int w = int(info.x);
    int c0 = ((int(x0) % w) + w) % w;
    int c1 = ((int(x0) + 1) % w + w) % w;
    uint r0 = min(uint(y0), info.y - 1u);
    uint r1 = min(uint(y0) + 1u, info.y - 1u);
    uint a = 3u * (info.z + r0 * info.x + uint(c0));
    uint b = 3u * (info.z + r0 * info.x + uint(c1));
    uint c = 3u * (info.z + r1 * info.x + uint(c0));
    uint e = 3u * (info.z + r1 * info.x + uint(c1));
    vec3 ta = vec3(chainTexels[a], chainTexels[a + 1u], chainTexels[a + 2u]);
    vec3 tb = vec3(chainTexels[b], chainTexels[b + 1u], chainTexels[b + 2u]);
    vec3 tc = vec3(chainTexels[c], chainTexels[c + 1u], chainTexels[c + 2u]);
    vec3 te = vec3(chainTexels[e], chainTexels[e + 1u], chainTexels[e + 2u]);
    vec3 top = mix(ta, tb, fx);
    vec3 bottom = mix(tc, te, fx);
    return mix(top, bottom, fy);
}

// Trilinear: the chain's levels `lod` falls between.
vec3 sampleChain(vec3 d, float lod) {
    float topLevel = float(level.chainCount - 1u);
    float l = clamp(lod, 0.0, topLevel);
    uint low = uint(floor(l));
    uint high = min(low + 1u, level.chainCount - 1u);
    float t = l - float(low);
    vec3 a = bilinear(low, d);
    if (t == 0.0 || high == low) {
        return a;
    }
    return mix(a, bilinear(high, d), t);
}

// Vulkan's face table, |major axis| = 1.
vec3 facePoint(uint face, float sc, float tc) {
    if (face == 0u) {
        return vec3(1.0, -tc, -sc);
    } else if (face == 1u) {
        return vec3(-1.0, -tc, sc);
    } else if (face == 2u) {
        return vec3(sc, 1.0, tc);
    } else if (face == 3u) {
        return vec3(sc, -1.0, -tc);
    } else if (face == 4u) {
        return vec3(sc, -tc, 1.0);
    }
    return vec3(-sc, -tc, -1.0);
}

// The GGX-weighted radiance about n = v = r, as Karis' prefilter with n·l weights.
vec3 prefiltered(vec3 n) {
    // glam's any_orthonormal_pair (Duff et al. 2017), as the CPU prefilter builds it.
    float s = n.z >= 0.0 ? 1.0 : -1.0;
    float a = -1.0 / (s + n.z);
    float b = n.x * n.y * a;
    vec3 tangent = vec3(1.0 + s * n.x * n.x * a, s * b, -s * n.x);
    vec3 bitangent = vec3(b, s + n.y * n.y * a, -n.y);
    float alpha2 = level.alpha * level.alpha;
    vec3 sum = vec3(0.0);
    float weight = 0.0;
    for (uint i = 0u; i < level.samples; i++) {
        // Hammersley point i of n, and its GGX half vector about +Z (Karis 2013).
        vec2 xi = vec2(float(i) / float(level.samples), float(bitfieldReverse(i)) * 2.3283064e-10);
        float phi = TAU * xi.x;
        float cosTheta = sqrt((1.0 - xi.y) / (1.0 + (alpha2 - 1.0) * xi.y));
        float sinTheta = sqrt(max(1.0 - cosTheta * cosTheta, 0.0));
        vec3 h = vec3(sinTheta * cos(phi), sinTheta * sin(phi), cosTheta);
        h = tangent * h.x + bitangent * h.y + n * h.z;
        float nDotH = dot(n, h);
        vec3 l = 2.0 * nDotH * h - n;
        float nDotL = dot(n, l);
        if (nDotL <= 0.0) {
            continue;
        }
        // pdf(l) = D(h) (n·h) / (4 v·h) = D / 4 with v = n.
        float dd = nDotH * nDotH * (alpha2 - 1.0) + 1.0;
        float distribution = alpha2 / (PI * dd * dd);
        float sampleAngle = 1.0 / (float(level.samples) * distribution / 4.0 + 1e-6);
        // Filament's K = 4: one level blurrier than the sample's own footprint.
        float lod = 0.5 * log2(sampleAngle / level.texelAngle) + 1.0;
        sum += sampleChain(l, lod) * nDotL;
        weight += nDotL;
    }
    if (weight > 0.0) {
        return sum / weight;
    }
    return sampleChain(n, 0.0);
}

void main() {
    uint texel = gl_GlobalInvocationID.x;
    uint perFace = level.size * level.size;
    if (texel >= 6u * perFace) {
        return;
    }
    uint face = texel / perFace;
    uint row = (texel % perFace) / level.size;
    uint column = texel % level.size;
    float sc = 2.0 * (float(column) + 0.5) / float(level.size) - 1.0;
    float tc = 2.0 * (float(row) + 0.5) / float(level.size) - 1.0;
    vec3 n = normalize(facePoint(face, sc, tc));
    vec3 color;
    if (level.mirror != 0u) {
        color = sampleChain(n, level.mirrorLod);
    } else {
        color = prefiltered(n);
    }
    cubeTexels[level.firstTexel + texel] = vec4(color, 1.0);
}
