"""The passes and the float64 report that shadow-map techniques share.

`techniques.base.ShadowMapTechnique` composes them (a technique changes a pass by
overriding its hook; the shader variant of the resolve pass is the light kind's
#define, the map set's MAP_COUNT / CASCADES and the technique's own #defines):

Pass 'shadow' (`render_depth_atlas`): the scene's depth from the light into a depth
texture (moderngl's `depth_texture`: GL_DEPTH_COMPONENT24) with
glPolygonOffset(factor=bias_slope, units=bias_constant), and the caster's shape id
(+1) into an R32I attachment. Several maps (the six faces of a point light's cube,
cascades) share one atlas texture, one tile per map, each drawn with its own
viewport and scissor.

Pass 'resolve' (`render_resolve`): a full-screen pass in the camera's view that
reads the G-buffer (position, normal), decides the light state, projects the
(normal-offset) position with the map's texture matrix T = BIAS @ P @ V, and
compares with a `sampler2DShadow` whose filtering the technique names ('hard': one
NEAREST compare; 'pcf': N x N bilinear hardware compares one texel apart, averaged).

Bias semantics (all reported per pixel in `ShadowRaster.bias` by `shadow_report`,
depth units = GL window depth of the map, in [0, 1]):

- polygon offset (bias_slope = factor, bias_constant = units): GL adds
  o = factor * m + units * r to every *stored* caster depth, with m =
  max(|dz/dx|, |dz/dy|) of the caster polygon in window depth per map texel and r
  the implementation's resolvable depth step. The report evaluates m on the
  receiver's own plane (exact where a surface shadows itself, i.e. for acne) in
  float64 (`shadowmaps.frames.plane_depth_slope`), and r is *measured* once per
  context (`polygon_offset_unit`; llvmpipe's Z24: 2^-23, most GPUs: 2^-24).
- bias_normal: the lookup position is q = p + n * delta, delta = bias_normal *
  texel_world(p) * sin(angle(n, l)). q lies delta / cos(angle(n, l)) in front of the
  receiver's plane along the light ray through it (at p' = that ray's point on the
  plane), so its depth part is depth(p') - depth(q): bias_normal * texel *
  tan(angle) in scene units, the normal offset's well-known slope-scaled effect.
- bias_world: the compared depth is depth(q) - bias_world * depth_per_world(q).

So the compare is  stored(texel(q)) >= depth(p') - bias, with depth(p') the
receiver's own plane at the lookup texel (= depth(p) without normal offset) and
bias = o + (depth(p') - depth(q)) + bias_world * depth_per_world(q); bias_world
(the field) = bias / depth_per_world(p). A hard lookup on a lone plane is
therefore shadowed exactly where bias < dz/dtexel . (texel(q) - texel centre)
(tests/raster/test_techniques.py checks that per pixel for every kind).

receiver_plane (pcf only): each tap compares with the reference moved along the
receiver's own plane, ref + dot(dz/dtexel, tap offset) (Isidoro 2006); that is
not a bias and is not part of `bias`. snap_texels (directional only): the
orthographic fit's texel grid is aligned to light-space multiples of a quantized
texel size (`shadowmaps.ortho.snap_to_texels`).

Maps (`shadowmaps.methods.map_set`): a spot light one perspective map, a directional
light one orthographic fit or cascades, a point light six 90-degree cube faces
(`shadowmaps.cube.cube_light_spaces`) in a 3 x 2 atlas, each face storing its own GL
window depth (so polygon offset keeps its GL meaning), selected per pixel by the
major axis of q - light (`map_index` = face, GL order +X, -X, +Y, -Y, +Z, -Z); PCF
taps are clamped into the face's tile.

moderngl is imported inside the functions that draw (importing this module stays
cheap; see shadowcheck/raster/__init__.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from shadowcheck.errors import InputError
from shadowcheck.lights import light_kind
from shadowcheck.model.buffers import LIT, SHADOWED, GBuffer, ShadowRaster
from shadowcheck.model.options import MAX_IMAGE_SIDE
from shadowcheck.model.scene import Light, View
from shadowcheck.raster.readback import read_texture, to_gl_rows
from shadowcheck.raster.uniforms import gl_matrix, set_array, set_uniform
from shadowcheck.shadowmaps.body import clip_planes
from shadowcheck.shadowmaps.cascades import blend_weight
from shadowcheck.shadowmaps.frames import LightSpace, depth_derivative, map_coords, plane_depth_slope, texel_world_size
from shadowcheck.shadowmaps.methods import MapSet

#: cos(angle(n, l)) is clamped at 1 / _MAX_SLOPE when the normal offset's depth is
#: reported (a receiver the light grazes would otherwise get an infinite bias).
_MAX_SLOPE = 1.0e3
#: glEnable target of the shadow pass's user clip plane (gl_ClipDistance[0]).
GL_CLIP_DISTANCE0 = 0x3000
#: A clip plane that keeps every caster.
_KEEP_ALL = (0.0, 0.0, 0.0, 1.0)

#: Polygon-offset units used to measure r (large, so the 24-bit quantisation of the
#: readback is negligible).
_CALIBRATION_UNITS = 1024.0


def polygon_offset_unit(gl) -> float:
    """r of glPolygonOffset for moderngl's depth textures on this context, measured:
    the stored-depth change of a screen-parallel quad per offset unit, rounded to the
    nearest power of two. Cached per context."""
    if "polygon_offset_r" in gl.cache:
        return gl.cache["polygon_offset_r"]
    import moderngl

    ctx = gl.ctx
    size = 8
    vs = "#version 450 core\nin vec2 in_xy; void main() { gl_Position = vec4(in_xy, 0.0, 1.0); }\n"
    fs = "#version 450 core\nlayout(location = 0) out int o; void main() { o = 1; }\n"
    depths = []
    with gl.scope() as own:
        prog = own(ctx.program(vertex_shader=vs, fragment_shader=fs))
        vbo = own(ctx.buffer(np.array([-1, -1, 3, -1, -1, 3], np.float32).tobytes()))
        vao = own(ctx.vertex_array(prog, [(vbo, "2f", "in_xy")]))
        dep = own(ctx.depth_texture((size, size)))
        ids = own(ctx.texture((size, size), 1, dtype="i4"))
        fbo = own(ctx.framebuffer([ids], dep))
        fbo.use()
        ctx.viewport = (0, 0, size, size)
        ctx.enable(moderngl.DEPTH_TEST)
        ctx.depth_func = "<"
        for units in (0.0, _CALIBRATION_UNITS):
            fbo.clear(depth=1.0)
            ctx.polygon_offset = (0.0, units)
            vao.render(moderngl.TRIANGLES)
            depths.append(float(np.median(read_texture(dep))))
        ctx.polygon_offset = (0.0, 0.0)
    r = (depths[1] - depths[0]) / _CALIBRATION_UNITS
    r = 2.0 ** round(math.log2(r)) if r > 0 else 2.0**-24
    gl.cache["polygon_offset_r"] = r
    return r


#: A triangle that crosses the light's clip volume with a corner farther outside than
#: this (|x|, |y| or |z| > CLIP_GUARD * w, or w <= 0) is clipped on the CPU in float64
#: before the shadow pass. GL clips in float32: for a triangle much larger than the
#: map's region (a 10 km ground quad under a strongly warped LiSPSM frustum) that
#: moves the clipped polygon's depth plane by several depth slopes, i.e. acne over the
#: whole plane. The float64 pieces lie on the same plane, so the stored surface (and
#: the polygon offset's slope) is the triangle's own.
CLIP_GUARD = 2.0


def clip_large_triangles(corners: np.ndarray, ids: np.ndarray, space: LightSpace, spheres=None):
    """(keep, (fan_corners, fan_ids)) for one map: keep is a bool mask of the scene
    triangles GL may draw as they are, fan_corners (M, 3, 3) float32 the float64
    clipped pieces of the others (against the map's clip volume and its clip plane),
    with their shape ids. (None, None) when no triangle needs it. spheres: optional
    (centres (N, 3), radii (N,)) bounding spheres of the triangles: only those that
    straddle a plane of the volume get the per-corner test."""
    m = space.view_proj
    planes = clip_planes(m)
    if space.clip_plane is not None:
        planes = np.concatenate([planes, np.asarray(space.clip_plane, np.float64)[None]])
    if len(corners) == 0:
        return None, None
    planes = planes / np.linalg.norm(planes[:, :3], axis=1, keepdims=True)
    cand = np.arange(len(corners))
    if spheres is not None:
        centres, radii = spheres
        dc = centres @ planes[:, :3].T + planes[:, 3]  # (N, P) signed distances
        straddle = ~np.any(dc < -radii[:, None], axis=1) & np.any(dc <= radii[:, None], axis=1)
        cand = np.nonzero(straddle)[0]
        if len(cand) == 0:
            return None, None
    tri = corners[cand]
    c = tri @ m[:, :3].T + m[:, 3]  # (K, 3, 4) clip coordinates
    d = tri @ planes[:, :3].T + planes[:, 3]  # (K, 3, P) signed plane distances (>= 0 inside)
    rejected = np.any(np.all(d < 0, axis=1), axis=1)  # wholly outside one plane: GL drops it
    crossing = ~rejected & np.any(d < 0, axis=(1, 2))
    w = c[..., 3]
    far_out = (w <= 0) | (np.max(np.abs(c[..., :3]), axis=-1) > CLIP_GUARD * w)
    large_k = crossing & np.any(far_out, axis=1)
    if not large_k.any():
        return None, None
    large = np.zeros(len(corners), bool)
    large[cand[large_k]] = True
    pieces, piece_ids = [], []
    for k in np.nonzero(large)[0]:
        poly = clip_polygon(corners[k], planes)
        for j in range(1, len(poly) - 1):
            pieces.append([poly[0], poly[j], poly[j + 1]])
            piece_ids.append(ids[k])
    fans = np.asarray(pieces, np.float32).reshape(-1, 3, 3)
    return ~large, (fans, np.asarray(piece_ids, np.int32))


def clip_polygon(poly: np.ndarray, planes: np.ndarray) -> np.ndarray:
    """Sutherland-Hodgman in float64: the part of a convex polygon (k, 3) with
    a.p + e >= 0 for every plane row (a, e); (0, 3) when nothing is left."""
    pts = np.asarray(poly, np.float64)
    for plane in planes:
        if len(pts) == 0:
            break
        dist = pts @ plane[:3] + plane[3]
        out = []
        for i in range(len(pts)):
            j = (i + 1) % len(pts)
            a, b, da, db = pts[i], pts[j], dist[i], dist[j]
            if da >= 0:
                out.append(a)
            if (da >= 0) != (db >= 0):
                out.append(a + (b - a) * (da / (da - db)))
        pts = np.asarray(out).reshape(-1, 3)
    return pts


def atlas_layout(count: int, resolution: int) -> tuple[list[tuple[int, int]], tuple[int, int]]:
    """Tile origins (texels) and atlas size for `count` square maps of `resolution`:
    ceil(sqrt(count)) columns (a cube: 3 x 2)."""
    cols = math.ceil(math.sqrt(count))
    rows = math.ceil(count / cols)
    tiles = [((k % cols) * resolution, (k // cols) * resolution) for k in range(count)]
    return tiles, (cols * resolution, rows * resolution)



def checked_atlas_layout(gl, count: int, resolution: int) -> tuple[list[tuple[int, int]], tuple[int, int]]:
    """`atlas_layout`, or InputError when the atlas exceeds the context's GL_MAX_TEXTURE_SIZE."""
    tiles, atlas = atlas_layout(count, resolution)
    max_size = int(gl.ctx.info.get("GL_MAX_TEXTURE_SIZE", MAX_IMAGE_SIDE))
    if max(atlas) > max_size:
        raise InputError(f"--resolution {resolution}: a {count}-map atlas of {atlas[0]}x{atlas[1]} exceeds GL_MAX_TEXTURE_SIZE {max_size}")
    return tiles, atlas


@dataclass(eq=False)
class DepthAtlas:
    """What the shadow pass leaves for the resolve pass: every map as one tile of one
    atlas. depth: the depth texture (GL window depth of each map); shape: the R32I
    texture of caster shape ids + 1; tiles: each map's texel origin; size: the atlas
    size in texels; resolution: texels per map side. extra: textures a technique's own
    passes add (moments, a blurred copy), by name; all owned by the caller's scope."""

    depth: object
    shape: object
    tiles: list
    size: tuple[int, int]
    resolution: int
    extra: dict = field(default_factory=dict)


#: above this many runs of kept triangles, one index buffer replaces the run draws
MAX_RUNS = 64


def draw_plans(rs, own, prog, spaces) -> list:
    """Per map: None (draw the scene as it is) or, when some triangles were clipped in
    float64, its draws [(vao, first vertex, vertex count)]: the kept scene triangles
    as contiguous runs of the scene's own VAO (or one indexed draw) and the clipped
    pieces from the scene's scratch buffer (all maps' pieces in one upload)."""
    ctx = rs.gl.ctx
    plans, positions, shape_ids, offset = [], [], [], 0
    cut = getattr(rs, "cutouts", None)
    cut_records = []  # a scene with cut-outs: the pieces' (uv, slot), from their source triangles
    for space in spaces:
        # with cut-outs the pieces carry their source triangle's index instead of its shape id
        ids_in = rs.shape_ids if cut is None else np.arange(len(rs.shape_ids), dtype=np.int32)
        keep, fans = clip_large_triangles(rs.corners, ids_in, space, rs.bounding_spheres)
        if keep is None:
            plans.append(None)
            continue
        draws = []
        edges = np.diff(np.concatenate([[0], keep.astype(np.int8), [0]]))
        starts, ends = np.nonzero(edges == 1)[0], np.nonzero(edges == -1)[0]
        if len(starts) <= MAX_RUNS:
            vao = rs.vertex_array(prog, "depth")
            draws += [(vao, 3 * int(a), 3 * int(b - a)) for a, b in zip(starts, ends)]
        else:
            kept = np.nonzero(keep)[0]
            ibo = own(ctx.buffer((3 * kept[:, None] + np.arange(3)).astype(np.int32).tobytes()))
            draws.append((own(rs.depth_subset_array(prog, ibo)), 0, 3 * len(kept)))
        corners, ids = fans
        if len(corners) and cut is not None:
            cut_records.append(cut.vertices(ids, corners, rs.corners))
            ids = rs.shape_ids[ids]
        if len(corners):
            positions.append(corners.reshape(-1, 3))
            shape_ids.append(np.repeat(ids, 3))
            draws.append(("scratch", offset, 3 * len(corners)))
            offset += 3 * len(corners)
        plans.append(draws)
    if positions:
        extra = (np.concatenate(cut_records),) if cut is not None else ()
        scratch = rs.scratch_vertex_array(prog, np.concatenate(positions), np.concatenate(shape_ids), *extra)
        plans = [None if p is None else [(scratch if v == "scratch" else v, a, c) for v, a, c in p] for p in plans]
    return plans


def render_depth_atlas(rs, own, maps: MapSet, tiles, size, config, timings: dict) -> DepthAtlas:
    """Pass 'shadow': every map's caster depths (polygon offset from config.bias_slope /
    bias_constant) and caster shape ids into its tile of one atlas; timings['shadow']."""
    import moderngl  # lazily: see the module docstring

    gl, ctx = rs.gl, rs.gl.ctx
    spaces = maps.spaces
    res = config.resolution
    depth_t = own(ctx.depth_texture(size))
    shape_t = own(ctx.texture(size, 1, dtype="i4"))
    shape_t.filter = (moderngl.NEAREST, moderngl.NEAREST)
    fbo = own(ctx.framebuffer([shape_t], depth_t))
    prog = rs.program("depth_vs.glsl", "depth_fs.glsl", getattr(rs, "geometry_defines", None))
    vao = rs.vertex_array(prog, "depth")
    # Float64 clipping of the triangles GL would clip badly, and the draws that
    # replace them: prepared before the timed pass (a validator's aid, not part of
    # the technique's cost).
    plans = draw_plans(rs, own, prog, spaces) if vao is not None else [None] * len(spaces)
    fbo.use()
    ctx.disable(moderngl.BLEND | moderngl.CULL_FACE)
    ctx.enable(moderngl.DEPTH_TEST)
    ctx.depth_func = "<"
    if getattr(rs, "cutouts", None) is not None:
        rs.bind_cutouts(prog)  # the alpha test's tables (variant CUTOUT)
    with gl.measure(timings, "shadow"):
        fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
        ctx.polygon_offset = (config.bias_slope, config.bias_constant)
        ctx.enable_direct(GL_CLIP_DISTANCE0)
        for space, (tx, ty), plan in zip(spaces, tiles, plans):
            ctx.viewport = (tx, ty, res, res)
            ctx.scissor = (tx, ty, res, res)
            if vao is not None:
                prog["u_view_proj"].write(gl_matrix(space.view_proj))
                plane = _KEEP_ALL if space.clip_plane is None else np.asarray(space.clip_plane, np.float64)
                set_uniform(prog, "u_clip", tuple(float(x) for x in plane))
                if plan is None:
                    vao.render(moderngl.TRIANGLES)
                else:
                    for draw_vao, first, count in plan:
                        draw_vao.render(moderngl.TRIANGLES, vertices=count, first=first)
        ctx.disable_direct(GL_CLIP_DISTANCE0)
        ctx.polygon_offset = (0.0, 0.0)
        ctx.scissor = None
    gl.check_error("shadow pass")
    return DepthAtlas(depth_t, shape_t, tiles, size, res)


def resolve_defines(light: Light, maps: MapSet) -> dict:
    """The resolve shader's variant for a light and its maps: the light kind's #define,
    MAP_COUNT, and CASCADES when receivers pick their map by view depth."""
    defines = {light_kind(light).define: None, "MAP_COUNT": len(maps.spaces)}
    if maps.select == "cascade":
        defines["CASCADES"] = None
    if maps.blends:
        defines["CASCADE_BLEND"] = None
    return defines


def render_resolve(rs, own, view: View, light: Light, config, maps: MapSet, atlas: DepthAtlas, gbuffer: GBuffer,
                   defines: dict, sampler_filter: str, timings: dict, bind=None) -> tuple[np.ndarray, np.ndarray]:
    """Pass 'resolve' with the resolve_fs.glsl variant `defines` and the compare sampler
    filtered by `sampler_filter` ('nearest' or 'linear'): per pixel (visibility, texel
    x, texel y, occluder depth) and (state, occluder shape + 1, map index + 1, 0), row 0
    = top; timings['resolve']. bind(program, first_unit) -> next free unit: optional,
    sets a technique's own uniforms and binds its textures / samplers (units 0-4 are
    taken) before the draw."""
    import moderngl  # lazily: see the module docstring

    ctx = rs.gl.ctx
    spaces = maps.spaces
    h, w = gbuffer.shape
    covered = gbuffer.shape_id >= 0
    pos = np.zeros((h, w, 4), np.float32)
    pos[..., :3] = np.where(covered[..., None], np.nan_to_num(gbuffer.position), 0.0)
    pos[..., 3] = covered
    nrm = np.zeros((h, w, 4), np.float32)
    nrm[..., :3] = np.where(covered[..., None], gbuffer.normal, 0.0)
    pos_t = own(ctx.texture((w, h), 4, data=to_gl_rows(pos), dtype="f4"))
    nrm_t = own(ctx.texture((w, h), 4, data=to_gl_rows(nrm), dtype="f4"))
    main_t = own(ctx.texture((w, h), 4, dtype="f4"))
    ids_t = own(ctx.texture((w, h), 4, dtype="i4"))
    for t in (pos_t, nrm_t, main_t, ids_t):
        t.filter = (moderngl.NEAREST, moderngl.NEAREST)
    filt = {"nearest": moderngl.NEAREST, "linear": moderngl.LINEAR}[sampler_filter]
    cmp_s = own(ctx.sampler(repeat_x=False, repeat_y=False, filter=(filt, filt), compare_func="<=", texture=atlas.depth))
    raw_s = own(
        ctx.sampler(repeat_x=False, repeat_y=False, filter=(moderngl.NEAREST, moderngl.NEAREST), compare_func="", texture=atlas.depth)
    )
    out = own(ctx.framebuffer([main_t, ids_t]))
    rprog = rs.program("fullscreen_vs.glsl", "resolve_fs.glsl", defines)
    rvao = rs.vertex_array(rprog, "none")
    for name, unit in (("u_position", 0), ("u_normal", 1), ("u_shadow", 2), ("u_depth", 3), ("u_shape", 4)):
        set_uniform(rprog, name, unit)
    set_uniform(rprog, "u_T", b"".join(gl_matrix(s.texture_matrix) for s in spaces))
    set_uniform(rprog, "u_tile", np.asarray(atlas.tiles, np.float32).tobytes())
    set_uniform(rprog, "u_res", float(atlas.resolution))
    set_uniform(rprog, "u_atlas", (float(atlas.size[0]), float(atlas.size[1])))
    lpos, ldir, cos_cutoff = light_kind(light).resolve_frame(light, maps)
    set_uniform(rprog, "u_light_pos", tuple(float(x) for x in lpos))
    set_uniform(rprog, "u_light_dir", tuple(float(x) for x in ldir))
    set_uniform(rprog, "u_cos_cutoff", cos_cutoff)
    for name, value in light_kind(light).resolve_uniforms(light, maps).items():  # the kind's own (a projector's frustum)
        set_uniform(rprog, name, gl_matrix(value) if isinstance(value, np.ndarray) else value)
    set_uniform(rprog, "u_bias_world", float(config.bias_world))
    set_uniform(rprog, "u_bias_normal", float(config.bias_normal))
    if maps.select == "cascade":
        set_array(rprog, "u_splits", np.asarray(maps.splits, np.float32))
        set_uniform(rprog, "u_eye", tuple(float(x) for x in view.eye))
        set_uniform(rprog, "u_forward", tuple(float(x) for x in view.forward))
    pos_t.use(0)
    nrm_t.use(1)
    cmp_s.use(2)
    raw_s.use(3)
    atlas.shape.use(4)
    units = 5 if bind is None else bind(rprog, 5)
    out.use()
    ctx.viewport = (0, 0, w, h)
    ctx.disable(moderngl.DEPTH_TEST)
    # A linear blend draws the pass twice: every band pixel in its own cascade, then in the next.
    fixed = (BLEND_PRIMARY, BLEND_NEXT) if maps.blends and maps.blend_mode == "linear" else (-1.0,)
    passes = []
    for threshold in fixed:
        if maps.blends:
            set_uniform(rprog, "u_blend", float(maps.blend))
            set_uniform(rprog, "u_blend_fixed", float(threshold))
        seconds: dict = {}
        with rs.gl.measure(seconds, "resolve"):
            out.clear(0.0, 0.0, 0.0, 0.0)
            rvao.render(moderngl.TRIANGLES, vertices=3)
        timings["resolve"] = timings.get("resolve", 0.0) + seconds["resolve"]
        passes.append((read_texture(main_t), read_texture(ids_t)))
    ctx.clear_samplers(0, units)
    rs.gl.check_error("resolve pass")
    if len(passes) == 1:
        return passes[0]
    return linear_blend(view, maps, gbuffer, *passes[0], *passes[1])


#: u_blend_fixed of the linear blend's two passes: a band pixel in its own cascade (the
#: weight never exceeds 2), then in the next one (any weight > 0).
BLEND_PRIMARY, BLEND_NEXT = 2.0, 0.0


def linear_blend(view: View, maps: MapSet, gbuffer: GBuffer, main_a, ids_a, main_b, ids_b):
    """The linear blend of the two passes: visibility (1 - t) v_own + t v_next with the
    band weight t of the receiver's view depth (`cascades.blend_weight`), the state from
    the blended visibility; every other output (texel, occluder, map index) is the
    receiver's own cascade's. Where the next cascade decided no state, its own stands."""
    main, ids = main_a.copy(), ids_a.copy()
    ev_a = (ids_a[..., 0] == LIT) | (ids_a[..., 0] == SHADOWED)
    ev_b = (ids_b[..., 0] == LIT) | (ids_b[..., 0] == SHADOWED)
    both = ev_a & ev_b
    p = gbuffer.position[both].astype(np.float64)
    _, t = blend_weight(maps.splits, maps.blend, (p - view.eye) @ view.forward)
    vis = (1.0 - t) * main_a[..., 0][both] + t * main_b[..., 0][both]
    main[..., 0][both] = vis
    ids[..., 0][both] = np.where(vis >= 0.5, LIT, SHADOWED)
    return main, ids


def shadow_report(gl, view: View, light: Light, config, maps: MapSet, gbuffer: GBuffer, main: np.ndarray, ids: np.ndarray,
                  r_unit: float, timings: dict) -> ShadowRaster:
    """The float64 report of a shadow-map lookup: every `ShadowRaster` field from the
    resolve pass's outputs (main, ids) and the same math in float64 (the bias it
    applied, per pixel; see the module docstring). r_unit: `polygon_offset_unit`."""
    spaces = maps.spaces
    h, w = gbuffer.shape
    state = ids[..., 0].astype(np.uint8)
    ev = (state == LIT) | (state == SHADOWED)

    def img(values, fill=np.nan, dtype=np.float32):
        out = np.full((h, w), fill, dtype)
        out[ev] = values
        return out

    kq = ids[..., 2][ev].astype(np.int64) - 1
    p = gbuffer.position[ev].astype(np.float64)
    n = gbuffer.normal[ev].astype(np.float64)
    res = float(config.resolution)
    kind = light_kind(light)

    def dir_at(x):  # the direction the light travels at x, as the shader's light_dir_at
        return kind.travel_directions(light, maps, x)

    def per_map(fn, idx, *arrays):
        """fn(T, *arrays) evaluated with each pixel's own map."""
        used = np.unique(idx)
        if len(used) == 1:
            return fn(spaces[used[0]].texture_matrix, *arrays)
        out = np.zeros(len(idx))
        for k in used:
            sel = idx == k
            out[sel] = fn(spaces[k].texture_matrix, *(a[sel] for a in arrays))
        return out

    rows, cols = np.nonzero(ev)
    blend_threshold = BLEND_PRIMARY if maps.blends and maps.blend_mode == "linear" else None
    kp = maps.index_of(p, view, gl_pixels=(cols, h - 1 - rows), threshold=blend_threshold)
    dp = dir_at(p)
    cos_nl = np.einsum("ij,ij->i", n, -dp)
    sin_nl = np.sqrt(np.maximum(0.0, 1.0 - cos_nl**2))
    tw = per_map(lambda t, a, b: texel_world_size(t, res, a, b), kp, p, dp)
    delta = config.bias_normal * tw * sin_nl
    q = p + n * delta[:, None]
    dq = dir_at(q)
    # The receiver's plane on the light ray through q (p' = q + t dq): its depth at the
    # lookup texel. q lies delta / cos in front of it along the ray.
    cos_q = np.maximum(np.einsum("ij,ij->i", n, -dq), 1.0 / _MAX_SLOPE)
    p_plane = q + dq * (delta / cos_q)[:, None]
    depth_p = per_map(lambda t, a: map_coords(t, a)[:, 2], kq, p)
    depth_q = per_map(lambda t, a: map_coords(t, a)[:, 2], kq, q)
    depth_plane = per_map(lambda t, a: map_coords(t, a)[:, 2], kq, p_plane) if config.bias_normal else depth_q
    dpw_p = per_map(depth_derivative, kq, p, dp)
    dpw_q = per_map(depth_derivative, kq, q, dq)
    slope = per_map(lambda t, a, b: plane_depth_slope(t, res, a, b), kq, p, n)
    offset = config.bias_slope * slope + config.bias_constant * r_unit
    bias = offset + (depth_plane - depth_q) + config.bias_world * dpw_q
    with np.errstate(divide="ignore", invalid="ignore"):
        bias_world = bias / dpw_p

    texel = np.full((h, w, 2), np.nan, np.float32)
    texel[ev] = main[..., 1:3][ev]
    map_index = np.full((h, w), -1, np.int16)
    map_index[ev] = kq
    occluder_shape = np.full((h, w), -1, np.int32)
    occluder_shape[ev] = ids[..., 1][ev] - 1
    return ShadowRaster(
        gbuffer=gbuffer,
        visibility=img(main[..., 0][ev]),
        state=state,
        receiver_depth=img(depth_p),
        occluder_depth=img(main[..., 3][ev]),
        occluder_shape=occluder_shape,
        texel=texel,
        map_index=map_index,
        bias=img(bias),
        depth_per_world=img(dpw_p),
        bias_world=img(bias_world),
        texel_world=img(tw),
        timings=timings,
        timer=gl.timer,
        device=gl.device,
    )
