#version 450 core
// Camera G-buffer pass: world position, flat geometric normal, shape id.
uniform mat4 u_view_proj;  // camera.gl_projection_matrix @ camera.gl_view_matrix, composed in float64

in vec3 in_position;
in vec3 in_normal;
in int in_shape;

out vec3 v_position;
flat out vec3 v_normal;
flat out int v_shape;
#ifdef CUTOUT
in vec2 in_uv;       // the cut-out's texture coordinate (raster/cutouts.py)
in int in_cut;       // its slot, -1: opaque
out vec2 v_uv;
flat out int v_cut;
#endif

void main() {
#ifdef CUTOUT
    v_uv = in_uv;
    v_cut = in_cut;
#endif
    v_position = in_position;
    v_normal = in_normal;
    v_shape = in_shape;
    gl_Position = u_view_proj * vec4(in_position, 1.0);
}
