"""The `truth` command: the exact per-pixel truth of one view, written as .npz or multi-layer .exr."""

from __future__ import annotations

import contextlib

import click
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

from shadowcheck.cli.common import load, scene_arg, schema_options, view_options, warn
from shadowcheck.files import check_output_paths
from shadowcheck.pipeline.reference_store import ReferenceStore
from shadowcheck.pipeline.shadow import select
from shadowcheck.pipeline.truth_cache import view_truth
from shadowcheck.pipeline.truth_file import save_truth, truth_arrays, truth_metadata
from shadowcheck.model.options import AO_TRUTH_OPTIONS, AREA_TRUTH_OPTIONS, TRUTH_COMMAND_AO_FLAGS, AreaTruthConfig


@click.command()
@scene_arg
@view_options
@click.option("--ao-radius", type=float, default=None,
              help="Also trace ambient occlusion within this radius (scene units; default: no AO).")
@schema_options(AO_TRUTH_OPTIONS, only=("samples", "seed"), rename=TRUTH_COMMAND_AO_FLAGS,
                dest={"samples": "ao_samples", "seed": "ao_seed"})
@schema_options(AREA_TRUTH_OPTIONS)
@click.option("--out", type=click.Path(dir_okay=False), required=True,
              help="The file to write: .npz, or .exr for the same images as one multi-layer OpenEXR file.")
def truth(scene, sensor, width, height, no_cache, reference_dir, ao_radius, ao_samples, ao_seed, light_samples,
          light_seed, light_target_stderr, out):
    """Ray-trace the exact truth of one view (every light, and AO with --ao-radius) and write it as .npz (or .exr).

    Hard lights get state_J and occluder_distance_J; area lights state_J (0 background,
    1 facing away, 3 lit, 4 umbra, 5 penumbra), visibility_J, visibility_stderr_J,
    irradiance_ratio_J and irradiance_ratio_stderr_J (--light-samples points on the
    emitter per pixel). Each (view, light) and the AO are reference-store entries, the
    ones `compare` and `ao` read: found there they are not traced again (unless
    --no-cache), and what is traced is stored."""
    if ao_radius is not None:
        from shadowcheck.model.options import AOTruthConfig, Spelling

        ao_cfg = AOTruthConfig.from_dict({"radius": ao_radius, "samples": ao_samples, "seed": ao_seed},
                                         Spelling.cli(TRUTH_COMMAND_AO_FLAGS))
    area_cfg = AreaTruthConfig(light_samples=light_samples, light_seed=light_seed,
                               light_target_stderr=light_target_stderr)
    check_output_paths(json_path=out, json_flag="--out")
    sc = load(scene)
    view, _ = select(sc, sensor, None, width, height)
    with _progress() as progress:
        t, infos = view_truth(sc, view, store=ReferenceStore(reference_dir), use_cache=not no_cache,
                              ao=ao_cfg if ao_radius is not None else None, area=area_cfg, progress=progress)
    for info in infos:
        warn(info.warning)
    write_truth_file(out, t, sc, view, sensor)
    stored = sum(info.cached for info in infos)
    click.echo(f"wrote {out}: {view.width}x{view.height}, {len(t.lights)} light(s){', AO' if t.ao is not None else ''}, "
               f"{t.seconds:.2f} s" + (f" ({stored} of {len(infos)} from the reference store)" if stored else ""))


def write_truth_file(out, truth, scene, view, sensor: int) -> None:
    """The `truth` command's file: world positions and the metadata (pipeline/truth_file.py),
    as .npz, or as a multi-layer EXR when the name ends in .exr (pipeline/truth_exr.py)."""
    from shadowcheck.pipeline.reference_store import TRUTH_VERSION
    from shadowcheck.provenance import package_versions

    meta = truth_metadata(scene, view, sensor, truth_version=TRUTH_VERSION, versions=package_versions())
    if str(out).lower().endswith(".exr"):
        from shadowcheck.pipeline.truth_exr import save_truth_exr

        save_truth_exr(out, truth_arrays(truth, origin=scene.origin, metadata=meta))
    else:
        save_truth(out, truth, origin=scene.origin, metadata=meta)


@contextlib.contextmanager
def _progress():
    """progress(light, done, total) for area-light truths: a rich progress bar (pixels done,
    rate, ETA) on a terminal's stderr, nothing otherwise (logs and pipes stay clean)."""
    console = Console(stderr=True)
    if not console.is_terminal:
        yield None
        return
    bar = Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TextColumn("px"),
                   TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn(), console=console, transient=True)
    tasks: dict[int, int] = {}

    def report(light, done, total):
        if light.index not in tasks:
            tasks[light.index] = bar.add_task(f"area light {light.index} ({light.name})", total=total)
        bar.update(tasks[light.index], completed=done, total=total)

    with bar:
        yield report
