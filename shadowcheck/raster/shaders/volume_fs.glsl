#version 450 core
// Shadow-volume counting pass: z-fail (Carmack's reverse) on the receivers of the camera
// G-buffer. A face adds its contribution (+weight when its outside turns away from the eye,
// -weight when it faces the eye) where it lies behind the receiver: the receiver is on the
// eye's side of the face's plane, or on the plane (within u_tie x its reach: a receiver on a
// cap's own triangle is in front of it, i.e. outside that volume), and a face at infinity
// is behind every receiver. Additive blending sums the
// counts (R), every fragment drawn (G: fill) and the counted ones (B: stencil updates).
uniform sampler2D u_position;  // the G-buffer's positions, w = 1 where covered
uniform float u_tie;           // TIE_ULPS float32 half-ulps (shadowcheck/volumes/geometry.py)

flat in vec3 v_normal;
flat in vec3 v_point;
flat in vec2 v_face;

layout(location = 0) out vec4 o_count;

void main() {
    vec4 pos = texelFetch(u_position, ivec2(gl_FragCoord.xy), 0);
    float counted = 0.0;
    if (pos.w > 0.5) {
        if (v_face.x < 0.0) {
            counted = 1.0;
        } else {
            float s = dot(v_normal, pos.xyz - v_point);
            vec3 ap = abs(pos.xyz);
            float tol = u_tie * max(v_face.x, max(ap.x, max(ap.y, ap.z)));
            counted = (-sign(v_face.y) * s >= -tol) ? 1.0 : 0.0;  // the eye's side is opposite the contribution's sign
        }
    }
    // the sign from the rasterizer's own facing (volumes/geometry.py clip_to_view winds every
    // triangle front-facing exactly where its contribution is negative): consistent under the
    // rounding of the corners, which can flip a sliver
    float signed_weight = gl_FrontFacing ? -abs(v_face.y) : abs(v_face.y);
    o_count = vec4(counted * signed_weight, 1.0, counted, 0.0);
}
