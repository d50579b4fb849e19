"""Mitsuba `mask` BSDFs -> `model.scene.Cutout` (the loader's helper for alpha-tested shapes).

A shape whose BSDF is a `mask` (or holds one) is a cut-out: opaque where its opacity is
at least 0.5 (`Cutout.cutoff`), a hole elsewhere, on both sides. The opacity is read the
way Mitsuba evaluates it (`Texture.eval_1`: linear values after any sRGB conversion, the
luminance of a colour texture, alpha channels dropped as Mitsuba drops them):

- a constant (`uniform`, `srgb`, a float or colour property; a bitmap or checkerboard
  that does not vary): its value;
- `bitmap`: the (H, W) table of `eval_1` at every texel centre of a nearest-filtered copy
  (Mitsuba converts texels before it filters them, so the table filtered by
  `Cutout.opacity_at` is Mitsuba's lookup), with the texture's `filter_type`,
  `wrap_mode` and `to_uv`;
- `checkerboard` of two constant colours: the 2 x 2 nearest, repeating table it is
  (its two values probed from Mitsuba at a cell where frac(u) and frac(v) lie on one
  side of 1/2 and at one where they do not: Mitsuba 3.9 gives color1 at the former),
  with its `to_uv`.

Textured opacity reads the shape's own texture coordinates (`Mesh.uvs`): Mitsuba meshes
(ply, obj, serialized, rectangle, cube) with texcoords only. Anything else (a nested
texture, another texture plugin, a tessellated analytic shape or a mesh without
texcoords under a textured opacity, a mask inside an instanced group, two masks in one
BSDF) is refused with one line naming the shape and its BSDF.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from shadowcheck.errors import InputError
from shadowcheck.model.scene import Cutout

#: Mitsuba's mask BSDF opacity when the file gives none.
MITSUBA_DEFAULT_OPACITY = 0.5
#: Texture plugins read into a Cutout: constants, and those read as tables.
CONSTANT_TEXTURES = ("uniform", "srgb")
TABLE_TEXTURES = ("bitmap", "checkerboard")


def _children(mi, node) -> list[tuple[str, int]]:
    props = node.props
    return [(key, int(props.get(key).index())) for key in props.keys()
            if props.type(key) == mi.Properties.Type.ResolvedReference]


def _mask_nodes(mi, state, shape_node: int) -> list[int]:
    """Node indices of the mask BSDFs in a shape's BSDF subtree (file order)."""
    nodes, out, seen = state.nodes, [], set()

    def walk(i):
        if i in seen:
            return
        seen.add(i)
        if nodes[i].type == mi.ObjectType.BSDF:
            if nodes[i].props.plugin_name() == "mask":
                out.append(i)
            for _, c in _children(mi, nodes[i]):
                walk(c)

    for _, c in _children(mi, nodes[shape_node]):
        walk(c)
    return out


def find_masks(mi, state) -> dict[int, list[tuple[int, int | None]]]:
    """Per shape node, the mask BSDFs of its BSDF: [(mask node, its opacity texture node or
    None)]. Call it after `transform_all` and before `instantiate` (references are node
    indices only until Mitsuba instantiates the tree)."""
    out = {}
    for i, node in enumerate(state.nodes):
        if node.type != mi.ObjectType.Shape:
            continue
        masks = _mask_nodes(mi, state, i)
        if masks:
            out[i] = [(m, next((c for key, c in _children(mi, state.nodes[m]) if key == "opacity"), None)) for m in masks]
    return out


def _plugin_dict(mi, state, node: int, where, resolve) -> dict:
    """A `mi.load_dict` description of a texture node (its own properties; file names
    resolved like the loader resolves them). InputError for nested objects."""
    props = state.nodes[node].props
    out = {"type": props.plugin_name()}
    for key in props.keys():
        if props.type(key) in (mi.Properties.Type.ResolvedReference, mi.Properties.Type.Reference):
            raise InputError(f"{where(state.nodes[node])}: mask opacity texture '{props.plugin_name()}' with a nested "
                             f"'{key}' is not supported (a constant, a bitmap or a checkerboard of two constants)")
        value = props.get(key)
        if key == "filename":
            value = resolve(value, state.nodes[node], "opacity texture file")
        out[key] = value
    return out


def _eval(mi, texture, uv: np.ndarray) -> np.ndarray:
    import drjit as dr  # only under truth/: Dr.Jit

    si = dr.zeros(mi.SurfaceInteraction3f, len(uv))
    si.uv = mi.Point2f(np.ascontiguousarray(uv[:, 0], np.float32), np.ascontiguousarray(uv[:, 1], np.float32))
    return np.array(texture.eval_1(si), np.float64).reshape(-1)


def _to_uv(mi, texture) -> np.ndarray:
    params = mi.traverse(texture)
    if "to_uv" not in params.keys():
        return np.eye(3)
    return np.array(params["to_uv"].matrix, np.float64).reshape(3, 3)


