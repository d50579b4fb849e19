"""glTF test scenes written by the project (numpy + pygltflib), and the Mitsuba XML scene
each is equivalent to (the same shapes in the same order, cameras and lights), so that a
test can check that both formats give the same truth.

`scripts/make_gltf_scenes.py` writes the bundled ones into scenes/ (gltf_spot_boxes.gltf +
.bin, gltf_spot_boxes.glb).

The scene: a 10 x 10 ground at y = 0 and four boxes placed every way glTF places meshes:
a TRS node (scale, rotation about y, translation); a child node with a column-major
`matrix` under a translated parent; and one mesh of two primitives, one indexed with
UNSIGNED_BYTE indices, one without indices. Cameras: a perspective one (yfov, aspectRatio,
znear, zfar) and an orthographic one (xmag, ymag). Lights (KHR_lights_punctual): a spot
(inner/outer cone), a directional light, a point light.
"""

from __future__ import annotations

import base64
import math

import numpy as np

EYE, TARGET = (6.0, 4.5, 7.0), (0.0, 0.5, 0.0)
YFOV_DEG, ASPECT, ZNEAR, ZFAR = 40.0, 4.0 / 3.0, 0.1, 100.0
ORTHO_EYE, ORTHO_XMAG, ORTHO_YMAG, ORTHO_NEAR, ORTHO_FAR = (-6.0, 6.0, 6.0), 4.0, 3.0, 0.1, 30.0
SPOT_POS, SPOT_TARGET, SPOT_OUTER_DEG, SPOT_INNER_DEG = (-3.0, 5.0, 2.0), (0.0, 0.0, 0.0), 30.0, 20.0
SUN_DIRECTION = (0.4, -1.0, -0.3)
LAMP_POS = (1.0, 3.0, 1.0)
BOX_A = dict(scale=0.5, angle_deg=30.0, translation=(-1.0, 0.5, -0.5))
PARENT_B, CHILD_B_SCALE, CHILD_B_OFFSET = (1.0, 0.0, 0.5), (0.4, 0.75, 0.4), (0.0, 0.75, 0.0)
NODE_C, C_SIZE, C_OFFSETS = (0.0, 0.0, -2.0), 0.3, ((-0.5, 0.3, 0.0), (0.5, 0.3, 0.0))

# a [-1, 1]^3 box: 8 corners, 12 outward triangles
BOX_V = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], np.float32)
BOX_F = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                  [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]], np.int64)
GROUND_V = np.array([[-5, 0, -5], [5, 0, -5], [5, 0, 5], [-5, 0, 5]], np.float32)
GROUND_F = np.array([[0, 2, 1], [0, 3, 2]], np.int64)


def look_rotation(eye, target, up=(0.0, 1.0, 0.0)) -> np.ndarray:
    """(3, 3) rotation of a glTF node that looks from eye to target: its -z is the view
    direction, +y the up vector, +x to the right."""
    f = np.subtract(target, eye, dtype=np.float64)
    f /= np.linalg.norm(f)
    z = -f
    x = np.cross(up, z)
    x /= np.linalg.norm(x)
    return np.stack([x, np.cross(z, x), z], axis=1)


