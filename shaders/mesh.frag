#version 450
// Normal mapping, fragment stage: Blinn-Phong in view space with one directional light.
//
// When useNormalTexture is set, the normal map (sampled as UNORM, never sRGB) is mapped from [0,1]
// to [-1,1] and N = normalize(mTbn * n) replaces the vertex normal in all the lighting.
// shadingMethod picks where the frame comes from: the vertex tangents (2, the lesson's method) or
// screen-space derivatives (3); 1 ignores the map, 0 uses the lighting from the vertex stage.
// Built twice by build.rs: plain, and with AUX_TARGETS (float normal and position targets).

layout(set = 0, binding = 0) uniform FrameUniforms {
    mat4 modelViewProjection;
    mat4 modelView;
    mat4 normalMatrix;
    vec4 lightDirection;
    vec4 lightColor;
    vec4 ambientColor;
    vec4 materialColor;
    vec4 specularColor;
    uint useNormalTexture;
    float tangentSign;
    float normalYSign;
    uint shadingMethod;
    uint twoChannelNormals;
    uint toksvig;
    uint padding0;
    uint padding1;
} frame;

const uint METHOD_VERTEX = 0u;
// The lesson's literal listing, kept to show its failures: mNormal is the inverse transpose of
// the model-view (LESSON) or the model-view itself (LESSON_MODEL_VIEW).
const uint METHOD_LESSON = 4u;
const uint METHOD_LESSON_MODEL_VIEW = 5u;
// build.rs compiles one variant per method with FIXED_METHOD set, so that the driver can drop
// the other methods' code; without it the method comes from the uniform (for measurement).
#ifdef FIXED_METHOD
#define METHOD FIXED_METHOD
#else
#define METHOD frame.shadingMethod
#endif
const uint METHOD_DERIVATIVE = 3u;

// naga does not take combined image samplers: one sampler, two textures.
layout(set = 0, binding = 1) uniform sampler textureSampler;
layout(set = 0, binding = 2) uniform texture2D albedoTexture;   // sRGB view: decoded to linear
layout(set = 0, binding = 3) uniform texture2D normalTexture;   // UNORM view: raw [0,1]

layout(location = 0) in vec3 viewPosition;
layout(location = 1) in vec2 texcoord;
layout(location = 2) in vec3 mTbnTangent;
layout(location = 3) in vec3 mTbnBitangent;
layout(location = 4) in vec3 mTbnNormal;
layout(location = 5) in vec2 vertexLighting;
#ifdef AUX_TARGETS
layout(location = 6) in vec3 objectPosition;
#endif

layout(location = 0) out vec4 outColor;
#ifdef AUX_TARGETS
layout(location = 1) out vec4 outNormal;     // view-space shading normal, w = 1 where covered
layout(location = 2) out vec4 outPosition;   // object-space position, w = 1 where covered
#endif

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
    bool lesson = METHOD >= METHOD_LESSON;
    // Double-sided surfaces: seen from behind, the normal and the whole tangent frame turn
    // around (glTF's convention). A mirroring model matrix reverses the winding, so
    // gl_FrontFacing means the opposite then. The lesson's listing does neither.
    bool frontFacing = gl_FrontFacing == (frame.tangentSign > 0.0);
    float side = (frontFacing || lesson) ? 1.0 : -1.0;
    vec3 vertexNormal = side * normalize(mTbnNormal);
    vec3 N = vertexNormal;
    float shininess = frame.specularColor.w;
    float specularScale = 1.0;
    if (frame.useNormalTexture != 0u) {
        mat3 mTbn = side * mat3(mTbnTangent, mTbnBitangent, mTbnNormal);
        if (METHOD == METHOD_DERIVATIVE) {
            // The frame wants OBJ's v-up coordinates, not the flipped ones used for sampling.
            mTbn = derivativeFrame(vertexNormal, viewPosition, vec2(texcoord.x, 1.0 - texcoord.y));
        }
        vec3 n = texture(sampler2D(normalTexture, textureSampler), texcoord).xyz * 2.0 - 1.0;
        if (frame.twoChannelNormals != 0u) {
            // x² + y² can exceed 1 (quantisation, filtering, bad data): clamp, or sqrt is NaN.
            // The lesson-style decode leaves it unclamped, to show the NaN.
            float zz = 1.0 - dot(n.xy, n.xy);
            n.z = sqrt(lesson ? zz : max(zz, 0.0));
        }
        n.y *= frame.normalYSign;
        if (frame.toksvig != 0u && !lesson) {
            // Toksvig (2005): a mip-averaged normal is shorter where the normals below it
            // disagree; widen the specular lobe by as much, so distant bumps do not sparkle.
            float len = clamp(length(n), 1e-4, 1.0);
            float ft = len / (len + shininess * (1.0 - len));
            specularScale = (1.0 + ft * shininess) / (1.0 + shininess);
            shininess *= ft;
        }
        N = normalize(mTbn * n);
    }

    vec3 L = normalize(frame.lightDirection.xyz);
    vec3 V = normalize(-viewPosition);
    vec3 H = normalize(L + V);
    // A map may tilt N towards a light that is below the surface's own horizon: such a light
    // must not shine (failure-modes.md, grazing light). The lesson has no such check.
    float aboveHorizon = lesson ? 1.0 : step(0.0, dot(vertexNormal, L));
    float diffuse = max(dot(N, L), 0.0);
    float specular = diffuse > 0.0 ? specularScale * pow(max(dot(N, H), 0.0), shininess) : 0.0;
    if (METHOD == METHOD_VERTEX) {
        diffuse = vertexLighting.x;
        specular = vertexLighting.y;
    }

    vec3 albedo = texture(sampler2D(albedoTexture, textureSampler), texcoord).rgb * frame.materialColor.rgb;
    vec3 color = frame.ambientColor.rgb * albedo
        + aboveHorizon * frame.lightColor.rgb * (albedo * diffuse + frame.specularColor.rgb * specular);
    outColor = vec4(color, 1.0);
#ifdef AUX_TARGETS
    outNormal = vec4(N, 1.0);
    outPosition = vec4(objectPosition, 1.0);
#endif
}
