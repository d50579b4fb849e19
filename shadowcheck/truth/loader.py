"""Mitsuba XML (or dict) -> `shadowcheck.model.scene.Scene`.

Mitsuba parses the scene (defaults, includes, references, ply/obj/serialized
meshes, transforms). We then keep only what both renderers need, as numpy:

- shapes, in file order (shape id = index in `Scene.meshes`): Mitsuba meshes
  (ply, obj, serialized, rectangle, cube) as their world-space vertex and face
  buffers; analytic sphere/disk/cylinder as the unit tessellation of
  `shadowcheck.model.tessellate` transformed by the shape's ``to_world`` in float64
  (their ``to_world`` already includes centre/radius/p0/p1);
- sensors: perspective and orthographic -> `View` (a thinlens as its pinhole, a note; a
  batch's children one View each); radiance/irradiance meters and distant sensors skipped
  (a note; one line when nothing else is left);
- emitters: point, spot, directional -> `Light`; an `<emitter type="area">` inside a
  shape -> an area `Light` whose `AreaEmitter` is exactly that shape's triangles (the
  shape stays geometry, shape id and all), one-sided like Mitsuba's: each triangle
  emits on the side of Mitsuba's own (shading) normal there, which `flip_normals`
  turns (`_emitting_sides`); constant / envmap -> `Scene.ignored_emitters`; sunsky -> its
  sky ignored, its sun a directional `Light` (`truth/sunsky.py`). Lights
  are numbered in file order (an area light at its shape's place), whatever order
  Mitsuba lists its emitters in (`_light_order`).

Anything else is rejected with a one-line `InputError` that names the file
(and line, where Mitsuba knows it). Mesh files are read here before Mitsuba reads
them (`mesh_file_problem`): Mitsuba trusts their face indices (one past the vertex
buffer segfaults, a negative one becomes 0) and reports empty or foreign files
with its internals. The scene is re-centred on the bounding box of its vertices
(in float64, before rounding to float32) and `Scene.origin` says where. No
Mitsuba object outlives `load_scene`.
"""

from __future__ import annotations

import errno
import hashlib
import json
import logging
import os
import re
import stat
import struct
import time
import zlib
import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np

from shadowcheck.errors import InputError
from shadowcheck.lights import LIGHT_KINDS
from shadowcheck.model.options import MAX_IMAGE_SIDE
from shadowcheck.model.scene_params import NO_PARAMS, SceneParams
from shadowcheck.model.scene import VIEW_KINDS, AreaEmitter, Light, Mesh, Scene, View, area_light, hash_with_cutouts
from shadowcheck.truth import scene_tree, sunsky
from shadowcheck.model.tessellate import (ANALYTIC_SHAPES, CURVE_SHAPES, TESSELLATION_VERSION, curve_tubes,
                                          transform_mesh, unit_shape)

log = logging.getLogger(__name__)

MESH_FILE_SHAPES = ("ply", "obj", "serialized")
MESH_SHAPES = MESH_FILE_SHAPES + ("rectangle", "cube")
# shapegroup / instance never reach Mitsuba's instantiation: truth/scene_tree.py flattens them
SUPPORTED_SHAPES = MESH_SHAPES + ANALYTIC_SHAPES + CURVE_SHAPES + ("shapegroup", "instance")
SUPPORTED_SENSORS = VIEW_KINDS
# Sensors that measure without a film image (no pixels to compare shadows on): skipped with a
# warning beside image sensors, one line when a scene has nothing else. A `batch` holds image sensors.
NO_IMAGE_SENSORS = ("radiancemeter", "irradiancemeter", "distant")
BATCH_SENSOR = "batch"
SUPPORTED_EMITTERS = tuple(LIGHT_KINDS)  # the registered light kinds (shadowcheck.lights)
AREA_EMITTER_SHAPES = MESH_SHAPES + ANALYTIC_SHAPES  # every surface we tessellate can carry an area emitter
IGNORED_EMITTERS = ("constant", "envmap")
MIN_FILM_SIZE, MAX_FILM_SIZE = 1, MAX_IMAGE_SIDE
MITSUBA_DEFAULT_FILM = (768, 576)  # hdrfilm's width/height when the file gives none
# Largest coordinate (vertex, eye, light position) in the re-centred scene frame.
# Both renderers work in float32: squared lengths of larger values overflow
# (Embree's edge cross products, the shaders' normalize), so a 1e30 plane is
# silently invisible and a light 1e30 away lights nothing. 1e9 keeps every
# squared length far below float32's 3.4e38.
MAX_COORDINATE = 1e9

# Mitsuba class name (str(obj) up to '[') -> plugin name.
_SHAPE_CLASSES = {
    "PLYMesh": "ply",
    "OBJMesh": "obj",
    "SerializedMesh": "serialized",
    "Rectangle": "rectangle",
    "Cube": "cube",
    "Sphere": "sphere",
    "Disk": "disk",
    "Cylinder": "cylinder",
    "Instance": "instance",
    "ShapeGroup": "shapegroup",
    "BSplineCurve": "bsplinecurve",
    "BSpline": "bsplinecurve",
    "LinearCurve": "linearcurve",
    "SDFGrid": "sdfgrid",
    "Ellipsoids": "ellipsoids",
    "EllipsoidsMesh": "ellipsoidsmesh",
}
_SENSOR_CLASSES = {"PerspectiveCamera": "perspective", "OrthographicCamera": "orthographic"}
_NO_IMAGE_CLASSES = {"RadianceMeter": "radiancemeter", "IrradianceMeter": "irradiancemeter", "DistantSensor": "distant"}
_EMITTER_CLASSES = {
    "PointLight": "point",
    "SpotLight": "spot",
    "DirectionalEmitter": "directional",
    "ConstantBackgroundEmitter": "constant",
    "EnvironmentMapEmitter": "envmap",
    "AreaLight": "area",
    **sunsky.CLASS_NAMES,
}


@dataclass(frozen=True)
class LoadReport:
    """What loading did besides building the Scene.

    dropped_degenerate: per shape id, how many zero-area triangles were dropped.
    files: every file that went into the content hash (the XML, its includes and
    each referenced file), as absolute paths. seconds: wall time of the load.
    unused_defines: the -D names no parsed file mentions as $name (not in the hash).
    notes: what the loader chose that the file did not say, one line each (a glTF camera's
    far plane when it has no zfar), for the command to print as warnings.
    """

    dropped_degenerate: tuple[int, ...]
    files: tuple[str, ...]
    seconds: float
    unused_defines: tuple[str, ...] = ()
    notes: tuple[str, ...] = ()

    @property
    def total_dropped(self) -> int:
        return int(sum(self.dropped_degenerate))


def load_scene(source, *, name: str | None = None, params: SceneParams | None = None) -> Scene:
    """Load a Mitsuba scene (path to an XML file, or a Mitsuba scene dict).

    name: what messages call a dict source (default '<dict>'); a path is named
    as given. params: Mitsuba's -D values and -a folders (`model.scene_params`). Raises `InputError` (one line) on any bad input. Dropped zero-area
    triangles are logged as a warning (`load_scene_with_report` returns them instead).
    """
    scene, report = load_scene_with_report(source, name=name, params=params)
    if report.total_dropped:
        log.warning("%s: dropped %d zero-area triangles", scene.path, report.total_dropped)
    return scene


def load_scene_with_report(source, *, name: str | None = None,
                           params: SceneParams | None = None) -> tuple[Scene, LoadReport]:
    """`load_scene`, also returning a `LoadReport` (dropped triangles, hashed files)."""
    if not isinstance(source, dict) and os.fspath(source).lower().endswith((".gltf", ".glb")):
        return _load_gltf(source, name, params or NO_PARAMS)  # shadowcheck.formats.gltf.EXTENSIONS
    from shadowcheck.truth import variant
    from shadowcheck.truth.trace import release_memory

    t0 = time.perf_counter()
    mi = variant.mitsuba()
    message = None
    try:
        scene, report = _Loader(mi, source, name, params or NO_PARAMS).run()
    except InputError as exc:
        # Re-raised below, outside this block, so that no traceback keeps Mitsuba objects alive.
        message = str(exc)
    finally:
        release_memory()
    if message is not None:
        raise InputError(message)
    report = LoadReport(report.dropped_degenerate, report.files, time.perf_counter() - t0, report.unused_defines,
                        report.notes)
    return scene, report


# ----------------------------------------------------------------------------- helpers