def opacity_cutout(mi, state, mask: int, node: int | None, where, resolve) -> Cutout:
    """The Cutout of a mask BSDF node whose opacity is texture node `node` (None: a
    property of the mask, or Mitsuba's default) (module docstring)."""
    nodes = state.nodes
    if node is None:
        props = nodes[mask].props
        value = props.get("opacity") if "opacity" in props.keys() else MITSUBA_DEFAULT_OPACITY
        return Cutout(opacity=float(np.mean(np.asarray(value, np.float64))), source="constant")
    desc = _plugin_dict(mi, state, node, where, resolve)
    plugin = desc["type"]
    if plugin not in CONSTANT_TEXTURES + TABLE_TEXTURES:
        raise InputError(f"{where(nodes[node])}: mask opacity texture '{plugin}' is not supported "
                         f"(supported: {', '.join(CONSTANT_TEXTURES + TABLE_TEXTURES)})")
    try:
        full = mi.load_dict(desc)
    except Exception as exc:  # noqa: BLE001 (Mitsuba raises RuntimeError/TypeError/...)
        raise InputError(f"{where(nodes[node])}: mask opacity texture '{plugin}': "
                         f"{str(exc).splitlines()[0] if str(exc) else type(exc).__name__}") from None
    if plugin in CONSTANT_TEXTURES or not full.is_spatially_varying():
        return Cutout(opacity=float(_eval(mi, full, np.zeros((1, 2)))[0]), source=plugin)
    to_uv = _to_uv(mi, full)
    if plugin == "checkerboard":
        inv = np.linalg.inv(to_uv)
        probes = (np.array([[0.25, 0.25, 1.0], [0.75, 0.25, 1.0]]) @ inv.T)[:, :2]
        same, other = _eval(mi, full, probes)  # a cell on one side of 1/2 in u and v, and a mixed one
        table = np.array([[same, other], [other, same]], np.float32)
        return Cutout(opacity=table, filter="nearest", wrap="repeat", to_uv=to_uv, source="checkerboard")
    flat = {k: v for k, v in desc.items() if k not in ("to_uv", "filter_type")}
    near = mi.load_dict({**flat, "filter_type": "nearest"})
    w, h = (int(x) for x in near.resolution())
    jj, ii = np.meshgrid((np.arange(w) + 0.5) / w, (np.arange(h) + 0.5) / h)
    table = _eval(mi, near, np.stack([jj.ravel(), ii.ravel()], axis=1)).reshape(h, w).astype(np.float32)
    label = desc.get("filename", "bitmap")
    return Cutout(opacity=table, filter=str(desc.get("filter_type", "bilinear")), wrap=str(desc.get("wrap_mode", "repeat")),
                  to_uv=to_uv, source=str(label))


def with_cutouts(mi, state, masks, slots, slot_shapes, meshes, *, where, resolve, tree=None, group_parts=None) -> list:
    """`meshes` (shape-id order, after re-centring) with `uvs` and `cutout` set on the
    shapes whose BSDF holds a mask. masks: `find_masks` of the tree before it was
    instantiated; slots: (kind, node) per shape id ('shape' or 'instance'); slot_shapes:
    the Mitsuba shape of each 'shape' slot."""
    out = list(meshes)
    for sid, ((kind, node), shape) in enumerate(zip(slots, slot_shapes)):
        tag = f"shape {sid} ('{meshes[sid].name}')"
        if kind == "instance":
            if tree is not None and group_parts is not None:
                group, _ = tree.instances[node]
                for member, _ in group_parts(group, tree):
                    if member in masks:
                        raise InputError(f"{where(state.nodes[member])}: {tag}: a mask BSDF inside an instanced "
                                         "shapegroup is not supported")
            continue
        found = masks.get(node)
        if not found:
            continue
        if len(found) > 1:
            raise InputError(f"{where(state.nodes[found[1][0]])}: {tag}: more than one mask BSDF on one shape is not supported")
        cut = opacity_cutout(mi, state, *found[0], where, resolve)
        uvs = None
        if cut.textured:
            has = shape is not None and shape.is_mesh() and meshes[sid].source not in ("sphere", "disk", "cylinder")
            if has and shape.has_vertex_texcoords():
                uvs = np.array(shape.vertex_texcoords_buffer(), np.float64).reshape(-1, 2)
            if uvs is None or len(uvs) != len(meshes[sid].vertices):
                raise InputError(f"{where(state.nodes[found[0][0]])}: {tag}: a textured mask opacity needs the shape's "
                                 f"texture coordinates ('{meshes[sid].source}' has none)")
            if not np.isfinite(uvs).all():
                raise InputError(f"{where(state.nodes[found[0][0]])}: {tag}: non-finite texture coordinates")
        out[sid] = replace(meshes[sid], uvs=uvs, cutout=cut)
    return out
