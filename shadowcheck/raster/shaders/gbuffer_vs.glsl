#version 450 core
// Camera G-buffer pass: world position, flat geometric normal, shape id.
uniform mat4 u_view_proj;  // camera.gl_projection_matrix @ camera.gl_view_matrix, composed in float64

in vec3 in_position;
in vec3 in_normal;
in int in_shape;

out vec3 v_position;
flat out vec3 v_normal;
flat out int v_shape;
#pragma include "cutout_vertex.glsl"

void main() {
    pass_cutout();
    v_position = in_position;
    v_normal = in_normal;
    v_shape = in_shape;
    gl_Position = u_view_proj * vec4(in_position, 1.0);
}