def quaternion(r: np.ndarray) -> list[float]:
    """[x, y, z, w] of a rotation matrix (Shepperd's method, the largest diagonal term)."""
    t = np.trace(r)
    if t > 0:
        s = 2.0 * math.sqrt(1.0 + t)
        q = [(r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s, 0.25 * s]
    else:
        i = int(np.argmax(np.diag(r)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * math.sqrt(1.0 + r[i, i] - r[j, j] - r[k, k])
        q = [0.0] * 4
        q[i] = 0.25 * s
        q[j] = (r[j, i] + r[i, j]) / s
        q[k] = (r[k, i] + r[i, k]) / s
        q[3] = (r[k, j] - r[j, k]) / s
    return [float(v) for v in q]


class _Blob:
    """One binary buffer and its views / accessors, 4-byte aligned."""

    def __init__(self, gltf):
        self.gltf, self.data = gltf, bytearray()

    def add(self, array: np.ndarray, kind: str, component: int) -> int:
        import pygltflib

        while len(self.data) % 4:
            self.data.append(0)
        raw = np.ascontiguousarray(array).tobytes()
        self.gltf.bufferViews.append(pygltflib.BufferView(buffer=0, byteOffset=len(self.data), byteLength=len(raw)))
        self.data += raw
        acc = pygltflib.Accessor(bufferView=len(self.gltf.bufferViews) - 1, componentType=component, type=kind,
                                 count=len(array))
        if kind == "VEC3":
            acc.min, acc.max = np.min(array, axis=0).tolist(), np.max(array, axis=0).tolist()
        self.gltf.accessors.append(acc)
        return len(self.gltf.accessors) - 1


def spot_boxes():
    """(pygltflib.GLTF2, the bytes of its one buffer) of the test scene; buffer 0 has no uri yet."""
    import pygltflib as g

    gltf = g.GLTF2(asset=g.Asset(version="2.0", generator="shadowcheck tests/gltf_scenes.py"))
    gltf.extensionsUsed = ["KHR_lights_punctual"]
    blob = _Blob(gltf)
    box_pos = blob.add(BOX_V, "VEC3", g.FLOAT)
    box_idx = blob.add(BOX_F.astype(np.uint16).ravel(), "SCALAR", g.UNSIGNED_SHORT)
    ground = g.Mesh(name="ground", primitives=[g.Primitive(
        attributes=g.Attributes(POSITION=blob.add(GROUND_V, "VEC3", g.FLOAT)),
        indices=blob.add(GROUND_F.astype(np.uint32).ravel(), "SCALAR", g.UNSIGNED_INT))])
    box = g.Mesh(name="box", primitives=[g.Primitive(attributes=g.Attributes(POSITION=box_pos), indices=box_idx)])
    c0 = (BOX_V * C_SIZE + np.float32(C_OFFSETS[0])).astype(np.float32)
    c1 = (BOX_V * C_SIZE + np.float32(C_OFFSETS[1])).astype(np.float32)[BOX_F.ravel()]  # no indices
    pair = g.Mesh(name="pair", primitives=[
        g.Primitive(attributes=g.Attributes(POSITION=blob.add(c0, "VEC3", g.FLOAT)),
                    indices=blob.add(BOX_F.astype(np.uint8).ravel(), "SCALAR", g.UNSIGNED_BYTE)),
        g.Primitive(attributes=g.Attributes(POSITION=blob.add(c1, "VEC3", g.FLOAT)))])
    gltf.meshes = [ground, box, pair]
    a = math.radians(BOX_A["angle_deg"])
    child = np.eye(4)
    child[:3, :3] = np.diag(CHILD_B_SCALE)
    child[:3, 3] = CHILD_B_OFFSET
    spot_rot = look_rotation(SPOT_POS, SPOT_TARGET)
    sun = np.asarray(SUN_DIRECTION) / np.linalg.norm(SUN_DIRECTION)
    up = (0.0, 0.0, 1.0) if abs(sun[1]) < 0.99 else (1.0, 0.0, 0.0)
    sun_rot = look_rotation((0.0, 0.0, 0.0), sun, up)
    gltf.cameras = [
        g.Camera(type="perspective", name="persp", perspective=g.Perspective(
            yfov=math.radians(YFOV_DEG), aspectRatio=ASPECT, znear=ZNEAR, zfar=ZFAR)),
        g.Camera(type="orthographic", name="ortho", orthographic=g.Orthographic(
            xmag=ORTHO_XMAG, ymag=ORTHO_YMAG, znear=ORTHO_NEAR, zfar=ORTHO_FAR)),
    ]
    gltf.nodes = [
        g.Node(name="ground", mesh=0),
        g.Node(name="box_a", mesh=1, translation=list(BOX_A["translation"]), scale=[BOX_A["scale"]] * 3,
               rotation=[0.0, math.sin(a / 2), 0.0, math.cos(a / 2)]),
        g.Node(name="parent_b", translation=list(PARENT_B), children=[3]),
        g.Node(name="box_b", mesh=1, matrix=child.T.ravel().tolist()),  # column-major
        g.Node(name="pair", mesh=2, translation=list(NODE_C)),
        g.Node(name="cam", camera=0, translation=list(EYE), rotation=quaternion(look_rotation(EYE, TARGET))),
        g.Node(name="cam_ortho", camera=1, translation=list(ORTHO_EYE),
               rotation=quaternion(look_rotation(ORTHO_EYE, (0.0, 0.0, 0.0)))),
        g.Node(name="spot_node", translation=list(SPOT_POS), rotation=quaternion(spot_rot),
               extensions={"KHR_lights_punctual": {"light": 0}}),
        g.Node(name="sun_node", rotation=quaternion(sun_rot), extensions={"KHR_lights_punctual": {"light": 1}}),
        g.Node(name="lamp_node", translation=list(LAMP_POS), extensions={"KHR_lights_punctual": {"light": 2}}),
    ]
    gltf.scenes = [g.Scene(nodes=[0, 1, 2, 4, 5, 6, 7, 8, 9])]
    gltf.scene = 0
    gltf.extensions = {"KHR_lights_punctual": {"lights": [
        {"type": "spot", "name": "spot", "intensity": 50.0,
         "spot": {"innerConeAngle": math.radians(SPOT_INNER_DEG), "outerConeAngle": math.radians(SPOT_OUTER_DEG)}},
        {"type": "directional", "name": "sun", "intensity": 3.0},
        {"type": "point", "name": "lamp", "intensity": 20.0},
    ]}}
    return gltf, bytes(blob.data)


def write(path, *, buffer: str = "file") -> list[str]:
    """Write the scene to `path` (.gltf or .glb); buffer: 'file' (a .bin beside a .gltf) or
    'data' (a base64 data URI). Returns the files written."""
    import pygltflib as g

    path = str(path)
    gltf, data = spot_boxes()
    gltf.buffers = [g.Buffer(byteLength=len(data))]
    if path.endswith(".glb"):
        gltf.set_binary_blob(data)
        gltf.save_binary(path)
        return [path]
    if buffer == "data":
        gltf.buffers[0].uri = "data:application/octet-stream;base64," + base64.b64encode(data).decode()
        gltf.save_json(path)
        return [path]
    bin_path = path[: -len(".gltf")] + ".bin"
    gltf.buffers[0].uri = bin_path.replace("\\", "/").rsplit("/", 1)[-1]
    with open(bin_path, "wb") as fh:
        fh.write(data)
    gltf.save_json(path)
    return [path, bin_path]


def equivalent_xml(width: int = 640, height: int = 480) -> str:
    """The Mitsuba XML scene with the same shapes (in the same order), sensors and lights."""
    def v(x):
        return ", ".join(repr(float(c)) for c in x)

    ax = BOX_A
    sx, sy, sz = CHILD_B_SCALE
    bx = np.add(PARENT_B, CHILD_B_OFFSET)
    film = f'<film type="hdrfilm"><integer name="width" value="{width}"/><integer name="height" value="{height}"/></film>'
    cubes = []
    for off in C_OFFSETS:
        cubes.append(f'<shape type="cube"><transform name="to_world"><scale value="{C_SIZE}"/>'
                     f'<translate value="{v(np.add(NODE_C, off))}"/></transform></shape>')
    return f"""<scene version="3.0.0">
    <sensor type="perspective" id="persp">
        <float name="fov" value="{YFOV_DEG}"/><string name="fov_axis" value="y"/>
        <float name="near_clip" value="{ZNEAR}"/><float name="far_clip" value="{ZFAR}"/>
        <transform name="to_world"><lookat origin="{v(EYE)}" target="{v(TARGET)}" up="0, 1, 0"/></transform>
        {film}
    </sensor>
    <sensor type="orthographic" id="ortho">
        <float name="near_clip" value="{ORTHO_NEAR}"/><float name="far_clip" value="{ORTHO_FAR}"/>
        <transform name="to_world"><scale x="{ORTHO_XMAG}" y="{ORTHO_XMAG}"/>
            <lookat origin="{v(ORTHO_EYE)}" target="0, 0, 0" up="0, 1, 0"/></transform>
        {film}
    </sensor>
    <emitter type="spot" id="spot">
        <float name="cutoff_angle" value="{SPOT_OUTER_DEG}"/><float name="beam_width" value="{SPOT_INNER_DEG}"/>
        <transform name="to_world"><lookat origin="{v(SPOT_POS)}" target="{v(SPOT_TARGET)}" up="0, 1, 0"/></transform>
    </emitter>
    <emitter type="directional" id="sun"><vector name="direction" value="{v(SUN_DIRECTION)}"/></emitter>
    <emitter type="point" id="lamp"><point name="position" value="{v(LAMP_POS)}"/></emitter>
    <shape type="rectangle" id="ground"><transform name="to_world"><scale value="5"/><rotate x="1" angle="-90"/></transform></shape>
    <shape type="cube" id="box_a"><transform name="to_world"><scale value="{ax['scale']}"/>
        <rotate y="1" angle="{ax['angle_deg']}"/><translate value="{v(ax['translation'])}"/></transform></shape>
    <shape type="cube" id="box_b"><transform name="to_world"><scale x="{sx}" y="{sy}" z="{sz}"/>
        <translate value="{v(bx)}"/></transform></shape>
    {cubes[0]}
    {cubes[1]}
</scene>
"""


def minimal(*, positions=None, indices=None) -> dict:
    """The smallest useful glTF as JSON (a dict): a 4 x 4 ground quad and a triangle over it,
    one perspective camera at (0.1, 2, 6) looking down -z (off the quad's axis of symmetry, so
    that no pixel centre lies exactly on the quad's side edges), one point light; the buffer is a
    data URI. Tests mutate it field by field."""
    pos = np.asarray(positions if positions is not None else
                     [[-2, 0, -2], [2, 0, -2], [2, 0, 2], [-2, 0, 2], [-0.5, 1, 0], [0.5, 1, 0], [0, 1, 0.8]],
                     np.float32)
    idx = np.asarray(indices if indices is not None else [0, 2, 1, 0, 3, 2, 4, 5, 6], np.uint16)
    pos_bytes, idx_bytes = pos.tobytes(), idx.tobytes()
    pad = b"\0" * (-len(idx_bytes) % 4)
    data = idx_bytes + pad + pos_bytes
    return {
        "asset": {"version": "2.0"},
        "extensionsUsed": ["KHR_lights_punctual"],
        "extensions": {"KHR_lights_punctual": {"lights": [{"type": "point", "name": "lamp"}]}},
        "scene": 0,
        "scenes": [{"nodes": [0, 1, 2]}],
        "nodes": [{"name": "thing", "mesh": 0},
                  {"name": "cam", "camera": 0, "translation": [0.1, 2, 6]},
                  {"name": "lamp", "translation": [0, 4, 0], "extensions": {"KHR_lights_punctual": {"light": 0}}}],
        "cameras": [{"type": "perspective", "perspective": {"yfov": 0.8, "aspectRatio": 4 / 3, "znear": 0.1}}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 1}, "indices": 0}]}],
        "buffers": [{"byteLength": len(data),
                     "uri": "data:application/octet-stream;base64," + base64.b64encode(data).decode()}],
        "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": len(idx_bytes)},
                        {"buffer": 0, "byteOffset": len(idx_bytes) + len(pad), "byteLength": len(pos_bytes)}],
        "accessors": [{"bufferView": 0, "componentType": 5123, "type": "SCALAR", "count": len(idx)},
                      {"bufferView": 1, "componentType": 5126, "type": "VEC3", "count": len(pos)}],
    }


