#version 450 core
flat in int v_shape;
layout(location = 0) out int o_shape;  // shape id + 1 (0 = empty texel)

void main() {
    o_shape = v_shape + 1;
}
