"""What another renderer needs to reproduce shadowcheck's pixels and shadow maps
(`shadowcheck views`), numpy only, every matrix float64 and 4x4 row-major (apply as
``M @ [x, y, z, 1]``), in the scene file's world coordinates (the loader's re-centring,
`Scene.origin`, undone).

Camera conventions (`model/camera.py`, design invariant 2):

- `view_matrix`: world -> OpenGL eye frame (right-handed, +x right, +y up, looking
  down -z); rigid (a sensor's scale, e.g. an orthographic film size, is moved into
  the projection).
- `projection_gl`: eye -> OpenGL clip space, NDC depth -1 (near) .. 1 (far).
  `projection_d3d`: the same frustum with NDC depth 0 (near) .. 1 (far) (Direct3D,
  Vulkan, Metal, WebGPU); `projection_d3d_reversed_z`: depth 1 (near) .. 0 (far).
  All three keep NDC +y up: a Vulkan user whose viewport does not flip y negates row 1.
- pixels: pixel (column i, row j) of a W x H image, row 0 at the top, is sampled at
  its centre NDC (-1 + (2 i + 1) / W, 1 - (2 j + 1) / H); pixel (0, 0) is the
  top-left one. No MSAA, no jitter.
- `principal_point_px`: where the optical axis meets the image, in pixel
  coordinates from the top-left corner (pixel (0, 0) spans [0, 1] x [0, 1]).

Shadow maps (`shadowmaps.methods.map_set`, the very call the raster makes): for each
map method that applies to the light (for an area light: to the hard proxy the raster
draws for it), the `MapSet` of that method for this view and config: per map its
view/projection/texture matrices (texture = BIAS @ projection @ view: a world point ->
(u, v, depth) in [0, 1] after the divide; v = 0 is the bottom row of the map texture,
GL's convention), near/far, and how a receiver picks its map (cascade splits, cube face
order). The maps depend on the view (directional fits, cascades) and on the config
(resolution and snap_texels, cascades, split_lambda, lispsm_n).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from shadowcheck.catalogue import ShadowConfig, applicable_method
from shadowcheck.model.camera import gl_projection_matrix, gl_view_matrix, tan_half_fov
from shadowcheck.model.scene import Light, Scene, View
from shadowcheck.pipeline.shadow import raster_light
from shadowcheck.shadowmaps.frames import BIAS
from shadowcheck.shadowmaps.methods import METHODS, map_set

#: GL clip -> Direct3D clip (z' = (z + w) / 2: NDC depth -1..1 becomes 0..1).
GL_TO_D3D = np.array([[1.0, 0, 0, 0], [0, 1.0, 0, 0], [0, 0, 0.5, 0.5], [0, 0, 0, 1.0]])
#: GL clip -> reversed-Z Direct3D clip (z' = (w - z) / 2: near 1, far 0).
GL_TO_D3D_REVERSED = np.array([[1.0, 0, 0, 0], [0, 1.0, 0, 0], [0, 0, -0.5, 0.5], [0, 0, 0, 1.0]])

#: What `conventions` says, once per file.
CONVENTIONS = {
    "matrices": "4x4 row-major, column vectors: clip = projection @ view_matrix @ [x, y, z, 1]",
    "coordinates": "world coordinates of the scene file (Scene.origin added back)",
    "camera": "OpenGL eye frame: right-handed, +x right, +y up, looking down -z",
    "projection_gl": "OpenGL clip space, NDC depth -1 (near) .. 1 (far)",
    "projection_d3d": "Direct3D/Vulkan clip space, NDC depth 0 (near) .. 1 (far), NDC +y up",
    "projection_d3d_reversed_z": "reversed Z: NDC depth 1 (near) .. 0 (far), NDC +y up",
    "pixels": "pixel (0, 0) is the top-left pixel; pixel (column i, row j) is sampled at its centre, "
              "NDC (-1 + (2 i + 1) / W, 1 - (2 j + 1) / H); no MSAA, no jitter",
    "depth": "shadowcheck's depth images are the distance from the eye (perspective) or from the image plane "
             "(orthographic), in scene units",
    "shadow_maps": "texture_matrix = BIAS @ projection @ view: world point -> (u, v, depth) in [0, 1] after the "
                   "divide (v = 0: the map's bottom row, GL texture convention; depth: GL window depth)",
    "lit": "images scored by `shadowcheck score` hold visibility: 1 lit, 0 shadowed",
}


def translation(offset) -> np.ndarray:
    m = np.eye(4)
    m[:3, 3] = np.asarray(offset, np.float64)
    return m


def camera_frame(view: View) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """`view.to_world` = rigid @ [[stretch, 0], [0, 1]] (polar decomposition of its 3x3 part,
    so the rigid part is orthonormal in float64 even for a float32 look-at and the
    stretch carries a sensor's scale): (rigid 4x4 camera-to-scene matrix in Mitsuba's
    camera convention, stretch (3, 3) symmetric, column norms of the 3x3 part (3,): world
    units per local unit along each camera axis)."""
    m = np.asarray(view.to_world, np.float64)
    u, sigma, vt = np.linalg.svd(m[:3, :3])
    rigid = np.eye(4)
    rigid[:3, :3], rigid[:3, 3] = u @ vt, m[:3, 3]
    return rigid, vt.T @ np.diag(sigma) @ vt, np.linalg.norm(m[:3, :3], axis=0)


def camera_matrices(view: View, origin) -> dict:
    """view_matrix (world -> rigid GL eye frame), the three projections and the world-unit
    near/far of `view`. `projection_gl @ view_matrix` equals the raster's own
    `gl_projection_matrix @ gl_view_matrix` after the world -> scene-frame shift: with
    to_world = rigid @ stretch, inv(to_world) = inv(stretch) @ inv(rigid), and the
    Mitsuba -> GL flip F (F @ F = I) moves inv(stretch) into the projection as
    F @ inv(stretch) @ F."""
    rigid, stretch, scale = camera_frame(view)
    view_matrix = gl_view_matrix(replace(view, to_world=rigid)) @ translation(-np.asarray(origin, np.float64))
    flip = np.diag([-1.0, 1.0, -1.0])
    inner = np.eye(4)
    inner[:3, :3] = flip @ np.linalg.inv(stretch) @ flip
    proj = gl_projection_matrix(view) @ inner
    return {"view_matrix": view_matrix, "projection_gl": proj, "projection_d3d": GL_TO_D3D @ proj,
            "projection_d3d_reversed_z": GL_TO_D3D_REVERSED @ proj,
            "near": float(view.near * scale[2]), "far": float(view.far * scale[2]), "scale": scale}


def view_export(scene: Scene, sensor: int, view: View) -> dict:
    """One sensor: its film, camera matrices and conventions (see the module docstring)."""
    origin = np.asarray(scene.origin, np.float64)
    cam = camera_matrices(view, origin)
    inv_view = np.linalg.inv(cam["view_matrix"])
    out = {
        "sensor": int(sensor),
        "name": view.name,
        "kind": view.kind,
        "width": int(view.width),
        "height": int(view.height),
        "aspect": float(view.aspect),
        "view_matrix": cam["view_matrix"],
        "camera_to_world": inv_view,
        "projection_gl": cam["projection_gl"],
        "projection_d3d": cam["projection_d3d"],
        "projection_d3d_reversed_z": cam["projection_d3d_reversed_z"],
        "near": cam["near"],
        "far": cam["far"],
        "eye": inv_view[:3, 3],
        "forward": -inv_view[:3, 2],
        "up": inv_view[:3, 1],
        "right": inv_view[:3, 0],
        "pixel_centre_ndc_first": [-1.0 + 1.0 / view.width, 1.0 - 1.0 / view.height],
        "row_order": "top-down (row 0 is the top row)",
    }
    ox, oy = (float(v) for v in view.principal_point)
    if view.kind == "perspective":
        tx, ty = tan_half_fov(view)
        out["fov_x_deg"] = float(np.degrees(2.0 * np.arctan(tx)))
        out["fov_y_deg"] = float(np.degrees(2.0 * np.arctan(ty)))
        out["principal_point_offset"] = [ox, oy]
        out["principal_point_px"] = [view.width * (0.5 - ox), view.height * (0.5 - oy)]
    else:
        scale = cam["scale"]
        out["ortho_half_width"] = float(scale[0])
        out["ortho_half_height"] = float(scale[1] / view.aspect)
        out["principal_point_offset"] = [0.0, 0.0]
        out["principal_point_px"] = [view.width / 2.0, view.height / 2.0]
    return out


def _world_plane(plane, origin) -> list | None:
    """A scene-frame plane (a, b, c, e) in world coordinates: e' = e - n . origin."""
    if plane is None:
        return None
    p = np.asarray(plane, np.float64).copy()
    p[3] -= float(p[:3] @ origin)
    return p


