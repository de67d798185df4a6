#version 450
// Normal mapping, fragment stage: Blinn-Phong in view space over the frame's lights, or with
// PBR defined glTF's metallic-roughness BRDF (Appendix B: GGX, height-correlated Smith,
// Schlick, Lambert, the metal/dielectric mix).
//
// When useNormalTexture is set, the normal map (sampled as UNORM, never sRGB) is mapped from [0,1]
// to [-1,1] and N = normalize(mTbn * n) replaces the vertex normal in all the lighting.
// The method picks where the frame comes from: the vertex tangents (the lesson's method) or
// screen-space derivatives; fragment ignores the map, vertex uses the lighting from the vertex
// stage. Variants and block layouts: see mesh.vert.

#include "frame_block.glsl"

// Per draw: transforms and material constants, the draw's own record (mesh.vert's DRAW).
struct DrawUniforms {
    mat4 modelViewProjection;
    mat4 modelView;
    mat4 normalMatrix;      // inverse transpose of modelView: keeps normals perpendicular under scale
    vec4 materialColor;
    vec4 specularColor;     // w = shininess exponent
    uint useNormalTexture;  // a uint: naga rejects bool in a uniform block
    float tangentSign;      // -1 when the model matrix mirrors (det < 0), else +1
    float normalYSign;      // +1: green is +V (OpenGL); -1: green is -V (DirectX)
    uint twoChannelNormals; // 1: the map holds x, y only and z is rebuilt
    uint toksvig;           // 1: shorten the specular lobe by the mip-averaged normal's length
    uint uvSets;            // bit 0: the albedo reads the second UV set; bit 1: the normal map does
    float normalScale;      // glTF's normalTexture.scale: multiplies the map's x and y
    uint unlit;             // KHR_materials_unlit: the albedo is the colour
    vec4 pbrFactors;        // PBR: x metallic, y perceptual roughness (glTF's factors), z the maps' UV sets, w occlusion strength
    vec4 emissive;          // PBR: rgb emissiveFactor times KHR_materials_emissive_strength
    // KHR_texture_transform: texture k (albedo, normal map, metallic-roughness, occlusion,
    // emissive) samples at (dot(row 2k, uv1), dot(row 2k+1, uv1)), uv1 = (u, v, 1) in glTF's
    // UV space (v down).
    vec4 uvTransforms[10];
    vec4 alphaMode;         // x the base colour's alpha factor, y the cutoff, z 1 MASK, 2 BLEND
};

layout(set = 0, binding = 1, std430) readonly buffer DrawBlock {
    DrawUniforms draws[];
} drawBlock;

#ifdef FIXED_METHOD
#define METHOD FIXED_METHOD
#else
#define METHOD frame.shadingMethod
#endif

// Per material. naga does not take combined image samplers: a sampler per texture.
layout(set = 1, binding = 0) uniform sampler albedoSampler;
layout(set = 1, binding = 1) uniform texture2D albedoTexture;   // sRGB view: decoded to linear
layout(set = 1, binding = 2) uniform texture2D normalTexture;   // UNORM view: raw [0,1]
layout(set = 1, binding = 3) uniform sampler normalSampler;
#ifdef PBR_TEXTURES
// glTF's other maps, in frames that have any (white stands in for a missing one).
layout(set = 1, binding = 4) uniform sampler metallicRoughnessSampler;
layout(set = 1, binding = 5) uniform texture2D metallicRoughnessTexture;  // UNORM: G rough, B metal
layout(set = 1, binding = 6) uniform sampler occlusionSampler;
layout(set = 1, binding = 7) uniform texture2D occlusionTexture;          // UNORM: R
layout(set = 1, binding = 8) uniform sampler emissiveSampler;
layout(set = 1, binding = 9) uniform texture2D emissiveTexture;           // sRGB view
#endif

