#version 450 core
#pragma include "cutout.glsl"
in vec3 v_position;
flat in vec3 v_normal;
flat in int v_shape;
#ifdef CUTOUT
in vec2 v_uv;
flat in int v_cut;
#endif

layout(location = 0) out vec4 o_position;  // xyz scene frame, w = 1 where covered
layout(location = 1) out vec4 o_normal;    // raw triangle normal (turned to the viewer in numpy)
layout(location = 2) out int o_shape;      // shape id + 1 (0 = background)

void main() {
#ifdef CUTOUT
    if (cut_out(v_cut, v_uv)) discard;  // the camera sees through a hole
#endif
    o_position = vec4(v_position, 1.0);
    o_normal = vec4(v_normal, 0.0);
    o_shape = v_shape + 1;
}
