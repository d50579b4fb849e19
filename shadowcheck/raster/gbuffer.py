"""The scene on the GPU and the camera G-buffer pass.

`RasterScene(gl, scene)` uploads exactly `scene.triangles()` (design invariant 1):
non-indexed float32 corners, a flat geometric normal per triangle (computed in
float64 from the same float32 corners) and the shape id as an integer attribute.
It owns every GL object it creates; use it as a context manager.
"""

from __future__ import annotations

import numpy as np

from shadowcheck.model.buffers import GBuffer, ShadowRaster
from shadowcheck.model.camera import eye_depth, gl_projection_matrix, gl_view_matrix
from shadowcheck.model.scene import Light, Scene, View
from shadowcheck.raster.context import GL
from shadowcheck.raster.cutouts import CutoutTable, bind as bind_cutout_textures
from shadowcheck.raster.glsl import shader_source
from shadowcheck.raster.readback import read_texture
from shadowcheck.raster.shadows import ShadowRenderer
from shadowcheck.raster.uniforms import gl_matrix

VERTEX_DTYPE = np.dtype([("position", "<f4", 3), ("normal", "<f4", 3), ("shape", "<i4")])


def flat_normals(triangles: np.ndarray) -> np.ndarray:
    """Unit geometric normals of (N, 3, 3) triangles, float64 (N, 3), from the float32
    corners as stored; (0, 0, 0) for degenerate triangles. Orientation follows the
    corner order (the G-buffer turns it towards the viewer)."""
    t = triangles.astype(np.float64)
    n = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
    length = np.linalg.norm(n, axis=1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(length > 0, n / length, 0.0)


class RasterScene:
    """A `Scene` uploaded to a GL context.

    gl: the `GL` from `gl_context()`. Methods: `gbuffer(view)`, `shadow(view, light,
    config, gbuffer=None)`. `timings` holds the seconds of the last passes
    ('gbuffer', 'shadow', 'resolve'), measured as `gl.timer` says.
    """

    def __init__(self, gl: GL, scene: Scene):
        self.gl = gl
        self.scene = scene
        self.timings: dict[str, float] = {}
        self._programs: dict = {}
        self._vaos: dict = {}
        self._shadow = None
        tris, ids = scene.triangles()
        self.triangle_count = len(tris)
        #: the uploaded corners (float32 values, as float64) and shape ids, for CPU-side
        #: work on exactly the rasterized triangles (the shadow pass's float64 clipping)
        self.corners = tris.astype(np.float64)
        self.shape_ids = ids.astype(np.int32)
        centres = self.corners.mean(axis=1) if len(tris) else np.zeros((0, 3))
        radii = np.max(np.linalg.norm(self.corners - centres[:, None], axis=-1), axis=1) if len(tris) else np.zeros(0)
        #: (centres (N, 3), radii (N,)) of the triangles' bounding spheres (float64)
        self.bounding_spheres = (centres, radii * (1.0 + 1e-9))
        verts = np.zeros(3 * len(tris), VERTEX_DTYPE)
        verts["position"] = tris.reshape(-1, 3)
        verts["normal"] = np.repeat(flat_normals(tris), 3, axis=0).astype(np.float32)
        verts["shape"] = np.repeat(ids.astype(np.int32), 3)
        self._vbo = gl.track(gl.ctx.buffer(verts.tobytes())) if len(verts) else None
        #: cut-out surfaces (raster/cutouts.py): None when the scene has none, and the passes draw as before
        self.cutouts = CutoutTable.build(scene) if len(verts) else None
        self._cut_vbo = self._cut_scratch = None
        self._cut_textures: list = []
        if self.cutouts is not None:
            self._cut_vbo = gl.track(gl.ctx.buffer(self.cutouts.vertices().tobytes()))
            self._cut_textures = self.cutouts.upload(gl)
        self._scratch = None  # reused vertex buffer for per-call extra triangles (float64-clipped pieces)
        self._scratch_vaos: dict = {}

    # --- ownership ---------------------------------------------------------------------

    def __enter__(self) -> "RasterScene":
        return self

    def __exit__(self, *exc) -> None:
        self.release()

    def release(self) -> None:
        """Release every GL object this scene created (idempotent)."""
        self.gl.release(*self._scratch_vaos.values(), *self._vaos.values(), *self._programs.values(), self._scratch, self._vbo,
                        self._cut_scratch, self._cut_vbo, *self._cut_textures)
        self._cut_scratch = self._cut_vbo = None
        self._cut_textures = []
        self._scratch_vaos.clear()
        self._vaos.clear()
        self._programs.clear()
        self._vbo = None
        self._scratch = None

    def program(self, vertex: str, fragment: str, defines: dict | None = None):
        """A compiled program from package-data shaders, cached per variant."""
        key = (vertex, fragment, tuple(sorted((defines or {}).items())))
        if key not in self._programs:
            ctx = self.gl.ctx
            self._programs[key] = self.gl.track(
                ctx.program(vertex_shader=shader_source(vertex, defines), fragment_shader=shader_source(fragment, defines))
            )
        return self._programs[key]

    @property
    def geometry_defines(self) -> dict | None:
        """The #defines of the passes that draw the scene's triangles (G-buffer, depth):
        CUTOUT when it has cut-out surfaces."""
        return {"CUTOUT": None} if self.cutouts is not None else None

    def bind_cutouts(self, program) -> None:
        """Bind the cut-out tables for a CUTOUT program (units 0-2); nothing without cut-outs."""
        if self.cutouts is not None:
            bind_cutout_textures(self.gl.ctx, program, self._cut_textures, 0)

    def _with_cutouts(self, buffers: list) -> list:
        if self._cut_vbo is not None:
            buffers.append((self._cut_vbo, "2f 1i", "in_uv", "in_cut"))
        return buffers

    def vertex_array(self, program, layout: str):
        """The scene's VAO for a program. layout 'gbuffer' binds position, normal and
        shape; 'depth' binds position and shape; 'none' binds nothing (gl_VertexID)."""
        key = (id(program), layout)
        if key not in self._vaos:
            ctx = self.gl.ctx
            if layout == "none":
                vao = ctx.vertex_array(program, [])
            elif self._vbo is None:
                vao = None
            elif layout == "gbuffer":
                vao = ctx.vertex_array(program, self._with_cutouts([(self._vbo, "3f 3f 1i", "in_position", "in_normal", "in_shape")]))
            else:
                vao = ctx.vertex_array(program, self._with_cutouts([(self._vbo, "3f 12x 1i", "in_position", "in_shape")]))
            self._vaos[key] = self.gl.track(vao) if vao is not None else None
        return self._vaos[key]

    def depth_subset_array(self, program, index_buffer):
        """A VAO drawing only some of the scene's triangles with the 'depth' layout:
        index_buffer holds int32 vertex indices (3 per triangle). The caller owns
        (and releases) the VAO."""
        return self.gl.ctx.vertex_array(
            program, self._with_cutouts([(self._vbo, "3f 12x 1i", "in_position", "in_shape")]), index_buffer=index_buffer,
            index_element_size=4
        )

    def scratch_vertex_array(self, program, positions: np.ndarray, shape_ids: np.ndarray, cut_vertices=None):
        """A 'depth'-layout VAO over the scene's scratch buffer, filled with extra
        triangles: positions (3 M, 3) float32 corners, shape_ids (3 M,) int32 (one per
        corner), and in a scene with cut-outs their (uv, slot) records `cut_vertices`
        (`CutoutTable.vertices` of the pieces). Buffer and VAO are kept and reused by later calls (a new VAO per call
        costs software GL a new vertex-fetch variant per draw); they are released with
        the scene."""
        vertices = np.zeros(len(positions), VERTEX_DTYPE)
        vertices["position"] = positions
        vertices["shape"] = shape_ids
        data = vertices.tobytes()
        self._scratch = self._scratch_holding(self._scratch, len(data))
        self._scratch.write(data)
        buffers = [(self._scratch, "3f 12x 1i", "in_position", "in_shape")]
        if self.cutouts is not None:
            cut = cut_vertices.tobytes()
            self._cut_scratch = self._scratch_holding(self._cut_scratch, len(cut))
            self._cut_scratch.write(cut)
            buffers.append((self._cut_scratch, "2f 1i", "in_uv", "in_cut"))
        key = id(program)
        if key not in self._scratch_vaos:
            self._scratch_vaos[key] = self.gl.track(self.gl.ctx.vertex_array(program, buffers))
        return self._scratch_vaos[key]

    def _scratch_holding(self, buffer, nbytes: int):
        """`buffer` when it holds nbytes; else a larger one, the old buffer and every scratch
        VAO (they bind it) released."""
        if buffer is not None and buffer.size >= nbytes:
            return buffer
        self.gl.release(*self._scratch_vaos.values(), buffer)
        self._scratch_vaos.clear()
        return self.gl.track(self.gl.ctx.buffer(reserve=max(nbytes, 4096)))

    # --- passes --------------------------------------------------------------------------

    def gbuffer(self, view: View) -> GBuffer:
        """Render the camera G-buffer at view.width x view.height (no MSAA, pixel
        centres as `camera.primary_rays`).

        Returns a `GBuffer`: depth = `camera.eye_depth` of the rasterized position
        (inf on background), position (nan on background), normal turned towards the
        viewer (0 on background), shape_id (-1 on background).
        """
        import moderngl

        gl, ctx = self.gl, self.gl.ctx
        w, h = view.width, view.height
        view_proj = gl_projection_matrix(view) @ gl_view_matrix(view)  # float64, rounded once below
        prog = self.program("gbuffer_vs.glsl", "gbuffer_fs.glsl", self.geometry_defines)
        vao = self.vertex_array(prog, "gbuffer")
        with gl.scope() as own:
            pos_t = own(ctx.texture((w, h), 4, dtype="f4"))
            nrm_t = own(ctx.texture((w, h), 4, dtype="f4"))
            ids_t = own(ctx.texture((w, h), 1, dtype="i4"))
            dep_t = own(ctx.depth_texture((w, h)))
            for t in (pos_t, nrm_t, ids_t):
                t.filter = (moderngl.NEAREST, moderngl.NEAREST)
            fbo = own(ctx.framebuffer([pos_t, nrm_t, ids_t], dep_t))
            fbo.use()
            ctx.viewport = (0, 0, w, h)
            ctx.disable(moderngl.BLEND | moderngl.CULL_FACE)
            ctx.enable(moderngl.DEPTH_TEST)
            ctx.depth_func = "<"
            ctx.polygon_offset = (0.0, 0.0)
            with gl.measure(self.timings, "gbuffer"):
                fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)  # all-zero bits: ids 0 = background
                if vao is not None:
                    prog["u_view_proj"].write(gl_matrix(view_proj))
                    self.bind_cutouts(prog)
                    vao.render(moderngl.TRIANGLES)
            pos = read_texture(pos_t)
            nrm = read_texture(nrm_t)
            ids = read_texture(ids_t).astype(np.int32) - 1
            gl.check_error("gbuffer pass")
        return assemble_gbuffer(view, pos, nrm, ids)

    def shadow(self, view: View, light: Light, config, gbuffer: GBuffer | None = None) -> ShadowRaster:
        """Shadow the light for the view with the technique `config.filter` names (see
        `shadows.ShadowRenderer.shadow`). gbuffer: the receivers (default: this scene's
        own G-buffer of the view)."""
        if self._shadow is None:
            self._shadow = ShadowRenderer(self)
        return self._shadow.shadow(view, light, config, gbuffer)


def assemble_gbuffer(view: View, pos: np.ndarray, nrm: np.ndarray, ids: np.ndarray) -> GBuffer:
    """Raw pass outputs (row 0 = top) -> GBuffer, in float64 numpy.

    The normal is flipped where it points away from the viewer: dot(n, p - eye) > 0
    (perspective) or dot(n, forward) > 0 (orthographic)."""
    covered = ids >= 0
    position = np.where(covered[..., None], pos[..., :3], np.nan).astype(np.float32)
    p64 = position.astype(np.float64)
    n = np.where(covered[..., None], nrm[..., :3], 0.0).astype(np.float64)
    to_point = p64 - view.eye if view.kind == "perspective" else np.broadcast_to(view.forward, p64.shape)
    away = np.einsum("...i,...i->...", n, np.nan_to_num(to_point)) > 0
    n = np.where(away[..., None], -n, n)
    depth = np.where(covered, eye_depth(view, np.nan_to_num(p64)), np.inf).astype(np.float32)
    return GBuffer(depth=depth, position=position, normal=n.astype(np.float32), shape_id=np.where(covered, ids, -1).astype(np.int32))
