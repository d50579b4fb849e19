"""The `reference` commands: list, build and prune the reference store of ray-traced truth."""

from __future__ import annotations

import json

import click

from shadowcheck.cli.common import command_scene_params, scene_param_options
from shadowcheck.cli.sweep import reference_option, scheduler_options
from shadowcheck.console import make_console
from shadowcheck.errors import InputError
from shadowcheck.pipeline.reference_store import ReferenceStore
from shadowcheck.sweep.store_maintenance import build, keep_hashes_for, list_entries, print_entries, prune


@click.group("reference")
def reference():
    """The reference store of ray-traced truth: list, build, prune."""


@reference.command("list")
@reference_option
@click.option("--verify", is_flag=True, help="Also check every entry's sha256 (reads every file).")
@click.option("--json", "as_json", is_flag=True, help="Print the entries as JSON instead of a table.")
def reference_list(reference_dir, verify, as_json):
    """List the store's entries with their metadata and state."""
    store = ReferenceStore(reference_dir)
    entries = list_entries(store, verify=verify)
    if as_json:
        click.echo(json.dumps([e.describe() | {"meta": e.meta} for e in entries], indent=1))
    else:
        print_entries(entries, make_console(), store.root)
    return 1 if verify and any(e.status != "ok" for e in entries) else 0


@reference.command("build")
@click.argument("inputs", nargs=-1, metavar="[SWEEP.toml | SCENE.xml]...", type=click.Path(dir_okay=False))
@click.option("--width", type=int, default=None, help="Film width for scene files (default: the scene's).")
@click.option("--height", type=int, default=None, help="Film height for scene files (default: the scene's).")
@scene_param_options
@scheduler_options
@reference_option
def reference_build(inputs, width, height, workers, scheduler, reference_dir):
    """Compute the truth entries the given sweeps or scenes need (all sensors and
    lights of a scene file, loaded with -D / -a; the bundled scenes when nothing is given)."""
    console = make_console()
    store = ReferenceStore(reference_dir)
    report, failed = build(inputs, store, width=width, height=height, workers=workers, scheduler=scheduler,
                           console=console, params=command_scene_params())
    console.print(f"{report.truth_needed} entries needed; {report.truth_line} ({store.root})", highlight=False)
    for w in dict.fromkeys(report.warnings):
        console.print(f"warning: {w}", highlight=False)
    if failed:
        first = next(iter(failed.values()))
        click.echo(f"shadowcheck: {len(failed)} entr{'y' if len(failed) == 1 else 'ies'} not built into {store.root} "
                   f"(first: {first})", err=True)
        return 1
    return 0


@reference.command("prune")
@click.argument("inputs", nargs=-1, metavar="[SWEEP.toml | SCENE.xml]...", type=click.Path(dir_okay=False))
@click.option("--dry-run", is_flag=True, help="Only say what would be removed.")
@click.option("--no-bundled", is_flag=True, help="Keep only the given scenes' entries (not the bundled scenes').")
@reference_option
def reference_prune(inputs, dry_run, no_bundled, reference_dir):
    """Remove entries that no bundled or given scene uses (by scene content), old
    truth versions, and damaged or incomplete entries older than an hour. Works only
    in a folder shadowcheck created as a store (its .shadowcheck-reference marker)
    and touches only files named like the store's own."""
    if no_bundled and not inputs:
        raise InputError("--no-bundled without sweep or scene files would remove every entry; name what to keep")
    store = ReferenceStore(reference_dir)
    store.require_marked("prune")  # before the kept scenes are loaded
    keep = keep_hashes_for(inputs, bundled=not no_bundled)
    removed = prune(store, set(keep), dry_run=dry_run)
    verb = "would remove" if dry_run else "removed"
    for r in removed:
        click.echo(f"{verb} {r.path.name}: {r.why}")
    entries = len({r.path.stem for r in removed if r.path.suffix in (".json", ".npz")})
    click.echo(f"{verb} {entries} entries ({sum(r.bytes for r in removed) / 1e6:.1f} MB) from {store.root}; "
               f"kept scenes: {len(keep)}")
    return 0
