"""Cut-out surfaces on the GPU (alpha test): the shader variant CUTOUT of the camera
G-buffer and shadow-map depth passes discards fragments where the opacity is below the
cutoff, the same lookup as `model.scene.Cutout.opacity_at` (shaders/cutout.glsl, its
float32 twin: to_uv, nearest or bilinear with texel centres at (j + 0.5) / W, wrap on
integer texel indices; texelFetch only, so GL's own filtering, its wrap modes and its
8-bit filter weights play no part).

`CutoutTable.build(scene)` is None for a scene without cut-outs (the passes then draw
exactly as before). Otherwise it holds, per uploaded vertex (the corners of
`Scene.triangles()`), the texture coordinate and the cut-out slot (-1: opaque) as a
second vertex buffer, and three textures: per slot an RGBA32I row (data offset, width
(0: constant), height, wrap + 4 * filter) and an RGBA32F row of three texels ((cutoff,
constant opacity), to_uv's two rows), and every opacity table in one R32F texture,
DATA_WIDTH texels wide, row-major (slot tables one after another).
"""

from __future__ import annotations

import numpy as np

from shadowcheck.errors import InputError
from shadowcheck.model.scene import CUTOUT_FILTERS, CUTOUT_WRAPS, Scene
from shadowcheck.model.options import MAX_IMAGE_SIDE
from shadowcheck.raster.uniforms import set_uniform

CUT_VERTEX_DTYPE = np.dtype([("uv", "<f4", 2), ("slot", "<i4")])
#: texels per row of the opacity data texture (cutout.glsl: CUT_DATA_WIDTH)
DATA_WIDTH = 4096


class CutoutTable:
    """What the CUTOUT passes read (module docstring); numpy until `upload`."""

    def __init__(self, scene: Scene):
        counts = [len(m.faces) for m in scene.meshes]
        n = int(sum(counts))
        self.tri_slot = np.full(n, -1, np.int32)
        self.tri_uv = np.zeros((n, 3, 2), np.float32)
        ints, floats, tables, offset, first = [], [], [], 0, 0
        for mesh, count in zip(scene.meshes, counts):
            cut = mesh.cutout
            if cut is not None and count and (cut.textured or cut.constant_hole):
                slot = len(ints)
                self.tri_slot[first:first + count] = slot
                if mesh.uvs is not None:
                    self.tri_uv[first:first + count] = mesh.uvs[mesh.faces]
                if cut.textured:
                    h, w = cut.opacity.shape
                    ints.append((offset, w, h, CUTOUT_WRAPS.index(cut.wrap) + 4 * CUTOUT_FILTERS.index(cut.filter)))
                    tables.append(cut.opacity.reshape(-1))
                    offset += h * w
                else:
                    ints.append((0, 0, 0, 0))
                m = cut.to_uv
                floats.append([[cut.cutoff, 0.0 if cut.textured else cut.opacity, 0.0, 0.0],
                               [m[0, 0], m[0, 1], m[0, 2], 0.0], [m[1, 0], m[1, 1], m[1, 2], 0.0]])
            first += count
        self.ints = np.asarray(ints, np.int32).reshape(-1, 4)
        self.floats = np.asarray(floats, np.float32).reshape(-1, 3, 4)
        data = np.concatenate(tables) if tables else np.zeros(1, np.float32)
        rows = -(-len(data) // DATA_WIDTH)
        self.data = np.zeros(rows * DATA_WIDTH, np.float32)
        self.data[:len(data)] = data
        self.data = self.data.reshape(rows, DATA_WIDTH)

    @classmethod
    def build(cls, scene: Scene) -> "CutoutTable | None":
        if not any(m.cutout is not None and len(m.faces) and (m.cutout.textured or m.cutout.constant_hole)
                   for m in scene.meshes):
            return None
        return cls(scene)

    def vertices(self, triangles: np.ndarray | None = None, corners: np.ndarray | None = None,
                 source_corners: np.ndarray | None = None) -> np.ndarray:
        """Per-corner (uv, slot) records: of every scene triangle (no arguments), or of
        pieces of scene triangles (`triangles`: (M,) source triangle per piece, `corners`:
        (M, 3, 3) piece corners, `source_corners`: the scene's (N, 3, 3) float64 corners):
        each piece corner's uv is its source triangle's uv at the corner's barycentrics
        (float64), so the clipped pieces interpolate the triangle's own uvs."""
        if triangles is None:
            out = np.zeros(3 * len(self.tri_slot), CUT_VERTEX_DTYPE)
            out["uv"] = self.tri_uv.reshape(-1, 2)
            out["slot"] = np.repeat(self.tri_slot, 3)
            return out
        src = np.asarray(triangles, np.int64)
        tri = np.asarray(source_corners, np.float64)[src]
        p = np.asarray(corners, np.float64)
        e1, e2 = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
        q = p - tri[:, None, 0]
        g11, g12, g22 = (np.einsum("mi,mi->m", a, b) for a, b in ((e1, e1), (e1, e2), (e2, e2)))
        r1, r2 = np.einsum("mki,mi->mk", q, e1), np.einsum("mki,mi->mk", q, e2)
        den = (g11 * g22 - g12 * g12)[:, None]
        with np.errstate(divide="ignore", invalid="ignore"):
            b1 = np.nan_to_num((g22[:, None] * r1 - g12[:, None] * r2) / den)
            b2 = np.nan_to_num((g11[:, None] * r2 - g12[:, None] * r1) / den)
        uv = self.tri_uv[src].astype(np.float64)
        at = (1.0 - b1 - b2)[..., None] * uv[:, None, 0] + b1[..., None] * uv[:, None, 1] + b2[..., None] * uv[:, None, 2]
        out = np.zeros(3 * len(src), CUT_VERTEX_DTYPE)
        out["uv"] = at.reshape(-1, 2)
        out["slot"] = np.repeat(self.tri_slot[src], 3)
        return out

    def upload(self, gl) -> list:
        """The three textures on `gl` (tracked; the caller releases them)."""
        import moderngl  # only under raster/: moderngl

        ctx = gl.ctx
        side = int(ctx.info.get("GL_MAX_TEXTURE_SIZE", MAX_IMAGE_SIDE))  # GL 4.5 guarantees at least this
        if len(self.data) > side or len(self.ints) > side:
            raise InputError(f"cut-out opacity textures: {self.data.size} texels in {len(self.ints)} tables exceed "
                             f"what one {DATA_WIDTH} x {side} texture holds")
        ints = gl.track(ctx.texture((1, len(self.ints)), 4, data=np.ascontiguousarray(self.ints).tobytes(), dtype="i4"))
        floats = gl.track(ctx.texture((3, len(self.floats)), 4, data=np.ascontiguousarray(self.floats).tobytes(), dtype="f4"))
        data = gl.track(ctx.texture((DATA_WIDTH, len(self.data)), 1, data=np.ascontiguousarray(self.data).tobytes(), dtype="f4"))
        for t in (ints, floats, data):
            t.filter = (moderngl.NEAREST, moderngl.NEAREST)
        return [ints, floats, data]


def bind(ctx, program, textures, first_unit: int = 0) -> int:
    """Bind the CUTOUT textures to units first_unit.. (no sampler objects there); the next free unit."""
    ctx.clear_samplers(first_unit, first_unit + 3)
    for k, (name, tex) in enumerate(zip(("u_cut_int", "u_cut_float", "u_cut_data"), textures)):
        tex.use(first_unit + k)
        set_uniform(program, name, first_unit + k)
    return first_unit + 3
