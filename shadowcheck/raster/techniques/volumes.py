"""'shadow-volume': stencil shadow volumes (Crow 1977; z-fail, Carmack's reverse), drawn
for the map method of the same name (`shadowmaps.methods`: a method with no maps). Not a
shadow map: this technique implements `render` itself.

Passes:

1. receivers: the camera G-buffer (`renderer.receivers`: the given one or the scene's own),
   the same receivers every shadow-map technique resolves;
2. 'silhouette' (CPU, numpy, timed with a wall clock): the light's volume faces from each
   mesh's edge adjacency (`volumes.geometry.light_volumes`: silhouette edges of closed
   meshes, per-triangle volumes for the others, near and far caps, extrusion to infinity
   with w = 0 corners) and their upload; in between, untimed, the faces are clipped to the
   view in float64 (`geometry.clip_to_view`: GL's float32 clipping cracked shared edges);
3. 'volumes' (GL, `gl.measure`): one pass over every face into an RGBA32F target with
   additive blending (no stencil buffer: moderngl 5 has no stencil state, and a float sum
   of +-1 is exact far beyond any count): R the z-fail count, G every fragment drawn (the
   fill), B the fragments that changed the count (what a stencil would have updated).
   The sign of a fragment comes from gl_FrontFacing, as a two-sided stencil's ops would
   (the faces are wound front-facing exactly where they face the eye), so that the
   rasterizer's rounding of the corners cannot make the counts inconsistent.
   Both faces in one pass (two-sided); GL_DEPTH_CLAMP so that no near or far plane clips a
   face (corners at infinity have w = 0; the float64 clipping has already cut every face to
   the view's side planes, which also keeps only w > 0).
   Whether a face lies behind the receiver is decided per fragment on the G-buffer's
   receiver position (`volume_fs.glsl`), i.e. against exactly the depth the other
   techniques resolve, without depth-buffer quantisation.

States (numpy, float64, the truth's rules on the raster's G-buffer): facing away where
n.l <= 0, outside where the light kind says so (a spot's cone, a projector's frustum),
shadowed where the count is not 0, else lit. Fields a shadow map has and a volume does
not (texels, map index, bias, occluder depth) are nan / -1: no acne and no
peter-panning can be attributed; every wrong pixel is aliasing (at silhouettes).
`cost` (the record's "cost"): silhouette_edges, extruded_triangles, cap_triangles,
fill_fragments, counted_fragments, negative_count_pixels (evaluated pixels with a count
below 0: a crack in the rasterized volumes; 0 when they are watertight).
"""

from __future__ import annotations

import time

import numpy as np

from shadowcheck.errors import InputError
from shadowcheck.lights import light_kind
from shadowcheck.model.buffers import BACKGROUND, FACING_AWAY, LIT, OUTSIDE, SHADOWED, GBuffer, ShadowRaster
from shadowcheck.model.camera import gl_projection_matrix, gl_view_matrix
from shadowcheck.model.scene import Light, View
from shadowcheck.raster.readback import read_texture, to_gl_rows
from shadowcheck.raster.techniques.base import Technique
from shadowcheck.raster.uniforms import set_uniform
from shadowcheck.volumes.geometry import HALF_ULP, TIE_ULPS, clip_to_view, light_volumes, scene_edges

#: glEnable target that turns near/far clipping into depth clamping.
GL_DEPTH_CLAMP = 0x864F


def light_states(gbuffer: GBuffer, light: Light, count: np.ndarray) -> np.ndarray:
    """(H, W) uint8 light states from the G-buffer and the z-fail count image (H, W)."""
    kind = light_kind(light)
    state = np.full(gbuffer.shape, BACKGROUND, np.uint8)
    covered = gbuffer.covered
    p = gbuffer.position[covered].astype(np.float64)
    n = gbuffer.normal[covered].astype(np.float64)
    to_light, _ = kind.to_light(light, p)
    with np.errstate(invalid="ignore"):
        facing = ~(np.einsum("ij,ij->i", n, to_light) > 0.0)  # n.l <= 0, as the truth decides
        outside = ~facing & kind.outside(light, to_light)
    shadowed = np.abs(count[covered]) >= 0.5
    state[covered] = np.where(facing, FACING_AWAY, np.where(outside, OUTSIDE, np.where(shadowed, SHADOWED, LIT)))
    return state


