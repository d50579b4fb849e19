#version 450 core
// Shadow-volume counting pass (shadowcheck/raster/techniques/volumes.py): one face of a
// volume per triangle; corners at infinity have w = 0 (drawn with GL_DEPTH_CLAMP, so no
// near or far plane clips them).
uniform mat4 u_view_proj;  // camera.gl_projection_matrix @ camera.gl_view_matrix, as the G-buffer's

in vec4 in_corner;
in vec3 in_normal;  // the face's unit outward normal (0 at infinity)
in vec3 in_point;   // a point of its plane
in vec2 in_face;    // (reach: largest |coordinate| of its finite corners, -1 at infinity; contribution)

flat out vec3 v_normal;
flat out vec3 v_point;
flat out vec2 v_face;

void main() {
    v_normal = in_normal;
    v_point = in_point;
    v_face = in_face;
    gl_Position = u_view_proj * in_corner;
}
