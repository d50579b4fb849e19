#version 450 core
// Screen-space ambient occlusion, one full-screen pass in the camera's view.
// Variants (injected #defines): METHOD_CRYTEK | METHOD_HEMISPHERE (with KERNEL_SIZE)
// | METHOD_GTAO (with GTAO_SLICES, GTAO_STEPS); ORTHO for orthographic views.
// Inputs are the G-buffer in *rigid* view space (scene units, GL eye frame:
// x right, y up, looking along -z), row 0 = GL bottom (uploaded by ssao.py).

uniform sampler2D u_position;   // xyz view-space position, w = 1 where covered
uniform sampler2D u_normal;     // xyz view-space unit normal, turned towards the viewer,
                                // w = dot(normal, position) (the texel's plane); 0 on background
uniform mat4 u_proj;            // rigid view space -> clip
uniform mat4 u_inv_proj;        // its inverse
uniform vec2 u_size;            // viewport in pixels (W, H)
uniform float u_radius;         // R, scene units (the truth's radius)
uniform float u_bias;           // scene units
uniform vec3 u_noise[16];       // 4 x 4 tiled per-pixel rotations / jitter
#if defined(METHOD_CRYTEK) || defined(METHOD_HEMISPHERE)
uniform vec3 u_kernel[KERNEL_SIZE];  // offsets in the unit ball (crytek) or unit hemisphere around +z
#endif

layout(location = 0) out float o_ao;

const float PI = 3.14159265358979;

// Pixel coordinates (GL: origin bottom-left, pixel centres at +0.5) of a view-space point.
vec2 to_pixel(vec3 p) {
    vec4 c = u_proj * vec4(p, 1.0);
    return (c.xy / c.w * 0.5 + 0.5) * u_size;
}

// G-buffer texel under a pixel coordinate; w = 0 when off screen or background.
vec4 fetch(vec2 px) {
    if (px.x < 0.0 || px.y < 0.0 || px.x >= u_size.x || px.y >= u_size.y) return vec4(0.0);
    return texelFetch(u_position, ivec2(px), 0);
}

// GTAO taps: the surface point seen at an exact (sub-pixel) position px, taken as the
// view ray through px met with the plane of the texel under it (u_normal: normal and
// n.p, one fetch). Exact on planes, and it keeps taps on the slice (a texel centre is
// up to half a pixel off the slice line, which on grazing planes reads as false
// occlusion). Where the ray grazes that plane the texel centre itself is used.
const float MIN_TAP_COS = 0.05;
vec4 surface_at(vec2 px) {
    if (px.x < 0.0 || px.y < 0.0 || px.x >= u_size.x || px.y >= u_size.y) return vec4(0.0);
    vec4 pl = texelFetch(u_normal, ivec2(px), 0);
    if (pl.xyz == vec3(0.0)) return vec4(0.0);
    vec2 ndc = px / u_size * 2.0 - 1.0;
#ifdef ORTHO
    vec3 o = (u_inv_proj * vec4(ndc, -1.0, 1.0)).xyz;  // affine projection: w = 1
    vec3 dir = vec3(0.0, 0.0, -1.0);
#else
    vec3 o = vec3(0.0);  // the eye
    vec3 dir = (u_inv_proj * vec4(ndc, 1.0, 1.0)).xyz;  // a point of the ray times w > 0: scale is free
#endif
    float den = dot(dir, pl.xyz);
    if (abs(den) < MIN_TAP_COS * length(dir)) return texelFetch(u_position, ivec2(px), 0);
    return vec4(o + dir * ((pl.w - dot(o, pl.xyz)) / den), 1.0);
}

vec3 noise_at(ivec2 pixel) {
    return u_noise[(pixel.x & 3) + 4 * (pixel.y & 3)];
}