def map_export(scene: Scene, view: View, light: Light, config) -> dict:
    """The MapSet the raster draws for (light, view, config), in world coordinates."""
    origin = np.asarray(scene.origin, np.float64)
    to_scene = translation(-origin)
    maps = map_set(light, view, scene.bounds(), config)
    out = {"select": maps.select, "count": len(maps), "resolution": int(config.resolution)}
    if maps.select == "cascade":
        out["splits"] = np.asarray(maps.splits, np.float64)
        out["splits_meaning"] = ("view-axis depth dot(p - eye, forward) in world units; map i serves "
                                 "[splits[i], splits[i + 1]), clamped to the first and last map")
    if maps.select == "cube":
        out["face_order"] = "GL cube faces +x, -x, +y, -y, +z, -z (the major axis of receiver - light)"
    spaces = []
    for space in maps.spaces:
        view_w = space.view @ to_scene
        entry = {
            "kind": space.kind,
            "view_matrix": view_w,
            "projection_gl": space.proj,
            "projection_d3d": GL_TO_D3D @ space.proj,
            "texture_matrix": BIAS @ space.proj @ view_w,
            "near": float(space.near),
            "far": float(space.far),
            "origin": np.asarray(space.origin, np.float64) + origin,
            "direction": np.asarray(space.direction, np.float64),
        }
        if space.cutoff_deg:
            entry["cutoff_deg"] = float(space.cutoff_deg)
        plane = _world_plane(space.clip_plane, origin)
        if plane is not None:
            entry["clip_plane"] = plane
        if space.params:
            entry["params"] = dict(space.params)
        spaces.append(entry)
    out["maps"] = spaces
    return out