def _class_name(obj) -> str:
    return str(obj).split("[", 1)[0].strip()


def _peek(props, key, default=None):
    """Read a parser property without marking it queried (Mitsuba reports unqueried
    properties as errors: peeking must not hide a typo)."""
    if key not in props:
        return default
    was = props.was_queried(key)
    try:
        return props.get(key)
    finally:
        if not was:
            props.mark_queried(key, False)


def _matrix(transform) -> np.ndarray:
    m = np.array(transform.matrix, dtype=np.float64)
    return m.reshape(4, 4, -1)[..., 0] if m.size != 16 else m.reshape(4, 4)


def _scalar(value) -> float:
    return float(np.asarray(value, dtype=np.float64).ravel()[0])


def _vec3(value) -> np.ndarray:
    return np.asarray(value, dtype=np.float64).reshape(3, -1)[:, 0].copy()


_NOT_FOUND = "not found"


def _file_problem(path: str) -> tuple[str | None, bool]:
    """(None, True) when `path` is a regular file (links followed), else (what it is instead,
    whether it exists: a directory or a FIFO does, a symbolic link loop does not)."""
    try:
        mode = os.stat(path).st_mode
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            return "is a symbolic link loop", False
        if os.path.islink(path):
            return f"is a symbolic link to a missing file ({os.readlink(path)})", False
        if exc.errno in (errno.ENOENT, errno.ENOTDIR):
            return _NOT_FOUND, False
        return f"cannot be read ({exc.strerror})", False
    if stat.S_ISREG(mode):
        return None, True
    return ("is a directory" if stat.S_ISDIR(mode) else "is not a regular file (a FIFO, socket or device)"), True


_CPP_PREFIX = re.compile(r"\[[\w./\\-]+\.(?:cpp|h|inl|py):\d+\]\s*")


def _one_line(text: str, replacements: dict[str, str] | None = None) -> str:
    """Mitsuba's (possibly multi-line, nested) message as one informative line."""
    lines = []
    for raw in str(text).splitlines():
        line = _CPP_PREFIX.sub("", raw).strip()
        if not line:
            continue
        if line.startswith("- ") and lines:
            lines[-1] = f"{lines[-1].rstrip(':')} {line}"
        else:
            lines.append(line)
    line = lines[-1] if lines else type(text).__name__
    for old, new in (replacements or {}).items():
        if old:
            line = line.replace(f'"{old}"', new).replace(old, new)
    line = re.sub(r"\s+", " ", line)
    return line if len(line) <= 400 else line[:397] + "..."


# ----------------------------------------------------------------------------- loader


