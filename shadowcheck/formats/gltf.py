"""glTF 2.0 (`.gltf`, `.glb`) -> the pieces of a `Scene`, in world coordinates (numpy only).

pygltflib reads the container (JSON, the GLB chunks, data URIs) into its dataclasses;
everything that decides geometry is decoded and checked here, with numpy, so that bad
input is one line naming the file and the field (`accessors[3].count`):

- meshes: every primitive of every mesh a node of the scene places (the node hierarchy,
  TRS or matrix), one shape per primitive, in depth-first node order; TRIANGLES only,
  indexed or not; POSITION float32, or integer with KHR_mesh_quantization; sparse
  accessors; skins and morph targets with non-zero weights are refused (the pose would
  change the triangles);
- cameras -> `View` (Mitsuba's camera frame: the glTF camera looks down its -z with +y up,
  Mitsuba's along +z with +x to the left, so to_world = node @ diag(-1, 1, -1)); the
  node's scale is dropped (glTF cameras do not scale). Perspective: yfov, aspectRatio,
  znear, zfar (absent: infinite, so the far plane is put just beyond the scene's
  bounding box, `INFINITE_FAR_MARGIN`); orthographic: xmag/ymag (the film's half extents)
  as the view's scale. glTF has no film: `DEFAULT_FILM_WIDTH` wide, the height from the
  camera's aspect ratio (4:3 without one); `--width/--height` override it;
- KHR_lights_punctual: point, spot (outerConeAngle -> `cutoff_deg`, innerConeAngle ->
  `beam_width_deg`: full intensity inside the inner cone, none outside the outer),
  directional; lights point down their node's -z. `range` is an attenuation hint and
  does not limit the shadow test.

Lights and views are numbered in the same depth-first node order. The content hash
covers the .gltf/.glb bytes and every buffer they use.
"""

from __future__ import annotations

import base64
import binascii
import hashlib
import json
import math
import os
import struct
import urllib.parse
import warnings
from dataclasses import dataclass, field

import numpy as np

from shadowcheck.errors import InputError
from shadowcheck.formats.gltf_schema import is_int as _is_int, is_number as _is_number, schema_problem
from shadowcheck.model.scene import Light, View

EXTENSIONS = (".gltf", ".glb")
#: glTF has no film size: this width, and the height that gives the camera's aspect ratio.
DEFAULT_FILM_WIDTH = 640
DEFAULT_ASPECT = 4.0 / 3.0  # a perspective camera without aspectRatio
#: zfar absent (an infinite projection): far = this x the distance from the eye to the
#: farthest corner of the scene's bounding box (and at least 2 x znear).
INFINITE_FAR_MARGIN = 1.5
FORMAT_VERSION = "1"  # part of the content hash: bump when the same file would give other triangles

_COMPONENT_DTYPES = {5120: "i1", 5121: "u1", 5122: "i2", 5123: "u2", 5125: "u4", 5126: "f4"}
_COMPONENT_NAMES = {5120: "BYTE", 5121: "UNSIGNED_BYTE", 5122: "SHORT", 5123: "UNSIGNED_SHORT",
                    5125: "UNSIGNED_INT", 5126: "FLOAT"}
_TYPE_SIZES = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}
_MODES = {0: "POINTS", 1: "LINES", 2: "LINE_LOOP", 3: "LINE_STRIP", 4: "TRIANGLES", 5: "TRIANGLE_STRIP",
          6: "TRIANGLE_FAN"}
#: Required extensions that change what the triangles are, and why they are refused.
GEOMETRY_EXTENSIONS = {
    "KHR_draco_mesh_compression": "Draco-compressed geometry",
    "EXT_meshopt_compression": "meshoptimizer-compressed buffers",
    "EXT_mesh_gpu_instancing": "GPU instancing of meshes",
    "KHR_mesh_quantization": None,  # read here
    "KHR_lights_punctual": None,  # read here
}
#: Required extensions that change only appearance (never a shadow): accepted.
APPEARANCE_PREFIXES = ("KHR_materials_", "KHR_texture_basisu", "EXT_texture_webp", "KHR_texture_transform")
_GLB_MAGIC, _GLB_JSON, _GLB_BIN = 0x46546C67, 0x4E4F534A, 0x004E4942


@dataclass
class GltfContent:
    """What a glTF file holds, in its own world coordinates (float64).

    shapes: (name, source, vertices (V, 3) float64, faces (F, 3) int64), one per primitive
    placed by a node. surfaces: per shape, (uvs, Cutout) of an alphaMode MASK material, else
    (None, None). views, lights: in world coordinates. files: every file hashed (the
    glTF itself first). content_hash: sha256 of their bytes.
    """

    shapes: list = field(default_factory=list)
    surfaces: list = field(default_factory=list)  # per shape: (uvs (V, 2) or None, Cutout or None)
    notes: list = field(default_factory=list)  # what was chosen for the file, one line each (LoadReport.notes)
    views: list = field(default_factory=list)
    lights: list = field(default_factory=list)
    files: list = field(default_factory=list)
    content_hash: str = ""


def read_gltf(path: str, label: str, *, search_path=()) -> GltfContent:
    """Read a .gltf or .glb file (`label`: the name messages use). search_path: folders where
    buffer and image files are looked for after the file's own folder (Mitsuba's `-a`).
    InputError on bad input."""
    return _Reader(path, label, search_path).run()


# ----------------------------------------------------------------------------- small checks