def light_export(scene: Scene, view: View, light: Light, config) -> dict:
    """One light in world coordinates, and the maps of every map method that applies to it."""
    origin = np.asarray(scene.origin, np.float64)
    out = {"light": int(light.index), "name": light.name, "kind": light.kind}
    if light.position is not None:
        out["position"] = np.asarray(light.position, np.float64) + origin
    if light.direction is not None:
        out["direction"] = np.asarray(light.direction, np.float64)
    if light.to_world is not None:
        out["to_world"] = translation(origin) @ np.asarray(light.to_world, np.float64)
    if light.kind == "spot":
        out["cutoff_deg"] = float(light.cutoff_deg)
        out["beam_width_deg"] = float(light.beam_width_deg)
    if light.kind == "projector":  # its rectangular frustum: half-angle tangents along local x, y (to_world's columns)
        out["frustum_tan"] = [float(t) for t in light.frustum_tan]
        out["fov_deg"] = [float(np.degrees(2.0 * np.arctan(t))) for t in light.frustum_tan]
    if light.emitter is not None and light.kind == "area":
        e = light.emitter
        out["emitter"] = {"shape_id": int(e.shape_id), "shape": scene.meshes[e.shape_id].name,
                          "triangles": int(len(e.triangles)), "area": float(e.total_area),
                          "centroid": e.centroid + origin, "planar": bool(e.planar),
                          "normal": None if e.normal is None else e.normal, "extent": float(e.extent)}
    drawn = raster_light(scene, light)  # an area light's hard proxy (--light-model area), else the light
    if drawn is not light:
        out["proxy"] = {"kind": drawn.kind, "position": np.asarray(drawn.position, np.float64) + origin,
                        "direction": None if drawn.direction is None else np.asarray(drawn.direction, np.float64),
                        "cutoff_deg": float(drawn.cutoff_deg) if drawn.kind == "spot" else None,
                        "note": "the raster draws the area light as this hard proxy; shadow_maps are its maps"}
    out["default_method"] = applicable_method(config.method, drawn.kind)
    methods = {}
    for name, method in METHODS.items():
        if not method.applies_to(drawn.kind):
            continue
        if getattr(method, "technique", None) is not None:  # e.g. shadow volumes: no maps to export
            methods[name] = {"select": "none", "count": 0, "maps": [],
                             "note": f"drawn by the technique {method.technique}, without shadow maps"}
        elif getattr(method, "receivers", False):  # SDSM: fitted to the raster's own G-buffer
            methods[name] = {"select": "cascade", "count": None, "maps": None, "available": False,
                             "note": "fits its cascades to the receivers of the raster's own G-buffer, which "
                                     "`views` does not draw; `compare --method " + name + "` records what it fitted"}
        else:
            methods[name] = map_export(scene, view, drawn, config.replace(method=name) if not method.sole else config)
    out["shadow_maps"] = methods
    return out