class _Loader:
    def __init__(self, mi, source, name, params: SceneParams = NO_PARAMS):
        self.mi = mi
        self.params = params
        self.unused_defines: tuple[str, ...] = ()
        self.notes: list[str] = []  # LoadReport.notes: what was loaded other than the file says
        self.tree = scene_tree.TreeEdits()
        if isinstance(source, dict):
            self.is_dict = True
            self.label = name or "<dict>"
            self.path = None
            self.folder = os.getcwd()
        else:
            self.is_dict = False
            self.label = name or os.fspath(source)
            self.path = os.path.abspath(os.fspath(source))
            self.folder = os.path.dirname(self.path)
        self.source = source
        self.state = None
        self.hashed_files: list[str] = []
        # Parse-order positions (indices into state.nodes), filled by _check_nodes:
        self.shape_nodes: list[int] = []  # every <shape>, in file order (= shape ids)
        self.emitter_nodes: list[int] = []  # every top-level emitter that is not an area emitter
        self.area_nodes: dict[int, int] = {}  # shape node -> its area emitter's node

    # -- errors

    def fail(self, message: str):
        raise InputError(message)

    def where(self, node) -> str:
        loc = self.mi.parser.file_location(self.state, node)
        if self.is_dict:
            return f"{self.label}: {loc}"
        return self._relabel(loc)

    def _path_names(self) -> dict[str, str]:
        names = {}
        if self.state is not None and not self.is_dict:
            for f in self.state.files:
                names[str(f)] = self._display(str(f))
        if self.path:
            names[self.path] = self.label
        return names

    def _relabel(self, text: str) -> str:
        """Absolute paths in a message -> the names the user knows (one pass)."""
        names = self._path_names()
        if not names:
            return text
        pattern = re.compile("|".join(re.escape(p) for p in sorted(names, key=len, reverse=True)))
        return pattern.sub(lambda m: names[m.group(0)], text)

    def _display(self, path: str) -> str:
        if path == self.path:
            return self.label
        try:
            rel = os.path.relpath(path, self.folder)
        except ValueError:
            return path
        if rel.startswith(".."):
            return path
        return os.path.join(os.path.dirname(self.label), rel)

    _LOCATED = re.compile(r'^(?:At|Error while loading|While loading)\s+(.+?\s+\(line \d+, col \d+\)|dictionary node "[^"]*"):\s*(.*)$')

    def mitsuba_error(self, exc: Exception, stage: str):
        """Re-raise one of Mitsuba's (multi-line, nested) errors as one InputError line."""
        msg = self._relabel(_one_line(str(exc), {}))
        low = msg.lower()
        if "file not found" in low or ("error while loading" in low and "not found" in low):
            kind = "file not found"
        elif "parsing of xml file" in low:
            kind = "malformed XML"
        elif "unresolved reference" in low:
            kind = "unresolved reference"
        elif "plugin" in low and "not found" in low:
            kind = "unknown plugin"
        elif "unreferenced propert" in low:
            kind = "unknown property"
        else:
            kind = f"Mitsuba could not {stage} the scene"
        missing = re.search(r"undefined parameter: \$(\w+)", msg)
        if missing:
            kind = "missing scene parameter"
            msg = re.sub(r"undefined parameter: \$\w+.*$", f"${missing.group(1)} has no value (give it with -D "
                         f"{missing.group(1)}=VALUE, or a <default> in the file)", msg)
        located = self._LOCATED.match(msg)
        if located:
            where, msg = located.groups()
            if self.is_dict:
                where = f"{self.label}: {where}"
        else:
            where = self.label
        raise InputError(f"{where}: {kind}: {msg}") from None

    # -- stages

    def run(self) -> tuple[Scene, LoadReport]:
        mi = self.mi
        from shadowcheck.truth import variant

        cfg = mi.parser.ParserConfig(variant.variant_name())
        # No merging of meshes / identical objects: each shape keeps its own id, in file order.
        cfg.merge_meshes = False
        cfg.merge_equivalent = False
        # -D values no file uses are reported (LoadReport.unused_defines), not fatal: one sweep's
        # defines serve scenes that use different parameters.
        cfg.unused_parameters = mi.LogLevel.Debug
        digest = hashlib.sha256()
        digest.update(f"shadowcheck-scene tessellation={TESSELLATION_VERSION}\n".encode())
        # Like mi.load_file: relative file names resolve against the scene's folder first, then
        # the -a folders (Mitsuba's own order for `mitsuba -a DIR scene.xml`).
        saved = mi.file_resolver()
        resolver = mi.FileResolver(saved)
        resolver.prepend(self.folder)
        for folder in self.params.search_path:
            resolver.append(folder)
        mi.set_file_resolver(resolver)
        try:
            return self._run(cfg, digest)
        finally:
            mi.set_file_resolver(saved)

    def _run(self, cfg, digest) -> tuple[Scene, LoadReport]:
        mi = self.mi
        if self.is_dict:
            if self.params.defines:
                self.fail(f"{self.label}: -D parameters apply to scene files (a dict has no $name to substitute)")
            digest.update(_canonical(self.source).encode())
            try:
                self.state = mi.parser.parse_dict(cfg, self.source)
            except Exception as exc:  # noqa: BLE001 (Mitsuba raises RuntimeError/TypeError/...)
                self.mitsuba_error(exc, "parse")
        else:
            problem, _ = _file_problem(self.path)
            if problem == _NOT_FOUND:
                self.fail(f"{self.label}: no such scene file")
            if problem:
                self.fail(f"{self.label}: the scene file {problem}")
            with open(self.path, "rb") as fh:
                data = fh.read()
            self._check_well_formed(data, self.label)
            try:
                self.state = mi.parser.parse_file(cfg, self.path, **self.params.as_dict())
            except Exception as exc:  # noqa: BLE001
                self.mitsuba_error(exc, "parse")
            texts = []
            for f in self.state.files:  # the XML itself and every <include>, in parse order
                f = str(f)
                with open(f, "rb") as fh:
                    # named relative to the scene's folder, so that moving the folder keeps the hash
                    name = "" if f == self.path else os.path.relpath(f, self.folder).replace(os.sep, "/")
                    digest.update(b"xml\0" + name.encode() + b"\0")
                    texts.append(fh.read())
                    digest.update(texts[-1])
                self.hashed_files.append(f)
            # The -D values the files use are part of the content (the XML text alone is not).
            used = [(k, v) for k, v in self.params.defines if any(f"${k}".encode() in t for t in texts)]
            self.unused_defines = tuple(k for k, _ in self.params.defines if k not in dict(used))
            if used:  # (nothing added without them: a scene's hash, and its stored truth, stay as they were)
                digest.update(b"defines\0" + json.dumps(used).encode())
        try:
            mi.parser.transform_all(cfg, self.state)
        except Exception as exc:  # noqa: BLE001
            self.mitsuba_error(exc, "load")
        if self.state.nodes[0].type == mi.ObjectType.Scene:  # what a shadow validator loads (truth/scene_tree.py)
            scene_tree.keep_visibility_only(mi, self.state, self.tree)
            self._note_pinholes()
            scene_tree.flatten_instances(mi, self.state, self.tree, self.where)
        self._check_nodes(digest)
        from shadowcheck.truth import mask  # alpha-tested shapes, found while references are node indices

        self.masks = mask.find_masks(mi, self.state)
        try:
            obj = mi.parser.instantiate(cfg, self.state)
        except Exception as exc:  # noqa: BLE001
            self.mitsuba_error(exc, "load")
        if not isinstance(obj, mi.Scene):
            self.fail(f"{self.label}: the root element is not a <scene> (got {_class_name(obj)})")
        try:
            return self._extract(obj, digest.hexdigest())
        finally:
            obj = None  # noqa: F841
            self.state = None

    def _note_pinholes(self):
        for i, was in sorted(self.tree.stubbed.items()):
            if was in scene_tree.PINHOLE_OF:
                node = self.state.nodes[i]
                what = f" '{node.props.id()}'" if node.props.id() else ""
                self.notes.append(
                    f"{self.where(node)}: sensor{what} is a {was} camera: loaded as its pinhole "
                    f"({scene_tree.PINHOLE_OF[was]}: same fov, clip planes and to_world); its aperture "
                    f"({', '.join(scene_tree.LENS_ONLY_KEYS)}) is ignored: each pixel's centre ray is compared")

    @staticmethod
    def _check_well_formed(data: bytes, label: str):
        try:
            ET.fromstring(data)
        except ET.ParseError as exc:
            line, col = exc.position
            msg = re.sub(r":\s*line \d+, column \d+$", "", str(exc))
            raise InputError(f"{label}: malformed XML: {msg} (line {line}, column {col + 1})") from None

    def _resolve(self, ref: str, node, kind: str) -> str:
        """The file `ref` names, found like Mitsuba's file resolver finds it (the first
        candidate that exists); an InputError saying what is wrong when it is not a
        readable regular file (a directory, a symbolic link loop, a FIFO, ...)."""
        if os.path.isabs(ref):
            candidates = [ref]
        else:
            folders = [self.folder]
            if not self.is_dict:
                f_index = node.file_index
                if 0 <= f_index < len(self.state.files):
                    folders.append(os.path.dirname(str(self.state.files[f_index])))
            resolver = self.mi.file_resolver()
            folders += [str(resolver[i]) for i in range(len(resolver))]
            candidates = [os.path.join(folder, ref) for folder in folders]
        problem = None
        for cand in candidates:
            found, exists = _file_problem(cand)
            if found is None:
                return os.path.abspath(cand)
            if exists:  # Mitsuba would take this one
                self.fail(f"{self.where(node)}: {kind} {ref} {found}")
            if problem is None and found != _NOT_FOUND:
                problem = found
        if problem is None:
            self.fail(f"{self.where(node)}: {kind} not found: {ref}")
        self.fail(f"{self.where(node)}: {kind} {ref} {problem}")

    def _check_nodes(self, digest):
        """Reject what we do not support before Mitsuba instantiates anything (clear
        messages with line numbers), and hash every referenced file."""
        mi = self.mi
        OT = mi.ObjectType
        # shape ids: the scene's geometry in file order (instances at their place; group members,
        # shapegroups and the stubs of truth/scene_tree.py are no shape of their own)
        slot_of = {n: sid for sid, (_, n) in enumerate(self.tree.slots)}
        self.shape_nodes = [n for _, n in self.tree.slots]
        field_of = {c: (n.props.plugin_name(), key) for n in self.state.nodes for key, c in scene_tree.children(mi, n)}
        for index, node in enumerate(self.state.nodes):
            props = node.props
            shapes = slot_of.get(index, -1)  # the shape's number in file order
            plugin = props.plugin_name()
            ident = props.id()
            if node.type == OT.Shape and index in self.tree.members:
                ident = ""  # a group member's marker id is no name of the user's
            what = f" '{ident}'" if ident else ""
            if node.type == OT.Shape and index in slot_of:
                area = self._area_child(node)
                if area is not None:
                    self.area_nodes[index] = area
                    if plugin not in AREA_EMITTER_SHAPES:
                        self.fail(
                            f"{self.where(self.state.nodes[area])}: area emitter on shape{what} of unsupported type "
                            f"'{plugin}' (area emitters are supported on: {', '.join(AREA_EMITTER_SHAPES)})"
                        )
            elif node.type == OT.Emitter and plugin != "area":
                self.emitter_nodes.append(index)
            if node.type == OT.Shape and plugin not in SUPPORTED_SHAPES:
                self.fail(
                    f"{self.where(node)}: shape{what} has unsupported type '{plugin}' "
                    f"(supported: {', '.join(SUPPORTED_SHAPES)})"
                )
            elif node.type == OT.Sensor and plugin not in SUPPORTED_SENSORS + NO_IMAGE_SENSORS + (BATCH_SENSOR,):
                self.fail(
                    f"{self.where(node)}: sensor{what} has unsupported type '{plugin}' "
                    f"(supported: {', '.join(SUPPORTED_SENSORS)}, thinlens as its pinhole, {BATCH_SENSOR} of these)"
                )
            elif node.type == OT.Emitter:
                if plugin not in SUPPORTED_EMITTERS + IGNORED_EMITTERS + sunsky.PLUGINS:
                    self.fail(
                        f"{self.where(node)}: emitter{what} has unsupported type '{plugin}' "
                        f"(supported: {', '.join(SUPPORTED_EMITTERS)}; ignored: {', '.join(IGNORED_EMITTERS)}; "
                        f"sky ignored, sun as a directional light: {', '.join(sunsky.PLUGINS)})"
                    )
            elif node.type == OT.Film:
                for key in ("width", "height"):
                    value = _peek(props, key)
                    if value is not None and not isinstance(value, (int, float)):
                        self.fail(f"{self.where(node)}: film {key} must be an integer (got a {type(value).__name__})")
                    if value is not None and not MIN_FILM_SIZE <= value <= MAX_FILM_SIZE:
                        self.fail(
                            f"{self.where(node)}: film {key} {value} out of range "
                            f"[{MIN_FILM_SIZE}, {MAX_FILM_SIZE}]"
                        )
            if "filename" in props and props.type("filename") == mi.Properties.Type.String:
                ref = _peek(props, "filename")
                is_mesh = node.type == OT.Shape and plugin in MESH_FILE_SHAPES
                kind = "mesh file" if is_mesh else "curve file" if plugin in CURVE_SHAPES else "file"
                if node.type == OT.Texture and index in field_of:  # a texture that matters: name its field
                    kind = "{} {} texture file".format(*field_of[index])
                found = self._resolve(ref, node, kind)
                try:
                    with open(found, "rb") as fh:
                        data = fh.read()
                except OSError as exc:
                    self.fail(f"{self.where(node)}: {kind} {ref} cannot be read ({exc.strerror or exc})")
                if is_mesh:
                    problem = mesh_file_problem(plugin, data, shape_index=_peek(props, "shape_index", 0),
                                                face_normals=bool(_peek(props, "face_normals", False)))
                    if problem:
                        mesh = ref if self.is_dict else self._display(found)
                        name = ident or f"{plugin}_{shapes}"  # the name _extract gives the shape
                        which = f"shape {shapes} ('{name}')" if shapes >= 0 else f"shapegroup member ({plugin})"
                        self.fail(f"{self.where(node)}: {which}: {mesh}: {problem}")
                digest.update(b"ref\0" + ref.encode() + b"\0")
                digest.update(data)
                self.hashed_files.append(found)

    def _area_child(self, node) -> int | None:
        """The node index of the area emitter a shape node holds (nested or by <ref>), or None."""
        mi, props = self.mi, node.props
        for key in props.keys():
            kind = props.type(key)
            if kind == mi.Properties.Type.ResolvedReference:
                child = _peek(props, key).index()
            elif kind == mi.Properties.Type.Reference:
                child = self.state.id_to_index.get(_peek(props, key).id())
            else:
                continue
            if child is not None and 0 <= child < len(self.state.nodes):
                target = self.state.nodes[child]
                if target.type == mi.ObjectType.Emitter and target.props.plugin_name() == "area":
                    return int(child)
        return None

    # -- extraction

    def _extract(self, mscene, content_hash: str) -> tuple[Scene, LoadReport]:
        raw = []  # (name, plugin, vertices float64 world, faces int64)
        self.slot_shapes = self._pair_slots(mscene)
        for i, ((slot, node), shape) in enumerate(zip(self.tree.slots, self.slot_shapes)):
            if slot == "instance":  # one Mesh per instance: its group's members, transforms composed
                name = self.state_ids[node] or f"instance_{i}"
                tag = f"{self.label}: shape {i} ('{name}')"
                group, matrix = self.tree.instances[node]
                parts = [transform_mesh(*self._triangles(self.members[m], tag)[1:], matrix @ t)
                         for m, t in scene_tree.group_parts(group, self.tree)]
                v, f = _concat_meshes(parts)
                raw.append((name, "instance", v, f))
                continue
            cls = _class_name(shape)
            plugin = _SHAPE_CLASSES.get(cls, cls.lower())
            name = shape.id() or f"{plugin}_{i}"
            plugin, v, f = self._triangles(shape, f"{self.label}: shape {i} ('{name}')")
            raw.append((name, plugin, v, f))

        views = self._views(mscene.sensors())
        lights, ignored, area_shapes = [], [], {}  # area_shapes: light index -> emitting shape id
        # ignored emitters are `constant` stubs (truth/scene_tree.py): named after what they were
        ignored_names = iter(self.state.nodes[n].props.id() or self.tree.stubbed.get(n, "constant")
                             for n in self.emitter_nodes
                             if self.tree.stubbed.get(n, self.state.nodes[n].props.plugin_name()) in IGNORED_EMITTERS)
        sun_nodes = iter(n for n in self.emitter_nodes if self.state.nodes[n].props.plugin_name() in sunsky.PLUGINS)
        for k, (kind, item) in enumerate(self._light_order(mscene)):
            if kind == "area":
                area_shapes[len(lights)] = item
                lights.append(None)  # made below, from the re-centred triangles
                continue
            cls = _class_name(item)
            plugin = _EMITTER_CLASSES.get(cls, cls.lower())
            if plugin in IGNORED_EMITTERS:
                ignored.append(next(ignored_names, None) or item.id() or plugin)
                continue
            if plugin in sunsky.PLUGINS:  # its sky ignored, its sun a directional light (truth/sunsky.py)
                node = next(sun_nodes)
                sky = self.state.nodes[node].props.id() or f"sunsky_{k}"
                ignored.append(sky)
                sun, note = sunsky.sun_light(self.mi, item, len(lights), sky, self.where(self.state.nodes[node]))
                self.notes.append(note)
                if sun is not None:
                    lights.append(sun)
                continue
            if plugin not in SUPPORTED_EMITTERS or plugin == "area":
                self.fail(f"{self.label}: emitter {k} has unsupported type '{plugin}' (supported: {', '.join(SUPPORTED_EMITTERS)})")
            lights.append(self._light(len(lights), plugin, item))

        origin, meshes, dropped = recentre(self.label, raw)
        from shadowcheck.truth import mask  # alpha-tested shapes (mask BSDFs): their uvs and Cutout

        meshes = mask.with_cutouts(self.mi, self.state, self.masks, self.tree.slots, self.slot_shapes, meshes, where=self.where,
                                   resolve=self._resolve, tree=self.tree, group_parts=scene_tree.group_parts)
        views = [_shift_view(v, origin) for v in views]
        lights = [None if li is None else _shift_light(li, origin) for li in lights]
        if area_shapes:
            sides = self._emitting_sides(mscene, meshes, origin, set(area_shapes.values()))
            for index, sid in area_shapes.items():
                lights[index] = self._area_light(index, meshes[sid], sides[sid])
        self._check_reach(raw, origin, views, lights)
        scene = Scene(
            path=self.label,
            meshes=tuple(meshes),
            views=tuple(views),
            lights=tuple(lights),
            ignored_emitters=tuple(ignored),
            origin=origin,
            content_hash=hash_with_cutouts(content_hash, meshes),  # the holes are content too
            params=self.params,
        )
        return scene, LoadReport(tuple(dropped), tuple(self.hashed_files), 0.0, self.unused_defines, tuple(self.notes))

    def _pair_slots(self, mscene) -> list:
        """Per shape id (`TreeEdits.slots`), the Mitsuba shape (None for an instance); group
        members (marker ids) go to `self.members`."""
        self.members, plain = {}, []
        markers = {marker: m for m, marker in self.tree.members.items()}
        for shape in mscene.shapes():
            m = markers.get(shape.id())
            if m is not None:
                self.members[m] = shape
            else:
                plain.append(shape)
        self.state_ids = {n: self.state.nodes[n].props.id() for _, n in self.tree.slots}
        for n in self.tree.instances:  # the stubs kept their ids
            self.state_ids[n] = self.state.nodes[n].props.id()
        wanted = sum(slot == "shape" for slot, _ in self.tree.slots)
        if wanted != len(plain):
            self.fail(f"{self.label}: Mitsuba made {len(plain)} shapes of the {wanted} in the file "
                      "(shadowcheck cannot pair them up)")
        it = iter(plain)
        return [next(it) if slot == "shape" else None for slot, _ in self.tree.slots]

    def _triangles(self, shape, tag: str) -> tuple[str, np.ndarray, np.ndarray]:
        """(plugin, vertices (V, 3) float64 in the shape's world (or group) frame, faces (F, 3))."""
        mi = self.mi
        cls = _class_name(shape)
        plugin = _SHAPE_CLASSES.get(cls, cls.lower())
        if plugin in ANALYTIC_SHAPES:
            m = _matrix(mi.traverse(shape)["to_world"])
            if not np.isfinite(m).all():
                self.fail(f"{tag}: non-finite to_world transform")
            v, f = transform_mesh(*unit_shape(plugin), m)
        elif plugin in CURVE_SHAPES:  # Mitsuba read the file; its control points are in world space
            p = mi.traverse(shape)
            cp = np.array(p["control_points"], dtype=np.float64).reshape(-1, 4)
            starts = np.array(p["segment_indices"], dtype=np.int64)
            if not np.isfinite(cp).all() or (cp[:, 3] < 0).any():
                self.fail(f"{tag}: non-finite control points or negative radii")
            v, f = curve_tubes(plugin, cp, starts)
        elif shape.is_mesh() and (plugin in MESH_SHAPES or shape.shape_type() in (mi.ShapeType.Mesh, mi.ShapeType.Rectangle)):
            v = np.array(shape.vertex_positions_buffer(), dtype=np.float64).reshape(-1, 3)
            f = np.array(shape.faces_buffer(), dtype=np.int64).reshape(-1, 3)
            if plugin not in MESH_SHAPES:
                plugin = "mesh"
        else:
            self.fail(f"{tag}: unsupported shape type '{plugin}' (supported: {', '.join(SUPPORTED_SHAPES)})")
        if not np.isfinite(v).all():
            self.fail(f"{tag}: non-finite vertex positions")
        if len(f) and (f.min() < 0 or f.max() >= len(v)):
            self.fail(f"{tag}: face indices out of range")
        return plugin, v, f

    def _light_order(self, mscene) -> list[tuple[str, object]]:
        """Every emitter in file order: ("area", shape id) for a shape's area emitter (at
        the shape's place in the file), ("emitter", Mitsuba emitter) for the others.

        Mitsuba lists area emitters among `scene.emitters()` where it met their shapes,
        which need not be the file's order (a <ref> to an emitter declared elsewhere, a
        dict); here the place of each is its node's in the parse (`state.nodes`, file or
        dict order): a shape's for an area emitter, the emitter's own otherwise. The other
        emitters keep Mitsuba's relative order (their nodes' order)."""
        shapes = self.slot_shapes  # per shape id (None: an instance, which emits nothing)
        emitting = [sid for sid, shape in enumerate(shapes) if shape is not None and shape.emitter() is not None]
        others = [e for e in mscene.emitters() if _class_name(e) != "AreaLight"]
        items = [("area", sid) for sid in emitting] + [("emitter", e) for e in others]
        if len(self.shape_nodes) == len(shapes) and len(self.emitter_nodes) == len(others):
            keys = [self.shape_nodes[sid] for sid in emitting] + self.emitter_nodes
        else:  # nodes and objects do not pair up: Mitsuba's own order, areas where it lists them
            order, areas = [], iter(emitting)
            for e in mscene.emitters():
                order.append(("area", next(areas, None)) if _class_name(e) == "AreaLight" else ("emitter", e))
            return [(kind, item) for kind, item in order if item is not None]
        return [item for _, item in sorted(zip(keys, items), key=lambda pair: pair[0])]

    def _emitting_sides(self, mscene, meshes, origin, shape_ids) -> dict[int, np.ndarray]:
        """Per emitting shape id, (F,) bool per face of its Mesh: True where the face emits on
        the side opposite to its right-hand winding normal.

        Mitsuba's area emitter is one-sided: it emits where light leaves on the side of the
        shape's shading normal (AreaLight::eval tests cos_theta(si.wi) in the shading frame;
        sample_direction the sampled normal), which `flip_normals` negates and vertex normals
        may set. Rather than re-deriving each plugin's convention (rectangle, disk, sphere,
        cube, mesh files, mirrored to_world), Mitsuba is asked: one short ray per face of our
        triangles, against the Mitsuba scene itself, from just off the face's centroid through
        it; the face emits on the side of the hit's `sh_frame.n`. Faces whose ray does not
        end on the same shape near the centroid (geometry within a hair of it) take the
        majority side of the others (all of them: the shape's `flip_normals`)."""
        import drjit as dr  # mitsuba/drjit: the loader lives in truth/

        mi = self.mi
        shapes = self.slot_shapes
        out = {}
        for sid in sorted(shape_ids):
            mesh = meshes[sid]
            if len(mesh.faces) == 0:
                out[sid] = np.zeros(0, bool)
                continue
            tri = mesh.vertices.astype(np.float64)[mesh.faces] + origin  # world frame, the float32 corners
            cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
            twice = np.linalg.norm(cross, axis=-1)
            ok = twice > 0.0
            n = np.zeros_like(cross)
            n[ok] = cross[ok] / twice[ok, None]
            centre = tri.mean(axis=1)
            # off the face by a fraction of its size (far more than the chord error of our
            # tessellation of a curved shape), and at least float32 resolution of the coordinates
            reach = np.maximum(0.05 * np.sqrt(0.5 * twice), 64 * 2.0**-24 * (1.0 + np.abs(centre).max(axis=1)))
            start = centre + reach[:, None] * n
            ray = mi.Ray3f(mi.Point3f(*[mi.Float(start[:, k]) for k in range(3)]),
                           mi.Vector3f(*[mi.Float(-n[:, k]) for k in range(3)]))
            ray.maxt = mi.Float(2.0 * reach)
            si = mscene.ray_intersect(ray)
            same = si.is_valid() & (si.shape == mi.ShapePtr(shapes[sid]))
            dr.eval(same, si.p, si.sh_frame.n)
            hit = np.array(same, dtype=bool)
            p = np.stack([np.array(c, np.float64) for c in (si.p.x, si.p.y, si.p.z)], axis=-1)
            sh = np.stack([np.array(c, np.float64) for c in (si.sh_frame.n.x, si.sh_frame.n.y, si.sh_frame.n.z)], axis=-1)
            hit &= ok & (np.linalg.norm(p - centre, axis=-1) <= 2.0 * reach)
            cos = np.einsum("ij,ij->i", sh, n)
            back = cos < 0.0
            decided = hit & (np.abs(cos) > 1e-3)
            if decided.any():
                majority = bool(back[decided].sum() * 2 > decided.sum())
            else:  # no face could ask (another surface within a hair of all of them): Mitsuba's flag, which
                # turns our winding's side (its own mesh buffers; our analytic tessellations wind outward / +z)
                node = self.state.nodes[self.shape_nodes[sid]] \
                    if len(self.shape_nodes) == len(shapes) and self.shape_nodes[sid] >= 0 else None
                majority = bool(node is not None and _peek(node.props, "flip_normals", False))
            out[sid] = np.where(decided, back, majority)
            del si, ray, same
        return out

    def _area_light(self, index: int, mesh, back: np.ndarray) -> Light:
        """The area light of an emitting shape (its Mesh in the scene frame): the
        AreaEmitter of exactly its triangles, each facing its emitting side."""
        tag = f"{self.label}: shape {mesh.shape_id} ('{mesh.name}')"
        node = self.area_nodes.get(self.shape_nodes[mesh.shape_id]) if mesh.shape_id < len(self.shape_nodes) else None
        if node is not None:
            tag = f"{self.where(self.state.nodes[node])}: area emitter of shape {mesh.shape_id} ('{mesh.name}')"
        if len(mesh.faces) and (back.all() or not back.any()):
            try:  # every face emits on the same side of its winding: the usual case
                emitter = AreaEmitter.from_mesh(mesh, flip=bool(back.all()))
            except ValueError:
                emitter = None
        else:  # faces emitting on either side of their winding (vertex normals against it): per face
            tri = mesh.vertices.astype(np.float64)[mesh.faces]
            cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
            twice = np.linalg.norm(cross, axis=-1)
            keep = np.isfinite(twice) & (twice > 0.0)
            normals = cross[keep] / np.where(keep, twice, 1.0)[keep, None]
            normals[back[keep]] *= -1.0
            emitter = AreaEmitter(mesh.shape_id, tri[keep], normals, 0.5 * twice[keep]) if keep.any() else None
        if emitter is None:
            self.fail(f"{tag}: the emitting shape has zero area (an area emitter needs a surface)")
        return area_light(index, mesh.name, emitter)

    def _check_reach(self, raw, origin, views, lights):
        check_reach(self.label, raw, origin, views, lights)

    def _views(self, sensors) -> list[View]:
        """The image sensors in order, a batch's children in its place (Mitsuba's batch renders
        each child into its own W/n x H slice of the batch film, and exposes each child's
        parameters and film under the child's name); sensors without a film image are skipped
        with a note, or one line when nothing else is left."""
        views, skipped = [], []
        for k, sensor in enumerate(sensors):
            cls = _class_name(sensor)
            name = sensor.id() or f"sensor_{k}"
            if cls in _NO_IMAGE_CLASSES:
                skipped.append(f"sensor {k} ('{name}', a {_NO_IMAGE_CLASSES[cls]})")
            elif cls == "BatchSensor":
                p = self.mi.traverse(sensor)
                # every sensor has a shutter: the children's names, in order
                children = list(dict.fromkeys(key[: -len(".shutter_open")] for key in p.keys()
                                              if key.endswith(".shutter_open")))
                for child in children:
                    kind = "perspective" if f"{child}.x_fov" in p else "orthographic"
                    tag = f"{self.label}: sensor {k} ('{name}', batch) child '{child}'"
                    if f"{child}.near_clip" not in p:  # not a camera (a meter: Mitsuba gives it no clip planes)
                        self.fail(f"{tag}: not a camera (a batch's children must be perspective, orthographic "
                                  "or thinlens to compare shadows on)")
                    size = tuple(int(x) for x in p[f"{child}.film.size"])
                    views.append(self._view_of(tag, child, kind, size, size, (0, 0), p, f"{child}."))
            else:
                views.append(self._view(k, sensor))
        if skipped and not views:
            self.fail(f"{self.label}: no sensor with a film image to compare shadows on: {', '.join(skipped)} "
                      f"(supported: {', '.join(SUPPORTED_SENSORS)}, thinlens as its pinhole, {BATCH_SENSOR} of these)")
        if skipped:
            self.notes.append(f"{self.label}: skipped {', '.join(skipped)}: no film image to compare shadows on")
        return views

    def _view(self, k: int, sensor) -> View:
        mi = self.mi
        cls = _class_name(sensor)
        kind = _SENSOR_CLASSES.get(cls)
        name = sensor.id() or f"sensor_{k}"
        tag = f"{self.label}: sensor {k} ('{name}')"
        if kind is None:
            self.fail(f"{tag}: unsupported sensor type '{cls}' (supported: {', '.join(SUPPORTED_SENSORS)})")
        film = sensor.film()
        size = tuple(int(x) for x in film.size())
        crop = tuple(int(x) for x in film.crop_size())
        offset = tuple(int(x) for x in film.crop_offset())
        return self._view_of(tag, name, kind, size, crop, offset, mi.traverse(sensor), "")

    def _view_of(self, tag, name, kind, size, crop, offset, p, prefix) -> View:
        """A View from a sensor's parameters `p` (under `prefix`: a batch child's name and a dot)."""
        if crop != size or offset != (0, 0):
            self.fail(f"{tag}: crop windows are not supported (film {size[0]}x{size[1]}, crop {crop[0]}x{crop[1]} at {offset})")
        w, h = size
        for label, value in (("width", w), ("height", h)):
            if not MIN_FILM_SIZE <= value <= MAX_FILM_SIZE:
                self.fail(f"{tag}: film {label} {value} out of range [{MIN_FILM_SIZE}, {MAX_FILM_SIZE}]")
        to_world = _matrix(p[prefix + "to_world"])
        near, far = _scalar(p[prefix + "near_clip"]), _scalar(p[prefix + "far_clip"])
        fov, pp = 0.0, (0.0, 0.0)
        if kind == "perspective":
            fov = _scalar(p[prefix + "x_fov"])
            pp = (_scalar(p[prefix + "principal_point_offset_x"]), _scalar(p[prefix + "principal_point_offset_y"]))
        values = np.concatenate([to_world.ravel(), [near, far, fov, *pp]])
        if not np.isfinite(values).all():
            self.fail(f"{tag}: non-finite to_world / clip / fov values")
        if not 0.0 < near < far:
            self.fail(f"{tag}: need 0 < near_clip < far_clip (got {near}, {far})")
        if abs(np.linalg.det(to_world[:3, :3])) == 0.0:
            self.fail(f"{tag}: singular to_world transform")
        return View(name=name, kind=kind, to_world=to_world, width=w, height=h, near=near, far=far, fov_x_deg=fov, principal_point=pp)

    def _light(self, index: int, kind: str, emitter) -> Light:
        p = self.mi.traverse(emitter)
        name = emitter.id() or f"{kind}_{index}"
        tag = f"{self.label}: light {index} ('{name}')"
        keys = set(p.keys())
        to_world = _matrix(p["to_world"]) if "to_world" in keys else None
        position = direction = None
        cutoff = beam = 0.0
        if kind == "point":
            if "position" in keys:
                position = _vec3(p["position"])
            else:
                position = to_world[:3, 3].copy()
            if to_world is None:
                to_world = np.eye(4)
                to_world[:3, 3] = position
        else:
            axis = to_world[:3, 2]
            norm = np.linalg.norm(axis)
            if not np.isfinite(norm) or norm == 0.0:
                self.fail(f"{tag}: degenerate to_world (no direction)")
            direction = axis / norm
            if kind == "spot":
                position = to_world[:3, 3].copy()
                cutoff, beam = _scalar(p["cutoff_angle"]), _scalar(p["beam_width"])
        frustum = (0.0, 0.0)
        if kind == "projector":  # its fov and its irradiance texture's aspect, from Mitsuba's own mapping
            from shadowcheck.truth.projector import projector_frustum

            position = to_world[:3, 3].copy()
            if abs(np.linalg.det(to_world[:3, :3])) == 0.0:
                self.fail(f"{tag}: singular to_world transform")
            frustum = projector_frustum(self.mi, emitter, to_world)
            if not all(np.isfinite(t) and t > 0.0 for t in frustum):
                self.fail(f"{tag}: degenerate projector frustum (tangents {frustum[0]:.4g}, {frustum[1]:.4g})")
        values = [to_world.ravel(), [cutoff, beam]]
        values += [x for x in (position, direction) if x is not None]
        if not np.isfinite(np.concatenate(values)).all():
            self.fail(f"{tag}: non-finite position / direction / angles")
        return Light(
            index=index, name=name, kind=kind, position=position, direction=direction,
            to_world=to_world, cutoff_deg=cutoff, beam_width_deg=beam, frustum_tan=frustum,
        )