def glb_bytes(doc: dict, blob: bytes = b"") -> bytes:
    """A .glb container of a glTF JSON dict and an optional BIN chunk."""
    import json
    import struct

    text = json.dumps(doc).encode()
    text += b" " * (-len(text) % 4)
    chunks = struct.pack("<II", len(text), 0x4E4F534A) + text
    if blob:
        blob += b"\0" * (-len(blob) % 4)
        chunks += struct.pack("<II", len(blob), 0x004E4942) + blob
    return struct.pack("<III", 0x46546C67, 2, 12 + len(chunks)) + chunks


# ----------------------------------------------------------------------------- alpha-mask fence
# A 4 x 2 fence in the plane z = 0 (x in [-2, 2], y in [0, 2]) over a 10 x 10 ground, its
# material alphaMode MASK with an 8 x 1 texture of alternating opaque / clear columns
# (NEAREST, CLAMP_TO_EDGE): the fence is opaque where floor(8 u) is even, u = (x + 2) / 4.
# Two more quads above it: alpha 0.3 from baseColorFactor (below the 0.5 cutoff: a hole
# everywhere) and alpha 0.8 (opaque). The sun shines through the bars onto the ground.

FENCE_COLUMNS = 8
FENCE_X, FENCE_Y = (-2.0, 2.0), (0.0, 2.0)
FENCE_SUN = (0.3, -1.0, 0.8)  # the sun's travel direction: the bars' shadows fall at z > 0, before the camera
FENCE_EYE, FENCE_TARGET = (1.0, 3.5, 7.0), (0.0, 0.6, 0.5)
CLEAR_QUAD_Y, SOLID_QUAD_Y = (2.2, 2.6), (2.8, 3.2)


