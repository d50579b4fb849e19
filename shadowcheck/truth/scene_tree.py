"""Edits of Mitsuba's parsed scene tree (`mi.parser.ParserState`) before anything is
instantiated: what a shadow validator loads of a scene, and instances flattened.

Mitsuba parses the file (includes, defaults, `$param` substitution, `<ref>`s resolved by
`transform_all`); what is left here is to say which nodes become objects:

- **Visibility only** (`keep_visibility_only`): integrators, samplers, reconstruction
  filters, media, phase functions, volumes, and every BSDF and texture that does not change
  what a ray hits are replaced by stubs (a `diffuse` BSDF, a `uniform` texture, ...) that
  need no file. Kept: shapes, sensors (their film reduced to an `hdrfilm` of the same size
  and crop; a `thinlens` becomes the `perspective` of its fov, clips and to_world, its
  aperture dropped), emitters with their children, except the ignored ones (constant, envmap:
  a `constant` stub, so a missing environment map no longer stops the load); a `mask` BSDF
  with its `opacity` texture (and any BSDF wrapping a mask, e.g. `twosided`), whose nested
  non-mask BSDF is a stub; a `projector` emitter's `irradiance` texture (its aspect ratio).
  Mitsuba instantiates every node, referenced or not, so stubs replace nodes in place
  (their ids and the references to them stay valid).
- **Instancing** (`flatten_instances`): `shapegroup`s and `instance`s are never built by
  Mitsuba (it refuses nested instancing, shadowcheck flattens it): the group members are
  instantiated as extra top-level shapes under a marker id, and the loader composes each
  instance's `to_world` (through nested groups) onto their triangles, one Mesh per
  instance.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from shadowcheck.errors import InputError

#: Node types never instantiated for real (their stub plugin).
STUB_PLUGINS = {"Integrator": "path", "Sampler": "independent", "ReconstructionFilter": "box",
                "Medium": "homogeneous", "PhaseFunction": "isotropic", "Volume": "constvolume"}
FILM_KEYS = ("width", "height", "crop_offset_x", "crop_offset_y", "crop_width", "crop_height")
IGNORED_EMITTER_PLUGINS = ("constant", "envmap")
#: Emitters whose textures change what is lit and where (kept with their children).
TEXTURED_EMITTERS = ("projector",)
MEMBER_PREFIX = "__shadowcheck_member_"
#: Lens cameras loaded as the pinhole camera of the same parameters, without these keys.
PINHOLE_OF = {"thinlens": "perspective"}
LENS_ONLY_KEYS = ("aperture_radius", "focus_distance")


@dataclass
class TreeEdits:
    """What the edits did, for the loader.

    stubbed: node index -> the plugin it had (its stub has another).
    slots: the scene's geometry in file order: ("shape", node) or ("instance", node); shape
    ids are positions in this list. members: member shape node -> its marker id.
    groups: shapegroup node -> its child shape nodes; instances: instance node ->
    (shapegroup node, to_world 4x4 float64)."""

    stubbed: dict[int, str] = field(default_factory=dict)
    slots: list[tuple[str, int]] = field(default_factory=list)
    members: dict[int, str] = field(default_factory=dict)
    groups: dict[int, list[int]] = field(default_factory=dict)
    instances: dict[int, tuple[int, np.ndarray]] = field(default_factory=dict)


def children(mi, node) -> list[tuple[str, int]]:
    """(property name, node index) of every resolved child reference of `node`."""
    props, out = node.props, []
    for key in props.keys():
        if props.type(key) == mi.Properties.Type.ResolvedReference:
            out.append((key, int(props.get(key).index())))
    return out


def _type_name(node) -> str:
    return str(node.type).rsplit(".", 1)[-1]


def _stub(mi, state, index: int, plugin: str, edits: TreeEdits, keep: dict | None = None) -> None:
    node = state.nodes[index]
    old = node.props
    props = mi.Properties(plugin)
    if old.id():
        props.set_id(old.id())
    for key, value in (keep or {}).items():
        props[key] = value
    edits.stubbed.setdefault(index, old.plugin_name())
    node.props = props


def keep_visibility_only(mi, state, edits: TreeEdits) -> None:
    """Replace, in place, every node that cannot change visibility by a stub (module doc)."""
    nodes = state.nodes
    count = len(nodes)
    kids = [children(mi, nodes[i]) for i in range(count)]
    kind = [_type_name(nodes[i]) for i in range(count)]
    plugin = [nodes[i].props.plugin_name() for i in range(count)]

    def contains_mask(i, seen=()):
        if plugin[i] == "mask":
            return True
        return any(kind[c] == "BSDF" and c not in seen and contains_mask(c, seen + (i,)) for _, c in kids[i])

    kept_textures: set[int] = set()

    def keep_subtree(i):
        if i in kept_textures:
            return
        kept_textures.add(i)
        for _, c in kids[i]:
            keep_subtree(c)

    for i in range(count):
        if kind[i] == "BSDF" and plugin[i] == "mask":
            for key, c in kids[i]:
                if key == "opacity":
                    keep_subtree(c)
        elif kind[i] == "Emitter" and plugin[i] in TEXTURED_EMITTERS:
            for _, c in kids[i]:
                keep_subtree(c)
    for i in range(count):
        t = kind[i]
        if t in STUB_PLUGINS:
            _stub(mi, state, i, STUB_PLUGINS[t], edits)
        elif t == "Film":
            props = nodes[i].props
            _stub(mi, state, i, "hdrfilm", edits, {k: props.get(k) for k in FILM_KEYS if k in props})
        elif t == "BSDF" and not contains_mask(i):
            _stub(mi, state, i, "diffuse", edits)
        elif t == "Texture" and i not in kept_textures:
            _stub(mi, state, i, "uniform", edits, {"value": 0.5})
        elif t == "Emitter" and plugin[i] in IGNORED_EMITTER_PLUGINS:
            _stub(mi, state, i, "constant", edits)
        elif t == "Sensor" and plugin[i] in PINHOLE_OF:
            # a lens camera is its pinhole: each pixel's centre ray, which a shadow validator
            # compares, is the pinhole's; the aperture only blurs (a loader note says so)
            props = nodes[i].props
            for key in LENS_ONLY_KEYS:
                if key in props:
                    del props[key]
            edits.stubbed.setdefault(i, plugin[i])
            props.set_plugin_name(PINHOLE_OF[plugin[i]])
        elif t == "Emitter" and plugin[i] == "spot":
            # a spot's `texture` (its projected pattern) must be spatially varying: a uniform stub is
            # refused, so the reference goes (the light's cone, not its pattern, decides visibility)
            for key, c in kids[i]:
                if key == "texture":
                    del nodes[i].props[key]


def _matrix(value) -> np.ndarray:
    m = np.array(value.matrix, dtype=np.float64)
    return m.reshape(4, 4, -1)[..., 0] if m.size != 16 else m.reshape(4, 4)


def flatten_instances(mi, state, edits: TreeEdits, where) -> None:
    """Lay the scene's geometry out in file order (`edits.slots`) and take shapegroups and
    instances out of Mitsuba's hands (module doc). where(node) -> a location for messages."""
    nodes = state.nodes
    root = nodes[0]
    shape_type = mi.ObjectType.Shape
    plugin = lambda i: nodes[i].props.plugin_name()  # noqa: E731
    props = root.props
    for key in props.keys():
        kind = props.type(key)
        if kind == mi.Properties.Type.Object and isinstance(props.get(key), mi.Shape):
            edits.slots.append(("shape", -1))  # a dict's ready-made Mitsuba shape: no node of its own
            continue
        if kind != mi.Properties.Type.ResolvedReference:
            continue
        c = int(props.get(key).index())
        if nodes[c].type != shape_type or plugin(c) == "shapegroup":
            continue
        edits.slots.append(("instance" if plugin(c) == "instance" else "shape", c))
    used_groups: list[int] = []
    for i in range(len(nodes)):
        if nodes[i].type != shape_type:
            continue
        if plugin(i) == "shapegroup":
            edits.groups[i] = [c for _, c in children(mi, nodes[i]) if nodes[c].type == shape_type]
        elif plugin(i) == "instance":
            props = nodes[i].props
            refs = [c for _, c in children(mi, nodes[i]) if nodes[c].type == shape_type]
            if len(refs) != 1 or plugin(refs[0]) != "shapegroup":
                raise InputError(f"{where(nodes[i])}: an instance needs exactly one <ref> to a shapegroup")
            m = _matrix(props.get("to_world")) if "to_world" in props else np.eye(4)
            if not np.isfinite(m).all():
                raise InputError(f"{where(nodes[i])}: non-finite to_world transform of an instance")
            edits.instances[i] = (refs[0], m)
            used_groups.append(refs[0])
    if not edits.groups and not edits.instances:
        return
    # Nested groups: a cycle (a group that instances itself) would flatten forever.
    for g in edits.groups:
        _group_depth(g, edits, nodes, where, ())
    for g, members in edits.groups.items():
        for m in members:
            if plugin(m) in ("instance", "shapegroup"):
                continue
            for key, c in children(mi, nodes[m]):
                if nodes[c].type == mi.ObjectType.Emitter:
                    raise InputError(f"{where(nodes[c])}: an emitter inside a shapegroup is not supported "
                                     "(instance the geometry, keep the light outside the group)")
            marker = f"{MEMBER_PREFIX}{m}"
            edits.members[m] = marker
    # Groups and instances leave the scene (their nodes become orphan stubs, never built), members join it.
    root_props = root.props
    for key, c in children(mi, root):
        if nodes[c].type == shape_type and plugin(c) in ("shapegroup", "instance"):
            del root_props[key]
    for i in list(edits.groups) + list(edits.instances):
        _stub(mi, state, i, "rectangle", edits)
    for m, marker in edits.members.items():
        nodes[m].props.set_id(marker)
        root_props[marker] = mi.Properties.ResolvedReference(m)


def _group_depth(g: int, edits: TreeEdits, nodes, where, path: tuple) -> None:
    if g in path:
        raise InputError(f"{where(nodes[g])}: shapegroup '{nodes[g].props.id()}' instances itself (a cycle)")
    for m in edits.groups.get(g, ()):
        if m in edits.instances:
            _group_depth(edits.instances[m][0], edits, nodes, where, path + (g,))


def group_parts(g: int, edits: TreeEdits) -> list[tuple[int, np.ndarray]]:
    """The leaf member shapes of group `g` with the transforms that place them in the
    group's frame (nested instances composed): [(member node, 4x4)]."""
    out = []
    for m in edits.groups.get(g, ()):
        if m in edits.instances:
            inner, matrix = edits.instances[m]
            out += [(leaf, matrix @ t) for leaf, t in group_parts(inner, edits)]
        elif m in edits.members:
            out.append((m, np.eye(4)))
    return out