# ----------------------------------------------------------------------------- mesh files
# What Mitsuba would take from a ply / obj / serialized file, read the way Mitsuba reads it
# (src/shapes/{ply,obj,serialized}.cpp): its PLY lists are triangles (a count of 3 and three
# indices), OBJ indices count from 1 and name vertices above their line, .serialized indices
# are uint32. Each reader returns the first problem as a phrase (None: nothing wrong), so that
# the loader names the file and its element in one line.


def mesh_file_problem(plugin: str, data: bytes, *, shape_index=0, face_normals: bool = False) -> str | None:
    """What is wrong with a mesh file's bytes for Mitsuba's `plugin` reader ("ply", "obj",
    "serialized"), as a phrase naming the element ("face 3 index 1000000 out of range (the
    mesh has 8 vertices)"), or None."""
    if plugin == "ply":
        return _ply_problem(data)
    if plugin == "obj":
        return _obj_problem(data, face_normals)
    return _serialized_problem(data, shape_index)


# PLY type names Mitsuba knows -> numpy codes (without byte order).
_PLY_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1", "short": "i2", "int16": "i2",
    "ushort": "u2", "uint16": "u2", "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "long": "i8", "ulong": "u8", "half": "f2", "float16": "f2", "float": "f4", "float32": "f4",
    "double": "f8", "float64": "f8",
}
_PLY_KEYWORDS = "ply, format, comment, element, property, end_header"
_PLY_INDEX_LISTS = ("vertex_index", "vertex_indices")  # Mitsuba's names, in the order it looks