def _numbers(value, n: int) -> np.ndarray | None:
    if not isinstance(value, (list, tuple)) or len(value) != n or not all(_is_number(x) for x in value):
        return None
    return np.asarray(value, np.float64)


def _quat_matrix(q: np.ndarray) -> np.ndarray:
    x, y, z, w = q / np.linalg.norm(q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def _without_scale(m: np.ndarray) -> np.ndarray | None:
    """The rigid part of a node's world matrix (columns normalised), or None when it is
    degenerate, shears or mirrors (cameras and lights have a frame, not a shape; a mirrored
    camera has no defined meaning in glTF)."""
    r = m[:3, :3]
    lengths = np.linalg.norm(r, axis=0)
    if not np.all(np.isfinite(lengths)) or np.any(lengths == 0.0):
        return None
    r = r / lengths
    if not np.allclose(r.T @ r, np.eye(3), atol=1e-5) or np.linalg.det(r) < 0.0:
        return None
    out = np.eye(4)
    out[:3, :3] = r
    out[:3, 3] = m[:3, 3]
    return out


# ----------------------------------------------------------------------------- reader


class _Reader:
    def __init__(self, path: str, label: str, search_path=()):
        self.path = os.path.abspath(path)
        self.folder = os.path.dirname(self.path)
        self.folders = [self.folder, *[os.path.abspath(f) for f in search_path]]
        self.label = label
        self.binary = path.lower().endswith(".glb")
        self.digest = hashlib.sha256()
        self.digest.update(f"shadowcheck-scene gltf={FORMAT_VERSION}\n".encode())
        self.content = GltfContent()
        self.buffers: dict[int, bytes] = {}

    def fail(self, message: str):
        raise InputError(f"{self.label}: {message}")

    # -- container

    def run(self) -> GltfContent:
        try:
            with open(self.path, "rb") as fh:
                data = fh.read()
        except FileNotFoundError:
            self.fail("no such scene file")
        except IsADirectoryError:
            self.fail("the scene file is a directory")
        except OSError as exc:
            self.fail(f"the scene file cannot be read ({exc.strerror or exc})")
        self.digest.update(b"gltf\0" + data)
        self.content.files.append(self.path)
        self.gltf = self._parse(data)
        self._check_extensions()
        try:
            self._walk()
        except (AttributeError, TypeError, KeyError, IndexError) as exc:
            # a field of the wrong JSON type (an object where a number belongs, ...): pygltflib keeps it as given
            self.fail(f"malformed glTF: a field has the wrong type ({type(exc).__name__}: {exc})")
        if not self.content.shapes or not any(len(f) for *_, f in self.content.shapes):
            self.fail("the scene has no geometry (no node of the scene places a mesh with triangles)")
        self._finish_far_planes()
        self.content.content_hash = self.digest.hexdigest()
        return self.content

    def _parse(self, data: bytes):
        import pygltflib  # the container: JSON into dataclasses, GLB chunks

        blob = None
        if self.binary:
            text, blob = self._glb_chunks(data)
        else:
            text = data
        try:
            raw = json.loads(text.decode("utf-8"))
        except UnicodeDecodeError as exc:
            self.fail(f"malformed glTF JSON: not UTF-8 ({exc.reason} at byte {exc.start})")
        except json.JSONDecodeError as exc:
            self.fail(f"malformed glTF JSON: {exc.msg} (line {exc.lineno}, column {exc.colno})")
        if not isinstance(raw, dict):
            self.fail("malformed glTF JSON: the top level is not an object")
        asset = raw.get("asset")
        version = asset.get("version") if isinstance(asset, dict) else None
        if not isinstance(version, str):
            self.fail("asset.version missing (not a glTF 2.0 file)")
        if not version.startswith("2."):
            self.fail(f"asset.version {version!r}: only glTF 2.x is supported")
        self.raw = raw
        problem = schema_problem(raw)
        if problem:
            self.fail(problem)
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                gltf = pygltflib.GLTF2.gltf_from_json(json.dumps(raw))
        except Exception as exc:  # noqa: BLE001 (dataclasses-json raises KeyError/TypeError/ValueError/...)
            self.fail(f"malformed glTF: {type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}")
        if blob is not None:
            gltf.set_binary_blob(blob)
        self.blob = blob
        return gltf

    def _glb_chunks(self, data: bytes) -> tuple[bytes, bytes | None]:
        """The JSON and BIN chunks of a GLB, each checked against the header's lengths."""
        if len(data) < 20:
            self.fail(f"not a GLB file ({len(data)} bytes, shorter than a GLB header and chunk)")
        magic, version, length = struct.unpack_from("<III", data)
        if magic != _GLB_MAGIC:
            self.fail("not a GLB file (it does not begin with 'glTF')")
        if version != 2:
            self.fail(f"GLB version {version} (only 2 is supported)")
        if length != len(data):
            self.fail(f"GLB header length {length} but the file has {len(data)} bytes (cut short or padded)")
        chunks, at = [], 12
        while at < length:
            if at + 8 > length:
                self.fail(f"GLB chunk {len(chunks)}: header cut short at byte {at}")
            size, kind = struct.unpack_from("<II", data, at)
            if at + 8 + size > length:
                self.fail(f"GLB chunk {len(chunks)}: length {size} runs past the end of the file")
            chunks.append((kind, data[at + 8:at + 8 + size]))
            at += 8 + size
        if not chunks or chunks[0][0] != _GLB_JSON:
            self.fail("GLB: the first chunk is not JSON")
        blob = chunks[1][1] if len(chunks) > 1 and chunks[1][0] == _GLB_BIN else None
        return chunks[0][1], blob

    def _check_extensions(self):
        required = self.raw.get("extensionsRequired", [])
        if not isinstance(required, list) or not all(isinstance(e, str) for e in required):
            self.fail("extensionsRequired is not a list of names")
        for name in required:
            if name in GEOMETRY_EXTENSIONS:
                why = GEOMETRY_EXTENSIONS[name]
                if why:
                    self.fail(f"extensionsRequired: {name} ({why}) is not supported: the triangles cannot be read")
            elif not name.startswith(APPEARANCE_PREFIXES):
                self.fail(f"extensionsRequired: {name} is not supported (it may change the geometry)")
        used = self.raw.get("extensionsUsed", [])
        self.quantized = isinstance(used, list) and "KHR_mesh_quantization" in used

    # -- buffers and accessors

    def _list(self, name: str) -> list:
        value = getattr(self.gltf, name, None)
        return value if isinstance(value, list) else []

    def _item(self, name: str, index, where: str):
        items = self._list(name)
        if not _is_int(index) or not 0 <= index < len(items):
            self.fail(f"{where} {index!r} out of range (the file has {len(items)} {name})")
        return items[index]

    def _buffer(self, index: int, where: str) -> bytes:
        if index in self.buffers:
            return self.buffers[index]
        buf = self._item("buffers", index, where)
        tag = f"buffers[{index}]"
        length = buf.byteLength
        if not _is_int(length) or length < 1:
            self.fail(f"{tag}.byteLength {length!r} is not a positive integer")
        uri = buf.uri
        if uri is None:
            if not self.binary or index != 0 or self.blob is None:
                self.fail(f"{tag} has no uri (only the first buffer of a .glb may use the BIN chunk)")
            data = self.blob
        elif not isinstance(uri, str):
            self.fail(f"{tag}.uri is not a string")
        elif uri.startswith("data:"):
            head, _, payload = uri.partition(",")
            if not head.endswith(";base64"):
                self.fail(f"{tag}.uri: a data URI that is not base64")
            try:
                data = base64.b64decode(payload, validate=True)
            except (binascii.Error, ValueError):
                self.fail(f"{tag}.uri: damaged base64 data")
        else:
            name = urllib.parse.unquote(uri)
            if "://" in name:
                self.fail(f"{tag}.uri {uri!r}: only files beside the scene and data URIs are read")
            found = self._find(name)
            try:
                with open(found, "rb") as fh:
                    data = fh.read()
            except FileNotFoundError:
                self.fail(f"{tag}.uri: buffer file not found: {name}")
            except IsADirectoryError:
                self.fail(f"{tag}.uri: buffer file {name} is a directory")
            except OSError as exc:
                self.fail(f"{tag}.uri: buffer file {name} cannot be read ({exc.strerror or exc})")
            self.content.files.append(found)
        if len(data) < length:
            self.fail(f"{tag}: byteLength {length} but the data has {len(data)} bytes")
        self.digest.update(f"buffer {index}\0".encode() + data[:length])
        self.buffers[index] = data[:length]
        return self.buffers[index]

    def _find(self, name: str) -> str:
        """The first of the search folders that holds `name` (else where it would be beside the file)."""
        for folder in self.folders:
            found = os.path.normpath(os.path.join(folder, name))
            if os.path.exists(found):
                return found
        return os.path.normpath(os.path.join(self.folder, name))

    def _view_bytes(self, index, where: str) -> tuple[bytes, int, int | None]:
        """(the bytes of bufferViews[index], its length, its byteStride or None)."""
        view = self._item("bufferViews", index, where)
        tag = f"bufferViews[{index}]"
        data = self._buffer(view.buffer, f"{tag}.buffer")
        offset = view.byteOffset or 0
        length, stride = view.byteLength, view.byteStride
        if not _is_int(offset) or offset < 0:
            self.fail(f"{tag}.byteOffset {offset!r} is not an integer >= 0")
        if not _is_int(length) or length < 1:
            self.fail(f"{tag}.byteLength {length!r} is not a positive integer")
        if offset + length > len(data):
            self.fail(f"{tag}: bytes [{offset}, {offset + length}) run past buffers[{view.buffer}] ({len(data)} bytes)")
        if stride is not None and (not _is_int(stride) or not 4 <= stride <= 252):
            self.fail(f"{tag}.byteStride {stride!r} out of range [4, 252]")
        return data[offset:offset + length], length, stride

    def accessor(self, index, where: str, *, types: tuple[str, ...], components: tuple[int, ...]) -> np.ndarray:
        """accessors[index] as a (count, n) array of its component type (sparse applied)."""
        acc = self._item("accessors", index, where)
        tag = f"accessors[{index}]"
        if acc.type not in types:
            self.fail(f"{tag}.type {acc.type!r} for {where} (expected {' or '.join(types)})")
        if acc.componentType not in components:
            names = ", ".join(_COMPONENT_NAMES[c] for c in components)
            got = _COMPONENT_NAMES.get(acc.componentType, repr(acc.componentType))
            self.fail(f"{tag}.componentType {got} for {where} (expected {names})")
        count = acc.count
        if not _is_int(count) or count < 1:
            self.fail(f"{tag}.count {count!r} is not a positive integer")
        n = _TYPE_SIZES[acc.type]
        dtype = np.dtype("<" + _COMPONENT_DTYPES[acc.componentType])
        element = n * dtype.itemsize
        if acc.bufferView is None:
            values = np.zeros((count, n), dtype)
        else:
            data, length, stride = self._view_bytes(acc.bufferView, f"{tag}.bufferView")
            offset = acc.byteOffset or 0
            if not _is_int(offset) or offset < 0 or offset % dtype.itemsize:
                self.fail(f"{tag}.byteOffset {offset!r} is not a multiple of its component size {dtype.itemsize}")
            stride = stride or element
            if stride < element:
                self.fail(f"{tag}: byteStride {stride} of its bufferView is smaller than one element ({element} bytes)")
            end = offset + stride * (count - 1) + element
            if end > length:
                self.fail(f"{tag}: count {count} runs past bufferViews[{acc.bufferView}] "
                          f"(needs {end} bytes, the view has {length})")
            values = np.ndarray((count, n), dtype, buffer=data, offset=offset, strides=(stride, dtype.itemsize)).copy()
        if acc.sparse is not None:
            self._apply_sparse(acc.sparse, values, tag, dtype)
        return values

    def _apply_sparse(self, sparse, values: np.ndarray, tag: str, dtype: np.dtype):
        count = sparse.count
        if not _is_int(count) or not 1 <= count <= len(values):
            self.fail(f"{tag}.sparse.count {count!r} out of range [1, {len(values)}]")
        idx_info, val_info = sparse.indices, sparse.values
        if idx_info is None or val_info is None:
            self.fail(f"{tag}.sparse needs indices and values")
        if idx_info.componentType not in (5121, 5123, 5125):
            self.fail(f"{tag}.sparse.indices.componentType {idx_info.componentType!r} (expected an unsigned integer)")
        idx = self._plain(idx_info, np.dtype("<" + _COMPONENT_DTYPES[idx_info.componentType]), count, 1,
                          f"{tag}.sparse.indices")[:, 0].astype(np.int64)
        if np.any(idx >= len(values)) or np.any(np.diff(idx) <= 0):
            self.fail(f"{tag}.sparse.indices: not strictly increasing indices below count {len(values)}")
        values[idx] = self._plain(val_info, dtype, count, values.shape[1], f"{tag}.sparse.values")

    def _plain(self, info, dtype, count: int, n: int, tag: str) -> np.ndarray:
        data, length, _ = self._view_bytes(info.bufferView, f"{tag}.bufferView")
        offset = info.byteOffset or 0
        if not _is_int(offset) or offset < 0:
            self.fail(f"{tag}.byteOffset {offset!r} is not an integer >= 0")
        size = count * n * dtype.itemsize
        if offset + size > length:
            self.fail(f"{tag}: {count} elements run past bufferViews[{info.bufferView}] ({length} bytes)")
        return np.frombuffer(data, dtype, count=count * n, offset=offset).reshape(count, n)

    def positions(self, index, where: str) -> np.ndarray:
        comps = (5126, 5120, 5121, 5122, 5123) if self.quantized else (5126,)
        raw = self.accessor(index, where, types=("VEC3",), components=comps)
        acc = self.gltf.accessors[index]
        return _to_float(raw, bool(acc.normalized))

    def texcoords(self, index, where: str) -> np.ndarray:
        comps = (5126, 5120, 5121, 5122, 5123) if self.quantized else (5126, 5121, 5123)
        raw = self.accessor(index, where, types=("VEC2",), components=comps)
        acc = self.gltf.accessors[index]
        if raw.dtype.kind != "f" and not self.quantized and not acc.normalized:
            self.fail(f"accessors[{index}] ({where}): integer texture coordinates must be normalized")
        return _to_float(raw, bool(acc.normalized))

    # -- the node hierarchy

    def _walk(self):
        scenes = self._list("scenes")
        if scenes:
            which = self.gltf.scene if self.gltf.scene is not None else 0
            scene = self._item("scenes", which, "scene")
            roots = scene.nodes or []
            where = f"scenes[{which}].nodes"
        else:  # no scene: every node that is nobody's child
            children = {c for node in self._list("nodes") for c in (node.children or []) if _is_int(c)}
            roots = [i for i in range(len(self._list("nodes"))) if i not in children]
            where = "nodes"
        if not isinstance(roots, list):
            self.fail(f"{where} is not a list of node indices")
        seen: set[int] = set()
        stack = [(r, np.eye(4), f"{where}[{k}]") for k, r in reversed(list(enumerate(roots)))]
        while stack:  # depth first, in file order
            index, parent, ref = stack.pop()
            node = self._item("nodes", index, ref)
            if index in seen:
                self.fail(f"nodes[{index}] appears twice in the node hierarchy (a cycle or a shared child)")
            seen.add(index)
            world = parent @ self._local(node, index)
            self._visit(index, node, world)
            kids = node.children or []
            if not isinstance(kids, list):
                self.fail(f"nodes[{index}].children is not a list")
            stack.extend((c, world, f"nodes[{index}].children[{k}]") for k, c in reversed(list(enumerate(kids))))

    def _local(self, node, index: int) -> np.ndarray:
        tag = f"nodes[{index}]"
        if node.matrix is not None:
            m = _numbers(node.matrix, 16)
            if m is None or not np.isfinite(m).all():
                self.fail(f"{tag}.matrix is not 16 finite numbers")
            m = m.reshape(4, 4).T  # column-major
            if not np.allclose(m[3], [0, 0, 0, 1]):
                self.fail(f"{tag}.matrix is not an affine transform (its last row is {m[3].tolist()})")
            return m
        t = _numbers(node.translation if node.translation is not None else [0, 0, 0], 3)
        r = _numbers(node.rotation if node.rotation is not None else [0, 0, 0, 1], 4)
        s = _numbers(node.scale if node.scale is not None else [1, 1, 1], 3)
        for name, v in (("translation", t), ("rotation", r), ("scale", s)):
            if v is None or not np.isfinite(v).all():
                self.fail(f"{tag}.{name} is not {3 if name != 'rotation' else 4} finite numbers")
        if np.linalg.norm(r) == 0.0:
            self.fail(f"{tag}.rotation is a zero quaternion")
        m = np.eye(4)
        m[:3, :3] = _quat_matrix(r) * s
        m[:3, 3] = t
        return m

    def _node_name(self, node, index: int, fallback: str) -> str:
        return node.name if isinstance(node.name, str) and node.name else f"{fallback}_{index}"

    def _visit(self, index: int, node, world: np.ndarray):
        if node.mesh is not None:
            self._mesh(index, node, world)
        if node.camera is not None:
            self._camera(index, node, world)
        ext = node.extensions if isinstance(node.extensions, dict) else {}
        punctual = ext.get("KHR_lights_punctual")
        if punctual is not None:
            self._light(index, node, world, punctual)

    # -- meshes

    def _mesh(self, index: int, node, world: np.ndarray):
        tag = f"nodes[{index}]"
        mesh = self._item("meshes", node.mesh, f"{tag}.mesh")
        if node.skin is not None:
            self.fail(f"{tag}.skin: skinned meshes are not supported (the pose changes the triangles)")
        prims = mesh.primitives
        if not isinstance(prims, list) or not prims:
            self.fail(f"meshes[{node.mesh}].primitives is empty")
        raw_node = self.raw["nodes"][index]
        weights = raw_node.get("weights") if raw_node.get("weights") is not None else mesh.weights
        if weights is not None and not (isinstance(weights, list) and all(_is_number(w) for w in weights)):
            self.fail(f"{tag}.weights is not a list of numbers")
        base = node.name if isinstance(node.name, str) and node.name else (
            mesh.name if isinstance(mesh.name, str) and mesh.name else f"mesh_{node.mesh}")
        for k, prim in enumerate(prims):
            where = f"meshes[{node.mesh}].primitives[{k}]"
            mode = 4 if prim.mode is None else prim.mode
            if mode != 4:
                self.fail(f"{where}.mode {mode} ({_MODES.get(mode, 'unknown')}): only TRIANGLES (4) is supported")
            if prim.targets and weights and any(w != 0 for w in weights):
                self.fail(f"{where}.targets: morph targets with non-zero weights are not supported")
            ext = prim.extensions if isinstance(prim.extensions, dict) else {}
            for name in ("KHR_draco_mesh_compression",):
                if name in ext:
                    self.fail(f"{where}.extensions: {name} is not supported")
            attrs = prim.attributes
            pos_index = getattr(attrs, "POSITION", None)
            if pos_index is None:
                self.fail(f"{where}.attributes.POSITION missing")
            local = self.positions(pos_index, f"{where}.attributes.POSITION")
            if not np.isfinite(local).all():
                bad = int(np.argwhere(~np.isfinite(local))[0][0])
                self.fail(f"accessors[{pos_index}] ({where}.attributes.POSITION): vertex {bad} is not finite")
            if prim.indices is not None:
                idx = self.accessor(prim.indices, f"{where}.indices", types=("SCALAR",),
                                    components=(5121, 5123, 5125))[:, 0].astype(np.int64)
                if len(idx) % 3:
                    self.fail(f"accessors[{prim.indices}] ({where}.indices): count {len(idx)} is not a multiple of 3")
                if idx.max() >= len(local):
                    bad = int(np.argmax(idx >= len(local)))
                    self.fail(f"accessors[{prim.indices}] ({where}.indices): index {int(idx[bad])} at {bad} is past "
                              f"the vertex count {len(local)}")
                faces = idx.reshape(-1, 3)
            else:
                if len(local) % 3:
                    self.fail(f"{where}: {len(local)} vertices without indices is not a multiple of 3")
                faces = np.arange(len(local), dtype=np.int64).reshape(-1, 3)
            v = local @ world[:3, :3].T + world[:3, 3]
            if not np.isfinite(v).all():
                self.fail(f"{where}: non-finite vertex positions after nodes[{index}]'s transform")
            name = base if len(prims) == 1 else f"{base}#{k}"
            self.content.shapes.append((name, "gltf", v, faces))
            self.content.surfaces.append(self._cutout(prim, where, len(local)))

    # -- alpha masks

    def _cutout(self, prim, where: str, vertices: int):
        """(uvs, Cutout) of a primitive whose material is alphaMode MASK, else (None, None).

        alpha = baseColorFactor[3] x the baseColorTexture's alpha at its TEXCOORD_n (glTF's
        rule; linear, never sRGB); a hole where alpha < alphaCutoff (default 0.5). The
        sampler's wrap (both axes alike) and magFilter (NEAREST or LINEAR) are the cut-out's;
        KHR_texture_transform becomes its `to_uv`. OPAQUE and BLEND surfaces are opaque."""
        from shadowcheck.model.scene import Cutout

        if prim.material is None:
            return None, None
        self._item("materials", prim.material, f"{where}.material")
        raw = self.raw["materials"][prim.material]
        tag = f"materials[{prim.material}]"
        if raw.get("alphaMode", "OPAQUE") not in ("OPAQUE", "MASK", "BLEND"):
            self.fail(f"{tag}.alphaMode {raw.get('alphaMode')!r} (expected OPAQUE, MASK or BLEND)")
        if raw.get("alphaMode") != "MASK":
            return None, None
        cutoff = raw.get("alphaCutoff", 0.5)
        if not _is_number(cutoff) or not 0.0 <= cutoff < math.inf:
            self.fail(f"{tag}.alphaCutoff {cutoff!r} is not a number >= 0")
        pbr = raw.get("pbrMetallicRoughness", {})
        factor = pbr.get("baseColorFactor", [1.0, 1.0, 1.0, 1.0])
        if _numbers(factor, 4) is None or not all(0.0 <= f <= 1.0 for f in factor):
            self.fail(f"{tag}.pbrMetallicRoughness.baseColorFactor is not 4 numbers in [0, 1]")
        attrs = prim.attributes
        color = getattr(attrs, "COLOR_0", None)
        accessors = self._list("accessors")
        if _is_int(color) and 0 <= color < len(accessors) and accessors[color].type == "VEC4":
            self.fail(f"{where}.attributes.COLOR_0: vertex-colour alpha in an alphaMode MASK material is not supported")
        info = pbr.get("baseColorTexture")
        if info is None:
            return None, Cutout(opacity=float(factor[3]), cutoff=float(cutoff), source=f"{tag} baseColorFactor")
        itag = f"{tag}.pbrMetallicRoughness.baseColorTexture"
        if not isinstance(info, dict):
            self.fail(f"{itag} is not an object")
        texcoord = info.get("texCoord", 0)
        to_uv = np.eye(3)
        transform = (info.get("extensions") or {}).get("KHR_texture_transform") if isinstance(
            info.get("extensions"), dict) else None
        if isinstance(transform, dict):
            to_uv, texcoord = self._texture_transform(transform, f"{itag}.extensions.KHR_texture_transform", texcoord)
        if not _is_int(texcoord) or texcoord < 0:
            self.fail(f"{itag}.texCoord {texcoord!r} is not an index")
        uv_index = getattr(attrs, f"TEXCOORD_{texcoord}", None)
        if uv_index is None:
            self.fail(f"{where}.attributes.TEXCOORD_{texcoord} missing (the alpha mask's texture reads it)")
        uvs = self.texcoords(uv_index, f"{where}.attributes.TEXCOORD_{texcoord}")
        if len(uvs) != vertices:
            self.fail(f"accessors[{uv_index}] ({where}.attributes.TEXCOORD_{texcoord}): count {len(uvs)} is not the "
                      f"vertex count {vertices}")
        if not np.isfinite(uvs).all():
            self.fail(f"accessors[{uv_index}] ({where}.attributes.TEXCOORD_{texcoord}): non-finite texture coordinates")
        texture = self._item("textures", info.get("index"), f"{itag}.index")
        ttag = f"textures[{info.get('index')}]"
        wrap, filt = self._sampler(texture.sampler, f"{ttag}.sampler")
        if texture.source is None:
            self.fail(f"{ttag}.source missing (only PNG and JPEG images are read for alpha masks)")
        alpha, name = self._image_alpha(texture.source, f"{ttag}.source")
        opacity = (alpha * np.float32(factor[3])).astype(np.float32)
        return uvs.astype(np.float32), Cutout(opacity=opacity, cutoff=float(cutoff), wrap=wrap, filter=filt,
                                              to_uv=to_uv, source=name)

    def _texture_transform(self, ext: dict, tag: str, texcoord):
        """KHR_texture_transform as a (3, 3) uv matrix: translation x rotation x scale."""
        offset = _numbers(ext.get("offset", [0.0, 0.0]), 2)
        scale = _numbers(ext.get("scale", [1.0, 1.0]), 2)
        rotation = ext.get("rotation", 0.0)
        if offset is None or scale is None or not _is_number(rotation) or not (
                np.isfinite(offset).all() and np.isfinite(scale).all() and math.isfinite(rotation)):
            self.fail(f"{tag}: offset, rotation and scale must be finite numbers")
        c, s_ = math.cos(rotation), math.sin(rotation)
        t = np.array([[1, 0, offset[0]], [0, 1, offset[1]], [0, 0, 1.0]])
        r = np.array([[c, -s_, 0], [s_, c, 0], [0, 0, 1.0]])  # the extension's column-major GLSL mat3, as rows
        return t @ r @ np.diag([scale[0], scale[1], 1.0]), ext.get("texCoord", texcoord)

    _WRAPS = {10497: "repeat", 33071: "clamp", 33648: "mirror"}

    def _sampler(self, index, tag: str) -> tuple[str, str]:
        if index is None:
            return "repeat", "bilinear"  # glTF: no sampler = repeat, auto filtering
        sampler = self._item("samplers", index, tag)
        wrap_s = 10497 if sampler.wrapS is None else sampler.wrapS
        wrap_t = 10497 if sampler.wrapT is None else sampler.wrapT
        where = f"samplers[{index}]"
        for key, value in (("wrapS", wrap_s), ("wrapT", wrap_t)):
            if value not in self._WRAPS:
                self.fail(f"{where}.{key} {value!r} (expected 10497 REPEAT, 33071 CLAMP_TO_EDGE or 33648 MIRRORED_REPEAT)")
        if wrap_s != wrap_t:
            self.fail(f"{where}: wrapS {wrap_s} and wrapT {wrap_t} differ (an alpha mask wraps both axes alike)")
        mag = sampler.magFilter
        if mag not in (None, 9728, 9729):
            self.fail(f"{where}.magFilter {mag!r} (expected 9728 NEAREST or 9729 LINEAR)")
        return self._WRAPS[wrap_s], "nearest" if mag == 9728 else "bilinear"

    def _image_alpha(self, index, tag: str) -> tuple[np.ndarray, str]:
        """(H, W) float32 alpha in [0, 1] of images[index] (PNG or JPEG; no alpha channel: 1)."""
        import io

        from PIL import Image, UnidentifiedImageError

        image = self._item("images", index, tag)
        where = f"images[{index}]"
        if image.bufferView is not None:
            data, _, _ = self._view_bytes(image.bufferView, f"{where}.bufferView")
            name = f"{where} (bufferView {image.bufferView})"
        elif isinstance(image.uri, str) and image.uri.startswith("data:"):
            try:
                data = base64.b64decode(image.uri.partition(",")[2], validate=True)
            except (binascii.Error, ValueError):
                self.fail(f"{where}.uri: damaged base64 data")
            name = f"{where} (data URI)"
        elif isinstance(image.uri, str):
            name = urllib.parse.unquote(image.uri)
            found = self._find(name)
            try:
                with open(found, "rb") as fh:
                    data = fh.read()
            except OSError as exc:
                self.fail(f"{where}.uri: alpha-mask image {name} cannot be read "
                          f"({'not found' if isinstance(exc, FileNotFoundError) else exc.strerror or exc})")
            self.content.files.append(found)
        else:
            self.fail(f"{where} has neither a uri nor a bufferView")
        self.digest.update(f"image {index}\0".encode() + data)
        try:
            with Image.open(io.BytesIO(data)) as im:
                if im.format not in ("PNG", "JPEG"):
                    self.fail(f"{where}: {im.format} image (alpha masks read PNG and JPEG)")
                if "A" in im.getbands():
                    alpha = np.asarray(im.getchannel("A"), np.float64)
                    top = 65535.0 if alpha.max(initial=0) > 255 else 255.0
                elif im.mode == "P" and "transparency" in im.info:
                    alpha, top = np.asarray(im.convert("RGBA").getchannel("A"), np.float64), 255.0
                else:
                    alpha, top = np.full((im.height, im.width), 1.0), 1.0
        except (UnidentifiedImageError, OSError, ValueError) as exc:
            self.fail(f"{where}: not a readable PNG or JPEG image ({exc})")
        return (alpha / top).astype(np.float32), name

    # -- cameras

    def _camera(self, index: int, node, world: np.ndarray):
        tag = f"nodes[{index}]"
        cam = self._item("cameras", node.camera, f"{tag}.camera")
        where = f"cameras[{node.camera}]"
        frame = _without_scale(world)
        if frame is None:
            self.fail(f"{tag}: a camera node needs a rotation (its world matrix shears, mirrors or is singular)")
        to_world = frame @ np.diag([-1.0, 1.0, -1.0, 1.0])  # glTF camera (-z forward, +x right) -> Mitsuba's
        name = node.name if isinstance(node.name, str) and node.name else (cam.name or f"camera_{node.camera}")
        if cam.type == "perspective":
            p = cam.perspective
            if p is None:
                self.fail(f"{where}.perspective missing")
            yfov, aspect, znear, zfar = p.yfov, p.aspectRatio, p.znear, p.zfar
            if not _is_number(yfov) or not 0.0 < yfov < math.pi:
                self.fail(f"{where}.perspective.yfov {yfov!r} out of range (0, pi) radians")
            if aspect is not None and (not _is_number(aspect) or not 0.0 < aspect < 1e6 or not math.isfinite(aspect)):
                self.fail(f"{where}.perspective.aspectRatio {aspect!r} is not a positive number")
            if not _is_number(znear) or not 0.0 < znear < 1e30:
                self.fail(f"{where}.perspective.znear {znear!r} is not a positive number")
            if zfar is not None and (not _is_number(zfar) or not znear < zfar < math.inf):
                self.fail(f"{where}.perspective.zfar {zfar!r} is not a number above znear {znear}")
            aspect = float(aspect) if aspect is not None else DEFAULT_ASPECT
            fov_x = 2.0 * math.degrees(math.atan(math.tan(yfov / 2.0) * aspect))
            if not fov_x < 180.0:
                self.fail(f"{where}.perspective: yfov {yfov} with aspectRatio {aspect} is a horizontal field of "
                          "view of 180 degrees or more")
            w, h = _film(aspect)
            view = View(name=name, kind="perspective", to_world=to_world, width=w, height=h, near=float(znear),
                        far=math.inf if zfar is None else float(zfar), fov_x_deg=fov_x)
        elif cam.type == "orthographic":
            o = cam.orthographic
            if o is None:
                self.fail(f"{where}.orthographic missing")
            for key in ("xmag", "ymag"):
                value = getattr(o, key)
                if not _is_number(value) or value == 0.0 or not math.isfinite(value) or abs(value) > 1e30:
                    self.fail(f"{where}.orthographic.{key} {value!r} is not a non-zero number")
            if not _is_number(o.znear) or not 0.0 <= o.znear < 1e30:
                self.fail(f"{where}.orthographic.znear {o.znear!r} is not a number >= 0")
            if not _is_number(o.zfar) or not o.znear < o.zfar < 1e30:
                self.fail(f"{where}.orthographic.zfar {o.zfar!r} is not a number above znear {o.znear}")
            xmag, ymag = abs(float(o.xmag)), abs(float(o.ymag))
            to_world = to_world @ np.diag([xmag, xmag, 1.0, 1.0])  # film x in [-1, 1] -> [-xmag, xmag]
            w, h = _film(xmag / ymag)
            # Mitsuba's near clip must be > 0; an orthographic znear of 0 starts the rays on the eye plane
            near = float(o.znear) if o.znear > 0 else 1e-6 * float(o.zfar)
            view = View(name=name, kind="orthographic", to_world=to_world, width=w, height=h, near=near,
                        far=float(o.zfar))
        else:
            self.fail(f"{where}.type {cam.type!r} (expected perspective or orthographic)")
        self.content.views.append(view)

    def _finish_far_planes(self):
        """zfar absent: the far plane just beyond the farthest corner of the scene's bounds."""
        if not any(math.isinf(v.far) for v in self.content.views):
            return
        from dataclasses import replace

        allv = np.concatenate([v for _, _, v, _ in self.content.shapes if len(v)])
        lo, hi = allv.min(axis=0), allv.max(axis=0)
        corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
        for k, view in enumerate(self.content.views):
            if math.isinf(view.far):
                reach = float(np.linalg.norm(corners - view.eye, axis=1).max())
                far = max(INFINITE_FAR_MARGIN * reach, 2.0 * view.near)
                self.content.views[k] = replace(view, far=far)
                self.content.notes.append(
                    f"{self.label}: sensor {k} ('{view.name}') has no zfar (an infinite projection): far plane "
                    f"at {far:.6g}, {INFINITE_FAR_MARGIN} x the distance to the farthest corner of the scene's bounds")

    # -- lights

    def _light(self, index: int, node, world: np.ndarray, ref):
        tag = f"nodes[{index}].extensions.KHR_lights_punctual"
        ext = self.raw.get("extensions")
        defs = ext.get("KHR_lights_punctual", {}).get("lights") if isinstance(ext, dict) and isinstance(
            ext.get("KHR_lights_punctual"), dict) else None
        which = ref.get("light") if isinstance(ref, dict) else None
        if not isinstance(defs, list) or not _is_int(which) or not 0 <= which < len(defs):
            count = len(defs) if isinstance(defs, list) else 0
            self.fail(f"{tag}.light {which!r} out of range (the file defines {count} KHR_lights_punctual lights)")
        light = defs[which]
        where = f"extensions.KHR_lights_punctual.lights[{which}]"
        if not isinstance(light, dict):
            self.fail(f"{where} is not an object")
        frame = _without_scale(world)
        if frame is None:
            self.fail(f"nodes[{index}]: a light node needs a rotation (its world matrix shears, mirrors or is singular)")
        to_world = frame @ np.diag([-1.0, 1.0, -1.0, 1.0])  # +z = the light's -z, the way it shines
        kind = light.get("type")
        name = light.get("name") if isinstance(light.get("name"), str) and light.get("name") else (
            self._node_name(node, index, f"light_{which}"))
        number = len(self.content.lights)
        position = to_world[:3, 3].copy()
        direction = to_world[:3, 2].copy()
        if kind == "point":
            item = Light(index=number, name=name, kind="point", position=position, to_world=to_world)
        elif kind == "directional":
            item = Light(index=number, name=name, kind="directional", direction=direction, to_world=to_world)
        elif kind == "spot":
            spot = light.get("spot", {})
            if not isinstance(spot, dict):
                self.fail(f"{where}.spot is not an object")
            inner, outer = spot.get("innerConeAngle", 0.0), spot.get("outerConeAngle", math.pi / 4.0)
            if not _is_number(outer) or not 0.0 < outer <= math.pi / 2.0:
                self.fail(f"{where}.spot.outerConeAngle {outer!r} out of range (0, pi/2] radians")
            if not _is_number(inner) or not 0.0 <= inner < outer:
                self.fail(f"{where}.spot.innerConeAngle {inner!r} out of range [0, outerConeAngle {outer})")
            item = Light(index=number, name=name, kind="spot", position=position, direction=direction,
                         to_world=to_world, cutoff_deg=math.degrees(outer), beam_width_deg=math.degrees(inner))
        else:
            self.fail(f"{where}.type {kind!r} (expected point, spot or directional)")
        self.content.lights.append(item)


def _to_float(raw: np.ndarray, normalized: bool) -> np.ndarray:
    """An accessor's values as float64; normalized integers to [0, 1] / [-1, 1] (glTF's rule)."""
    if raw.dtype.kind == "f":
        return raw.astype(np.float64)
    if not normalized:
        return raw.astype(np.float64)
    top = float(np.iinfo(raw.dtype).max)
    return np.maximum(raw.astype(np.float64) / top, -1.0)


def _film(aspect: float) -> tuple[int, int]:
    """The default film: DEFAULT_FILM_WIDTH wide, the height from the aspect ratio (width / height)."""
    from shadowcheck.model.options import MAX_IMAGE_SIDE

    return DEFAULT_FILM_WIDTH, int(min(max(1, round(DEFAULT_FILM_WIDTH / aspect)), MAX_IMAGE_SIDE))