def views_export(scene: Scene, views: list[tuple[int, View]], config: ShadowConfig | None = None) -> dict:
    """The `views --json` object: {"conventions", "scene", "origin", "config", "views": [...],
    "lights": [...]}; a light's shadow maps are those of the first view given (the maps of
    a directional light depend on the view: `views_by_sensor` repeats them per view)."""
    config = config if config is not None else ShadowConfig()
    out = {
        "scene": scene.path,
        "scene_hash": scene.content_hash,
        "origin": np.asarray(scene.origin, np.float64),
        **(scene.params.as_record() if getattr(scene, "params", None) else {}),  # the -D / -a it was loaded with
        "conventions": dict(CONVENTIONS),
        "config": config.as_dict(),
        "views": [view_export(scene, sensor, view) for sensor, view in views],
        "lights": [],
        "ignored_emitters": list(scene.ignored_emitters),
    }
    for light in scene.lights:
        per_view = [light_export(scene, view, light, config) for _, view in views]
        entry = per_view[0] if per_view else light_export(scene, scene.views[0], light, config)
        entry["shadow_maps_by_sensor"] = {str(sensor): lv["shadow_maps"] for (sensor, _), lv in zip(views, per_view)}
        entry["shadow_maps_sensor"] = views[0][0] if views else 0
        out["lights"].append(entry)
    return out


def project_to_pixels(view_entry: dict, points: np.ndarray) -> np.ndarray:
    """(..., 2) continuous pixel coordinates (column, row from the top-left corner; pixel
    (i, j) has its centre at (i + 0.5, j + 0.5)) of (..., 3) world points, through the
    exported `projection_gl @ view_matrix`: what an engine does with these matrices."""
    m = np.asarray(view_entry["projection_gl"], np.float64) @ np.asarray(view_entry["view_matrix"], np.float64)
    p = np.asarray(points, np.float64)
    clip = p @ m[:3, :3].T + m[:3, 3]
    w = p @ m[3, :3] + m[3, 3]
    ndc = clip[..., :2] / w[..., None]
    return np.stack([(ndc[..., 0] + 1.0) * 0.5 * view_entry["width"],
                     (1.0 - ndc[..., 1]) * 0.5 * view_entry["height"]], axis=-1)
