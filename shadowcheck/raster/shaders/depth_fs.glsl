#version 450 core
#pragma include "cutout.glsl"
flat in int v_shape;
layout(location = 0) out int o_shape;  // shape id + 1 (0 = empty texel)
#ifdef CUTOUT
in vec2 v_uv;
flat in int v_cut;
#endif

void main() {
#ifdef CUTOUT
    if (cut_out(v_cut, v_uv)) discard;  // a hole casts no shadow
#endif
    o_shape = v_shape + 1;
}