#ifdef ENVIRONMENT
// The environment's prefiltered specular cube (one perceptual roughness per mip, lod =
// roughness * (levels - 1)) and the split-sum BRDF table (x n.v, y roughness: A, B).
layout(set = 2, binding = 0) uniform sampler environmentSampler;
layout(set = 2, binding = 1) uniform textureCube environmentSpecular;
layout(set = 2, binding = 2) uniform texture2D environmentBrdfTable;
// The irradiance's harmonics at each texel: the Lambertian radiance of a white surface.
layout(set = 2, binding = 3) uniform textureCube environmentIrradiance;
const float ENVIRONMENT_TOP_LEVEL = 4.0;
#endif

layout(location = 0) in vec3 viewPosition;
layout(location = 1) in vec4 texcoords;  // xy: the albedo's, zw: the normal map's
layout(location = 2) in vec3 mTbnTangent;
layout(location = 3) in vec3 mTbnBitangent;
layout(location = 4) in vec3 mTbnNormal;
#ifdef GOURAUD
layout(location = 5) in vec3 vertexDiffuse;
layout(location = 6) in vec3 vertexSpecular;
#endif
layout(location = 7) flat in vec4 drawMaterialColor;
layout(location = 8) flat in vec4 drawSpecularColor;
layout(location = 9) flat in vec4 drawFlags;   // see mesh.vert
#ifdef AUX_TARGETS
layout(location = 10) in vec3 objectPosition;
#endif
// The frame block's ambient light and lone light, passed on flat (mesh.vert says why).
layout(location = 11) flat in vec4 frameAmbient;
#ifdef ONE_LIGHT
layout(location = 12) flat in vec4 oneLightPosition;
layout(location = 13) flat in vec4 oneLightRadiance;
#ifndef DIRECTIONAL_LIGHTS
layout(location = 16) flat in vec4 oneLightCone;
#endif
#endif
#ifdef PBR
layout(location = 14) flat in vec4 drawPbr;       // x metallic, y perceptual roughness,
                                                  // z the maps' UV sets, w occlusion strength
layout(location = 15) flat in vec4 drawEmissive;  // rgb emissive colour
#endif
#ifdef ALPHA_MODES
layout(location = 18) flat in vec4 drawAlpha;     // x alpha factor, y cutoff, z 1 MASK, 2 BLEND, w 1 to coverage
#endif
#ifdef PBR_TEXTURES
layout(location = 17) in vec4 pbrTexcoords;       // xy: metallic-roughness, zw: occlusion
layout(location = 10) in vec2 emissiveTexcoord;  // (AUX_TARGETS' location: never with PBR)
#endif

layout(location = 0) out vec4 outColor;
#ifdef AUX_TARGETS
layout(location = 1) out vec4 outNormal;     // view-space shading normal, w = 1 where covered
layout(location = 2) out vec4 outPosition;   // object-space position, w = 1 where covered
#endif

// sin(3°): how far above the face's plane a light fades in.
const float HORIZON_BAND = 0.052;

#ifdef PBR
const float PI = 3.14159265358979;
// The least perceptual roughness: GGX's distribution is a delta at 0 and cannot be evaluated
// (glTF Appendix B); Filament's floor for f32.
const float MIN_ROUGHNESS = 0.045;

// glTF 2.0 Appendix B: GGX (Trowbridge-Reitz) distribution, alpha = roughness squared.
float distributionGgx(float NdotH, float alpha2) {
    float d = NdotH * NdotH * (alpha2 - 1.0) + 1.0;
    return NdotH > 0.0 ? alpha2 / (PI * d * d) : 0.0;
}

// Appendix B: the height-correlated Smith visibility, G / (4 |N.L| |N.V|).
float visibilitySmith(float NdotL, float NdotV, float alpha2) {
    float v = NdotL * sqrt(NdotV * NdotV * (1.0 - alpha2) + alpha2);
    float l = NdotV * sqrt(NdotL * NdotL * (1.0 - alpha2) + alpha2);
    float sum = v + l;
    return sum > 0.0 ? 0.5 / sum : 0.0;
}

