"""`shadowcheck views`: the exported matrices reproduce the truth's pixels, in the scene
file's world coordinates, and match matrices computed by hand."""

import json

import numpy as np
import pytest

from cli_in_process import run
from shadowcheck.catalogue import ShadowConfig
from shadowcheck.pipeline.views import project_to_pixels, views_export
from shadowcheck.shadowmaps.frames import project
from shadowcheck.shadowmaps.methods import map_set
from shadowcheck.truth import load_scene
from shadowcheck.truth.trace import TruthScene

#: Pixel-centre reprojection tolerance of the issue (pixels).
REPROJECTION_TOL_PX = 1e-3
#: float64 matrices computed two ways.
MATRIX_TOL = 1e-12
#: The geometry sits this far from the world origin, so re-centring (Scene.origin) matters.
FAR = np.array([1000.0, -40.0, 250.0])

SHAPES = """
<shape type="rectangle"><transform name="to_world"><scale value="6"/><rotate x="1" angle="-90"/>
  <translate x="{x}" y="{y}" z="{z}"/></transform></shape>
<shape type="cube"><transform name="to_world"><scale value="0.8"/><rotate y="1" angle="30"/>
  <translate x="{x}" y="{y1}" z="{z}"/></transform></shape>
<shape type="sphere"><point name="center" x="{xs}" y="{y2}" z="{zs}"/><float name="radius" value="0.9"/></shape>
<emitter type="directional"><vector name="direction" x="-0.4" y="-1" z="0.3"/></emitter>
<emitter type="spot"><transform name="to_world"><lookat origin="{lx}, {ly}, {lz}" target="{x}, {y}, {z}" up="0,0,1"/>
  </transform><float name="cutoff_angle" value="35"/></emitter>
"""


def far_scene(tmp_path, sensor: str, w=64, h=48):
    x, y, z = FAR
    shapes = SHAPES.format(x=x, y=y, z=z, y1=y + 0.8, xs=x + 2.0, y2=y + 0.9, zs=z + 1.0, lx=x - 3, ly=y + 6, lz=z + 2)
    film = f'<film type="hdrfilm"><integer name="width" value="{w}"/><integer name="height" value="{h}"/></film>'
    lookat = f'<lookat origin="{x + 5}, {y + 6}, {z + 9}" target="{x}, {y + 0.5}, {z}" up="0,1,0"/>'
    xml = f'<scene version="3.0.0">{sensor.replace("FILM", film).replace("LOOKAT", lookat)}{shapes}</scene>'
    path = tmp_path / "far.xml"
    path.write_text(xml)
    return path


SENSORS = {
    "perspective": '<sensor type="perspective"><float name="fov" value="50"/><float name="near_clip" value="0.2"/>'
                   '<transform name="to_world">LOOKAT</transform>FILM</sensor>',
    "principal-point": '<sensor type="perspective"><float name="fov" value="40"/><string name="fov_axis" value="y"/>'
                       '<float name="principal_point_offset_x" value="0.13"/>'
                       '<float name="principal_point_offset_y" value="-0.08"/>'
                       '<transform name="to_world">LOOKAT</transform>FILM</sensor>',
    "orthographic": '<sensor type="orthographic"><float name="near_clip" value="0.5"/>'
                    '<transform name="to_world"><scale x="7" y="7" z="2"/>LOOKAT</transform>FILM</sensor>',
}


