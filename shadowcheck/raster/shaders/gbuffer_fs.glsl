#version 450 core
in vec3 v_position;
flat in vec3 v_normal;
flat in int v_shape;

layout(location = 0) out vec4 o_position;  // xyz scene frame, w = 1 where covered
layout(location = 1) out vec4 o_normal;    // raw triangle normal (turned to the viewer in numpy)
layout(location = 2) out int o_shape;      // shape id + 1 (0 = background)

void main() {
    o_position = vec4(v_position, 1.0);
    o_normal = vec4(v_normal, 0.0);
    o_shape = v_shape + 1;
}
