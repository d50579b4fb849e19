"""The `sweep` and `reference` commands. `register(main)` adds them to the CLI group.

Thin, like cli.py: parse, call shadowcheck.sweep / shadowcheck.reference_cli, print.
Bad input raises InputError (the group prints one line and exits 2); a sweep
with failed runs exits 1.
"""

from __future__ import annotations

import click

_reference_option = click.option(
    "--reference", "reference_dir", type=click.Path(file_okay=False), default=None,
    help="Reference store folder (default: $SHADOWCHECK_REFERENCE or ./reference).")


def _scheduler_options(f):
    f = click.option("--scheduler", default=None, metavar="ADDRESS",
                     help="Run on a Dask distributed cluster (tcp://HOST:PORT) instead of local processes.")(f)
    f = click.option("--workers", type=int, default=None,
                     help="Local worker processes (default 1: run in this process).")(f)
    return f


@click.command("sweep")
@click.argument("sweep_file", metavar="SWEEP.toml", type=click.Path(dir_okay=False))
@click.option("--out", "out_dir", type=click.Path(file_okay=False), required=True,
              help="Results folder (created, or resumed: completed runs are skipped).")
@_scheduler_options
@_reference_option
@click.option("--all-rows", is_flag=True, help="Print every configuration in the summary, not only the Pareto fronts.")
@click.option("--no-images", is_flag=True, help="Write only result.json per run (no PNGs; about twice as fast).")
def sweep(sweep_file, out_dir, workers, scheduler, reference_dir, all_rows, no_images):
    """Run every (scene, sensor, light, configuration) of a sweep file against the truth.

    Truth is computed once per (scene content, view, light, size) into the
    reference store, then every run reads it from there. Rows are written as
    runs complete (DIR/results.jsonl, results.csv, runs/<run_id>/), so an
    interrupted sweep resumes where it stopped. Format: docs/sweeps.md.
    """
    from shadowcheck.table import make_console

    from shadowcheck import pareto
    from shadowcheck.sweep import run_sweep

    console = make_console()
    report = run_sweep(sweep_file, out_dir, workers=workers, scheduler=scheduler, reference=reference_dir,
                       console=console, show_table=not all_rows, images=not no_images)
    if all_rows and report.rows:
        pareto.print_summary(report.rows, console, only_front=False)
    if report.failed:
        click.echo(f"shadowcheck: {len(report.failed)} run(s) failed (details in {out_dir}/errors.log; "
                   "rerun the sweep to retry them)", err=True)
        return 1
    return 0


@click.group("reference")
def reference():
    """The reference store of ray-traced truth: list, build, prune."""


@reference.command("list")
@_reference_option
@click.option("--verify", is_flag=True, help="Also check every entry's sha256 (reads every file).")
@click.option("--json", "as_json", is_flag=True, help="Print the entries as JSON instead of a table.")
def reference_list(reference_dir, verify, as_json):
    """List the store's entries with their metadata and state."""
    import json

    from shadowcheck.table import make_console

    from shadowcheck.reference import ReferenceStore
    from shadowcheck.reference_cli import list_entries, print_entries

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
@_scheduler_options
@_reference_option
def reference_build(inputs, width, height, workers, scheduler, reference_dir):
    """Compute the truth entries the given sweeps or scenes need (all sensors and
    lights of a scene file; the bundled scenes when nothing is given)."""
    from shadowcheck.table import make_console

    from shadowcheck.reference import ReferenceStore
    from shadowcheck.reference_cli import build

    console = make_console()
    store = ReferenceStore(reference_dir)
    report, failed = build(inputs, store, width=width, height=height, workers=workers, scheduler=scheduler,
                           console=console)
    console.print(f"{report.truth_needed} entries needed; {report.truth_line} ({store.root})", highlight=False)
    for w in dict.fromkeys(report.warnings):
        console.print(f"warning: {w}", highlight=False)
    return 1 if failed else 0


@reference.command("prune")
@click.argument("inputs", nargs=-1, metavar="[SWEEP.toml | SCENE.xml]...", type=click.Path(dir_okay=False))
@click.option("--dry-run", is_flag=True, help="Only say what would be removed.")
@click.option("--no-bundled", is_flag=True, help="Keep only the given scenes' entries (not the bundled scenes').")
@_reference_option
def reference_prune(inputs, dry_run, no_bundled, reference_dir):
    """Remove entries that no bundled or given scene uses (by scene content), old
    truth versions, damaged entries and stale incomplete ones."""
    from shadowcheck.errors import InputError
    from shadowcheck.reference import ReferenceStore
    from shadowcheck.reference_cli import keep_hashes_for, prune

    if no_bundled and not inputs:
        raise InputError("--no-bundled without sweep or scene files would remove every entry; name what to keep")
    store = ReferenceStore(reference_dir)
    keep = keep_hashes_for(inputs, bundled=not no_bundled)
    removed = prune(store, set(keep), dry_run=dry_run)
    verb = "would remove" if dry_run else "removed"
    for r in removed:
        click.echo(f"{verb} {r.path.name}: {r.why}")
    entries = len({r.path.stem for r in removed if r.path.suffix in (".json", ".npz")})
    click.echo(f"{verb} {entries} entries ({sum(r.bytes for r in removed) / 1e6:.1f} MB) from {store.root}; "
               f"kept scenes: {len(keep)}")
    return 0


def register(main) -> None:
    """Add `sweep` and `reference` to the click group `main` (idempotent)."""
    for cmd in (sweep, reference):
        if cmd.name not in main.commands:
            main.add_command(cmd)
