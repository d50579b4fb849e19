"""The `score` command: an engine's shadow mask (or visibility) of one view and light,
scored against the ray-traced truth with `compare`'s metrics (`pipeline.score.run_score`).
Render the view from `shadowcheck views` (docs/engines.md)."""

from __future__ import annotations

import click

from shadowcheck.cli.common import (check_run_outputs, finish_run, light_option, load, run_output_options, scene_arg,
                                    schema_options, view_options)
from rich.table import Table

from shadowcheck.console import COMPARE_METRICS, SOFT_COMPARE_METRICS, make_console
from shadowcheck.metrics import names as metric_names
from shadowcheck.metrics.registration import DEPTH_CONVENTIONS, DEPTH_KINDS
from shadowcheck.metrics.tolerances import LIT_THRESHOLD
from shadowcheck.model.options import AO_TRUTH_OPTIONS, AREA_TRUTH_OPTIONS, TRUTH_COMMAND_AO_FLAGS, AOTruthConfig, \
    AreaTruthConfig
from shadowcheck.pipeline.reference_store import ReferenceStore
from shadowcheck.pipeline.score import EngineInputs, run_score
from shadowcheck.pipeline.shadow import select
from shadowcheck.report import render_run_page


def _fmt(value) -> str:
    if value is None or (isinstance(value, float) and value != value):
        return "n/a"
    return f"{value:.4g}" if isinstance(value, float) else str(value)


def print_score(record: dict) -> None:
    """The terminal table of a score record: compare's metric rows (soft ones for an area
    light or a fractional image) and the registration."""
    console = make_console()
    engine, reg = record["engine"], record["registration"]
    title = (f"{record['scene']}  sensor {record['sensor']}  light {record['light']} ({record['light_type']})  "
             f"{record['width']}x{record['height']}  engine image {engine['image']}")
    table = Table(title=title, show_header=True, header_style="bold")
    for name in ("quantity", "value", "unit"):
        table.add_column(name)
    metrics = record["metrics"]
    rows = []
    if record["light_type"] != "area":
        for group in COMPARE_METRICS:
            values = [metric_names.value(record, name) for name in group]
            units = list(dict.fromkeys(metric_names.unit(name) for name in group))
            rows.append((" / ".join(metric_names.label(name) for name in group), " / ".join(_fmt(v) for v in values),
                         " / ".join(units)))
    if record["light_type"] == "area" or "soft_rmse" in metrics:
        for label, name, floor in SOFT_COMPARE_METRICS:
            group = name if isinstance(name, tuple) else (name,)
            value = " / ".join(_fmt(metric_names.value(record, n)) for n in group)
            if floor:
                value += f" (noise floor {_fmt(metric_names.value(record, floor))})"
            rows.append((label, value, metric_names.unit(group[0])))
    if reg.get("depth_agreement") is not None:
        rows.append(("depth agreement with the truth", f"{100 * reg['depth_agreement']:.2f} %",
                     f"of {reg['compared_pixels']} pixels"))
    else:
        rows.append(("shadow edges: mismatch as is / best shift",
                     f"{_fmt(reg.get('edge_mismatch'))} / {_fmt(reg.get('best_edge_mismatch'))} at "
                     f"{reg.get('best_shift_px')}{' flipped' if reg.get('best_flipped_rows') else ''}",
                     f"of {reg.get('edge_pixels')} pixels near the edges"))
    if record.get("ao"):
        m = record["ao"]["metrics"]
        rows.append(("AO ssim / rmse / mean bias", f"{_fmt(m.get('ssim'))} / {_fmt(m.get('rmse'))} / "
                     f"{_fmt(m.get('mean_bias'))}", f"{m.get('evaluated_pixels')} pixels"))
    t = record["timing"]
    rows.append(("truth time", f"{t['truth_s']:.3f} s" + (" (from reference store)" if t["truth_cached"] else ""), ""))
    for row in rows:
        table.add_row(*row)
    console.print(table)
    if record.get("not_measured"):
        console.print(f"not measured: {', '.join(record['not_measured']['metrics'])} "
                      f"({record['not_measured']['why']})")


@click.command("score")
@scene_arg
@view_options
@light_option
@click.option("--image", "image", type=click.Path(dir_okay=False), required=True,
              help="The engine's shadow mask or visibility (PNG 8/16-bit grey, EXR, .npy): 1 lit, 0 shadowed.")
@click.option("--channel", default=None, help="The image's channel (R, G, B, A, an EXR channel name, or an index); "
                                              "needed when it has several.")
@click.option("--invert", is_flag=True, help="The image holds shadow = 1 (it is scored as 1 - value).")
@click.option("--flip-y", "flip_y", is_flag=True, help="The image's first row is the bottom one (GL readback); "
                                                        "applies to --depth and --ao too.")
@click.option("--threshold", type=float, default=LIT_THRESHOLD, show_default=True,
              help="Visibility from which a pixel counts as lit, for the hard metrics.")
@click.option("--depth", type=click.Path(dir_okay=False), default=None,
              help="The engine's depth of the same view: checked against the truth's before anything is scored.")
@click.option("--depth-kind", type=click.Choice(DEPTH_KINDS), default="linear", show_default=True,
              help="linear: view-axis depth in world units; distance: from the eye; window: depth-buffer values 0..1.")
@click.option("--depth-convention", type=click.Choice(DEPTH_CONVENTIONS), default="gl", show_default=True,
              help="Window depth: gl and d3d (0 near, 1 far: the same values for the same near/far) or reversed "
                   "(reversed Z: 1 near, 0 far).")
@click.option("--depth-channel", default=None, help="The depth file's channel, when it has several.")
@click.option("--ao", "ao_path", type=click.Path(dir_okay=False), default=None,
              help="The engine's AO buffer (1 unoccluded): scored with the AO metrics against the AO truth.")
@click.option("--ao-channel", default=None, help="The AO file's channel, when it has several.")
@schema_options(AO_TRUTH_OPTIONS, rename=TRUTH_COMMAND_AO_FLAGS,
                dest={"radius": "ao_radius", "samples": "ao_samples", "seed": "ao_seed"})
@schema_options(AREA_TRUTH_OPTIONS)
@run_output_options()
def score(scene, sensor, width, height, no_cache, reference_dir, light_index, image, channel, invert, flip_y, threshold,
          depth, depth_kind, depth_convention, depth_channel, ao_path, ao_channel, ao_radius, ao_samples, ao_seed,
          light_samples, light_seed, light_target_stderr, json_path, out_dir, force):
    """Score an engine's shadows of one view and light against the ray-traced truth."""
    inputs = EngineInputs(image=image, channel=channel, invert=invert, flip_y=flip_y, threshold=threshold, depth=depth,
                          depth_kind=depth_kind, depth_convention=depth_convention, depth_channel=depth_channel,
                          ao=ao_path, ao_channel=ao_channel)
    area = AreaTruthConfig(light_samples=light_samples, light_seed=light_seed, light_target_stderr=light_target_stderr)
    ao_config = AOTruthConfig(radius=ao_radius, samples=ao_samples, seed=ao_seed)
    check_run_outputs(json_path, out_dir, force)
    sc = load(scene)
    view, light = select(sc, sensor, light_index, width, height)
    run = run_score(sc, view, light, inputs, sensor=sensor, store=ReferenceStore(reference_dir),
                    use_cache=not no_cache, area_truth_config=area, ao_config=ao_config)
    finish_run(run, print_score, command="score", json_path=json_path, out_dir=out_dir, force=force, page=render_run_page)
    return 0
