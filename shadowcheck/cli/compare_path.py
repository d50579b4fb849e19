"""`compare SCENE --path PATH.toml`: one view's sensor moved along a camera path; every
frame scored, and the technique's flicker at fixed world points (`pipeline.path`)."""

from __future__ import annotations

from shadowcheck.catalogue import require_applicable
from shadowcheck.cli.common import finish_run
from shadowcheck.console import _fmt, make_console
from shadowcheck.metrics import names as metric_names
from shadowcheck.model.options import TIMING_FRAMES
from shadowcheck.pipeline.path import run_path
from shadowcheck.pipeline.path_file import read_path
from shadowcheck.pipeline.reference_store import ReferenceStore


def compare_path(scene, view, light, config, path_file, *, sensor, reference_dir, no_cache, json_path, out_dir,
                 force, timing_frames: int = TIMING_FRAMES) -> None:
    """Read the path (exit 2 on a bad file, before anything is traced), run it, print the
    summary, write --json (one object: `frames` and the path `metrics`) and --out."""
    path = read_path(path_file)
    if light.kind != "area":
        require_applicable(config.method, light, "--method")  # as the flag spells it, before anything is traced
    run = run_path(scene, view, light, config, path, sensor=sensor, store=ReferenceStore(reference_dir),
                   use_cache=not no_cache, keep_frames=out_dir is not None, timing_frames=timing_frames)
    finish_run(run, print_path, command="compare --path", json_path=json_path, out_dir=out_dir, force=force)


#: The path metrics the command prints, one row each (labels and units from the metric table).
PATH_METRICS = ("flicker_toggle_rate", "flicker_mean_abs_delta", "flicker_temporal_std", "flicker_points",
                "flicker_hidden_fraction", "frame_misclassified_fraction_mean", "frame_misclassified_fraction_max",
                "frame_texel_utilisation_mean")


def print_path(record: dict) -> None:
    """The path's summary: its frames, the flicker and the per-frame error, and the timing."""
    from rich.table import Table

    console = make_console()
    t = record["timing"]
    title = (f"{record['scene']}  path {record['path']['file']} ({record['path']['frames']} frames)  light "
             f"{record['light']} ({record['light_type']})  {record['width']}x{record['height']}")
    table = Table(title=title, show_header=True)
    table.add_column("metric")
    table.add_column("value", justify="right")
    table.add_column("unit")
    for name in PATH_METRICS:
        m = metric_names.metric(name)
        table.add_row(m.short, _fmt(record["metrics"].get(name)), m.unit)
    table.add_row("raster time", f"{t['raster_s'] * 1e3:.2f} ms",
                  f"sum over the path's frames, each the median of {t['frames']} draws")
    table.add_row("frames per second", _fmt(t["frames_per_second"]), f"truth cached: {_fmt(t['truth_cached'])}")
    console.print(table)