@dataclass
class _PlyElement:
    name: str
    count: int
    props: list  # (name, numpy code, count code or None for a scalar)


def _ply_header(data: bytes):
    """(format, elements, offset of the body) or a problem phrase; Mitsuba's header grammar."""
    pos, number, fmt, seen_ply, elements = 0, 0, None, False, []
    while True:
        end = data.find(b"\n", pos)
        if end < 0:
            if not seen_ply:
                return "not a PLY file (it does not begin with a 'ply' line)"
            return "the PLY header has no 'end_header' line (not a PLY file, or cut short)"
        number += 1
        tokens = data[pos:end].decode("latin-1").split()
        pos = end + 1
        if not tokens or tokens[0] == "comment":
            continue
        key, rest = tokens[0], tokens[1:]
        where = f"PLY header line {number}"
        if not seen_ply:
            if key != "ply":
                return "not a PLY file (it does not begin with a 'ply' line)"
            if rest:
                return f"{where}: unexpected text after 'ply'"
            seen_ply = True
        elif key == "format":
            if fmt is not None:
                return f"{where}: a second 'format' line"
            if len(rest) != 2 or rest[0] not in ("ascii", "binary_little_endian", "binary_big_endian"):
                return f"{where}: expected 'format ascii|binary_little_endian|binary_big_endian 1.0'"
            if rest[1] != "1.0":
                return f"{where}: PLY version {rest[1]!r} (Mitsuba reads 1.0)"
            fmt = rest[0]
        elif key == "element":
            if len(rest) != 2 or not rest[1].isdigit():
                return f"{where}: expected 'element NAME COUNT' with a count of 0 or more"
            elements.append(_PlyElement(rest[0], int(rest[1]), []))
        elif key == "property":
            if fmt is None or not elements:
                return f"{where}: 'property' before the 'format' and 'element' lines"
            if rest[:1] == ["list"]:
                if len(rest) != 4 or rest[1] not in _PLY_TYPES or rest[2] not in _PLY_TYPES:
                    return f"{where}: expected 'property list COUNT_TYPE INDEX_TYPE NAME' with PLY types"
                elements[-1].props.append((rest[3], _PLY_TYPES[rest[2]], _PLY_TYPES[rest[1]]))
            else:
                if len(rest) != 2 or rest[0] not in _PLY_TYPES:
                    return f"{where}: expected 'property TYPE NAME' with a PLY type (e.g. float)"
                elements[-1].props.append((rest[1], _PLY_TYPES[rest[0]], None))
        elif key == "end_header":
            break
        elif key == "ply":
            return f"{where}: a second 'ply' line"
        else:
            return f"{where}: unknown keyword {key!r} (Mitsuba's PLY reader knows {_PLY_KEYWORDS})"
    if fmt is None:
        return "the PLY header has no 'format' line"
    return fmt, elements, pos


