"""HTML reports: results folder -> view model (viewmodel) -> charts (plots) -> pages (render).

- `build_report(results_dir, report_dir)`: the `shadowcheck report` command;
- `render_run_page(out_dir, record)`: index.html of one `compare --out` run.
"""

from __future__ import annotations


def build_report(results_dir, report_dir):
    from shadowcheck.report.render import build_report as _build

    return _build(results_dir, report_dir)


def render_run_page(out_dir, record, **kwargs):
    from shadowcheck.report.render import render_run_page as _render

    return _render(out_dir, record, **kwargs)


__all__ = ["build_report", "render_run_page"]
