"""The pure-data scene: triangles, views and lights as numpy arrays.

Nothing here imports Mitsuba or moderngl. `shadowcheck.truth.loader` builds a
`Scene` from a Mitsuba XML file; both renderers then consume the same `Scene`,
so what is traced is exactly what is rasterized (design invariant 1).

Coordinates: every array is in the *scene frame*, which is world space minus
`Scene.origin`. The loader re-centres the scene on its bounding box (in float64,
before rounding to float32) so that geometry far from the world origin keeps
its precision on both sides; `origin` says where the scene frame sits.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from shadowcheck.model.scene_params import NO_PARAMS, SceneParams

VIEW_KINDS = ("perspective", "orthographic")
#: How a cut-out's opacity texture is addressed outside [0, 1) (Mitsuba's bitmap `wrap_mode`).
CUTOUT_WRAPS = ("repeat", "mirror", "clamp")
#: How it is filtered (Mitsuba's bitmap `filter_type`; glTF NEAREST -> 'nearest', LINEAR -> 'bilinear').
CUTOUT_FILTERS = ("bilinear", "nearest")


@dataclass(frozen=True, eq=False)
class Cutout:
    """An alpha-tested (cut-out) surface: opaque where opacity >= cutoff, a hole elsewhere,
    on both sides, for every ray (camera and shadow) and every raster pass (Mitsuba's
    `mask` BSDF thresholded at 0.5; glTF alphaMode MASK with its alphaCutoff).

    opacity: a constant float, or an (H, W) float32 texture of the values Mitsuba's
    `eval_1` reads (linear, after any sRGB conversion; luminance of a colour texture).
    Row order and uv convention are Mitsuba's bitmap texture's (and glTF's): texel
    (row i, column j) covers u in [j/W, (j+1)/W) and v in [i/H, (i+1)/H), so v = 0 is
    row 0, the *first* row of the image file (its top), with no flip.
    wrap: 'repeat' (default), 'mirror' or 'clamp', applied to integer texel indices.
    filter: 'bilinear' (default; texel centres at (j + 0.5)/W, (i + 0.5)/H, the four
    neighbours of uv * (W, H) - 0.5, each index wrapped) or 'nearest' (the texel that
    holds uv * (W, H), floored).
    to_uv: (3, 3) float64 affine transform applied to the shape's uv before the lookup
    (Mitsuba's bitmap `to_uv`): uv' = to_uv[:2, :2] @ uv + to_uv[:2, 2].
    source: what the opacity came from (a file name, 'constant', ...), for messages.

    `opacity_at` is the float64 reference lookup; the truth (truth/cutout.py) and the
    raster shaders follow it, and tests check it against Mitsuba's own bitmap texture.
    """

    opacity: float | np.ndarray = 1.0
    cutoff: float = 0.5
    wrap: str = "repeat"
    filter: str = "bilinear"
    to_uv: np.ndarray = field(default_factory=lambda: np.eye(3))
    source: str = ""

    def __post_init__(self):
        if self.wrap not in CUTOUT_WRAPS:
            raise ValueError(f"cut-out wrap must be one of {', '.join(CUTOUT_WRAPS)}, got {self.wrap!r}")
        if self.filter not in CUTOUT_FILTERS:
            raise ValueError(f"cut-out filter must be one of {', '.join(CUTOUT_FILTERS)}, got {self.filter!r}")
        if not np.isfinite(self.cutoff):
            raise ValueError(f"cut-out cutoff must be finite, got {self.cutoff!r}")
        object.__setattr__(self, "cutoff", float(self.cutoff))
        if self.textured:
            tex = np.ascontiguousarray(self.opacity, np.float32)
            if tex.ndim != 2 or tex.shape[0] < 1 or tex.shape[1] < 1:
                raise ValueError(f"cut-out opacity texture must be (H, W), got shape {tex.shape}")
            if not np.isfinite(tex).all():
                raise ValueError("cut-out opacity texture has non-finite values")
            tex.setflags(write=False)
            object.__setattr__(self, "opacity", tex)
        else:
            value = float(self.opacity)
            if not np.isfinite(value):
                raise ValueError(f"cut-out opacity must be finite, got {self.opacity!r}")
            object.__setattr__(self, "opacity", value)
        m = np.array(self.to_uv, np.float64)
        if m.shape != (3, 3) or not np.isfinite(m).all():
            raise ValueError(f"cut-out to_uv must be a finite (3, 3) matrix, got shape {m.shape}")
        m.setflags(write=False)
        object.__setattr__(self, "to_uv", m)

    @property
    def textured(self) -> bool:
        return isinstance(self.opacity, np.ndarray) and self.opacity.ndim > 0

    @property
    def constant_hole(self) -> bool:
        """A constant opacity below the cutoff: the whole surface is a hole."""
        return not self.textured and self.opacity < self.cutoff

    def opacity_at(self, uv) -> np.ndarray:
        """(N,) float64 opacity at (N, 2) shape uvs, the way Mitsuba's bitmap texture
        evaluates it (`to_uv`, then `filter` with `wrap` on texel indices)."""
        uv = np.asarray(uv, np.float64).reshape(-1, 2)
        if not self.textured:
            return np.full(len(uv), self.opacity)
        m = self.to_uv
        u = m[0, 0] * uv[:, 0] + m[0, 1] * uv[:, 1] + m[0, 2]
        v = m[1, 0] * uv[:, 0] + m[1, 1] * uv[:, 1] + m[1, 2]
        tex = self.opacity.astype(np.float64)
        h, w = tex.shape
        if self.filter == "nearest":
            j = _wrap_index(np.floor(u * w), w, self.wrap)
            i = _wrap_index(np.floor(v * h), h, self.wrap)
            return tex[i, j]
        x, y = u * w - 0.5, v * h - 0.5
        x0, y0 = np.floor(x), np.floor(y)
        fx, fy = x - x0, y - y0
        j0, j1 = _wrap_index(x0, w, self.wrap), _wrap_index(x0 + 1, w, self.wrap)
        i0, i1 = _wrap_index(y0, h, self.wrap), _wrap_index(y0 + 1, h, self.wrap)
        top = (1.0 - fx) * tex[i0, j0] + fx * tex[i0, j1]
        bottom = (1.0 - fx) * tex[i1, j0] + fx * tex[i1, j1]
        return (1.0 - fy) * top + fy * bottom

    def cut_at(self, uv) -> np.ndarray:
        """(N,) bool: True where the surface is a hole (opacity < cutoff)."""
        return self.opacity_at(uv) < self.cutoff

    def fingerprint(self) -> str:
        """A deterministic text of everything that decides the holes (for content hashes)."""
        if self.textured:
            tex = self.opacity
            opacity = f"texture {tex.shape[0]}x{tex.shape[1]} {hashlib.sha256(tex.tobytes()).hexdigest()}"
        else:
            opacity = f"constant {self.opacity!r}"
        return (f"cutout opacity={opacity} cutoff={self.cutoff!r} wrap={self.wrap} filter={self.filter} "
                f"to_uv={[float(x) for x in self.to_uv.ravel()]}")


def _wrap_index(i: np.ndarray, n: int, wrap: str) -> np.ndarray:
    """Integer texel indices (given as floats) wrapped into [0, n) like Dr.Jit's textures."""
    i = i.astype(np.int64)
    if wrap == "clamp":
        return np.clip(i, 0, n - 1)
    if wrap == "repeat":
        return np.mod(i, n)
    i = np.mod(i, 2 * n)  # mirror: ... 1 0 | 0 1 ... n-1 | n-1 ... 0 | 0 ...
    return np.where(i >= n, 2 * n - 1 - i, i)


@dataclass(frozen=True, eq=False)
class Mesh:
    """One shape as a triangle mesh.

    vertices: (V, 3) float32, scene frame. faces: (F, 3) int32 into vertices.
    shape_id: index of the shape in `Scene.meshes` (the id written to G-buffers).
    source: the Mitsuba plugin it came from ('ply', 'obj', 'sphere', ...).
    uvs: (V, 2) float32 texture coordinates per vertex, or None; loaded where a
    cut-out needs them (a textured `cutout` requires them).
    cutout: the alpha test that makes parts of the surface holes (`Cutout`), or None
    for an opaque surface. Both default to None, so a mesh without them is opaque.
    """

    name: str
    shape_id: int
    vertices: np.ndarray
    faces: np.ndarray
    source: str
    uvs: np.ndarray | None = None
    cutout: Cutout | None = None

    def __post_init__(self):
        if self.uvs is not None:
            uvs = np.ascontiguousarray(self.uvs, np.float32)
            if uvs.shape != (len(self.vertices), 2):
                raise ValueError(f"mesh '{self.name}': uvs must be ({len(self.vertices)}, 2), got {uvs.shape}")
            if not np.isfinite(uvs).all():
                raise ValueError(f"mesh '{self.name}': non-finite uvs")
            object.__setattr__(self, "uvs", uvs)
        if self.cutout is not None and self.cutout.textured and self.uvs is None:
            raise ValueError(f"mesh '{self.name}': a textured cut-out needs uvs")

    def cutout_fingerprint(self) -> str:
        """'' for an opaque mesh; else the cut-out and the uvs it reads (for content hashes)."""
        if self.cutout is None:
            return ""
        uvs = "none" if self.uvs is None else hashlib.sha256(self.uvs.tobytes()).hexdigest()
        return f"shape {self.shape_id} {self.cutout.fingerprint()} uvs={uvs}"


@dataclass(frozen=True, eq=False)
class View:
    """One Mitsuba sensor.

    to_world: (4, 4) float64 camera-to-scene-frame matrix in Mitsuba's camera
    convention (local +z forward, +y up, +x to the *left* of the image). For an
    orthographic sensor it may carry a scale: the local film spans x in [-1, 1]
    and y in [-1/aspect, 1/aspect] before it.
    fov_x_deg: horizontal field of view (perspective only), after fov_axis.
    principal_point: Mitsuba's principal_point_offset_x/y, in film fractions.
    """

    name: str
    kind: str
    to_world: np.ndarray
    width: int
    height: int
    near: float
    far: float
    fov_x_deg: float = 0.0
    principal_point: tuple[float, float] = (0.0, 0.0)

    @property
    def aspect(self) -> float:
        return self.width / self.height

    @property
    def eye(self) -> np.ndarray:
        return self.to_world[:3, 3].copy()

    @property
    def forward(self) -> np.ndarray:
        f = self.to_world[:3, 2]
        return f / np.linalg.norm(f)

    def resized(self, width: int | None, height: int | None) -> "View":
        """The same view at another film size, keeping the horizontal field of view."""
        from dataclasses import replace

        w = width or self.width
        h = height or (self.height if width is None else max(1, round(w / self.aspect)))
        return replace(self, width=int(w), height=int(h))


#: An emitter is planar when every triangle normal lies within this angle of the mean normal ...
PLANAR_TOLERANCE_DEG = 0.5
#: ... and every vertex within this fraction of `AreaEmitter.extent` of the plane through the centroid.
PLANAR_TOLERANCE_REL = 1e-4


@dataclass(frozen=True, eq=False)
class AreaEmitter:
    """The emitting surface of an area light: exactly the triangles of one shape.

    The emitter stays geometry (design invariant 1): the camera sees it, it casts
    shadows on other lights, and the soft-shadow truth samples exactly these
    triangles (`shadowcheck.truth.area`).

    shape_id: index in `Scene.meshes` of the emitting shape (its pixels are not
    evaluated: the emitter itself is the visible surface there).
    triangles: (T, 3, 3) float64 corners, scene frame: the shape's float32 vertices,
    exactly (build it from the final, re-centred mesh with `from_mesh`, so that the
    sampled points lie on the very triangles that are traced). normals: (T, 3) float64 unit normals pointing to the
    emitting (front) side: Mitsuba's area emitter emits only on the side its shape's
    normals point to. areas: (T,) float64, all > 0 (zero-area triangles emit
    nothing and are not part of an emitter; `from_mesh` drops them).

    Derived (cached): `total_area`, `centroid` (area-weighted), `mean_normal`
    (area-weighted mean of the unit normals: length 1 for a planar emitter, ~0 for a
    closed one), `planar`, `normal` (the unit mean normal of a planar emitter, else
    None), `extent` (a light size for PCSS-style methods, see there), `cdf` (the
    area CDF that picks triangles).
    """

    shape_id: int
    triangles: np.ndarray
    normals: np.ndarray
    areas: np.ndarray

    def __post_init__(self):
        tri = np.ascontiguousarray(self.triangles, np.float64)
        nrm = np.ascontiguousarray(self.normals, np.float64)
        areas = np.ascontiguousarray(self.areas, np.float64)
        if tri.ndim != 3 or tri.shape[1:] != (3, 3) or len(tri) == 0:
            raise ValueError(f"emitter of shape {self.shape_id}: triangles must be (T, 3, 3) with T >= 1, got {tri.shape}")
        if nrm.shape != (len(tri), 3) or areas.shape != (len(tri),):
            raise ValueError(f"emitter of shape {self.shape_id}: normals (T, 3) and areas (T,) must match {len(tri)} triangles")
        if not (np.isfinite(tri).all() and np.isfinite(nrm).all() and np.isfinite(areas).all()):
            raise ValueError(f"emitter of shape {self.shape_id}: non-finite triangles, normals or areas")
        if not np.all(areas > 0.0):
            raise ValueError(f"emitter of shape {self.shape_id}: every triangle needs an area > 0")
        if not np.allclose(np.linalg.norm(nrm, axis=-1), 1.0, rtol=0.0, atol=1e-9):
            raise ValueError(f"emitter of shape {self.shape_id}: normals must be unit vectors")
        for name, value in (("triangles", tri), ("normals", nrm), ("areas", areas)):
            value.setflags(write=False)
            object.__setattr__(self, name, value)

    @classmethod
    def from_triangles(cls, shape_id: int, triangles: np.ndarray, *, flip: bool = False) -> "AreaEmitter":
        """An emitter from (T, 3, 3) corners whose right-hand (counter-clockwise) winding
        gives the emitting side (`flip`: the other side, Mitsuba's `flip_normals`).
        Zero-area triangles are dropped; ValueError when nothing is left (a zero-area
        emitter)."""
        tri = np.asarray(triangles, np.float64).reshape(-1, 3, 3)
        cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        twice = np.linalg.norm(cross, axis=-1)
        keep = np.isfinite(twice) & (twice > 0.0)
        if not keep.any():
            raise ValueError(f"emitter of shape {shape_id}: zero emitting area")
        normals = cross[keep] / twice[keep, None]
        return cls(shape_id=int(shape_id), triangles=tri[keep], normals=-normals if flip else normals,
                   areas=0.5 * twice[keep])

    @classmethod
    def from_mesh(cls, mesh: "Mesh", *, flip: bool = False) -> "AreaEmitter":
        """The emitter made of every (non-degenerate) triangle of `mesh`, in the mesh's
        frame (the scene frame once the loader has re-centred the scene)."""
        v = np.asarray(mesh.vertices, np.float64)
        return cls.from_triangles(mesh.shape_id, v[np.asarray(mesh.faces)], flip=flip)

    @cached_property
    def total_area(self) -> float:
        return float(self.areas.sum())

    @cached_property
    def centroid(self) -> np.ndarray:
        """(3,) float64 area-weighted centre of the emitting surface."""
        return (self.areas @ self.triangles.mean(axis=1)) / self.total_area

    @cached_property
    def mean_normal(self) -> np.ndarray:
        """(3,) float64 area-weighted mean of the unit normals (not normalised)."""
        return (self.areas @ self.normals) / self.total_area

    @cached_property
    def extent(self) -> float:
        """The emitter's size along its widest direction, as a light size for PCSS-style
        methods: sqrt(12 * lambda_max), lambda_max the largest eigenvalue of the
        area-weighted covariance of the surface (the width of a uniform segment with
        the same spread). Exact for a rectangle (its longer side) and a sphere (its
        diameter); 0.87 x the diameter of a disk (sqrt(3) r)."""
        # uniform triangle: E[x x^T] = (sum_i v_i v_i^T + s s^T) / 12, s = v_0 + v_1 + v_2
        s = self.triangles.sum(axis=1)
        second = (np.einsum("tia,tib->tab", self.triangles, self.triangles) + np.einsum("ta,tb->tab", s, s)) / 12.0
        c = self.centroid
        cov = np.einsum("t,tab->ab", self.areas, second) / self.total_area - np.outer(c, c)
        return float(np.sqrt(max(12.0 * float(np.linalg.eigvalsh(cov)[-1]), 0.0)))

    @cached_property
    def planar(self) -> bool:
        """Every triangle normal within PLANAR_TOLERANCE_DEG of the mean normal and every
        corner within PLANAR_TOLERANCE_REL * extent of the plane through the centroid."""
        m = self.mean_normal
        length = float(np.linalg.norm(m))
        if length < 0.5:
            return False
        m = m / length
        if np.min(self.normals @ m) < np.cos(np.radians(PLANAR_TOLERANCE_DEG)):
            return False
        off = np.abs((self.triangles.reshape(-1, 3) - self.centroid) @ m)
        return bool(off.max() <= PLANAR_TOLERANCE_REL * max(self.extent, 1e-300))

    @cached_property
    def normal(self) -> np.ndarray | None:
        """(3,) float64 unit normal (the emitting side) of a planar emitter, else None."""
        if not self.planar:
            return None
        return self.mean_normal / np.linalg.norm(self.mean_normal)

    @cached_property
    def cdf(self) -> np.ndarray:
        """(T,) float64 cumulative area fractions: triangle t holds [cdf[t-1], cdf[t]);
        cdf[-1] is exactly 1."""
        c = np.cumsum(self.areas) / self.total_area
        c[-1] = 1.0
        c.setflags(write=False)
        return c


@dataclass(frozen=True, eq=False)
class Light:
    """One emitter that casts shadows.

    kind: the name of its light kind (`shadowcheck.lights.LIGHT_KINDS`: 'point',
    'spot', 'directional', 'area', 'projector'), which answers what every stage asks of it.
    position: (3,) float64 (point, spot; area: the emitter's centroid). direction:
    (3,) float64 unit vector the light travels along (spot axis, directional; area:
    the emitter's unit normal when it is planar, else None). to_world: the emitter's
    frame (spot: local +z is the axis). Angles in degrees.
    emitter: the emitting triangles of an area light (kind 'area'), and of the hard
    light that approximates one (`shadowcheck.lights.area.AreaLight.proxy`); None for
    the other lights.
    frustum_tan: a projector's (kind 'projector') frustum, as the tangents (tx, ty) of
    its half-angles along its local x and y axes: it reaches the local points with
    z > 0, |x| <= tx z, |y| <= ty z (local = `to_world`'s inverse, Mitsuba's camera
    frame: +z the axis; tx / ty = the irradiance texture's width / height).
    """

    index: int
    name: str
    kind: str
    position: np.ndarray | None = None
    direction: np.ndarray | None = None
    to_world: np.ndarray | None = None
    cutoff_deg: float = 0.0
    beam_width_deg: float = 0.0
    emitter: AreaEmitter | None = None
    frustum_tan: tuple[float, float] = (0.0, 0.0)


def area_light(index: int, name: str, emitter: AreaEmitter) -> Light:
    """The `Light` of an area emitter: kind 'area', position = the centroid, direction =
    the unit normal of a planar emitter (None otherwise), to_world = a frame at the
    centroid whose +z is that normal (identity rotation for a non-planar emitter)."""
    to_world = np.eye(4)
    to_world[:3, 3] = emitter.centroid
    normal = emitter.normal
    if normal is not None:
        to_world[:3, :3] = frame_about(normal)
    return Light(index=int(index), name=name, kind="area", position=emitter.centroid.copy(),
                 direction=None if normal is None else normal.copy(), to_world=to_world, emitter=emitter)


def frame_about(axis: np.ndarray) -> np.ndarray:
    """(3, 3) rotation whose columns are a right-handed orthonormal frame with +z = the
    unit `axis` (Duff et al. 2017)."""
    z = np.asarray(axis, np.float64)
    sign = 1.0 if z[2] >= 0.0 else -1.0
    a = -1.0 / (sign + z[2])
    b = z[0] * z[1] * a
    x = np.array([1.0 + sign * z[0] * z[0] * a, sign * b, -sign * z[0]])
    y = np.array([b, sign + z[1] * z[1] * a, -z[1]])
    return np.stack([x, y, z], axis=1)


def hash_with_cutouts(content_hash: str, meshes) -> str:
    """`content_hash` when no mesh is a cut-out (so opaque scenes keep their hashes);
    else a hash of it and every cut-out with its uvs: every loader (XML, glTF) folds the
    holes into the scene's hash with this, whatever files they came from."""
    parts = [m.cutout_fingerprint() for m in meshes]
    if not any(parts):
        return content_hash
    digest = hashlib.sha256(f"{content_hash}\n".encode())
    for part in parts:
        digest.update(part.encode() + b"\n")
    return digest.hexdigest()


@dataclass(frozen=True, eq=False)
class Scene:
    """Everything both renderers need, as plain data."""

    path: str
    meshes: tuple[Mesh, ...]
    views: tuple[View, ...]
    lights: tuple[Light, ...]
    ignored_emitters: tuple[str, ...] = ()
    origin: np.ndarray = field(default_factory=lambda: np.zeros(3))
    content_hash: str = ""
    #: the -D values and -a folders it was loaded with (model/scene_params.py): records and
    #: reproducing commands carry them
    params: SceneParams = NO_PARAMS

    def triangles(self) -> tuple[np.ndarray, np.ndarray]:
        """All triangles: (N, 3, 3) float32 corners and (N,) int32 shape ids."""
        tris = [m.vertices[m.faces] for m in self.meshes]
        ids = [np.full(len(m.faces), m.shape_id, np.int32) for m in self.meshes]
        if not tris:
            return np.zeros((0, 3, 3), np.float32), np.zeros(0, np.int32)
        return np.concatenate(tris).astype(np.float32), np.concatenate(ids)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Axis-aligned bounds of all geometry, float64 (lo, hi)."""
        if not self.meshes:
            return np.zeros(3), np.zeros(3)
        lo = np.min([m.vertices.min(axis=0) for m in self.meshes], axis=0)
        hi = np.max([m.vertices.max(axis=0) for m in self.meshes], axis=0)
        return lo.astype(np.float64), hi.astype(np.float64)

    def view(self, index: int) -> View:
        from shadowcheck.errors import InputError

        if not 0 <= index < len(self.views):
            raise InputError(f"{self.path}: --sensor {index} out of range (scene has {len(self.views)} sensors)")
        return self.views[index]

    def light(self, index: int) -> Light:
        from shadowcheck.errors import InputError

        if not 0 <= index < len(self.lights):
            raise InputError(
                f"{self.path}: --light {index} out of range (scene has {len(self.lights)} shadow-casting lights)"
            )
        return self.lights[index]
