"""Command-line interface: parses, composes the stages, prints. Nothing else."""

from __future__ import annotations

import sys

import click

from shadowcheck.errors import InputError


class _Group(click.Group):
    """Turns InputError (and click's usage errors) into one line and exit code 2."""

    def main(self, *args, **kwargs):
        kwargs["standalone_mode"] = False
        try:
            rc = super().main(*args, **kwargs)
            sys.exit(rc if isinstance(rc, int) else 0)
        except InputError as exc:
            click.echo(f"shadowcheck: error: {exc}", err=True)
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
