"""What every command shares: the scene argument, view and shadow-map options, scene
loading with its warnings, and the warnings a command prints when it finishes."""

from __future__ import annotations

import os

import click

# Warnings of the running command: printed (one line each) when it finishes, so
# that a command that fails prints exactly one line, its error.
pending_warnings: list[str] = []


def python_warning(message, category, filename, lineno, file=None, line=None):
    pending_warnings.append(f"{category.__name__}: {str(message).splitlines()[0]} ({os.path.basename(filename)}:{lineno})")


_SCENE_PARAMS = "shadowcheck.scene_params"  # click context meta key: the -D / -a of this command


def _remember(name):
    def callback(ctx, param, value):
        if name == "defines":  # a bad spelling fails before any work (one line, exit 2)
            from shadowcheck.model.scene_params import parse_define

            for text in value or ():
                parse_define(text)
        ctx.meta.setdefault(_SCENE_PARAMS, {})[name] = tuple(value or ())
        return value

    return callback


def scene_param_options(f):
    """Mitsuba's scene flags: -D name=value (repeatable) and -a/--search-path DIR (repeatable).
    Not passed to the command function: `load_scene_for_command` (and `load`) read them from
    the click context, so every command that takes a scene gets them from `scene_arg`."""
    f = click.option("-a", "--search-path", "search_path", multiple=True, expose_value=False, is_eager=True,
                     callback=_remember("search_path"), metavar="DIR",
                     help="Also look for the scene's files (meshes, textures, includes) in DIR, after the "
                          "scene's folder (repeatable; Mitsuba's -a).")(f)
    f = click.option("-D", "defines", multiple=True, expose_value=False, is_eager=True,
                     callback=_remember("defines"), metavar="NAME=VALUE",
                     help="Scene parameter: $NAME in the scene file becomes VALUE (repeatable; Mitsuba's -D).")(f)
    return f


def scene_arg(f):
    """The SCENE argument and its -D / -a flags (`scene_param_options`)."""
    return scene_param_options(click.argument("scene", type=click.Path(dir_okay=False))(f))


def command_scene_params():
    """The SceneParams of the running command's -D / -a flags (none outside a command)."""
    from shadowcheck.model.scene_params import from_cli

    ctx = click.get_current_context(silent=True)
    given = ctx.meta.get(_SCENE_PARAMS, {}) if ctx is not None else {}
    return from_cli(given.get("defines", ()), given.get("search_path", ()))


def schema_options(schema, *, only=None, rename=None, dest=None):
    """click options for the options of `schema` (shadowcheck.model.options), in
    schema order: types, defaults, choices and help come from the declarations.
    only: the option names to add (default all); rename: name -> flag where this
    command spells an option otherwise; dest: name -> the keyword the command gets."""
    rename, dest = rename or {}, dest or {}

    def add(f):
        for o in reversed([o for o in schema if only is None or o.name in only]):
            flag, param = rename.get(o.name, o.cli_flag), dest.get(o.name, o.name)
            text = o.help + (f" Unit: {o.unit}." if o.unit and o.unit not in o.help else "")
            if o.kind is bool:
                f = click.option(flag, param, is_flag=True, default=o.default, help=text)(f)
            else:
                kind = click.Choice(o.choices) if o.choices else o.kind
                f = click.option(flag, param, type=kind, default=o.default, show_default=o.default is not None,
                                 help=text)(f)
        return f

    return add


def view_options(f):
    from shadowcheck.model.options import VIEW_OPTIONS

    f = schema_options(VIEW_OPTIONS, only=("sensor", "width", "height"))(f)
    f = click.option("--no-cache", is_flag=True, help="Compute the truth afresh, without reading the reference store.")(f)
    f = click.option("--reference", "reference_dir", type=click.Path(file_okay=False), default=None,
                     help="Reference store folder (default: $SHADOWCHECK_REFERENCE or ./reference).")(f)
    return f


def light_option(f):
    from shadowcheck.model.options import VIEW_OPTIONS

    return schema_options(VIEW_OPTIONS, only=("light",), dest={"light": "light_index"})(f)


def shadow_options(f):
    from shadowcheck.catalogue import ShadowConfig

    return schema_options(ShadowConfig.schema)(f)


def config_from(kwargs):
    """The ShadowConfig of a command's keyword arguments (the flags of `shadow_options`)."""
    from shadowcheck.catalogue import ShadowConfig

    return ShadowConfig(**{name: kwargs[name] for name in ShadowConfig.schema.names()})


def force_option(f):
    """--force of the commands that write an output folder (compare/ao --out, report -o)."""
    return click.option("--force", is_flag=True,
                        help="Write into an existing folder that shadowcheck did not write: replace only the files "
                             "this command writes there, leave the others.")(f)


def load_scene_for_command(path, params=None):
    """Load a command's scene with its -D / -a flags (`command_scene_params`, or `params`),
    queueing the loader's warnings (dropped triangles, -D names the scene does not use)."""
    from shadowcheck.truth.loader import load_scene_with_report

    params = command_scene_params() if params is None else params
    scene, report = load_scene_with_report(path, params=params)
    if report.total_dropped:
        warn(f"{scene.path}: dropped {report.total_dropped} zero-area triangles")
    for name in report.unused_defines:
        warn(f"{scene.path}: -D {name}: the scene does not use ${name}")
    for note in report.notes:
        warn(note)
    return scene


load = load_scene_for_command  # the name the commands import


def warn(message):
    """A one-line warning, printed when the command has finished (not when it fails)."""
    if message:
        pending_warnings.append(str(message).replace("\n", " "))


# ---------------------------------------------- the outputs of the single-run commands (compare, score, ao)


def run_output_options(out_help: str = "Write PNGs, result.json and a report page here."):
    """--json, --out (what the folder holds: out_help) and --force of a single-run command."""
    def add(f):
        f = force_option(f)
        f = click.option("--out", "out_dir", type=click.Path(file_okay=False), default=None, help=out_help)(f)
        return click.option("--json", "json_path", type=click.Path(dir_okay=False), default=None,
                            help="Write the result object here.")(f)
    return add


def check_run_outputs(json_path, out_dir, force: bool) -> None:
    """Refuse unusable --json / --out before anything is traced (exit 2, nothing written)."""
    from shadowcheck.files import check_out_folder, check_output_paths

    check_output_paths(json_path, out_dir)
    check_out_folder(out_dir, force=force)


def finish_run(run, print_summary, *, command: str, json_path, out_dir, force: bool, page=None) -> None:
    """The end of a single-run command: the run's warnings queued, print_summary(record),
    then --out and --json written (`pipeline.outputs.write_outputs`) and the folder named,
    with the page to open when page (folder, record) -> Path wrote one."""
    from shadowcheck.pipeline.outputs import write_outputs

    for message in run.warnings:
        warn(message)
    print_summary(run.record)
    written = write_outputs(run, json_path=json_path, out_dir=out_dir, force=force, command=command, page=page)
    if out_dir:
        click.echo(f"wrote {len(written)} files to {out_dir}" + (f" (open {written[-1]})" if page else ""))
