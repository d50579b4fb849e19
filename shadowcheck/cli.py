"""Command-line interface: parses, composes the stages, prints. Nothing else."""

from __future__ import annotations

import os
import sys
import warnings

import click

from shadowcheck.errors import InputError

# Warnings of the running command: printed (one line each) when it finishes, so
# that a command that fails prints exactly one line, its error.
_pending_warnings: list[str] = []


def _python_warning(message, category, filename, lineno, file=None, line=None):
    _pending_warnings.append(f"{category.__name__}: {str(message).splitlines()[0]} ({os.path.basename(filename)}:{lineno})")


class _Group(click.Group):
    """Turns InputError, OSError (a path that cannot be read or written) and click's
    usage errors into one line and exit code 2; warnings are printed at the end."""

    def main(self, *args, **kwargs):
        kwargs["standalone_mode"] = False
        _pending_warnings.clear()
        try:
            with warnings.catch_warnings():
                warnings.showwarning = _python_warning
                rc = super().main(*args, **kwargs)
            for message in _pending_warnings:
                click.echo(f"shadowcheck: warning: {message}", err=True)
            sys.exit(rc if isinstance(rc, int) else 0)
        except InputError as exc:
            click.echo(f"shadowcheck: error: {exc}", err=True)
            sys.exit(2)
        except OSError as exc:
            where = f"{exc.filename}: " if exc.filename else ""
            click.echo(f"shadowcheck: error: {where}{exc.strerror or exc}", err=True)
            sys.exit(2)
        except click.exceptions.Abort:
            click.echo("shadowcheck: aborted", err=True)
            sys.exit(130)
        except click.ClickException as exc:
            msg = exc.format_message().replace("\n", " ")
            click.echo(f"shadowcheck: error: {msg}", err=True)
            sys.exit(2)


@click.group(cls=_Group, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="shadowcheck")
def main():
    """Measure how wrong shadow maps and SSAO are against ray-traced truth."""


@main.command()
def doctor():
    """Check the machine: libLLVM for Dr.Jit, Mitsuba variant, headless OpenGL."""
    from shadowcheck.truth import llvm, variant

    click.echo(f"libLLVM      {llvm.find_libllvm()}")
    v = variant.versions()
    click.echo(f"mitsuba      {v['mitsuba']} (drjit {v['drjit']}, variant {v['variant']})")
    from shadowcheck.raster.context import gl_context

    with gl_context() as gl:
        click.echo(f"OpenGL       {gl.device} (GL {gl.version})")


def _scene_arg(f):
    return click.argument("scene", type=click.Path(dir_okay=False))(f)


def _view_options(f):
    f = click.option("--height", type=int, default=None, help="Film height (default: the scene's; keeps the field of view).")(f)
    f = click.option("--width", type=int, default=None, help="Film width (default: the scene's; keeps the field of view).")(f)
    f = click.option("--sensor", type=int, default=0, show_default=True, help="Sensor index in file order.")(f)
    f = click.option("--no-cache", is_flag=True, help="Compute the truth afresh, without reading the reference store.")(f)
    f = click.option("--reference", "reference_dir", type=click.Path(file_okay=False), default=None,
                     help="Reference store folder (default: $SHADOWCHECK_REFERENCE or ./reference).")(f)
    return f


def _shadow_options(f):
    from shadowcheck.config import FILTERS, SHADOW_METHODS, ShadowConfig

    d = ShadowConfig()
    opts = [
        click.option("--method", type=click.Choice(SHADOW_METHODS), default=d.method, show_default=True,
                     help="Shadow-map parameterisation (a point light always uses a cube map)."),
        click.option("--resolution", type=int, default=d.resolution, show_default=True, help="Texels per map side."),
        click.option("--cascades", type=int, default=d.cascades, show_default=True, help="Cascades for pssm methods (1..8)."),
        click.option("--split-lambda", type=float, default=d.split_lambda, show_default=True,
                     help="Practical split scheme weight: 1 = logarithmic, 0 = uniform."),
        click.option("--lispsm-n", type=float, default=None, help="Override LiSPSM's optimal n (scene units)."),
        click.option("--bias-constant", type=float, default=d.bias_constant, show_default=True,
                     help="glPolygonOffset units (smallest depth steps)."),
        click.option("--bias-slope", type=float, default=d.bias_slope, show_default=True,
                     help="glPolygonOffset factor (multiples of the depth slope)."),
        click.option("--bias-world", type=float, default=d.bias_world, show_default=True,
                     help="Constant depth bias in scene units along the light ray."),
        click.option("--bias-normal", type=float, default=d.bias_normal, show_default=True,
                     help="Normal-offset bias in texels, scaled by sin(angle to light)."),
        click.option("--receiver-plane", is_flag=True, help="Receiver-plane depth bias for filtered lookups."),
        click.option("--filter", "filter_", type=click.Choice(FILTERS), default=d.filter, show_default=True,
                     help="hard: one compare; pcf: N x N bilinear compares."),
        click.option("--pcf-size", type=int, default=d.pcf_size, show_default=True, help="PCF kernel size N."),
        click.option("--snap-texels", is_flag=True, help="Snap cascade fits to whole texels (stabilisation)."),
    ]
    for opt in reversed(opts):
        f = opt(f)
    return f