def _ply_problem(data: bytes) -> str | None:
    header = _ply_header(data)
    if isinstance(header, str):
        return header
    fmt, elements, body = header
    named = {}
    for el in elements:
        named.setdefault(el.name, el)
    vertex, face = named.get("vertex"), named.get("face")
    if vertex is None or vertex.count == 0:
        return "no vertices (the header declares " + ("0 vertices)" if vertex else "no 'vertex' element)")
    scalars = {name for name, _, count in vertex.props if count is None}
    missing = [c for c in "xyz" if c not in scalars]
    if missing:
        return f"the vertex element has no {missing[0]!r} property"
    if face is None or face.count == 0:
        return "no faces (the header declares " + ("0 faces)" if face else "no 'face' element)")
    lists = [name for name, _, count in face.props if count is not None]
    index_list = next((n for n in _PLY_INDEX_LISTS if n in lists), None)
    if index_list is None:
        return "the face element has no 'vertex_indices' list"
    read = _ply_binary if fmt != "ascii" else _ply_ascii
    return read(data, body, elements, face, index_list, vertex.count, ">" if fmt == "binary_big_endian" else "<")


def _ply_faces(counts: dict, indices, vertices: int, complete: int) -> str | None:
    """The first bad face among the `complete` records read: a list that is not a triangle,
    an index out of [0, vertices)."""
    first_bad_count = complete
    for name, c in counts.items():
        wrong = np.flatnonzero(c != 3)
        if len(wrong) and wrong[0] < first_bad_count:
            first_bad_count, bad_list, bad_n = int(wrong[0]), name, c[wrong[0]]
    idx = indices[:first_bad_count]
    bad = (idx < 0) | (idx >= vertices)
    if idx.dtype.kind == "f":
        bad |= np.isnan(idx)
    if bad.any():
        f, k = np.argwhere(bad)[0]
        value = idx[f, k].item()
        what = "is negative" if value < 0 else "out of range"
        return f"face {f} index {value} {what} (the mesh has {vertices} vertices; PLY face indices count from 0)"
    if first_bad_count < complete:
        return f"face {first_bad_count} has a {bad_list} list of {bad_n.item()} entries (Mitsuba reads triangles only)"
    return None


