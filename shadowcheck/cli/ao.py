"""The `ao` command: SSAO against ray-traced AO truth."""

from __future__ import annotations

import click

from shadowcheck.cli.common import (check_run_outputs, finish_run, load, run_output_options, schema_options, scene_arg,
                                    view_options)
from shadowcheck.pipeline.ao import run_ao
from shadowcheck.pipeline.reference_store import ReferenceStore
from shadowcheck.pipeline.shadow import select
from shadowcheck.report import render_run_page
from shadowcheck.model.options import AO_RUN_OPTIONS, TIMING_OPTIONS, ao_run_configs


def _print_record(record: dict) -> None:
    m, t, tm, cfg = record["metrics"], record["truth"], record["timing"], record["config"]

    def f(v, spec=".4f"):
        return "n/a" if v is None or v != v else format(v, spec)

    click.echo(f"{record['scene']}  sensor {record['sensor']}  {record['width']}x{record['height']}  "
               f"{cfg['method']}  R={cfg['radius']:g}  samples={cfg['samples']}  blur={cfg['blur']}")
    click.echo(f"  SSIM {f(m['ssim'])}  RMSE {f(m['rmse'])}  mean bias {f(m['mean_bias'], '+.4f')}  "
               f"(edges {f(m['rmse_edges'])}, interior {f(m['rmse_interior'])}; {m['evaluated_pixels']} px)")
    click.echo(f"  truth: {t['samples']} samples/px, mean stderr {f(t['mean_stderr'], '.2e')}, "
               + ("from the reference store" if tm["truth_cached"] else f"{tm['truth_s']:.2f} s"))
    floor = t.get("noise_floor") or {}
    if floor:
        click.echo(f"  noise floor (two truth estimates): SSIM {f(floor.get('ssim'))}  RMSE {f(floor.get('rmse'))}")
    passes = ", ".join(f"{k} {v * 1e3:.2f} ms" for k, v in tm["raster_passes"].items())
    click.echo(f"  raster: {passes} (median of {tm['frames']} frames; {tm['timer']}, {tm['device']})")


@click.command("ao")
@scene_arg
@view_options
@schema_options(AO_RUN_OPTIONS)
@schema_options(TIMING_OPTIONS)
@run_output_options("Write ao_truth.png, ao_raster.png, ao_diff.png, result.json and a report page here.")
def ao(scene, sensor, width, height, method, radius, samples, truth_samples, seed, bias, blur, blur_depth_sigma,
       timing_frames, json_path, out_dir, force, no_cache, reference_dir):
    """Compare screen-space AO of one view with the ray-traced AO truth."""
    ssao, truth, _ = ao_run_configs(dict(method=method, radius=radius, samples=samples, bias=bias, blur=blur,
                                         blur_depth_sigma=blur_depth_sigma, truth_samples=truth_samples, seed=seed))
    check_run_outputs(json_path, out_dir, force)
    sc = load(scene)
    view, _ = select(sc, sensor, None, width, height)
    run = run_ao(sc, view, ssao, truth, sensor=sensor, store=ReferenceStore(reference_dir), use_cache=not no_cache,
                 timing_frames=timing_frames)
    finish_run(run, _print_record, command="ao", json_path=json_path, out_dir=out_dir, force=force, page=render_run_page)
    return 0
