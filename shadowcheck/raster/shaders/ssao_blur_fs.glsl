#version 450 core
// Depth-aware (bilateral) blur of the AO image, one separable direction per pass.
// weight = exp(-x^2 / (2 sigma_s^2)) * exp(-(dz / (sigma_d * |z|))^2 / 2), with
// x the tap offset in pixels (|x| <= u_half_width, sigma_s = (u_half_width + 1) / 2)
// and dz the view-space depth difference to the centre (relative to its depth).
// Background taps are skipped; the background keeps its value.

uniform sampler2D u_ao;
uniform sampler2D u_position;   // view-space xyz, w = coverage
uniform ivec2 u_dir;            // (1, 0) or (0, 1)
uniform int u_half_width;
uniform float u_depth_sigma;

layout(location = 0) out float o_ao;

void main() {
    ivec2 pixel = ivec2(gl_FragCoord.xy);
    ivec2 size = textureSize(u_ao, 0);
    vec4 pw = texelFetch(u_position, pixel, 0);
    float centre = texelFetch(u_ao, pixel, 0).r;
    if (pw.w == 0.0 || u_half_width == 0) { o_ao = centre; return; }
    float sigma_s = 0.5 * float(u_half_width + 1);
    float zscale = max(abs(pw.z) * u_depth_sigma, 1e-12);
    float sum = 0.0, wsum = 0.0;
    for (int i = -u_half_width; i <= u_half_width; ++i) {
        ivec2 q = pixel + u_dir * i;
        if (q.x < 0 || q.y < 0 || q.x >= size.x || q.y >= size.y) continue;
        vec4 qw = texelFetch(u_position, q, 0);
        if (qw.w == 0.0) continue;
        float dz = (qw.z - pw.z) / zscale;
        float w = exp(-0.5 * float(i * i) / (sigma_s * sigma_s) - 0.5 * dz * dz);
        sum += w * texelFetch(u_ao, q, 0).r;
        wsum += w;
    }
    o_ao = sum / wsum;
}