// Karis' analytic fit of the split-sum BRDF table (Physically Based Shading on Mobile, 2014):
// the scale and bias of f0 for light from every direction, for the ambient term until the
// environment's own table is made.
vec2 environmentBrdf(float roughness, float NdotV) {
    const vec4 c0 = vec4(-1.0, -0.0275, -0.572, 0.022);
    const vec4 c1 = vec4(1.0, 0.0425, 1.04, -0.04);
    vec4 r = roughness * c0 + c1;
    float a004 = min(r.x * r.x, exp2(-9.28 * NdotV)) * r.x + r.y;
    return vec2(-1.04, 1.04) * a004 + r.zw;
}
#endif

#ifdef ENVIRONMENT
// The split sum's Fresnel with Fdez-Aguera's (2019) multiple scattering, as the Khronos
// sample viewer's getIBLGGXFresnel: a rough metal keeps the energy single scattering loses.
vec3 environmentFresnel(vec3 f0, vec2 ab, float roughness, float NdotV) {
    vec3 fr = max(vec3(1.0 - roughness), f0) - f0;
    vec3 kS = f0 + fr * pow(1.0 - NdotV, 5.0);
    vec3 fssEss = kS * ab.x + ab.y;
    float ems = 1.0 - (ab.x + ab.y);
    vec3 fAvg = f0 + (1.0 - f0) / 21.0;
    vec3 fmsEms = ems * fssEss * fAvg / (1.0 - fAvg * ems);
    return fssEss + fmsEms;
}
#endif

#include "tone.glsl"

// Tangent frame from screen-space derivatives (Schüler 2013), no tangent attribute: T and B
// are the directions of +u and +v on the surface, in the same convention the baker used.
mat3 derivativeFrame(vec3 N, vec3 p, vec2 uv) {
    vec3 dp1 = dFdx(p);
    vec3 dp2 = dFdy(p);
    vec2 duv1 = dFdx(uv);
    vec2 duv2 = dFdy(uv);
    vec3 dp2perp = cross(dp2, N);
    vec3 dp1perp = cross(N, dp1);
    vec3 T = dp2perp * duv1.x + dp1perp * duv2.x;
    vec3 B = dp2perp * duv1.y + dp1perp * duv2.y;
    // Schüler drops the system's determinant N·(dp1×dp2) for scale invariance, but its sign
    // matters: Vulkan's framebuffer y points down, which makes it negative on front faces and
    // would turn T and B around. Degenerate UVs give T = B = 0: keep the scale finite.
    float orientation = dot(cross(dp1, dp2), N) < 0.0 ? -1.0 : 1.0;
    float scale = orientation * inversesqrt(max(max(dot(T, T), dot(B, B)), 1e-30));
    return mat3(T * scale, B * scale, N);
}

