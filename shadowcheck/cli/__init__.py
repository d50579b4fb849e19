"""Command-line interface: parses, composes the stages, prints. Nothing else."""

from __future__ import annotations

import sys
import warnings

import click

from shadowcheck.cli import common
from shadowcheck.errors import InputError


class _Group(click.Group):
    """Turns InputError, OSError (a path that cannot be read or written) and click's
    usage errors (a missing command included) into one line and exit code 2; warnings
    are printed at the end."""

    def main(self, *args, **kwargs):
        kwargs["standalone_mode"] = False
        common.pending_warnings.clear()
        try:
            with warnings.catch_warnings():
                warnings.showwarning = common.python_warning
                rc = super().main(*args, **kwargs)
            for message in common.pending_warnings:
                click.echo(f"shadowcheck: warning: {message}", err=True)
            sys.exit(rc if isinstance(rc, int) else 0)
        except InputError as exc:
            click.echo(f"shadowcheck: error: {exc}", err=True)
            sys.exit(2)
        except OSError as exc:
            where = f"{exc.filename}: " if exc.filename else ""
            click.echo(f"shadowcheck: error: {where}{exc.strerror or exc}", err=True)
            sys.exit(2)
        except click.exceptions.NoArgsIsHelpError as exc:  # click's message is the whole help text
            ctx = exc.ctx
            click.echo(f"shadowcheck: error: {ctx.command_path}: missing command (one of: "
                       f"{', '.join(ctx.command.list_commands(ctx))}); see {ctx.command_path} --help", err=True)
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


def _register_commands() -> None:
    """One module per command family (shadowcheck.cli.<command>)."""
    from shadowcheck.cli import ao, check, compare, doctor, reference, report, score, sweep, truth, views

    for command in (doctor.doctor, truth.truth, compare.compare, ao.ao, sweep.sweep, reference.reference,
                    report.report, check.check, views.views, score.score):
        main.add_command(command)


_register_commands()