def fence_opaque(x) -> np.ndarray:
    """Whether the fence is opaque at x (closed form of its texture)."""
    u = (np.asarray(x, np.float64) - FENCE_X[0]) / (FENCE_X[1] - FENCE_X[0])
    column = np.clip(np.floor(u * FENCE_COLUMNS), 0, FENCE_COLUMNS - 1)
    return (column % 2) == 0


def _png(alpha: np.ndarray) -> bytes:
    import io

    from PIL import Image

    rgba = np.zeros(alpha.shape + (4,), np.uint8)
    rgba[..., :3] = 200
    rgba[..., 3] = alpha
    out = io.BytesIO()
    Image.fromarray(rgba, "RGBA").save(out, "PNG")
    return out.getvalue()


def mask_fence():
    """(pygltflib.GLTF2, buffer bytes) of the fence scene; the PNG lives in a bufferView."""
    import pygltflib as g

    gltf = g.GLTF2(asset=g.Asset(version="2.0", generator="shadowcheck tests/gltf_scenes.py"))
    gltf.extensionsUsed = ["KHR_lights_punctual"]
    blob = _Blob(gltf)

    def quad(x, y, z=0.0):
        v = np.array([[x[0], y[1], z], [x[1], y[1], z], [x[1], y[0], z], [x[0], y[0], z]], np.float32)
        uv = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], np.float32)  # glTF: v = 0 is the image's top row
        return v, uv

    prims = []
    for (v, uv), material in ((quad(FENCE_X, FENCE_Y), 0), (quad(FENCE_X, CLEAR_QUAD_Y), 1),
                              (quad(FENCE_X, SOLID_QUAD_Y), 2)):
        attrs = g.Attributes(POSITION=blob.add(v, "VEC3", g.FLOAT), TEXCOORD_0=blob.add(uv, "VEC2", g.FLOAT))
        prims.append(g.Primitive(attributes=attrs, indices=blob.add(np.array([0, 3, 2, 0, 2, 1], np.uint16),
                                                                       "SCALAR", g.UNSIGNED_SHORT), material=material))
    ground = g.Primitive(attributes=g.Attributes(POSITION=blob.add(GROUND_V, "VEC3", g.FLOAT)),
                         indices=blob.add(GROUND_F.astype(np.uint16).ravel(), "SCALAR", g.UNSIGNED_SHORT))
    alpha = np.where(np.arange(FENCE_COLUMNS) % 2 == 0, 255, 0).astype(np.uint8)[None, :]
    png = _png(alpha)
    while len(blob.data) % 4:
        blob.data.append(0)
    gltf.bufferViews.append(g.BufferView(buffer=0, byteOffset=len(blob.data), byteLength=len(png)))
    blob.data += png
    gltf.images = [g.Image(bufferView=len(gltf.bufferViews) - 1, mimeType="image/png")]
    gltf.samplers = [g.Sampler(magFilter=9728, minFilter=9728, wrapS=33071, wrapT=33071)]
    gltf.textures = [g.Texture(sampler=0, source=0)]
    gltf.materials = [
        g.Material(name="bars", alphaMode="MASK", alphaCutoff=0.5,
                   pbrMetallicRoughness=g.PbrMetallicRoughness(baseColorTexture=g.TextureInfo(index=0))),
        g.Material(name="clear", alphaMode="MASK",
                   pbrMetallicRoughness=g.PbrMetallicRoughness(baseColorFactor=[1, 1, 1, 0.3])),
        g.Material(name="solid", alphaMode="MASK",
                   pbrMetallicRoughness=g.PbrMetallicRoughness(baseColorFactor=[1, 1, 1, 0.8])),
    ]
    gltf.meshes = [g.Mesh(name="ground", primitives=[ground]), g.Mesh(name="fence", primitives=prims)]
    sun = np.asarray(FENCE_SUN) / np.linalg.norm(FENCE_SUN)
    gltf.cameras = [g.Camera(type="perspective", perspective=g.Perspective(yfov=math.radians(45), aspectRatio=4 / 3,
                                                                            znear=0.1, zfar=50.0))]
    gltf.nodes = [
        g.Node(name="ground", mesh=0),
        g.Node(name="fence", mesh=1),
        g.Node(name="cam", camera=0, translation=list(FENCE_EYE),
               rotation=quaternion(look_rotation(FENCE_EYE, FENCE_TARGET))),
        g.Node(name="sun_node", rotation=quaternion(look_rotation((0, 0, 0), sun, (0.0, 1.0, 0.0))),
               extensions={"KHR_lights_punctual": {"light": 0}}),
    ]
    gltf.scenes = [g.Scene(nodes=[0, 1, 2, 3])]
    gltf.scene = 0
    gltf.extensions = {"KHR_lights_punctual": {"lights": [{"type": "directional", "name": "sun"}]}}
    return gltf, bytes(blob.data)


def write_fence(path) -> list[str]:
    """Write the fence scene as a .glb (image in the BIN chunk)."""
    import pygltflib as g

    gltf, data = mask_fence()
    gltf.buffers = [g.Buffer(byteLength=len(data))]
    gltf.set_binary_blob(data)
    gltf.save_binary(str(path))
    return [str(path)]
