"""The `report` and `check` commands (wired into cli.main by `register(main)`)."""

from __future__ import annotations

import click


def register(main: click.Group) -> None:
    """Add `report` and `check` to the shadowcheck command group."""

    @main.command()
    @click.argument("results_dir", type=click.Path(file_okay=False))
    @click.option("-o", "--out", "report_dir", type=click.Path(file_okay=False), required=True,
                  help="Folder to write the HTML report to (created; replaced if it holds an older report).")
    def report(results_dir, report_dir):
        """Write a static HTML report (index.html + images) of a results folder."""
        from shadowcheck.report import build_report

        page = build_report(results_dir, report_dir)
        click.echo(f"wrote {page}")

    @main.command()
    @click.option("--config", "config_path", type=click.Path(dir_okay=False), default=None,
                  help="Thresholds file (default: ./shadowcheck.toml, else [tool.shadowcheck] in ./pyproject.toml).")
    @click.option("--junit", type=click.Path(dir_okay=False), default=None, help="Write JUnit XML here (one test per threshold).")
    @click.option("--markdown", "markdown_path", type=click.Path(dir_okay=False), default=None,
                  help="Write a Markdown summary here (also appended to $GITHUB_STEP_SUMMARY when set).")
    @click.option("--reference", "reference_dir", type=click.Path(file_okay=False), default=None,
                  help="Reference store folder (default: the file's `reference`, else $SHADOWCHECK_REFERENCE or ./reference).")
    @click.option("--out", "out_dir", type=click.Path(file_okay=False), default=None,
                  help="Also write each check's images as a results folder here (for `shadowcheck report`).")
    @click.option("--report", "report_dir", type=click.Path(file_okay=False), default=None,
                  help="Also write an HTML report of the checked runs here.")
    @click.pass_context
    def check(ctx, config_path, junit, markdown_path, reference_dir, out_dir, report_dir):
        """Run the comparisons of a thresholds file and gate on them (exit 0 pass, 1 fail, 2 bad config)."""
        from shadowcheck.check import check_main

        rc = check_main(config_path, junit, markdown_path, reference_dir, out_dir, report_dir)
        ctx.exit(rc)
