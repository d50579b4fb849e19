"""The `views` command: every sensor's camera and every light's shadow maps, as another
renderer needs them to reproduce shadowcheck's pixels (`pipeline.views`; docs/engines.md)."""

from __future__ import annotations

import click
import numpy as np
from rich.table import Table

from shadowcheck.cli.common import load, scene_arg, schema_options, shadow_options, config_from
from shadowcheck.console import make_console
from shadowcheck.files import check_output_paths
from shadowcheck.model.options import VIEW_OPTIONS
from shadowcheck.pipeline.outputs import write_record
from shadowcheck.pipeline.shadow import select
from shadowcheck.pipeline.views import views_export


def _vec(v) -> str:
    return "(" + ", ".join(f"{float(x):.6g}" for x in np.asarray(v).ravel()) + ")"


def _matrix(m) -> str:
    return "\n".join("[" + " ".join(f"{float(x):11.6g}" for x in row) + "]" for row in np.asarray(m))


def print_views(data: dict) -> None:
    """The human-readable tables: one per sensor, one for the lights."""
    console = make_console()
    console.print(f"{data['scene']}  (world coordinates; scene origin {_vec(data['origin'])})")
    for v in data["views"]:
        table = Table(title=f"sensor {v['sensor']} ({v['name']}, {v['kind']})  {v['width']}x{v['height']}",
                      show_header=False)
        table.add_column("quantity")
        table.add_column("value")
        fov = (f"{v['fov_x_deg']:.6g} x {v['fov_y_deg']:.6g} deg" if v["kind"] == "perspective"
               else f"half-extent {v['ortho_half_width']:.6g} x {v['ortho_half_height']:.6g}")
        rows = [("eye / forward / up", f"{_vec(v['eye'])} / {_vec(v['forward'])} / {_vec(v['up'])}"),
                ("field of view", fov), ("near / far", f"{v['near']:.6g} / {v['far']:.6g}"),
                ("principal point (px from top-left)", _vec(v["principal_point_px"])),
                ("pixel (0, 0) centre, NDC", f"{_vec(v['pixel_centre_ndc_first'])}, rows top-down"),
                ("view_matrix (world -> GL eye)", _matrix(v["view_matrix"])),
                ("projection_gl (depth -1..1)", _matrix(v["projection_gl"])),
                ("projection_d3d (depth 0..1)", _matrix(v["projection_d3d"]))]
        for row in rows:
            table.add_row(*row)
        console.print(table)
    table = Table(title="lights (shadow maps for sensor "
                  f"{data['lights'][0]['shadow_maps_sensor'] if data['lights'] else '-'}, "
                  f"resolution {data['config']['resolution']})")
    for name in ("light", "kind", "where", "maps per method"):
        table.add_column(name)
    for light in data["lights"]:
        where = []
        if "position" in light:
            where.append(f"at {_vec(light['position'])}")
        if light.get("direction") is not None:
            where.append(f"along {_vec(light['direction'])}")
        if light["kind"] == "spot":
            where.append(f"cone {light['cutoff_deg']:.4g} deg")
        if light["kind"] == "projector":
            where.append("frustum {:.4g} x {:.4g} deg".format(*light["fov_deg"]))
        if "emitter" in light:
            e = light["emitter"]
            where.append(f"{e['triangles']} triangles, area {e['area']:.4g}, extent {e['extent']:.4g}")
        maps = "; ".join(f"{name}: " + (f"{m['count']} {m['select']}" if m.get("count") is not None else "not exported")
                         + (f" splits {_vec(m['splits'])}" if "splits" in m else "")
                         for name, m in light["shadow_maps"].items())
        table.add_row(f"{light['light']} {light['name']}", light["kind"], "\n".join(where), maps)
    console.print(table)
    console.print("every matrix is in the --json file (4x4 row-major); docs/engines.md shows how to use them")


@click.command("views")
@scene_arg
@schema_options(VIEW_OPTIONS, only=("width", "height"))
@click.option("--sensor", "sensors", type=int, multiple=True,
              help="Export only this sensor (repeatable; default: every sensor).")
@shadow_options
@click.option("--json", "json_path", type=click.Path(dir_okay=False), default=None,
              help="Write every matrix here (the views object of docs/engines.md).")
def views(scene, width, height, sensors, json_path, **kwargs):
    """Export every sensor's camera matrices and every light's shadow-map matrices in
    world coordinates, so another renderer can draw exactly shadowcheck's pixels.
    The shadow-map options choose the maps exported (every map method is exported)."""
    config = config_from(kwargs)
    check_output_paths(json_path)
    sc = load(scene)
    chosen = sensors or tuple(range(len(sc.views)))
    picked = [(s, select(sc, s, None, width, height)[0]) for s in chosen]
    data = views_export(sc, picked, config)
    if json_path:
        write_record(json_path, data)
        click.echo(f"wrote {json_path}")
    else:
        print_views(data)
    return 0