class ShadowVolumes(Technique):
    name = "shadow-volume"
    #: chosen by `--method shadow-volume` (its map method names it), not by --filter
    selected_by = "method"

    def render(self, renderer, view: View, light: Light, config, gbuffer: GBuffer | None = None) -> ShadowRaster:
        timings: dict[str, float] = {}
        gbuffer = renderer.receivers(view, gbuffer, timings)
        counts, faces = self.counts(renderer, view, light, gbuffer, timings)
        return self.report(renderer.gl, light, gbuffer, counts, faces, timings)

    def counts(self, renderer, view: View, light: Light, gbuffer: GBuffer, timings: dict):
        """The passes 'silhouette' and 'volumes' on the receivers `gbuffer`: the (H, W, 4)
        float64 count image (R: z-fail count, G: fragments drawn, B: fragments counted, row
        0 = top) and the `VolumeFaces` drawn."""
        import moderngl  # lazily: see shadowcheck/raster/__init__.py

        if view.kind != "perspective":
            raise InputError(f"--method shadow-volume: the view is {view.kind}; shadow volumes are drawn for "
                             "perspective cameras only (their faces at infinity need the eye at a point)")
        rs, gl = renderer.rs, renderer.gl
        ctx = gl.ctx
        h, w = gbuffer.shape
        covered = gbuffer.covered
        pos = np.zeros((h, w, 4), np.float32)
        pos[..., :3] = np.where(covered[..., None], np.nan_to_num(gbuffer.position), 0.0)
        pos[..., 3] = covered
        with gl.scope() as own:
            pos_t = own(ctx.texture((w, h), 4, data=to_gl_rows(pos), dtype="f4"))
            count_t = own(ctx.texture((w, h), 4, dtype="f4"))
            for t in (pos_t, count_t):
                t.filter = (moderngl.NEAREST, moderngl.NEAREST)
            fbo = own(ctx.framebuffer([count_t]))
            prog = rs.program("volume_vs.glsl", "volume_fs.glsl")
            t0 = time.perf_counter()
            faces = light_volumes(scene_edges(rs.scene), light, view.eye)
            seconds = time.perf_counter() - t0
            # float64 clipping to the view (a validator's aid against GL's float32 cracks, not the technique's cost)
            corners = clip_to_view(faces.vertices, gl_projection_matrix(view) @ gl_view_matrix(view),
                                   margin=4.0 / min(w, h))
            t0 = time.perf_counter()
            vbo = own(ctx.buffer(corners.tobytes())) if len(corners) else None
            timings["silhouette"] = seconds + time.perf_counter() - t0
            vao = own(ctx.vertex_array(prog, [(vbo, "4f 3f 3f 2f", "in_corner", "in_normal", "in_point", "in_face")])) \
                if vbo is not None else None
            set_uniform(prog, "u_position", 0)
            set_uniform(prog, "u_tie", float(TIE_ULPS * HALF_ULP))
            pos_t.use(0)
            fbo.use()
            ctx.viewport = (0, 0, w, h)
            ctx.disable(moderngl.DEPTH_TEST | moderngl.CULL_FACE)
            ctx.front_face = "ccw"  # gl_FrontFacing's meaning the faces are wound for (geometry.clip_to_view)
            ctx.enable(moderngl.BLEND)
            ctx.blend_func = (moderngl.ONE, moderngl.ONE)
            ctx.blend_equation = moderngl.FUNC_ADD
            ctx.enable_direct(GL_DEPTH_CLAMP)
            try:
                with gl.measure(timings, "volumes"):
                    fbo.clear(0.0, 0.0, 0.0, 0.0)
                    if vao is not None:
                        vao.render(moderngl.TRIANGLES)
            finally:
                ctx.disable_direct(GL_DEPTH_CLAMP)
                ctx.disable(moderngl.BLEND)
                ctx.blend_func = moderngl.DEFAULT_BLENDING
            counts = read_texture(count_t).astype(np.float64)
            gl.check_error("shadow-volume pass")
        return counts, faces

    def report(self, gl, light: Light, gbuffer: GBuffer, counts: np.ndarray, faces, timings: dict) -> ShadowRaster:
        """The `ShadowRaster` of a count image (states, visibility, cost; nan / -1 for the
        shadow-map fields)."""
        h, w = gbuffer.shape
        count = counts[..., 0]
        state = light_states(gbuffer, light, count)
        evaluated = (state == LIT) | (state == SHADOWED)
        visibility = np.where(evaluated, (state == LIT).astype(np.float32), np.nan).astype(np.float32)
        nan = np.full((h, w), np.nan, np.float32)
        cost = {
            "silhouette_edges": faces.silhouette_edges,
            "extruded_triangles": faces.extruded_triangles,
            "cap_triangles": faces.cap_triangles,
            "fill_fragments": int(round(counts[..., 1].sum())),
            "counted_fragments": int(round(counts[..., 2].sum())),
            "negative_count_pixels": int((evaluated & (count <= -0.5)).sum()),
        }
        return ShadowRaster(
            gbuffer=gbuffer, visibility=visibility, state=state, receiver_depth=nan, occluder_depth=nan.copy(),
            occluder_shape=np.full((h, w), -1, np.int32), texel=np.full((h, w, 2), np.nan, np.float32),
            map_index=np.full((h, w), -1, np.int16), bias=nan.copy(), depth_per_world=nan.copy(),
            bias_world=nan.copy(), texel_world=nan.copy(), timings=timings, timer=gl.timer, device=gl.device,
            cost=cost,
        )


SHADOW_VOLUMES = ShadowVolumes()