@pytest.mark.parametrize("kind", list(SENSORS))
def test_truth_positions_project_to_pixel_centres(tmp_path, kind):
    scene = load_scene(far_scene(tmp_path, SENSORS[kind]))
    assert np.linalg.norm(scene.origin - FAR) < 10.0  # the scene really was re-centred far away
    view = scene.views[0]
    with TruthScene(scene) as ts:
        gb = ts.gbuffer(view)
    covered = gb.covered
    assert covered.mean() > 0.3
    exported = views_export(scene, [(0, view)])["views"][0]
    world = gb.position.astype(np.float64) + scene.origin  # the truth file's world positions
    px = project_to_pixels(exported, world[covered])
    rows, cols = np.nonzero(covered)
    centres = np.stack([cols + 0.5, rows + 0.5], axis=-1)
    assert np.abs(px - centres).max() < REPROJECTION_TOL_PX
    # the D3D projection puts the same points in the same pixels, depth in [0, 1]
    m = np.asarray(exported["projection_d3d"]) @ np.asarray(exported["view_matrix"])
    clip = world[covered] @ m[:3, :3].T + m[:3, 3]
    w = world[covered] @ m[3, :3] + m[3, 3]
    assert (clip[:, 2] / w >= 0).all() and (clip[:, 2] / w <= 1).all()
    # the view matrix is rigid (the sensor's scale lives in the projection)
    r = np.asarray(exported["view_matrix"])[:3, :3]
    assert np.allclose(r @ r.T, np.eye(3), atol=1e-12) and np.linalg.det(r) > 0


def test_hand_computed_camera(tmp_path):
    """Eye at world (1000, -40, 255) looking down -z (fov_x 90 deg, 4x2 film): the view
    matrix is a translation, the projections are gluPerspective's and its D3D twin."""
    x, y, z = FAR
    sensor = ('<sensor type="perspective"><float name="fov" value="90"/><string name="fov_axis" value="x"/>'
              '<float name="near_clip" value="0.5"/><float name="far_clip" value="20"/>'
              f'<transform name="to_world"><lookat origin="{x}, {y}, {z + 5}" target="{x}, {y}, {z}" up="0,1,0"/>'
              '</transform>FILM</sensor>')
    scene = load_scene(far_scene(tmp_path, sensor, 4, 2))
    v = views_export(scene, [(0, scene.views[0])])["views"][0]
    n, f = 0.5, 20.0
    expect_view = np.eye(4)
    expect_view[:3, 3] = [-x, -y, -(z + 5)]
    expect_gl = np.array([[1.0, 0, 0, 0], [0, 2.0, 0, 0], [0, 0, -(f + n) / (f - n), -2 * f * n / (f - n)], [0, 0, -1, 0]])
    expect_d3d = np.array([[1.0, 0, 0, 0], [0, 2.0, 0, 0], [0, 0, -f / (f - n), -f * n / (f - n)], [0, 0, -1, 0]])
    expect_rev = np.array([[1.0, 0, 0, 0], [0, 2.0, 0, 0], [0, 0, n / (f - n), f * n / (f - n)], [0, 0, -1, 0]])
    assert np.abs(np.asarray(v["view_matrix"]) - expect_view).max() < MATRIX_TOL * 1e3  # |translation| ~ 1e3
    assert np.abs(np.asarray(v["projection_gl"]) - expect_gl).max() < MATRIX_TOL
    assert np.abs(np.asarray(v["projection_d3d"]) - expect_d3d).max() < MATRIX_TOL
    assert np.abs(np.asarray(v["projection_d3d_reversed_z"]) - expect_rev).max() < MATRIX_TOL
    assert v["fov_x_deg"] == pytest.approx(90.0) and v["fov_y_deg"] == pytest.approx(2 * np.degrees(np.arctan(0.5)))
    assert v["pixel_centre_ndc_first"] == [-0.75, 0.5]
    assert v["principal_point_px"] == [2.0, 1.0]
    # pixel (0, 0), the top-left one, looks up and to the left: (-0.75 tan45, 0.5 tan(fov_y/2)) at depth 1
    px = project_to_pixels(v, np.array([x - 0.75, y + 0.5 * 0.5, z + 4.0]))
    assert np.allclose(px, [0.5, 0.5], atol=1e-9)


