// Alpha test of cut-out surfaces (variant CUTOUT; shadowcheck/raster/cutouts.py lays the tables out).
// Float32 twin of model.scene.Cutout.opacity_at / cut_at: to_uv, then nearest (the texel holding
// uv * size) or bilinear (texel centres at (j + 0.5) / W, the four neighbours of uv * size - 0.5),
// each integer index wrapped (0 repeat, 1 mirror, 2 clamp); texelFetch only (no GL filtering).
#ifdef CUTOUT
uniform isampler2D u_cut_int;    // per slot: (data offset, width (0: constant), height, wrap + 4 * filter)
uniform sampler2D u_cut_float;   // per slot, 3 texels: (cutoff, constant opacity), to_uv row 0, to_uv row 1
uniform sampler2D u_cut_data;    // every opacity table, row-major, CUT_DATA_WIDTH texels per row
const int CUT_DATA_WIDTH = 4096;

int cut_mod(int i, int n) {  // i mod n in [0, n) for negative i too (GLSL's % is undefined there)
    int r = i - n * int(floor(float(i) / float(n)));
    if (r < 0) r += n;
    if (r >= n) r -= n;
    return r;
}

int cut_wrap(int i, int n, int mode) {
    if (mode == 2) return clamp(i, 0, n - 1);
    if (mode == 0) return cut_mod(i, n);
    int m = cut_mod(i, 2 * n);
    return m >= n ? 2 * n - 1 - m : m;
}

float cut_texel(int offset, int w, int i, int j) {
    int k = offset + i * w + j;
    return texelFetch(u_cut_data, ivec2(k % CUT_DATA_WIDTH, k / CUT_DATA_WIDTH), 0).r;
}

bool cut_out(int slot, vec2 uv) {
    if (slot < 0) return false;
    ivec4 ip = texelFetch(u_cut_int, ivec2(0, slot), 0);
    vec4 c = texelFetch(u_cut_float, ivec2(0, slot), 0);
    if (ip.y == 0) return c.y < c.x;
    vec4 r0 = texelFetch(u_cut_float, ivec2(1, slot), 0);
    vec4 r1 = texelFetch(u_cut_float, ivec2(2, slot), 0);
    float u = r0.x * uv.x + r0.y * uv.y + r0.z;
    float v = r1.x * uv.x + r1.y * uv.y + r1.z;
    int w = ip.y, h = ip.z, wrap = ip.w % 4;
    float value;
    if (ip.w / 4 == 1) {
        value = cut_texel(ip.x, w, cut_wrap(int(floor(v * float(h))), h, wrap), cut_wrap(int(floor(u * float(w))), w, wrap));
    } else {
        float x = u * float(w) - 0.5, y = v * float(h) - 0.5;
        float x0 = floor(x), y0 = floor(y);
        float fx = x - x0, fy = y - y0;
        int j0 = cut_wrap(int(x0), w, wrap), j1 = cut_wrap(int(x0) + 1, w, wrap);
        int i0 = cut_wrap(int(y0), h, wrap), i1 = cut_wrap(int(y0) + 1, h, wrap);
        float top = (1.0 - fx) * cut_texel(ip.x, w, i0, j0) + fx * cut_texel(ip.x, w, i0, j1);
        float bottom = (1.0 - fx) * cut_texel(ip.x, w, i1, j0) + fx * cut_texel(ip.x, w, i1, j1);
        value = (1.0 - fy) * top + fy * bottom;
    }
    return value < c.x;
}
#endif
