#version 450 core
// Shadow-volume counting pass (shadowcheck/raster/techniques/volumes.py): one face of a
// volume per triangle, its corners already in the camera's clip space (projected and clipped
// to the view's side planes in float64: volumes/geometry.py clip_to_view); drawn with
// GL_DEPTH_CLAMP, so no near or far plane clips them.

in vec4 in_corner;  // clip coordinates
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
    gl_Position = in_corner;
}
