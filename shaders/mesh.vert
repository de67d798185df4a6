#version 450
// Normal mapping, vertex stage: the lesson's tangent-space matrix mTbn, built in view space.
//
// naga rejects a mat3 varying, so mTbn travels as its three columns (tangent, bitangent, normal)
// and the fragment shader rebuilds it. build.rs compiles one variant per shading method
// (FIXED_METHOD, from src/method_table.rs, which also defines the METHOD_* constants), one that
// reads the method from the frame uniform, and one with AUX_TARGETS (object position passed on
// for the float normal target the study reads); each fixed-method variant but the vertex
// method's also with PBR (glTF's metallic-roughness BRDF, mesh.frag). The blocks below must match
// src/renderer/uniforms.rs; build.rs measures them and the Rust side asserts the sizes.

#include "frame_block.glsl"

// Per draw: transforms and material constants: the draw's own record (DRAW, below).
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
    vec4 alphaMode;         // x the base colour's alpha factor, y the cutoff, z 1 MASK, 2 BLEND,
                            // w 1: MASK by alpha to coverage (a multisampled frame)
};

layout(set = 0, binding = 1, std430) readonly buffer DrawBlock {
    DrawUniforms draws[];
} drawBlock;

// The draw's record is the first of the range it binds: each draw binds the draw buffer at
// its record's dynamic offset. Indexed by the instance index instead (each draw one
// instance, firstInstance its index), lavapipe loads every member lane by lane for every
// vertex: 3.5 of 46.0 million instructions a frame of the character (docs/speed.md). A push
// constant would carry the index too, but lavapipe uploads push constants into a fresh
// 1 MiB buffer every submit (measured: 150 page faults a frame).
#define DRAW drawBlock.draws[0]

#ifdef FIXED_METHOD
#define METHOD FIXED_METHOD
#else
#define METHOD frame.shadingMethod
#endif

layout(location = 0) in vec3 vposition;
layout(location = 1) in vec3 vnormal;
layout(location = 2) in vec2 vtexcoord;
layout(location = 3) in vec4 vtangent;   // xyz = MikkTSpace tangent, w = handedness (+1 or -1)
layout(location = 4) in vec2 vtexcoord1; // a second UV set (glTF's TEXCOORD_1)

layout(location = 0) out vec3 viewPosition;
layout(location = 1) out vec4 texcoords;   // xy: the albedo's, zw: the normal map's
layout(location = 2) out vec3 mTbnTangent;
layout(location = 3) out vec3 mTbnBitangent;
layout(location = 4) out vec3 mTbnNormal;
#ifdef GOURAUD
// The vertex method's variants only (build.rs): the others' vertices carry two outputs fewer.
layout(location = 5) out vec3 vertexDiffuse;    // Gouraud: the lights' diffuse sum at the vertex
layout(location = 6) out vec3 vertexSpecular;   // Gouraud: their specular sum
#endif
// The draw's material constants and flags, constant over the draw: the fragment stage reads
// them from here rather than from the draw buffer, measured 1.3x faster on lavapipe (its
// storage-buffer loads are per fragment, flat inputs per triangle).
layout(location = 7) flat out vec4 drawMaterialColor;
layout(location = 8) flat out vec4 drawSpecularColor;
// x tangentSign, y normalYSign, z useNormalTexture, w twoChannelNormals + 2 toksvig + 4 unlit
layout(location = 9) flat out vec4 drawFlags;
#ifdef AUX_TARGETS
layout(location = 10) out vec3 objectPosition;
#endif
// The frame's ambient light, and in the one-light variants its light, reach the fragment stage
// the same way: per fragment, lavapipe would load them from the frame buffer again. Measured on
// the cube at 512², three interleaved runs: 2.78 against 2.49 ms; the sphere 7.9-8.8 against
// 7.1 ms. Frames of several lights read them from the frame buffer (a loop cannot index
// separate inputs).
layout(location = 11) flat out vec4 frameAmbient;
#ifdef ONE_LIGHT
layout(location = 12) flat out vec4 oneLightPosition;
layout(location = 13) flat out vec4 oneLightRadiance;
#ifndef DIRECTIONAL_LIGHTS
layout(location = 16) flat out vec4 oneLightCone;  // a directional light has no cone
#endif
#endif
#ifdef PBR
// The metallic-roughness factors and the emissive colour, flat like the other constants.
layout(location = 14) flat out vec4 drawPbr;
layout(location = 15) flat out vec4 drawEmissive;
#endif
#ifdef ALPHA_MODES
// The alpha factor, cutoff and mode of a masked or blended material (glTF's MASK, BLEND).
layout(location = 18) flat out vec4 drawAlpha;
#endif
#ifdef PBR_TEXTURES
// The metallic-roughness, occlusion and emissive maps' coordinates, each from the set its
// material names, flipped and transformed as the others are.
layout(location = 17) out vec4 pbrTexcoords;     // xy: metallic-roughness, zw: occlusion
// Location 10 is AUX_TARGETS' objectPosition, which no PBR variant has.
layout(location = 10) out vec2 emissiveTexcoord;
#endif

// Texture k's coordinates: UV set `second` or the first, flipped into glTF's (and Vulkan's)
// v-down space, through KHR_texture_transform (the identity unless a file gives one).
vec2 textureUv(uint k, bool second) {
    vec2 uv = second ? vtexcoord1 : vtexcoord;
    vec3 flipped = vec3(uv.x, 1.0 - uv.y, 1.0);
    return vec2(dot(DRAW.uvTransforms[2u * k].xyz, flipped),
        dot(DRAW.uvTransforms[2u * k + 1u].xyz, flipped));
}

