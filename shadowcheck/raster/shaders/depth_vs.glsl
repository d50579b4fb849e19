#version 450 core
// Shadow pass: depth from the light (polygon offset applied by GL), shape id of the caster.
uniform mat4 u_view_proj;  // light proj @ light view, composed in float64
uniform vec4 u_clip;       // scene-frame plane: casters with dot(u_clip, (p, 1)) < 0 are clipped
                           // (GL_CLIP_DISTANCE0; (0, 0, 0, 1) keeps everything)

in vec3 in_position;
in int in_shape;
flat out int v_shape;
#pragma include "cutout_vertex.glsl"

void main() {
    v_shape = in_shape;
    pass_cutout();
    gl_Position = u_view_proj * vec4(in_position, 1.0);
    gl_ClipDistance[0] = dot(u_clip, vec4(in_position, 1.0));
}
