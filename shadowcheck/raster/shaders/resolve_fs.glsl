#version 450 core
// Resolve pass in the camera's view: per pixel, light state and shadow-map visibility.
// Variants (injected #defines, never copies of this file):
// - the light kind's: LIGHT_SPOT | LIGHT_DIRECTIONAL | LIGHT_POINT | LIGHT_PROJECTOR (shadowcheck/lights/*.py `define`);
// - the maps': MAP_COUNT (1, 6 cube faces in a 3 x 2 atlas, or 1..8 cascades), CASCADES
//   (directional: the map is picked by the receiver's view-axis depth against u_splits),
//   CASCADE_BLEND (blend bands between cascades: dithered, or two passes mixed linearly);
// - the technique's (shadowcheck/raster/techniques/*.py `defines`): FILTER_PCF with PCF_SIZE,
//   RECEIVER_PLANE (per-tap reference depth on the receiver's plane); none: one hard compare;
//   the soft ones (FILTER_PCF_LIGHT, FILTER_PCSS, FILTER_VSM, FILTER_EVSM, FILTER_MSM) with
//   SOFT_RESOLVE and their own (soft.glsl).
#pragma include "common.glsl"

uniform sampler2D u_position;     // xyz scene frame, w = 1 where covered (row 0 = GL bottom)
uniform sampler2D u_normal;       // unit normal turned towards the viewer
uniform sampler2DShadow u_shadow; // depth atlas with compare (<=), NEAREST (hard) or LINEAR (pcf)
uniform sampler2D u_depth;        // the same depth atlas without compare
uniform isampler2D u_shape;       // caster shape id + 1 per texel

uniform mat4 u_T[MAP_COUNT];      // texture matrices (BIAS @ P @ V)
uniform vec2 u_tile[MAP_COUNT];   // texel offset of each map in the atlas
uniform float u_res;              // texels per map side
uniform vec2 u_atlas;             // atlas size in texels
uniform vec3 u_light_pos;
uniform vec3 u_light_dir;         // direction the light travels (spot axis, directional)
uniform float u_cos_cutoff;
#ifdef LIGHT_PROJECTOR
uniform mat3 u_light_local;       // scene frame -> the projector's local frame (to_world's inverse; +z the axis)
uniform vec2 u_frustum_tan;       // tangents of its half-angles along local x, y (lights/projector.py)
#endif
uniform float u_bias_world;       // scene units along the light ray
uniform float u_bias_normal;      // texels at the receiver, times sin(angle(n, l))
#ifdef CASCADES
uniform float u_splits[MAP_COUNT + 1];  // view-axis depths: cascade i serves [splits[i], splits[i + 1])
uniform vec3 u_eye;
uniform vec3 u_forward;               // unit view axis: depth = dot(p - eye, forward)
#endif
#ifdef CASCADE_BLEND
// Blend bands (shadowmaps.cascades.blend_weight): the last u_blend of cascade k's depth range
// before its far split also belongs to cascade k + 1, which serves a pixel there when the
// band's weight t exceeds the threshold: u_blend_fixed when >= 0 (the linear mode's two passes),
// else the pixel's 4 x 4 ordered-dither value (twin: cascades.dither_threshold).
uniform float u_blend;
uniform float u_blend_fixed;
const float BAYER4[16] = float[16](0.0, 8.0, 2.0, 10.0, 12.0, 4.0, 14.0, 6.0, 3.0, 11.0, 1.0, 9.0, 15.0, 7.0, 13.0, 5.0);
#endif
ivec2 g_px;  // this fragment's pixel (set first thing in main)

layout(location = 0) out vec4 o_main;  // visibility, texel.x, texel.y, occluder depth
layout(location = 1) out ivec4 o_ids;  // state, occluder shape + 1, map index + 1, 0