void main() {
    bool lesson = METHOD == METHOD_LESSON || METHOD == METHOD_LESSON_MODEL_VIEW;
    // The surface's own plane, from screen-space derivatives (taken here, in uniform control
    // flow): the horizon a light must be above. The interpolated vertex normal is no horizon:
    // on real meshes it leans (45° on a bevelled box panel) and cut lit faces in hard shapes.
    vec3 faceNormal = cross(dFdx(viewPosition), dFdy(viewPosition));
    float tangentSign = drawFlags.x;
    // Double-sided surfaces: seen from behind, the normal and the whole tangent frame turn
    // around (glTF's convention). A mirroring model matrix reverses the winding, so
    // gl_FrontFacing means the opposite then. The lesson's listing does neither.
    bool frontFacing = gl_FrontFacing == (tangentSign > 0.0);
    float side = (frontFacing || lesson) ? 1.0 : -1.0;
    vec3 vertexNormal = side * normalize(mTbnNormal);
    vec3 N = vertexNormal;
    // Degenerate derivatives (a triangle seen edge-on) leave the vertex normal as the horizon.
    faceNormal = dot(faceNormal, faceNormal) > 1e-30 ? normalize(faceNormal) : vertexNormal;
    // On the side that is seen: towards the eye (view space, or the environment's axes, both
    // about the eye). Not the vertex normal's side: a messy file's may lie in the face's
    // plane, where rounding picked either side row by row and striped lit faces black.
    faceNormal = dot(faceNormal, viewPosition) > 0.0 ? -faceNormal : faceNormal;
    vec4 specularColor = drawSpecularColor;
    float shininess = specularColor.w;
    float specularScale = 1.0;
    // The mip-averaged normal's length (1: no spread), for PBR's Toksvig.
    float mapLength = 1.0;
    // The lesson's useNormalTexture uniform: a per-draw value, from the draw's record. The
    // methods that never sample the map (vertex, fragment: the renderer sets it 0 for them)
    // compile the branch away; lavapipe would otherwise run the whole mapped path masked,
    // and the frame without a map would cost what the mapped one does.
    bool useNormalTexture = METHOD != METHOD_FRAGMENT && METHOD != METHOD_VERTEX
        && drawFlags.z != 0.0;
    if (useNormalTexture) {
        mat3 mTbn = side * mat3(mTbnTangent, mTbnBitangent, mTbnNormal);
        if (METHOD == METHOD_DERIVATIVE) {
            // The frame wants OBJ's v-up coordinates, not the flipped ones used for sampling.
            mTbn = derivativeFrame(vertexNormal, viewPosition, vec2(texcoords.z, 1.0 - texcoords.w));
        }
        vec3 n = texture(sampler2D(normalTexture, normalSampler), texcoords.zw).xyz * 2.0 - 1.0;
        if ((uint(drawFlags.w) & 1u) != 0u) {
            // x² + y² can exceed 1 (quantisation, filtering, bad data): clamp, or sqrt is NaN.
            // The lesson-style decode leaves it unclamped, to show the NaN.
            float zz = 1.0 - dot(n.xy, n.xy);
            n.z = sqrt(lesson ? zz : max(zz, 0.0));
        }
        n.y *= drawFlags.y;
        if ((uint(drawFlags.w) & 2u) != 0u && !lesson) {
            // Toksvig (2005): a mip-averaged normal is shorter where the normals below it
            // disagree; widen the specular lobe by as much, so distant bumps do not sparkle.
            float len = clamp(length(n), 1e-4, 1.0);
            mapLength = len;
            float ft = len / (len + shininess * (1.0 - len));
            specularScale = (1.0 + ft * shininess) / (1.0 + shininess);
            shininess *= ft;
        }
        // glTF's normalTexture.scale, after Toksvig has read the averaged length.
        n.xy *= drawMaterialColor.w;
        N = normalize(mTbn * n);
    }

    vec4 albedoTexel = texture(sampler2D(albedoTexture, albedoSampler), texcoords.xy);
    vec3 albedo = albedoTexel.rgb * drawMaterialColor.rgb;
#ifdef PBR
    // glTF's metallic-roughness (Appendix B). baseColor is the albedo; alpha = roughness²,
    // widened by the normal map's spread below it (Toksvig: alpha² + 2 (1 - |n|) / |n|).
    float metallic = drawPbr.x;
    float roughness = drawPbr.y;
    vec3 emissive = drawEmissive.rgb;
    // How much of the ambient (indirect) light reaches the surface: 1 + strength (R - 1).
    float occlusion = 1.0;
#ifdef PBR_TEXTURES
    vec4 mr = texture(sampler2D(metallicRoughnessTexture, metallicRoughnessSampler),
        pbrTexcoords.xy);
    metallic *= mr.b;
    roughness *= mr.g;
    occlusion = 1.0 + drawPbr.w
        * (texture(sampler2D(occlusionTexture, occlusionSampler), pbrTexcoords.zw).r - 1.0);
    emissive *= texture(sampler2D(emissiveTexture, emissiveSampler), emissiveTexcoord).rgb;
#endif
    metallic = clamp(metallic, 0.0, 1.0);
    roughness = clamp(roughness, MIN_ROUGHNESS, 1.0);
    float alpha2 = min(roughness * roughness * roughness * roughness
        + 2.0 * (1.0 - mapLength) / mapLength, 1.0);
    vec3 f0 = mix(vec3(0.04), albedo, metallic);
    vec3 V = normalize(-viewPosition);
    float NdotV = max(abs(dot(N, V)), 1e-4);
#ifdef ENVIRONMENT
    // Image-based light, the sample viewer's way: the metal reflects F(baseColor) of the
    // prefiltered radiance; the dielectric mixes Lambert and the reflection by F(0.04). The
    // roughness is the one the lobe has after Toksvig's widening. A frame lit by an
    // environment is shaded in its axes (uniforms.rs, shading_view): N and R look up the
    // cubes as they are.
    float lobeRoughness = sqrt(sqrt(alpha2));
    vec3 R = reflect(-V, N);
    vec3 reflected = textureLod(samplerCube(environmentSpecular, environmentSampler),
        R, lobeRoughness * ENVIRONMENT_TOP_LEVEL).rgb;
    // Horizon specular occlusion (Filament): a reflection the map tilts below the surface's
    // own plane would see the inside of the mesh.
    float horizon = min(1.0 + dot(R, faceNormal), 1.0);
    reflected *= horizon * horizon;
    vec3 lambert = textureLod(samplerCube(environmentIrradiance, environmentSampler), N, 0.0).rgb
        * albedo;
    vec2 ab = texture(sampler2D(environmentBrdfTable, environmentSampler),
        vec2(NdotV, lobeRoughness)).rg;
    vec3 metal = environmentFresnel(albedo, ab, lobeRoughness, NdotV) * reflected;
    vec3 dielectricF = environmentFresnel(vec3(0.04), ab, lobeRoughness, NdotV);
    vec3 dielectric = mix(lambert, reflected, dielectricF);
    // The occlusion map darkens this indirect light only (glTF), never a light's.
    // frameAmbient's rgb holds the environment's intensity in a frame lit by one.
    vec3 color = occlusion * frameAmbient.rgb * mix(dielectric, metal, metallic)
        + emissive;
#else
    // The ambient light as a uniform environment (a frame without an environment): diffuse
    // Lambert, specular through the analytic split-sum fit; diffuse only where the specular
    // layer does not reflect.
    // The occlusion map darkens this indirect light only (glTF), never a light's.
    vec2 ab = environmentBrdf(roughness, NdotV);
    vec3 color = occlusion * frameAmbient.rgb * (albedo * (1.0 - metallic)
        * (1.0 - (0.04 * ab.x + ab.y)) + f0 * ab.x + ab.y) + emissive;
#endif
#else
    vec3 color = frameAmbient.rgb * albedo;
#endif
#ifdef GOURAUD
    if (METHOD == METHOD_VERTEX) {
        color += albedo * vertexDiffuse + specularColor.rgb * vertexSpecular;
    } else
#endif
    {
#ifndef PBR
        vec3 V = normalize(-viewPosition);
#endif
#ifdef ONE_LIGHT
        // The frame has exactly one light (the renderer picks this variant then): a
        // constant trip count the compiler unrolls.
        const uint lightLoopCount = 1u;
#else
        uint lightLoopCount = frame.lightCount;
#endif
        for (uint i = 0u; i < lightLoopCount; i++) {
#ifdef ONE_LIGHT
            vec4 position = oneLightPosition;
            vec4 radiance = oneLightRadiance;
#ifndef DIRECTIONAL_LIGHTS
            vec4 cone = oneLightCone;
#endif
#else
            vec4 position = frame.lights[i].position;
            vec4 radiance = frame.lights[i].radiance;
            vec4 cone = frame.lights[i].cone;
#endif
            vec3 L = normalize(position.xyz);
            float attenuation = 1.0;
#ifndef DIRECTIONAL_LIGHTS
            // lavapipe runs both sides of every branch, masked: a frame whose lights are all
            // directional (the renderer picks this variant then) is compiled without this one.
            if (position.w != 0.0) {
                // Point light: inverse-square falloff, windowed to zero at its range
                // (KHR_lights_punctual's recommended window).
                vec3 toLight = position.xyz - viewPosition;
                float distanceSquared = max(dot(toLight, toLight), 1e-8);
                L = toLight * inversesqrt(distanceSquared);
                float window = radiance.w > 0.0
                    ? clamp(1.0 - pow(distanceSquared / (radiance.w * radiance.w), 2.0), 0.0, 1.0)
                    : 1.0;
#ifdef PBR
                // KHR_lights_punctual's range: the window over d², the window not squared.
                attenuation = window / distanceSquared;
#else
                attenuation = window * window / distanceSquared;
#endif
                // A spot's cone (KHR_lights_punctual); a point light's factor is 1.
                float spot = clamp(dot(-L, cone.xyz) + cone.w, 0.0, 1.0);
                attenuation *= spot * spot;
            }
#endif
            vec3 H = normalize(L + V);
            // A map may tilt N towards a light that is below the surface's own horizon: such a
            // light must not shine (failure-modes.md, grazing light). It fades in over the
            // first 3° above the face's plane rather than switching on. The lesson has no such
            // check.
            float aboveHorizon = lesson ? 1.0 : smoothstep(0.0, HORIZON_BAND, dot(faceNormal, L));
#ifdef PBR
            float NdotL = max(dot(N, L), 0.0);
            float VdotH = abs(dot(V, H));
            float schlick = pow(1.0 - VdotH, 5.0);
            // Schlick's Fresnel of the dielectric (f0 0.04) and of the metal (f0 baseColor),
            // mixed by metallic as Appendix B mixes the two BRDFs.
            vec3 fresnel = f0 + (1.0 - f0) * schlick;
            float dielectricFresnel = 0.04 + 0.96 * schlick;
            float specular = visibilitySmith(NdotL, NdotV, alpha2) * distributionGgx(dot(N, H), alpha2);
            vec3 brdf = (1.0 - metallic) * (1.0 - dielectricFresnel) * albedo / PI + fresnel * specular;
            color += aboveHorizon * (radiance.rgb * attenuation) * NdotL * brdf;
#else
            float diffuse = max(dot(N, L), 0.0);
            float specular = diffuse > 0.0 ? specularScale * pow(max(dot(N, H), 0.0), shininess) : 0.0;
            color += aboveHorizon * (radiance.rgb * attenuation) * (albedo * diffuse + specularColor.rgb * specular);
#endif
        }
    }
    // KHR_materials_unlit: the base colour alone.
    if ((uint(drawFlags.w) & 4u) != 0u) {
        color = albedo;
    }
    // Exposure (a factor of 1 when none is set), then the frame's tone curve, if any.
    color *= frameAmbient.w;
#if TONE_CURVE != 0
    color = toneCurve(color);
#endif
#ifdef ALPHA_MODES
    // The variant of masked and blended draws. glTF's MASK: below the cutoff the fragment
    // is not drawn (late, as the sample viewer, so that every derivative above was taken
    // with the whole quad). BLEND: premultiplied, for the pipeline's ONE, ONE_MINUS_SRC_ALPHA.
    float alpha = albedoTexel.a * drawAlpha.x;
    // MASK in a multisampled frame: alpha to coverage (the glTF spec's suggestion; the
    // pipeline turns the output alpha into the samples covered). The alpha is sharpened to
    // go from 0 to 1 over one pixel about the cutoff, so the edge is as sharp as discard's
    // and smooth across the pixel; the colour is not premultiplied (and the pipeline writes
    // no alpha: the samples covered keep the target's).
    float alphaWidth = max(fwidth(alpha), 1e-4);
    if (drawAlpha.w == 1.0) {
        float sharpened = clamp((alpha - drawAlpha.y) / alphaWidth + 0.5, 0.0, 1.0);
        if (sharpened <= 0.0) {
            discard;
        }
        outColor = vec4(color, sharpened);
    } else {
        if (drawAlpha.z == 1.0 && alpha < drawAlpha.y) {
            discard;
        }
        float coverage = drawAlpha.z == 2.0 ? clamp(alpha, 0.0, 1.0) : 1.0;
        outColor = vec4(color * coverage, coverage);
    }
#else
    outColor = vec4(color, 1.0);
#endif
#ifdef AUX_TARGETS
    outNormal = vec4(N, 1.0);
    outPosition = vec4(objectPosition, 1.0);
#endif
}
