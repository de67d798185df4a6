#version 450
// The environment behind the model (EnvironmentLight::background): one triangle over the
// whole frame, drawn before the meshes with no depth test; the fragment stage looks each
// pixel's view ray up in the environment.

layout(location = 0) out vec2 clipPosition;

void main() {
    // Vertices 0, 1, 2 at (-1, -1), (3, -1), (-1, 3): the triangle covers the frame.
    vec2 p = vec2(float((gl_VertexIndex << 1) & 2), float(gl_VertexIndex & 2)) * 2.0 - 1.0;
    clipPosition = p;
    gl_Position = vec4(p, 1.0, 1.0);
}