// Which map serves p. Twin: shadowmaps.methods.MapSet.index_of (cube_face_of, cascade_of).
int map_of(vec3 p) {
#if defined(LIGHT_POINT)
    return cube_face(p - u_light_pos);
#elif defined(CASCADES)
    float z = dot(p - u_eye, u_forward);
    int k = 0;
    for (int i = 1; i < MAP_COUNT; ++i) {
        if (z >= u_splits[i]) k = i;
    }
#ifdef CASCADE_BLEND
    if (k + 1 < MAP_COUNT) {
        float width = u_blend * (u_splits[k + 1] - u_splits[k]);
        float t = clamp((z - (u_splits[k + 1] - width)) / width, 0.0, 1.0);
        float th = u_blend_fixed >= 0.0 ? u_blend_fixed : (BAYER4[(g_px.y & 3) * 4 + (g_px.x & 3)] + 0.5) / 16.0;
        if (t > th) k += 1;
    }
#endif
    return k;
#else
    return 0;
#endif
}

// The direction the light travels at p. Twin: LightKind.travel_directions (shadowcheck/lights).
vec3 light_dir_at(vec3 p) {
#ifdef LIGHT_DIRECTIONAL
    return u_light_dir;
#else
    return normalize(p - u_light_pos);
#endif
}

// The soft techniques' helpers and uniforms (FILTER_PCF_LIGHT, FILTER_PCSS, FILTER_VSM, FILTER_EVSM,
// FILTER_MSM define SOFT_RESOLVE; shadowcheck/raster/techniques/soft.py).
#pragma include "soft.glsl"

