#version 450
// Normal mapping, fragment stage: Blinn-Phong in view space with one directional light.
//
// When useNormalTexture is set, the normal map (sampled as UNORM, never sRGB) is mapped from [0,1]
// to [-1,1] and N = normalize(mTbn * n) replaces the vertex normal in all the lighting.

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
    float padding;
} frame;

// naga does not take combined image samplers: one sampler, two textures.
layout(set = 0, binding = 1) uniform sampler textureSampler;
layout(set = 0, binding = 2) uniform texture2D albedoTexture;   // sRGB view: decoded to linear
layout(set = 0, binding = 3) uniform texture2D normalTexture;   // UNORM view: raw [0,1]

layout(location = 0) in vec3 viewPosition;
layout(location = 1) in vec2 texcoord;
layout(location = 2) in vec3 mTbnTangent;
layout(location = 3) in vec3 mTbnBitangent;
layout(location = 4) in vec3 mTbnNormal;

layout(location = 0) out vec4 outColor;

void main() {
    mat3 mTbn = mat3(mTbnTangent, mTbnBitangent, mTbnNormal);
    vec3 vertexNormal = normalize(mTbnNormal);
    vec3 N = vertexNormal;
    if (frame.useNormalTexture != 0u) {
        vec3 n = texture(sampler2D(normalTexture, textureSampler), texcoord).xyz * 2.0 - 1.0;
        n.y *= frame.normalYSign;
        N = normalize(mTbn * n);
    }

    vec3 L = normalize(frame.lightDirection.xyz);
    vec3 V = normalize(-viewPosition);
    vec3 H = normalize(L + V);
    // A map may tilt N towards a light that is below the surface's own horizon: such a light
    // must not shine (failure-modes.md, grazing light).
    float aboveHorizon = step(0.0, dot(vertexNormal, L));
    float diffuse = max(dot(N, L), 0.0);
    float specular = diffuse > 0.0 ? pow(max(dot(N, H), 0.0), frame.specularColor.w) : 0.0;

    vec3 albedo = texture(sampler2D(albedoTexture, textureSampler), texcoord).rgb * frame.materialColor.rgb;
    vec3 color = frame.ambientColor.rgb * albedo
        + aboveHorizon * frame.lightColor.rgb * (albedo * diffuse + frame.specularColor.rgb * specular);
    outColor = vec4(color, 1.0);
}
