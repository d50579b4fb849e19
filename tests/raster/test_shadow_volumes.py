"""Shadow volumes (`--method shadow-volume`, raster/techniques/volumes.py, volumes/geometry.py).

- the edge adjacency of closed, open, reversed and non-manifold meshes, and the silhouette
  of a cube, against hand-counted edges;
- the analytic box-on-plane scene (tests/synthetic_scenes.py: float64 ray/box tests, no
  renderer): every unambiguous pixel right for a spot, a directional and a point light,
  with the camera outside and inside the box's shadow volume (z-fail);
- open and non-manifold casters (an open box seen from above, a single-sided quad wound
  both ways, three fins on one edge) against the ray-traced truth;
- every bundled hard-light scene and the hard-case suite (scenes/hard/) against the
  ray-traced truth: agreement on at least
  AGREEMENT of the evaluated pixels, and every disagreement on a silhouette edge's
  footprint (tests/raster/volume_footprint.py, computed independently) within
  BOUNDARY_PX of the boundary, or flagged by the technique itself (a negative count: a
  ray grazing a volume face's edge in the image); a disagreement elsewhere fails, naming
  the pixels.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from shadowcheck.catalogue import ShadowConfig
from shadowcheck.errors import InputError
from shadowcheck.model.buffers import LIT, SHADOWED
from shadowcheck.model.scene import Light, Mesh, Scene
from shadowcheck.raster.gbuffer import RasterScene
from shadowcheck.raster.shadows import ShadowRenderer
from shadowcheck.raster.techniques.volumes import SHADOW_VOLUMES
from shadowcheck.volumes.geometry import inside, light_volumes, mesh_edges, winding_number

from synthetic_scenes import (BOUNDARY_MARGIN, POINT, SPOT, SUN, analytic_states, box_mesh, box_scene,
                              perspective_view, plane_mesh)
from volume_footprint import boundary_offsets, on_footprint, silhouette_edges

ROOT = Path(__file__).resolve().parents[2]
VOLUMES = ShadowConfig(method="shadow-volume")

#: fraction of the evaluated pixels on which volumes and truth must agree (issue 18) ...
AGREEMENT = 0.9995
#: ... except on lispsm_boards.xml, whose 60 boards each carry a shadow edge: at 160x120
#: 9 of its 5 397 evaluated pixels (0.17 %) lie within 0.03 px of a boundary and go either
#: way (measured; the fraction does not fall with the film: farther boards come into view).
AGREEMENT_BY_SCENE = {"lispsm_boards": 0.998}
#: a disagreement's pixel centre lies within this many pixels of the shadow boundary
#: (rasterization rules and fixed-point edge equations; measured at most 0.03)
BOUNDARY_PX = 0.1
#: at most this fraction of a sample of calm lit pixels may lie on the footprint (it is not everything)
CALM_ON_FOOTPRINT = 0.25
W, H = 160, 120

def cube(shape_id=0, flip=False, drop=()):
    """The cube [-1, 1]^3, wound outward (inward with flip), without the triangles `drop`.
    (synthetic_scenes.box_mesh winds some faces inward: the renderers do not care, the
    adjacency does: it reports those edges as non-manifold.)"""
    m = box_mesh(shape_id, lo=np.array([-1.0, -1.0, -1.0]), hi=np.array([1.0, 1.0, 1.0]))
    v = m.vertices.astype(np.float64)
    t = v[m.faces]
    outward = np.einsum("ij,ij->i", np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), t.mean(axis=1)) > 0
    faces = np.where(outward[:, None] != flip, m.faces, m.faces[:, ::-1])
    return Mesh("cube", shape_id, m.vertices, np.delete(faces, list(drop), axis=0).astype(np.int32), "cube")


# --- adjacency and silhouettes (numpy) ----------------------------------------------------


def test_edge_adjacency_of_closed_open_reversed_and_nonmanifold_meshes():
    closed = mesh_edges(cube())
    assert closed.closed and len(closed.triangles) == 12 and len(closed.edges) == 18  # 12 sides + 6 diagonals
    assert closed.orientation == 1 and mesh_edges(cube(flip=True)).orientation == -1
    top = [i for i, f in enumerate(cube().faces) if np.all(cube().vertices[f][:, 1] > 0)]  # the +y face: 2 triangles
    open_box = mesh_edges(cube(drop=top))
    assert not open_box.closed and open_box.open_edges == 4 and open_box.nonmanifold_edges == 0
    quad = mesh_edges(plane_mesh())
    assert not quad.closed and quad.open_edges == 4 and len(quad.edges) == 5
    # three fins on the edge (0,0,0)-(0,0,1): one edge used three times
    v = np.array([[0, 0, 0], [0, 0, 1], [1, 0, 0], [0, 1, 0], [-1, -1, 0]], np.float32)
    fins = mesh_edges(Mesh("fins", 0, v, np.array([[0, 1, 2], [0, 1, 3], [0, 1, 4]], np.int32), "ply"))
    assert fins.nonmanifold_edges == 1 and fins.open_edges == 6
    # the same cube with duplicated corners (one vertex per face corner, as Mitsuba's cube) welds shut
    m = cube()
    split = Mesh("split", 0, m.vertices[m.faces].reshape(-1, 3), np.arange(36, dtype=np.int32).reshape(12, 3), "cube")
    assert mesh_edges(split).closed and len(mesh_edges(split).edges) == 18


def test_winding_number_inside_and_outside_a_closed_mesh():
    for flip in (False, True):
        edges = mesh_edges(cube(flip=flip))
        assert winding_number(edges, [0.2, -0.3, 0.5]) == pytest.approx(1.0, abs=1e-9)
        assert winding_number(edges, [3.0, 0.0, 0.0]) == pytest.approx(0.0, abs=1e-9)
        assert inside(edges, [0.9, 0.9, 0.9]) and not inside(edges, [1.1, 0, 0]) and not inside(edges, None)


def test_silhouette_of_a_cube():
    edges = [mesh_edges(cube())]
    eye = np.array([0.0, 0.0, 10.0])
    # directional light along the diagonal: three faces lit, the silhouette a hexagon of 6 edges, no far caps
    sun = Light(0, "sun", "directional", direction=np.array([-1.0, -1.0, -1.0]) / np.sqrt(3))
    faces = light_volumes(edges, sun, eye)
    assert (faces.silhouette_edges, faces.extruded_triangles, faces.cap_triangles) == (6, 6, 6)
    # a point light above the top face: the 4 top edges, a quad (2 triangles) each, 10 dark triangles, near + far caps
    bulb = Light(0, "bulb", "point", position=np.array([0.0, 5.0, 0.0]))
    faces = light_volumes(edges, bulb, eye)
    assert (faces.silhouette_edges, faces.extruded_triangles, faces.cap_triangles) == (4, 8, 20)
    assert faces.per_triangle_meshes == ()
    # the light inside the cube: per-triangle volumes (every triangle, 12 near + 12 far caps, the 18 edges cancel
    # except where a fold seen from the light adds up: none for a convex cube around the light)
    faces = light_volumes(edges, Light(0, "bulb", "point", position=np.zeros(3)), eye)
    assert faces.per_triangle_meshes == ("cube",) and faces.cap_triangles == 24 and faces.silhouette_edges == 0
    # an open quad: every edge is a silhouette edge
    faces = light_volumes([mesh_edges(plane_mesh())], bulb, eye)
    assert faces.silhouette_edges == 4 and faces.per_triangle_meshes == ("plane",)


# --- analytic scene --------------------------------------------------------------------------

#: the camera inside the box's volume for the sun: the segment from it towards the sun enters the box
INSIDE_SUN = (np.array([-0.7, 0.3, 0.15]), np.array([-3.0, 0.0, 1.5]))


@pytest.mark.parametrize("light, where", [(SPOT, "outside"), (SUN, "outside"), (POINT, "outside"), (SUN, "inside")],
                         ids=["spot", "directional", "point", "directional-camera-inside"])
def test_every_unambiguous_pixel_of_the_box_scene(gl, light, where):
    if where == "inside":
        eye, target = INSIDE_SUN
        seg = np.linspace(0, 1.0, 50)[:, None] * (-SUN.direction)[None, :] + eye
        assert np.any(np.all((seg > [-0.5, 0, -0.5]) & (seg < [0.5, 1, 0.5]), axis=1))  # the eye is in the box's shadow
        view = perspective_view(W, H, eye=tuple(eye), target=tuple(target), fov=70.0)
    else:
        view = perspective_view(W, H)
    with RasterScene(gl, box_scene(view)) as rs:
        sr = rs.shadow(view, light, VOLUMES)
    state, sure = analytic_states(sr.gbuffer, light, BOUNDARY_MARGIN)
    decided = sure & ((state == LIT) | (state == SHADOWED))
    assert (state[decided] == SHADOWED).sum() > 50 and (state[decided] == LIT).sum() > 50
    wrong = np.argwhere(decided & (sr.state != state))
    assert len(wrong) == 0, f"{len(wrong)} wrong pixels, e.g. {wrong[:10].tolist()}"
    assert sr.cost["negative_count_pixels"] == 0 and sr.cost["silhouette_edges"] > 0
    assert set(sr.timings) == {"gbuffer", "silhouette", "volumes"}
    assert np.isnan(sr.bias).all() and (sr.map_index == -1).all()


def test_volumes_refuse_a_filter_and_an_orthographic_camera(gl):
    view = perspective_view(32, 24)
    with RasterScene(gl, box_scene(view)) as rs:
        with pytest.raises(InputError, match=r"^--filter pcf: --method shadow-volume draws its own hard shadows"):
            rs.shadow(view, SPOT, ShadowConfig(method="shadow-volume", filter="pcf"))
        from dataclasses import replace

        with pytest.raises(InputError, match="perspective cameras only"):
            rs.shadow(replace(view, kind="orthographic"), SPOT, VOLUMES)


# --- against the truth -------------------------------------------------------------------------


def compare_with_truth(scene, view, light, gl, name):
    """(agreement, evaluated, disagreements) of volumes against the ray-traced truth; fails on
    a disagreement off the silhouette footprint or farther than BOUNDARY_PX from the boundary."""
    from shadowcheck.pipeline.shadow import shadow_truth

    truth_gb, truth, _ = shadow_truth(scene, view, light, store=None)
    with RasterScene(gl, scene) as rs:
        sr = rs.shadow(view, light, VOLUMES)
        counts, _ = SHADOW_VOLUMES.counts(ShadowRenderer(rs), view, light, sr.gbuffer, {})
    ev = ((truth.state == LIT) | (truth.state == SHADOWED)) & (truth_gb.shape_id == sr.gbuffer.shape_id) \
        & np.isfinite(sr.visibility)
    # a count below 0 is a miscounted pixel the technique reports itself (cost.negative_count_pixels): a ray
    # grazing a volume face's edge in the image, decided by the rasterizer's fixed-point rounding
    flagged = ev & (counts[..., 0] <= -0.5)
    assert int(flagged.sum()) == sr.cost["negative_count_pixels"] <= (1 - AGREEMENT) * ev.sum(), name
    wrong = np.argwhere(ev & ((truth.state == LIT) != (sr.state == LIT)) & ~flagged)
    edges = silhouette_edges(scene, light)
    foot = on_footprint(sr.gbuffer, edges, light, wrong)
    assert foot.all(), f"{name}: disagreements off every silhouette footprint at (row, col) {wrong[~foot].tolist()}"
    offsets = boundary_offsets(sr.gbuffer, edges, light, wrong)
    far = offsets > BOUNDARY_PX
    assert not far.any(), f"{name}: disagreements {offsets[far]} px from the boundary at {wrong[far].tolist()}"
    # the footprint is narrow: most pixels whose 5 x 5 neighbourhood the truth calls all lit are off it (those
    # on it lie near a silhouette edge's own image, e.g. a box's base on the ground, or a swept surface's end)
    pad = np.pad(np.where(ev, truth.state, 0).astype(int), 2)
    calm = ev & (np.lib.stride_tricks.sliding_window_view(pad, (5, 5)) == LIT).all(axis=(2, 3))
    sample = np.argwhere(calm)[:: max(1, int(calm.sum()) // 40)]
    if len(sample) >= 10:
        assert on_footprint(sr.gbuffer, edges, light, sample).mean() <= CALM_ON_FOOTPRINT, name
    n = int(ev.sum())
    assert n > 100, name
    return 1.0 - (len(wrong) + int(flagged.sum())) / n, n, len(wrong) + int(flagged.sum())


BUNDLED = [p.stem for p in sorted((ROOT / "scenes").glob("*.xml"))]
#: the hard-case suite (docs/hard-cases.md "Shadow volumes on hard cases"), on a smaller film
HARD = [f"hard/{p.stem}" for p in sorted((ROOT / "scenes" / "hard").glob("*.xml"))]
HARD_SIZE = (96, 72)


@pytest.mark.parametrize("name", BUNDLED + HARD)
def test_bundled_hard_light_scenes_agree_with_the_truth(gl, name):
    from shadowcheck.truth.loader import load_scene
    from shadowcheck.pipeline.shadow import select

    scene = load_scene(str(ROOT / "scenes" / f"{name}.xml"))
    width, height = HARD_SIZE if name.startswith("hard/") else (W, H)
    lights = [light for light in scene.lights if light.kind in ("point", "spot", "directional", "projector")]
    if not lights:
        pytest.skip(f"{name}: no point, spot, directional or projector light (area lights: their proxies)")
    if any(getattr(m, "cutout", None) is not None for m in scene.meshes):  # holes: refused, one clear line
        view, light = select(scene, 0, lights[0].index, 32, 24)
        with RasterScene(gl, scene) as rs, pytest.raises(InputError, match="cut-out .* shadow volumes cannot draw holes"):
            rs.shadow(view, light, VOLUMES)
        return
    open_meshes = [e.name for e in map(mesh_edges, scene.meshes) if len(e.triangles) and not e.closed]
    for light in lights:
        view, light = select(scene, 0, light.index, width, height)
        agreement, n, k = compare_with_truth(scene, view, light, gl, f"{name} light {light.index}")
        bound = AGREEMENT_BY_SCENE.get(name, AGREEMENT)
        assert agreement >= bound, f"{name} light {light.index}: {k} of {n} disagree (open meshes: {open_meshes})"


def test_open_reversed_and_nonmanifold_casters_agree_with_the_truth(gl):
    """An open box seen from above (its inside lit through the opening), a single-sided quad
    wound both ways, three fins on one edge: per-triangle volumes, against the truth."""
    top = [i for i, f in enumerate(cube().faces) if np.all(cube().vertices[f][:, 1] > 0)]
    box = cube(1, drop=top)
    box = Mesh("open_box", 1, box.vertices * np.float32(0.5) + np.float32([-1.2, 0.5, 0.0]), box.faces, "ply")
    quad = plane_mesh(2, half=0.4)
    quad_up = Mesh("quad", 2, quad.vertices + np.float32([1.0, 1.2, -0.8]), quad.faces, "ply")
    quad_down = Mesh("quad_flipped", 3, quad.vertices + np.float32([1.0, 0.8, 1.0]), quad.faces[:, ::-1].copy(), "ply")
    v = np.array([[0, 0.4, 0], [0, 0.4, 0.8], [0.5, 0.4, 0], [0, 0.9, 0], [-0.4, 0.1, 0]], np.float32)
    fins = Mesh("fins", 4, v + np.float32([0.0, 0.0, 0.8]), np.array([[0, 1, 2], [0, 1, 3], [0, 1, 4]], np.int32), "ply")
    view = perspective_view(W, H, eye=(0.5, 7.0, 4.0))
    scene = Scene("open-casters", (plane_mesh(), box, quad_up, quad_down, fins), (view,), (SPOT, SUN, POINT))
    edges = {m.name: mesh_edges(m) for m in scene.meshes}
    assert not any(e.closed for e in edges.values()) and edges["fins"].nonmanifold_edges == 1
    for light in scene.lights:
        agreement, n, k = compare_with_truth(scene, view, light, gl, f"open casters, {light.kind}")
        assert agreement >= 0.999, f"{light.kind}: {k} of {n} disagree"


def test_the_record_carries_the_volume_cost_the_metric_table_names(gl):
    """The "volumes" kind of metrics/names.py is exactly a real shadow-volume record's cost and pass
    times; a shadow-map record has no cost."""
    from shadowcheck.metrics import names
    from shadowcheck.pipeline.shadow import run_shadow, select
    from shadowcheck.truth.loader import load_scene

    scene = load_scene(str(ROOT / "scenes" / "spot_box_sphere.xml"))
    view, light = select(scene, 0, 0, 48, 36)
    record = run_shadow(scene, view, light, VOLUMES, sensor=0, store=None, gl=gl).record
    dotted = names.names("volumes")
    assert all(isinstance(names.value(record, n), (int, float)) for n in dotted), {n: names.value(record, n) for n in dotted}
    assert set(record["cost"]) == {n.split(".", 1)[1] for n in dotted if n.startswith("cost.")}
    assert (record["shadow_maps"]["method"], record["shadow_maps"]["count"], record["config"]["method"]) == \
        ("shadow-volume", 0, "shadow-volume")
    assert record["metrics"]["acne"] == 0 and record["metrics"]["peter_panning"] == 0
    assert {"silhouette", "volumes"} <= set(record["timing"]["raster_passes"]) and record["timing"]["raster_s"] > 0
    plain = run_shadow(scene, view, light, ShadowConfig(resolution=256), sensor=0, store=None, gl=gl).record
    assert "cost" not in plain


def test_compare_takes_the_method_and_refuses_a_filter_beside_it(tmp_path):
    """`compare --method shadow-volume` through the CLI: exit 0 and a record with the cost; with
    --filter pcf one line on stderr, exit 2, no --json written."""
    import json

    from cli_in_process import run

    scene = str(ROOT / "scenes" / "spot_box_sphere.xml")
    out = tmp_path / "r.json"
    code, _, err = run(["compare", scene, "--method", "shadow-volume", "--width", "48", "--height", "36",
                        "--reference", str(tmp_path / "ref"), "--json", str(out)])
    assert code == 0, err
    record = json.loads(out.read_text())
    assert record["config"]["method"] == "shadow-volume" and record["cost"]["silhouette_edges"] > 0
    bad = tmp_path / "bad.json"
    code, _, err = run(["compare", scene, "--method", "shadow-volume", "--filter", "pcf", "--width", "48",
                        "--height", "36", "--json", str(bad)])
    assert code == 2 and not bad.exists() and len(err.strip().splitlines()) == 1
    assert "--filter pcf: --method shadow-volume draws its own hard shadows" in err


def test_clipping_to_the_view_keeps_shared_edges_shared_and_winds_by_contribution():
    """geometry.clip_to_view: two faces sharing an edge that leaves the view are cut at bitwise
    the same point; every corner ends inside |x|, |y| <= (1 + margin) w; a triangle is
    counter-clockwise on screen exactly where its contribution is negative."""
    from shadowcheck.volumes.geometry import CORNER_FLOATS, clip_to_view

    shared = [[0.0, 0.0, -1.0, 1.0], [5.0, 0.5, -1.0, 1.0]]  # a corner in the view, one far right of it
    faces = np.zeros((2, 3, CORNER_FLOATS))
    faces[0, :, :4] = [shared[0], shared[1], [0.2, 0.8, -1.0, 1.0]]
    faces[1, :, :4] = [shared[1], shared[0], [0.3, -0.7, -1.0, 1.0]]
    faces[0, :, 11], faces[1, :, 11] = -1.0, 1.0
    out = clip_to_view(faces.reshape(-1, CORNER_FLOATS), np.eye(4), margin=0.01).astype(np.float64).reshape(-1, 3, 12)
    c = out[:, :, :4]
    assert np.all(np.abs(c[:, :, :2]) <= 1.01 * c[:, :, 3:4] + 1e-6)
    on_edge = [tuple(p) for p in c.reshape(-1, 4) if abs(p[0] - 1.01) < 1e-6]  # cut points at x = 1.01 w
    cut_of = {}
    for tri in out:
        for p in tri[:, :4]:
            if abs(p[0] - 1.01) < 1e-6 and abs(p[1] - 0.101) < 1e-3:  # the shared edge's cut (y = 0.1 x)
                cut_of.setdefault(tri[0, 11], set()).add(tuple(p))
    assert on_edge and set(cut_of) == {-1.0, 1.0} and cut_of[-1.0] == cut_of[1.0]
    ndc = c[:, :, :2] / c[:, :, 3:4]
    u, v = ndc[:, 1] - ndc[:, 0], ndc[:, 2] - ndc[:, 0]
    area = u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]
    assert np.all((area > 0) == (out[:, 0, 11] < 0))


def test_a_sweep_plans_shadow_volumes_beside_the_maps_and_leaves_out_their_filters(tmp_path):
    from shadowcheck.sweep.driver import plan_sweep
    from shadowcheck.sweep.sweep_file import load_sweep

    path = tmp_path / "s.toml"
    path.write_text(f'name = "s"\nscenes = ["{ROOT / "scenes" / "spot_box_sphere.xml"}"]\nwidth = 32\nheight = 24\n'
                    '[shadow]\nmethod = ["uniform", "shadow-volume"]\nfilter = ["hard", "pcf"]\n')
    plan = plan_sweep(load_sweep(path))
    drawn = sorted((r.config["method"], r.config["filter"]) for r in plan.runs)
    assert drawn == [("shadow-volume", "hard"), ("uniform", "hard"), ("uniform", "pcf")]
    assert sum(plan.inapplicable.values()) == 1 and "no filter pcf" in plan.inapplicable_line