void main() {
    ivec2 px = ivec2(gl_FragCoord.xy);
    g_px = px;
    vec4 pos = texelFetch(u_position, px, 0);
    o_main = vec4(0.0);
    o_ids = ivec4(BACKGROUND, 0, 0, 0);
    if (pos.w < 0.5) return;

    vec3 p = pos.xyz;
    vec3 n = texelFetch(u_normal, px, 0).xyz;
    vec3 d = light_dir_at(p);
    float cos_nl = dot(n, -d);
    if (cos_nl <= 0.0) { o_ids.x = FACING_AWAY; return; }
#ifdef LIGHT_SPOT
    if (dot(d, u_light_dir) < u_cos_cutoff) { o_ids.x = OUTSIDE; return; }
#endif
#ifdef LIGHT_PROJECTOR
    // the closed pyramid (twin: lights.projector.in_frustum)
    vec3 lp = u_light_local * d;
    if (!(lp.z > 0.0 && abs(lp.x) <= u_frustum_tan.x * lp.z && abs(lp.y) <= u_frustum_tan.y * lp.z)) { o_ids.x = OUTSIDE; return; }
#endif
    int k = map_of(p);
#ifdef LIGHT_DIRECTIONAL
    vec3 mp = map_coords(u_T[k], p);
    if (any(lessThan(mp, vec3(0.0))) || any(greaterThan(mp, vec3(1.0)))) { o_ids.x = OUTSIDE; return; }
#endif

    // Normal offset: move the lookup along n by bias_normal texels (at p) * sin(angle(n, l)).
    float sin_nl = sqrt(max(0.0, 1.0 - cos_nl * cos_nl));
    vec3 q = p + n * (u_bias_normal * texel_world_size(u_T[k], u_res, p, d) * sin_nl);
    int kq = map_of(q);
    vec3 m = map_coords(u_T[kq], q);
    // World bias: subtract bias_world scene units along the light ray, in depth units at q.
    float ref = m.z - u_bias_world * depth_derivative(u_T[kq], q, light_dir_at(q));
    vec2 texel = m.xy * u_res;

    ivec2 ti = clamp(ivec2(floor(texel)), ivec2(0), ivec2(int(u_res) - 1));
    ivec2 ta = ti + ivec2(u_tile[kq]);
    float occluder = texelFetch(u_depth, ta, 0).r;
    int shape = texelFetch(u_shape, ta, 0).r;

    float vis;
#ifdef FILTER_PCF
    vis = 0.0;
    const float h = 0.5 * float(PCF_SIZE - 1);
#ifdef RECEIVER_PLANE
    vec2 grad = plane_depth_gradient(u_T[kq], u_res, q, n);
#endif
    for (int j = 0; j < PCF_SIZE; ++j) {
        for (int i = 0; i < PCF_SIZE; ++i) {
            // Taps one texel apart, each a bilinear hardware compare, clamped into the map's tile.
            vec2 t = clamp(texel + vec2(float(i) - h, float(j) - h), vec2(0.5), vec2(u_res - 0.5));
#ifdef RECEIVER_PLANE
            float tap_ref = ref + dot(grad, t - texel);
#else
            float tap_ref = ref;
#endif
            vis += texture(u_shadow, vec3((t + u_tile[kq]) / u_atlas, tap_ref));
        }
    }
    vis /= float(PCF_SIZE * PCF_SIZE);
#elif defined(FILTER_PCF_LIGHT)
    // A disk of fixed world diameter u_kernel_width at the receiver (a fixed penumbra width).
    {
        float tw = texel_world_size(u_T[kq], u_res, q, light_dir_at(q));
        float radius = min(0.5 * u_kernel_width / tw, u_max_radius);
        vis = disk_pcf(kq, texel, ref, receiver_gradient(kq, q, n), radius, pattern_rotation(px));
    }
#elif defined(FILTER_PCSS)
    // Fernando 2005: blocker search over the region a light of size W sees from the receiver
    // (blockers no nearer than u_search_near), penumbra w = W (dr - db) / db, PCF over a disk of
    // diameter w; no blocker: lit.
    {
        vec3 dq = light_dir_at(q);
        float tw = texel_world_size(u_T[kq], u_res, q, dq);
        float dr = light_metric(q, u_light_pos, u_light_dir);
        vec2 grad = receiver_gradient(kq, q, n);
        mat2 rot = pattern_rotation(px);
        float reach = penumbra_width(dr, u_search_near);  // the region's diameter at the receiver
        float search = min(0.5 * reach / tw, u_max_radius);
        vec2 blockers = find_blockers(kq, texel, ref, grad, search, rot);
        if (blockers.y == 0.0) {
            vis = 1.0;
        } else {
            float w = penumbra_width(dr, blockers.x / blockers.y);
            vis = disk_pcf(kq, texel, ref, grad, min(0.5 * w / tw, u_max_radius), rot);
        }
    }
#elif defined(FILTER_VSM)
    // Donnelly, Lauritzen 2006: Chebyshev's bound on the filtered (z, z^2).
    vis = chebyshev(moments_at(kq, texel).xy, moment_depth(q), u_min_variance, u_bleed);
#elif defined(FILTER_EVSM)
    // Exponential VSM: Chebyshev on exp(c+ x) (and -exp(-c- x) with EVSM_NEGATIVE), the lower bound
    // wins; the minimum variance is the depth's, carried through each warp's slope at the filtered mean.
    {
        vec4 mom = moments_at(kq, texel);
        float z = moment_depth(q);
        vec2 w = evsm_warp(z, u_evsm);
        vec2 slope = 2.0 * u_evsm * abs(vec2(mom.x, mom.z));  // the warps' slopes at the casters' mean
        vis = chebyshev(mom.xy, w.x, u_min_variance * slope.x * slope.x, u_bleed);
#ifdef EVSM_NEGATIVE
        vis = min(vis, chebyshev(mom.zw, w.y, u_min_variance * slope.y * slope.y, u_bleed));
#endif
    }
#elif defined(FILTER_MSM)
    // Moment shadow maps, Hamburger 4MSM with moment bias alpha (MSM_QUANTIZED: 16-bit storage).
    {
        vec4 mom = moments_at(kq, texel);
#ifdef MSM_QUANTIZED
        mom = msm_dequantize(mom);
#endif
        vis = reduce_bleeding(msm_hamburger(mom, moment_depth(q), u_msm_alpha), u_bleed);
    }
#else
    // One nearest compare, at the centre of the texel that was fetched above.
    vis = texture(u_shadow, vec3((vec2(ta) + 0.5) / u_atlas, ref));
#endif
    o_main = vec4(vis, texel, occluder);
    o_ids = ivec4(vis >= 0.5 ? LIT : SHADOWED, shape, kq + 1, 0);
}