def _config_from(kwargs):
    from shadowcheck.config import ShadowConfig

    return ShadowConfig(
        method=kwargs["method"], resolution=kwargs["resolution"], cascades=kwargs["cascades"],
        split_lambda=kwargs["split_lambda"], lispsm_n=kwargs["lispsm_n"], bias_constant=kwargs["bias_constant"],
        bias_slope=kwargs["bias_slope"], bias_world=kwargs["bias_world"], bias_normal=kwargs["bias_normal"],
        receiver_plane=kwargs["receiver_plane"], filter=kwargs["filter_"], pcf_size=kwargs["pcf_size"],
        snap_texels=kwargs["snap_texels"],
    )


def _load(path):
    from shadowcheck.truth.loader import load_scene_with_report

    scene, report = load_scene_with_report(path)
    if report.total_dropped:
        _warn(f"{scene.path}: dropped {report.total_dropped} zero-area triangles")
    return scene


def _warn(message):
    """A one-line warning, printed when the command has finished (not when it fails)."""
    if message:
        _pending_warnings.append(str(message).replace("\n", " "))


@main.command()
@_scene_arg
@_view_options
@click.option("--ao-radius", type=float, default=None, help="Also trace ambient occlusion within this world radius.")
@click.option("--ao-samples", type=int, default=64, show_default=True, help="AO samples per pixel.")
@click.option("--ao-seed", type=int, default=0, show_default=True, help="AO sequence seed.")
@click.option("--out", type=click.Path(dir_okay=False), required=True, help="The .npz to write.")
def truth(scene, sensor, width, height, no_cache, reference_dir, ao_radius, ao_samples, ao_seed, out):
    """Ray-trace the exact truth of one view and write it as .npz."""
    import time

    from shadowcheck.buffers import Truth
    from shadowcheck.compare import select
    from shadowcheck.truth.trace import TruthScene
    from shadowcheck.truth_file import save_truth

    if ao_radius is not None:
        from shadowcheck.config import AOTruthConfig

        ao_cfg = AOTruthConfig(radius=ao_radius, samples=ao_samples, seed=ao_seed)
    from shadowcheck.compare import check_output_paths

    check_output_paths(json_path=out)
    sc = _load(scene)
    view, _ = select(sc, sensor, None, width, height)
    start = time.perf_counter()
    with TruthScene(sc) as ts:
        gb = ts.gbuffer(view)
        lights = {light.index: ts.light(gb, light) for light in sc.lights}
        ao = ts.ao(gb, radius=ao_cfg.radius, samples=ao_cfg.samples, seed=ao_cfg.seed) if ao_radius is not None else None
    t = Truth(gbuffer=gb, lights=lights, ao=ao, seconds=time.perf_counter() - start)
    save_truth(out, t)
    click.echo(f"wrote {out}: {view.width}x{view.height}, {len(lights)} light(s){', AO' if ao else ''}, {t.seconds:.2f} s")


@main.command()
@_scene_arg
@_view_options
@click.option("--light", "light_index", type=int, default=0, show_default=True, help="Light index (shadow-casting emitters in file order).")
@_shadow_options
@click.option("--json", "json_path", type=click.Path(dir_okay=False), default=None, help="Write the result object here.")
@click.option("--out", "out_dir", type=click.Path(file_okay=False), default=None, help="Write PNGs and a report page here.")
def compare(scene, sensor, width, height, no_cache, reference_dir, light_index, json_path, out_dir, **kwargs):
    """Compare a shadow-mapped raster of one view and light with the ray-traced truth."""
    from shadowcheck import compare as cmp
    from shadowcheck.reference import ReferenceStore
    from shadowcheck.table import print_compare

    config = _config_from(kwargs)
    cmp.check_output_paths(json_path, out_dir)
    sc = _load(scene)
    view, light = cmp.select(sc, sensor, light_index, width, height)
    store = ReferenceStore(reference_dir)
    truth_gb, truth_light, info = cmp.shadow_truth(sc, view, light, store=store, use_cache=not no_cache)
    _warn(info.warning)
    raster = cmp.shadow_raster(sc, view, light, config)
    record, pixel_images = cmp.result_record(sc, sensor, view, light, config, truth_gb, truth_light, raster, info)
    for message in cmp.coverage_warnings(sc, truth_gb, truth_light, raster):
        _warn(message)
    print_compare(record)
    if json_path:
        from shadowcheck.truth_file import write_atomic

        data = cmp.dumps(record).encode()
        write_atomic(json_path, lambda f: f.write(data))
    if out_dir:
        from shadowcheck.report import render_run_page

        written = cmp.write_outputs(out_dir, light, truth_gb, truth_light, raster, pixel_images, record)
        page = render_run_page(out_dir, record)
        click.echo(f"wrote {len(written) + 1} files to {out_dir} (open {page})")


def _register_commands() -> None:
    """Commands that live in their own modules (ao, sweep, reference, report, check)."""
    from shadowcheck import cli_ao, cli_report, cli_sweep

    for module in (cli_ao, cli_sweep, cli_report):
        module.register(main)


_register_commands()
