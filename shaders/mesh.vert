#version 450
// Normal mapping, vertex stage: the lesson's tangent-space matrix mTbn, built in view space.
//
// naga rejects a mat3 varying, so mTbn travels as its three columns (tangent, bitangent, normal)
// and the fragment shader rebuilds it. Built twice by build.rs: plain, and with AUX_TARGETS
// (object position passed on for the float normal target the study reads).

layout(set = 0, binding = 0) uniform FrameUniforms {
    mat4 modelViewProjection;
    mat4 modelView;
    mat4 normalMatrix;      // inverse transpose of modelView: keeps normals perpendicular under scale
    vec4 lightDirection;    // view space, towards the light
    vec4 lightColor;
    vec4 ambientColor;
    vec4 materialColor;
    vec4 specularColor;     // w = shininess exponent
    uint useNormalTexture;  // a uint: naga rejects bool in a uniform block
    float tangentSign;      // -1 when the model matrix mirrors (det < 0), else +1
    float normalYSign;      // +1: green is +V (OpenGL); -1: green is -V (DirectX)
    uint shadingMethod;     // 0 vertex (Gouraud), 1 fragment, 2 tangent, 3 derivative, 4-5 lesson
    uint twoChannelNormals; // 1: the map holds x, y only and z is rebuilt
    uint toksvig;           // 1: shorten the specular lobe by the mip-averaged normal's length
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

layout(location = 0) in vec3 vposition;
layout(location = 1) in vec3 vnormal;
layout(location = 2) in vec2 vtexcoord;
layout(location = 3) in vec4 vtangent;   // xyz = MikkTSpace tangent, w = handedness (+1 or -1)

layout(location = 0) out vec3 viewPosition;
layout(location = 1) out vec2 texcoord;
layout(location = 2) out vec3 mTbnTangent;
layout(location = 3) out vec3 mTbnBitangent;
layout(location = 4) out vec3 mTbnNormal;
layout(location = 5) out vec2 vertexLighting;   // Gouraud: (diffuse, specular) at the vertex
#ifdef AUX_TARGETS
layout(location = 6) out vec3 objectPosition;
#endif

void main() {
    vec3 normal = normalize(mat3(frame.normalMatrix) * vnormal);
    // A tangent is a direction: w = 0 keeps the translation out, and it follows the surface, so it
    // takes the model-view itself (not the inverse transpose, which is for normals).
    vec3 tangent = normalize((frame.modelView * vec4(vtangent.xyz, 0.0)).xyz);
    // MikkTSpace: bitangent = sign * cross(N, T); a mirroring model matrix flips the sign once more.
    vec3 bitangent = (vtangent.w * frame.tangentSign) * cross(normal, tangent);

    if (METHOD >= METHOD_LESSON) {
        // The lesson: the tangent through the normal's matrix with w = 1, no handedness sign.
        mat4 mNormal = METHOD == METHOD_LESSON ? frame.normalMatrix : frame.modelView;
        normal = normalize((mNormal * vec4(vnormal, 0.0)).xyz);
        tangent = normalize((mNormal * vec4(vtangent.xyz, 1.0)).xyz);
        bitangent = cross(normal, tangent);
    }
    mTbnTangent = tangent;
    mTbnBitangent = bitangent;
    mTbnNormal = normal;
    viewPosition = (frame.modelView * vec4(vposition, 1.0)).xyz;
    // OBJ texture coordinates have v = 0 at the bottom of the image; Vulkan samples row 0
    // (the top of the file) at v = 0. Flip for sampling only: the tangent frame was generated
    // from the unflipped coordinates, so +V stays "up in the image", as the map was baked.
    texcoord = vec2(vtexcoord.x, 1.0 - vtexcoord.y);

    vertexLighting = vec2(0.0);
    if (METHOD == METHOD_VERTEX) {
        vec3 L = normalize(frame.lightDirection.xyz);
        vec3 H = normalize(L + normalize(-viewPosition));
        float diffuse = max(dot(normal, L), 0.0);
        float specular = diffuse > 0.0 ? pow(max(dot(normal, H), 0.0), frame.specularColor.w) : 0.0;
        vertexLighting = vec2(diffuse, specular);
    }
#ifdef AUX_TARGETS
    objectPosition = vposition;
#endif
    gl_Position = frame.modelViewProjection * vec4(vposition, 1.0);
}