void main() {
    mat4 modelView = DRAW.modelView;
    vec3 normal = normalize(mat3(DRAW.normalMatrix) * vnormal);
    // A tangent is a direction: w = 0 keeps the translation out, and it follows the surface, so it
    // takes the model-view itself (not the inverse transpose, which is for normals).
    vec3 tangent = normalize((modelView * vec4(vtangent.xyz, 0.0)).xyz);
    // MikkTSpace: bitangent = sign * cross(N, T); a mirroring model matrix flips the sign once more.
    vec3 bitangent = (vtangent.w * DRAW.tangentSign) * cross(normal, tangent);

    if (METHOD == METHOD_LESSON || METHOD == METHOD_LESSON_MODEL_VIEW) {
        // The lesson: the tangent through the normal's matrix with w = 1, no handedness sign.
        mat4 mNormal = METHOD == METHOD_LESSON ? DRAW.normalMatrix : modelView;
        normal = normalize((mNormal * vec4(vnormal, 0.0)).xyz);
        tangent = normalize((mNormal * vec4(vtangent.xyz, 1.0)).xyz);
        bitangent = cross(normal, tangent);
    }
    mTbnTangent = tangent;
    mTbnBitangent = bitangent;
    mTbnNormal = normal;
    viewPosition = (modelView * vec4(vposition, 1.0)).xyz;
    // OBJ texture coordinates have v = 0 at the bottom of the image; Vulkan samples row 0
    // (the top of the file) at v = 0. Flip for sampling only: the tangent frame was generated
    // from the unflipped coordinates, so +V stays "up in the image", as the map was baked.
    // Each texture reads the set its material names.
    texcoords = vec4(textureUv(0u, (DRAW.uvSets & 1u) != 0u),
        textureUv(1u, (DRAW.uvSets & 2u) != 0u));

#ifdef GOURAUD
    vertexDiffuse = vec3(0.0);
    vertexSpecular = vec3(0.0);
    if (METHOD == METHOD_VERTEX) {
        // The same light loop as the fragment stage, evaluated at the vertex.
        float shininess = DRAW.specularColor.w;
        vec3 V = normalize(-viewPosition);
        for (uint i = 0u; i < frame.lightCount; i++) {
            vec4 position = frame.lights[i].position;
            vec4 radiance = frame.lights[i].radiance;
            vec3 L = normalize(position.xyz);
            float attenuation = 1.0;
#ifndef DIRECTIONAL_LIGHTS
            if (position.w != 0.0) {
                vec3 toLight = position.xyz - viewPosition;
                float distanceSquared = max(dot(toLight, toLight), 1e-8);
                L = toLight * inversesqrt(distanceSquared);
                float window = radiance.w > 0.0
                    ? clamp(1.0 - pow(distanceSquared / (radiance.w * radiance.w), 2.0), 0.0, 1.0)
                    : 1.0;
                // A spot's cone (KHR_lights_punctual); a point light's factor is 1.
                vec4 cone = frame.lights[i].cone;
                float spot = clamp(dot(-L, cone.xyz) + cone.w, 0.0, 1.0);
                attenuation = window * window / distanceSquared * (spot * spot);
            }
#endif
            vec3 H = normalize(L + V);
            float diffuse = max(dot(normal, L), 0.0);
            float specular = diffuse > 0.0 ? pow(max(dot(normal, H), 0.0), shininess) : 0.0;
            vec3 light = radiance.rgb * attenuation;
            vertexDiffuse += light * diffuse;
            vertexSpecular += light * specular;
        }
    }
#endif
    // The colour's w (alpha) is not shaded: it carries the normal scale instead.
    drawMaterialColor = vec4(DRAW.materialColor.rgb, DRAW.normalScale);
    drawSpecularColor = DRAW.specularColor;
    drawFlags = vec4(DRAW.tangentSign, DRAW.normalYSign, float(DRAW.useNormalTexture),
        float(DRAW.twoChannelNormals + 2u * DRAW.toksvig + 4u * DRAW.unlit));
#ifdef AUX_TARGETS
    objectPosition = vposition;
#endif
    frameAmbient = frame.ambientColor;
#ifdef ONE_LIGHT
    oneLightPosition = frame.lights[0].position;
    oneLightRadiance = frame.lights[0].radiance;
#ifndef DIRECTIONAL_LIGHTS
    oneLightCone = frame.lights[0].cone;
#endif
#endif
#ifdef PBR
    drawPbr = DRAW.pbrFactors;
    drawEmissive = DRAW.emissive;
#endif
#ifdef PBR_TEXTURES
    // Bit k of pbrFactors.z: map k (metallic-roughness, occlusion, emissive) reads the second set.
    uint mapUvSets = uint(DRAW.pbrFactors.z);
    pbrTexcoords = vec4(textureUv(2u, (mapUvSets & 1u) != 0u), textureUv(3u, (mapUvSets & 2u) != 0u));
    emissiveTexcoord = textureUv(4u, (mapUvSets & 4u) != 0u);
#endif
#ifdef ALPHA_MODES
    drawAlpha = DRAW.alphaMode;
#endif
    gl_Position = DRAW.modelViewProjection * vec4(vposition, 1.0);
}