def test_light_maps_are_the_raster_maps_in_world_coordinates(tmp_path):
    """Every exported map is what `map_set` (the raster's call) makes, moved to world
    coordinates: a world point lands on the same (u, v, depth); cascades carry splits."""
    scene = load_scene(far_scene(tmp_path, SENSORS["perspective"]))
    view = scene.views[0]
    config = ShadowConfig(resolution=512, cascades=3)
    data = views_export(scene, [(0, view)], config)
    sun, spot = data["lights"]
    assert sun["kind"] == "directional" and spot["kind"] == "spot"
    assert {"uniform", "lispsm", "pssm", "lispsm-pssm"} <= set(sun["shadow_maps"])
    assert {"uniform", "lispsm"} <= set(spot["shadow_maps"]) and "pssm" not in spot["shadow_maps"]
    assert np.allclose(spot["position"], FAR + [-3, 6, 2], atol=1e-9)
    pssm = sun["shadow_maps"]["pssm"]
    assert pssm["count"] == 3 and len(pssm["splits"]) == 4 and pssm["select"] == "cascade"
    rng = np.random.default_rng(1)
    lo, hi = scene.bounds()
    points = rng.uniform(lo, hi, (50, 3))
    for light, entry in ((scene.lights[0], sun), (scene.lights[1], spot)):
        for method, exported in entry["shadow_maps"].items():
            if not exported.get("maps"):  # not exported (fitted to the raster's G-buffer) or drawn without maps
                continue
            ours = map_set(light, view, scene.bounds(), config.replace(method=method))
            assert exported["count"] == len(ours)
            for space, e in zip(ours.spaces, exported["maps"]):
                scale = np.abs(space.texture_matrix).max()
                got = project(np.asarray(e["texture_matrix"]), points + scene.origin)
                assert np.abs(got - project(space.texture_matrix, points)).max() < 1e-9 * max(scale, 1.0) * 1e3


def test_views_command_json_and_table(tmp_path):
    scene = far_scene(tmp_path, SENSORS["principal-point"])
    out = tmp_path / "views.json"
    code, stdout, err = run(["views", str(scene), "--width", "32", "--height", "24", "--json", str(out)])
    assert code == 0, err
    data = json.loads(out.read_text())
    v = data["views"][0]
    assert (v["sensor"], v["width"], v["height"]) == (0, 32, 24)
    assert len(v["view_matrix"]) == 4 and len(v["projection_gl"][0]) == 4
    assert len(data["lights"]) == 2 and "pssm" in data["lights"][0]["shadow_maps"]
    code, stdout, err = run(["views", str(scene)])
    assert code == 0, err
    assert "projection_gl" in stdout and "sensor 0" in stdout
    code, _, err = run(["views", str(scene), "--sensor", "4"])
    assert code == 2 and "--sensor 4" in err and len(err.strip().splitlines()) == 1


def test_area_light_export():
    """scenes/area_penumbra.xml: a 1 x 1 rectangle (scale 0.5 of Mitsuba's [-1, 1]^2) turned to face down
    (rotate x 90) at y = 4: two triangles, area 1, centroid (0, 4, 0), normal -y, in world coordinates."""
    from pathlib import Path

    scene = load_scene(Path(__file__).resolve().parents[2] / "scenes" / "area_penumbra.xml")
    light = views_export(scene, [(0, scene.views[0])])["lights"][0]
    e = light["emitter"]
    assert light["kind"] == "area" and e["triangles"] == 2 and e["planar"]
    assert e["area"] == pytest.approx(1.0, rel=1e-6) and e["extent"] == pytest.approx(1.0, rel=1e-6)
    assert np.allclose(e["centroid"], [0.0, 4.0, 0.0], atol=1e-6) and np.allclose(e["normal"], [0, -1, 0], atol=1e-6)
    assert light["proxy"]["kind"] in ("point", "spot")
    assert np.allclose(light["proxy"]["position"], [0.0, 4.0, 0.0], atol=1e-6)
    maps = light["shadow_maps"]["cube"] if light["proxy"]["kind"] == "point" else light["shadow_maps"]["uniform"]
    assert maps["count"] == (6 if light["proxy"]["kind"] == "point" else 1)