def _ply_truncated(el: _PlyElement, got: int, detail: str) -> str:
    return f"truncated: the header declares {el.count} '{el.name}' records, the file holds {got} ({detail})"


def _ply_binary(data, body, elements, face, index_list, vertices, order) -> str | None:
    offset = body
    for el in elements:
        fields = []
        for i, (name, code, count) in enumerate(el.props):
            if count is None:
                fields.append((f"s{i}", order + code))
            else:  # Mitsuba's layout: a count and three items
                fields += [(f"c{i}", order + count), (f"l{i}", order + code, (3,))]
        dt = np.dtype(fields)
        have = min(el.count, (len(data) - offset) // dt.itemsize) if dt.itemsize else el.count
        if el is face:
            rec = np.frombuffer(data, dt, count=have, offset=offset)
            names = {f"c{i}": name for i, (name, _, count) in enumerate(el.props) if count is not None}
            counts = {name: rec[c] for c, name in names.items()}
            j = next(i for i, (name, _, count) in enumerate(el.props) if name == index_list and count is not None)
            problem = _ply_faces(counts, rec[f"l{j}"], vertices, have)
            if problem:
                return problem
        if have < el.count:
            return _ply_truncated(el, have, f"{len(data) - body} bytes after the header")
        offset += el.count * dt.itemsize
    if offset != len(data):
        return f"{len(data) - offset} bytes after the last element (Mitsuba rejects trailing content)"
    return None


def _ply_ascii(data, body, elements, face, index_list, vertices, order) -> str | None:
    tokens = data[body:].split()
    pos = 0
    for el in elements:
        width = sum(1 if count is None else 4 for _, _, count in el.props)
        have = min(el.count, (len(tokens) - pos) // width) if width else el.count
        if el is face:
            table = np.array(tokens[pos:pos + have * width], dtype=bytes).reshape(have, width)
            counts, indices, col = {}, None, 0
            try:
                for name, code, count in el.props:
                    if count is not None:
                        counts[name] = _ascii_numbers(table[:, col], "i8", name)
                        if name == index_list and indices is None:
                            indices = _ascii_numbers(table[:, col + 1:col + 4], "f8" if code[0] == "f" else "i8", name)
                        col += 4
                    else:
                        col += 1
            except ValueError as exc:
                return str(exc)
            problem = _ply_faces(counts, indices, vertices, have)
            if problem:
                return problem
        if have < el.count:
            return _ply_truncated(el, have, f"{len(tokens)} numbers after the header")
        pos += el.count * width
    if pos != len(tokens):
        return f"{len(tokens) - pos} numbers after the last element (Mitsuba rejects trailing content)"
    return None


def _ascii_numbers(column: np.ndarray, code: str, name: str) -> np.ndarray:
    try:
        return column.astype(code)
    except ValueError:
        for face, token in enumerate(column.reshape(len(column), -1)):
            for t in token:
                try:
                    np.array([t]).astype(code)
                except ValueError:
                    raise ValueError(f"face {face}: {t.decode('latin-1')!r} in its {name} list is not a number") from None
        raise


_OBJ_CORNER = re.compile(rb"([+-]?\d+)(?:/([+-]?\d*)(?:/([+-]?\d*))?)?")
_OBJ_VERTEX_LINE = re.compile(rb"^[ \t\r]*v[ \t]", re.M)


def _obj_problem(data: bytes, face_normals: bool) -> str | None:
    """Mitsuba's OBJ reader: a face corner's vertex must be defined above its line; texture
    coordinate and normal indices are checked against the whole file; no relative indices."""
    total = len(_OBJ_VERTEX_LINE.findall(data))
    seen = {"v": 0, "vt": 0, "vn": 0}
    late = []  # (line, kind, index) of texture/normal references, checked against the totals
    triangles = 0
    for number, raw in enumerate(data.split(b"\n"), 1):
        line = raw.lstrip(b" \t\r")
        head = line.split(None, 1)[0] if line else b""
        if head in (b"v", b"vt", b"vn") and line[len(head):len(head) + 1] in (b" ", b"\t"):
            seen[head.decode()] += 1
        elif head == b"f" and line[1:2] in (b" ", b"\t"):
            corners = 0
            for token in line[2:].split():
                m = _OBJ_CORNER.fullmatch(token)
                if m is None:
                    break  # where Mitsuba stops reading the line
                v = int(m.group(1))
                if v == 0:
                    return f"line {number}: face vertex index 0 (OBJ indices count from 1)"
                if v < 0:
                    return (f"line {number}: face vertex index {v}: relative (negative) indices are not "
                            "supported by Mitsuba's OBJ reader")
                if v > seen["v"]:
                    if v <= total:
                        return (f"line {number}: face vertex index {v} names a vertex defined below this line "
                                f"({seen['v']} above it; Mitsuba reads vertices before the faces that use them)")
                    return f"line {number}: face vertex index {v} out of range (the mesh has {total} vertices)"
                for kind, text in (("vt", m.group(2)), ("vn", m.group(3))):
                    if text and int(text) != 0 and not (kind == "vn" and face_normals):
                        late.append((number, kind, int(text)))
                corners += 1
            triangles += max(0, corners - 2)
    names = {"vt": "texture coordinate", "vn": "normal"}
    for number, kind, index in late:
        if not 1 <= index <= seen[kind]:
            return f"line {number}: face {names[kind]} index {index} out of range (the file has {seen[kind]})"
    if total == 0:
        return "no vertices (no 'v' lines)"
    if triangles == 0:
        return "no faces (no 'f' line with 3 or more vertices)"
    return None


_SERIALIZED_MAGIC, _SERIALIZED_VERSIONS = 0x041C, (3, 4)


def _serialized_problem(data: bytes, shape_index) -> str | None:
    if len(data) < 4 or struct.unpack_from("<H", data)[0] != _SERIALIZED_MAGIC:
        return "not a Mitsuba .serialized file (no 0x041C format identifier)"
    version = struct.unpack_from("<H", data, 2)[0]
    if version not in _SERIALIZED_VERSIONS:
        return f".serialized version {version} (Mitsuba reads 3 and 4)"
    if not isinstance(shape_index, int) or shape_index < 0:
        return f"shape_index {shape_index!r} is not an index (0 or more)"
    offset = 0
    if shape_index:
        count = struct.unpack_from("<I", data, len(data) - 4)[0] if len(data) >= 8 else 0
        if shape_index >= count:
            return f"shape_index {shape_index} out of range (the file holds {count} meshes)"
        size = 8 if version == 4 else 4
        at = len(data) - 4 - size * (count - shape_index)
        offset = struct.unpack_from("<Q" if size == 8 else "<I", data, at)[0] if at >= 4 else len(data)
        if offset + 4 > len(data):
            return f"the end-of-file dictionary points mesh {shape_index} outside the file"
    try:
        raw = zlib.decompressobj().decompress(data[offset + 4:])
    except zlib.error as exc:
        return f"mesh {shape_index}: damaged compressed data ({exc})"
    p = 4
    if version == 4:
        p = raw.find(b"\0", 4) + 1
        if p == 0:
            return f"mesh {shape_index}: truncated (no end to its name)"
    if len(raw) < p + 16:
        return f"mesh {shape_index}: truncated (no vertex and triangle counts)"
    flags = struct.unpack_from("<I", raw)[0]
    vertices, triangles = struct.unpack_from("<QQ", raw, p)
    if vertices == 0:
        return f"mesh {shape_index}: no vertices"
    if triangles == 0:
        return f"mesh {shape_index}: no faces (0 triangles)"
    per_vertex = 3 + 3 * bool(flags & 0x1) + 2 * bool(flags & 0x2) + 3 * bool(flags & 0x8)
    faces_at = p + 16 + vertices * per_vertex * (8 if flags & 0x2000 else 4)
    if len(raw) < faces_at + 12 * triangles:
        return (f"mesh {shape_index}: truncated (it declares {vertices} vertices and {triangles} triangles, "
                f"its data ends {faces_at + 12 * triangles - len(raw)} bytes short)")
    faces = np.frombuffer(raw, "<u4", count=3 * triangles, offset=faces_at).reshape(-1, 3)
    bad = np.argwhere(faces >= vertices)
    if len(bad):
        f, k = bad[0]
        return f"mesh {shape_index}: face {f} index {faces[f, k]} out of range (the mesh has {vertices} vertices)"
    return None


def recentre(label: str, raw) -> tuple[np.ndarray, list[Mesh], list[int]]:
    """Re-centre shapes on their bounding box, in float64, before rounding to float32; drop
    the triangles that have zero area in float32. raw: (name, source, vertices (V, 3) float64
    world, faces (F, 3) int) per shape, in shape-id order. Returns (origin, meshes, dropped
    per shape id); InputError when there is no geometry. Every scene format goes through here."""
    nonempty = [v for _, _, v, _ in raw if len(v)]
    if not nonempty or not any(len(f) for *_, f in raw):
        raise InputError(f"{label}: the scene has no geometry")
    allv = np.concatenate(nonempty)
    origin = 0.5 * (allv.min(axis=0) + allv.max(axis=0))
    meshes, dropped = [], []
    for sid, (name, plugin, v, f) in enumerate(raw):
        v32 = (v - origin).astype(np.float32)
        if len(f):
            cross = np.cross(v32[f[:, 1]].astype(np.float64) - v32[f[:, 0]], v32[f[:, 2]].astype(np.float64) - v32[f[:, 0]])
            keep = np.any(cross != 0.0, axis=1)
            dropped.append(int((~keep).sum()))
            f = f[keep]
        else:
            dropped.append(0)
        meshes.append(Mesh(name, sid, v32, np.ascontiguousarray(f, dtype=np.int32), plugin))
    if not any(len(m.faces) for m in meshes):
        raise InputError(f"{label}: the scene has no geometry (every triangle has zero area)")
    return origin, meshes, dropped


def check_reach(label: str, raw, origin, views, lights):
    """Every coordinate of the re-centred scene must stay within MAX_COORDINATE (views and
    lights already in the re-centred frame)."""
    limit = MAX_COORDINATE
    for sid, (name, _, v, _) in enumerate(raw):
        if len(v):
            reach = float(np.abs(v - origin).max())
            if not reach <= limit:
                raise InputError(f"{label}: shape {sid} ('{name}'): vertices {reach:.3g} units from the scene's centre "
                                 f"(at most {limit:.0e} is supported: float32 rendering)")
    for k, view in enumerate(views):
        reach = float(np.abs(view.eye).max())
        if not reach <= limit:
            raise InputError(f"{label}: sensor {k} ('{view.name}'): eye {reach:.3g} units from the scene's centre "
                             f"(at most {limit:.0e} is supported)")
    for li in lights:
        if li.position is not None:
            reach = float(np.abs(li.position).max())
            if not reach <= limit:
                hint = "; use a directional light" if li.kind == "point" else ""
                raise InputError(f"{label}: light {li.index} ('{li.name}'): position {reach:.3g} units from the "
                                 f"scene's centre (at most {limit:.0e} is supported{hint})")


def _load_gltf(path, name: str | None, params: SceneParams = NO_PARAMS) -> tuple[Scene, LoadReport]:
    """A glTF scene (`shadowcheck.formats.gltf`, numpy only: no Mitsuba object is made),
    re-centred and checked exactly like an XML scene. `-a` folders are searched for its
    buffer and image files; glTF has no `$name`, so every `-D` is reported unused."""
    from dataclasses import replace

    from shadowcheck.formats.gltf import read_gltf

    t0 = time.perf_counter()
    label = name or os.fspath(path)
    content = read_gltf(os.fspath(path), label, search_path=params.search_path)
    origin, meshes, dropped = recentre(label, content.shapes)
    meshes = [replace(m, uvs=uvs, cutout=cutout) if cutout is not None else m
              for m, (uvs, cutout) in zip(meshes, content.surfaces)]  # alphaMode MASK primitives
    views = [_shift_view(v, origin) for v in content.views]
    lights = [_shift_light(li, origin) for li in content.lights]
    check_reach(label, content.shapes, origin, views, lights)
    scene = Scene(path=label, meshes=tuple(meshes), views=tuple(views), lights=tuple(lights), origin=origin,
                  content_hash=hash_with_cutouts(content.content_hash, meshes), params=params)
    return scene, LoadReport(tuple(dropped), tuple(content.files), time.perf_counter() - t0,
                             unused_defines=tuple(k for k, _ in params.defines), notes=tuple(content.notes))


def _shift_view(view: View, origin: np.ndarray) -> View:
    from dataclasses import replace

    m = view.to_world.copy()
    m[:3, 3] -= origin
    return replace(view, to_world=m)


def _shift_light(light: Light, origin: np.ndarray) -> Light:
    from dataclasses import replace

    m = None
    if light.to_world is not None:
        m = light.to_world.copy()
        m[:3, 3] -= origin
    pos = None if light.position is None else light.position - origin
    return replace(light, to_world=m, position=pos)


def _canonical(obj) -> str:
    """A deterministic text for a scene dict (for its content hash)."""

    def conv(x):
        if isinstance(x, dict):
            return {str(k): conv(v) for k, v in sorted(x.items(), key=lambda kv: str(kv[0]))}
        if isinstance(x, (list, tuple)):
            return [conv(v) for v in x]
        if isinstance(x, (bool, int, str)) or x is None:
            return x
        if isinstance(x, float):
            return repr(x)
        if isinstance(x, np.ndarray):
            return {"ndarray": str(x.dtype), "shape": list(x.shape), "sha256": hashlib.sha256(np.ascontiguousarray(x).tobytes()).hexdigest()}
        try:  # Mitsuba / Dr.Jit values (transforms, vectors): their numbers
            return {"type": type(x).__name__, "values": np.asarray(x.matrix if hasattr(x, "matrix") else x, dtype=np.float64).ravel().tolist()}
        except Exception:  # noqa: BLE001
            return {"type": type(x).__name__, "repr": repr(x)}

    return json.dumps(conv(obj), sort_keys=True)


def _concat_meshes(parts) -> tuple[np.ndarray, np.ndarray]:
    """[(vertices, faces)] -> one (vertices (V, 3) float64, faces (F, 3) int64)."""
    if not parts:
        return np.zeros((0, 3)), np.zeros((0, 3), np.int64)
    offsets = np.cumsum([0] + [len(v) for v, _ in parts[:-1]])
    return (np.concatenate([v for v, _ in parts]),
            np.concatenate([np.asarray(f, np.int64) + o for (_, f), o in zip(parts, offsets)]))