#if defined(METHOD_CRYTEK)
// Mittring 2007: points in a sphere of radius R around p, compared with the depth
// buffer only (a point is occluded when the stored surface is in front of it),
// with a range check against distant occluders. An open plane hides half the
// sphere, so the visible fraction is rescaled by 2 (open plane -> 1).
float ambient_occlusion(vec3 p, vec3 n, ivec2 pixel) {
    vec3 r = normalize(noise_at(pixel));
    float occluded = 0.0;
    for (int i = 0; i < KERNEL_SIZE; ++i) {
        vec3 s = p + reflect(u_kernel[i], r) * u_radius;
        vec4 q = fetch(to_pixel(s));
        if (q.w == 0.0) continue;
        bool in_range = abs(p.z - q.z) < u_radius;
        if (in_range && q.z >= s.z + u_bias) occluded += 1.0;
    }
    float visible = 1.0 - occluded / float(KERNEL_SIZE);
    return clamp(2.0 * visible, 0.0, 1.0);
}
#elif defined(METHOD_HEMISPHERE)
// Normal-oriented hemisphere kernel (Chapman / LearnOpenGL style): points in the
// hemisphere of radius R above the surface, randomly rotated about n per pixel,
// occluded when the stored depth is in front by more than the bias; smooth range check.
float ambient_occlusion(vec3 p, vec3 n, ivec2 pixel) {
    vec3 r = noise_at(pixel);
    vec3 t = r - n * dot(r, n);
    if (dot(t, t) < 1e-8) t = abs(n.x) < 0.9 ? vec3(1.0, 0.0, 0.0) - n * n.x : vec3(0.0, 1.0, 0.0) - n * n.y;
    t = normalize(t);
    mat3 tbn = mat3(t, cross(n, t), n);
    float occluded = 0.0;
    for (int i = 0; i < KERNEL_SIZE; ++i) {
        vec3 s = p + tbn * u_kernel[i] * u_radius;
        vec4 q = fetch(to_pixel(s));
        if (q.w == 0.0) continue;
        float range = smoothstep(0.0, 1.0, u_radius / max(abs(p.z - q.z), 1e-12));
        if (q.z >= s.z + u_bias) occluded += range;
    }
    return 1.0 - occluded / float(KERNEL_SIZE);
}
#elif defined(METHOD_GTAO)
// Ground-truth AO (Jimenez et al. 2016, as in XeGTAO): per slice (a screen
// direction), the highest horizon within R on either side, then the exact
// cosine-weighted integral of the visible arc about the normal projected into the
// slice, weighted by the projected normal's length. No falloff: taps farther than
// R do not raise the horizon (V_R). The bias lifts p along n before the search.
// With few slices the plain slice average of the paper does not reach 1 on an open
// surface (it is 1 only averaged over all directions), so the sum is divided by the
// same sum for an unoccluded hemisphere (a ratio estimator with the same limit).
float ambient_occlusion(vec3 p, vec3 n, ivec2 pixel) {
    vec3 noise = noise_at(pixel);
#ifdef ORTHO
    vec3 v = vec3(0.0, 0.0, 1.0);
#else
    vec3 v = normalize(-p);
#endif
    vec3 pb = p + n * u_bias;
    vec2 c = to_pixel(p);
    float r_px = 0.5 * (length(to_pixel(p + vec3(u_radius, 0.0, 0.0)) - c) +
                        length(to_pixel(p + vec3(0.0, u_radius, 0.0)) - c));
    float visibility = 0.0;
    float unoccluded = 0.0;
    for (int s = 0; s < GTAO_SLICES; ++s) {
        float phi = (float(s) + noise.x) * PI / float(GTAO_SLICES);
        vec2 omega = vec2(cos(phi), sin(phi));
        vec3 dir = vec3(omega, 0.0);
        vec3 ortho_dir = dir - dot(dir, v) * v;
        vec3 axis = normalize(cross(ortho_dir, v));
        vec3 pn = n - axis * dot(n, axis);
        float pn_len = length(pn);
        if (pn_len < 1e-6) continue;
        float sgn = dot(ortho_dir, pn) >= 0.0 ? 1.0 : -1.0;
        float cos_n = clamp(dot(pn, v) / pn_len, 0.0, 1.0);
        float nang = sgn * acos(cos_n);
        float hc0 = cos(nang + 0.5 * PI);  // lowest horizons: the tangent plane
        float hc1 = cos(nang - 0.5 * PI);
        for (int j = 0; j < GTAO_STEPS; ++j) {
            float t = (float(j) + noise.y) / float(GTAO_STEPS);
            float off = max(t * t * r_px, float(j) + 1.0);  // at least one new pixel per step
            if (off > r_px + 1.0) break;
            vec2 o = omega * off;
            vec4 q0 = surface_at(c + o);
            vec4 q1 = surface_at(c - o);
            if (q0.w != 0.0) {
                vec3 d = q0.xyz - pb;
                float l = length(d);
                if (l < u_radius && l > 0.0) hc0 = max(hc0, dot(d, v) / l);
            }
            if (q1.w != 0.0) {
                vec3 d = q1.xyz - pb;
                float l = length(d);
                if (l < u_radius && l > 0.0) hc1 = max(hc1, dot(d, v) / l);
            }
        }
        float h0 = -acos(clamp(hc1, -1.0, 1.0));  // the -omega side
        float h1 = acos(clamp(hc0, -1.0, 1.0));   // the +omega side
        h0 = nang + max(h0 - nang, -0.5 * PI);
        h1 = nang + min(h1 - nang, 0.5 * PI);
        float sin_n = sin(nang);
        float a0 = 0.25 * (cos_n + 2.0 * h0 * sin_n - cos(2.0 * h0 - nang));
        float a1 = 0.25 * (cos_n + 2.0 * h1 * sin_n - cos(2.0 * h1 - nang));
        visibility += pn_len * (a0 + a1);
        unoccluded += pn_len * (cos_n + nang * sin_n);  // the same integral with h = n -+ pi/2
    }
    return unoccluded > 0.0 ? clamp(visibility / unoccluded, 0.0, 1.0) : 1.0;
}
#endif

void main() {
    ivec2 pixel = ivec2(gl_FragCoord.xy);
    vec4 pw = texelFetch(u_position, pixel, 0);
    if (pw.w == 0.0) { o_ao = 1.0; return; }
    vec3 n = normalize(texelFetch(u_normal, pixel, 0).xyz);
    o_ao = ambient_occlusion(pw.xyz, n, pixel);
}
