"""The `compare` command: one view and light, shadow-mapped raster against the truth.

For an area light the truth is soft (two estimates: --light-seed and --light-seed + 1,
the second for the noise floor of every metric), the raster draws the light's hard
proxy at the emitter's centroid (--light-model area: soft techniques with the
emitter's size; centroid: a point-like light) and the metrics are the soft ones
(`pipeline.shadow.run_soft`). The area-light options mean nothing for other lights
(a warning says so when one is given)."""

from __future__ import annotations

import click

from shadowcheck.catalogue import require_applicable
from shadowcheck.cli.common import (check_run_outputs, config_from, finish_run, light_option, load, run_output_options,
                                    scene_arg, schema_options, shadow_options, view_options, warn)
from shadowcheck.console import print_compare
from shadowcheck.model.options import TIMING_OPTIONS, AreaTruthConfig
from shadowcheck.pipeline.reference_store import ReferenceStore
from shadowcheck.pipeline.shadow import (AREA_EXTRA_OPTIONS, raster_light, require_proxy_applicable, run_shadow,
                                         select)
from shadowcheck.report import render_run_page


@click.command()
@scene_arg
@view_options
@light_option
@shadow_options
@schema_options(AREA_EXTRA_OPTIONS)
@schema_options(TIMING_OPTIONS)
@run_output_options()
@click.option("--path", "path_file", type=click.Path(dir_okay=False), default=None,
              help="Camera path file (TOML: frames, [[keyframe]] origin/target/up/fov): score every frame and the "
                   "flicker at fixed world points (docs/paths.md).")
def compare(scene, sensor, width, height, no_cache, reference_dir, light_index, json_path, out_dir, force, light_model,
            light_samples, light_seed, light_target_stderr, timing_frames, path_file=None, **kwargs):
    """Compare a shadow-mapped raster of one view and light with the ray-traced truth
    (an area light: its soft truth and the soft metrics)."""
    config = config_from(kwargs)
    area_values = {"light_model": light_model, "light_samples": light_samples, "light_seed": light_seed,
                   "light_target_stderr": light_target_stderr}
    AREA_EXTRA_OPTIONS.validate(area_values)
    truth_config = AreaTruthConfig(light_samples=light_samples, light_seed=light_seed,
                                   light_target_stderr=light_target_stderr)
    check_run_outputs(json_path, out_dir, force)
    sc = load(scene)
    view, light = select(sc, sensor, light_index, width, height)
    if path_file is not None:  # issue 19: a camera path (cli/compare_path.py)
        from shadowcheck.cli.compare_path import compare_path

        return compare_path(sc, view, light, config, path_file, sensor=sensor, reference_dir=reference_dir,
                            no_cache=no_cache, json_path=json_path, out_dir=out_dir, force=force,
                            timing_frames=timing_frames)
    if light.kind == "area":
        require_proxy_applicable(config.method, light, raster_light(sc, light, light_model))  # before any tracing
    else:
        require_applicable(config.method, light, "--method")
        given = [o.cli_flag for o in AREA_EXTRA_OPTIONS if area_values[o.name] != o.default]
        if given:
            warn(f"{sc.path}: {', '.join(given)}: light {light.index} is a {light.kind} light; "
                 "the area-light options apply to area lights only")
    run = run_shadow(sc, view, light, config, sensor=sensor, store=ReferenceStore(reference_dir),
                     use_cache=not no_cache, light_model=light_model, area_truth_config=truth_config,
                     timing_frames=timing_frames)
    finish_run(run, print_compare, command="compare", json_path=json_path, out_dir=out_dir, force=force, page=render_run_page)
