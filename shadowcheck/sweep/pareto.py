"""Speed against error: Pareto fronts over sweep rows, and the printed summary.

A row is on a front when no other row of its group is at least as good on both
axes and strictly better on one. Groups are one (kind, scene, scene content,
sensor, light, film size): fronts only compare configurations of the same
picture. Time is `timing.raster_s` (what the real-time technique costs).
A group of an area light's shadow runs (soft runs, `light_type` "area") gets the
"soft" front, time vs visibility RMSE (`time_vs_soft_rmse`), besides the two fields
every row has (false there: those runs have no misclassification or hard SSIM).
Rows with a non-finite value on an axis are never on that front and dominate
nothing, nor are rows that evaluated no pixel (`metrics.names.unevaluated`: their
error is unknown, however an old row recorded it). Identical points are all on
the front.
"""

from __future__ import annotations

import math
from collections import defaultdict

import numpy as np
from rich.table import Table

from shadowcheck.console import make_console
from shadowcheck.metrics import names as metric_names


def pareto_front(x, y, *, maximize_y: bool = False) -> np.ndarray:
    """Boolean mask of the non-dominated points, minimising x and minimising y
    (maximising y when maximize_y).

    x, y: 1-D sequences of the same length (non-finite entries: not on the front).
    """
    x = np.asarray(x, np.float64)
    y = np.asarray(y, np.float64)
    if x.shape != y.shape or x.ndim != 1:
        raise ValueError("x and y must be 1-D and of the same length")
    if maximize_y:
        y = -y
    ok = np.isfinite(x) & np.isfinite(y)
    front = ok.copy()
    idx = np.flatnonzero(ok)
    for i in idx:
        others = idx[idx != i]
        dominated = (x[others] <= x[i]) & (y[others] <= y[i]) & ((x[others] < x[i]) | (y[others] < y[i]))
        if dominated.any():
            front[i] = False
    return front


def _get(row: dict, dotted: str):
    value = row
    for part in dotted.split("."):
        if not isinstance(value, dict) or part not in value:
            return math.nan
        value = value[part]
    return math.nan if value is None else value


def group_key(row: dict) -> tuple:
    return (row.get("kind", "shadow"), row.get("scene"), row.get("scene_hash"), row.get("sensor"), row.get("light"),
            row.get("width"), row.get("height"))


# Per kind: pareto field -> (error metric, maximise it?)
FRONTS = {
    "shadow": {"time_vs_misclassified": ("metrics.misclassified_fraction", False), "time_vs_ssim": ("metrics.ssim", True)},
    "ao": {"time_vs_rmse": ("metrics.rmse", False), "time_vs_ssim": ("metrics.ssim", True)},
    # shadow runs of an area light (soft runs): scored by the soft metrics against the soft truth
    "soft": {"time_vs_soft_rmse": ("metrics.soft_rmse", False)},
    # runs along a camera path (sweep.path_kind): the flicker, and the error that stability may cost
    "path": {"time_vs_toggle_rate": ("metrics.flicker_toggle_rate", False),
             "time_vs_frame_misclassified": ("metrics.frame_misclassified_fraction_mean", False)},
}
# Every row has these fields (false where the kind has no such axis, e.g. AO has no misclassification).
REQUIRED_FIELDS = ("time_vs_misclassified", "time_vs_ssim")
TIME = "timing.raster_s"


def soft_row(row: dict) -> bool:
    """Whether a row is a soft run: a shadow run of an area light (its metrics are the soft ones)."""
    return row.get("kind", "shadow") == "shadow" and row.get("light_type") == "area"


def front_kind(key: tuple, members: list[dict]) -> str:
    """The FRONTS entry of a group: its kind, or "soft" for the shadow runs of an area light."""
    return "soft" if key[0] == "shadow" and any(soft_row(r) for r in members) else key[0]


def mark(rows: list[dict]) -> list[dict]:
    """Set row['pareto'] on every row (in place; also returned)."""
    groups = defaultdict(list)
    for row in rows:
        groups[group_key(row)].append(row)
    for key, members in groups.items():
        fronts = FRONTS.get(front_kind(key, members), {})
        marks = [{f: False for f in REQUIRED_FIELDS} for _ in members]
        t = [math.nan if metric_names.unevaluated(r) else float(_get(r, TIME)) for r in members]
        for field, (metric, maximize) in fronts.items():
            mask = pareto_front(t, [float(_get(r, metric)) for r in members], maximize_y=maximize)
            for m, on in zip(marks, mask):
                m[field] = bool(on)
        for row, m in zip(members, marks):
            row["pareto"] = m
    return rows


def _varying_options(rows: list[dict]) -> list[str]:
    """Config options whose values differ between rows (what labels a configuration)."""
    values = defaultdict(set)
    for r in rows:
        for k, v in (r.get("config") or {}).items():
            values[k].add(repr(v))
    return [k for k, vs in values.items() if len(vs) > 1]


# Short names for labels; options in VALUE_ONLY are shown by their value alone.
SHORT = {"resolution": "res", "bias_constant": "bc", "bias_slope": "bs", "bias_world": "bw", "bias_normal": "bn",
         "cascades": "k", "split_lambda": "lambda", "lispsm_n": "n", "pcf_size": "pcf", "receiver_plane": "rpdb",
         "snap_texels": "snap", "samples": "spp", "radius": "r", "blur_depth_sigma": "sigma"}
VALUE_ONLY = ("method", "filter", "light_model")


def config_label(row: dict, options: list[str]) -> str:
    """A compact label of the options that vary (e.g. 'pcf res=1024 bc=2 bs=2')."""
    cfg = row.get("config") or {}
    if not options:
        options = ["method", "resolution"] if "resolution" in cfg else list(cfg)[:2]
    parts = []
    for k in sorted(options, key=lambda k: (k not in VALUE_ONLY, list(cfg).index(k) if k in cfg else 99)):
        v = cfg.get(k)
        if isinstance(v, float):
            v = f"{v:g}"
        parts.append(str(v) if k in VALUE_ONLY else f"{SHORT.get(k, k)}={v}")
    return " ".join(parts)


def print_summary(rows: list[dict], console=None, *, only_front: bool = True) -> None:
    """A rich table per group: the rows on either front (or all), fastest first."""
    if console is None:
        console = make_console()
    by_kind = defaultdict(list)
    for row in rows:
        by_kind["soft" if soft_row(row) else row.get("kind", "shadow")].append(row)
    options = {kind: _varying_options(members) for kind, members in by_kind.items()}
    groups = defaultdict(list)
    for row in rows:
        groups[group_key(row)].append(row)
    for key, members in sorted(groups.items(), key=lambda kv: tuple(str(x) for x in kv[0])):
        kind = front_kind(key, members)
        fields = list(FRONTS.get(kind, {}))
        shown = [r for r in members if not only_front or any((r.get("pareto") or {}).get(f) for f in fields)]
        shown.sort(key=lambda r: (float(_get(r, TIME)), str(r.get("run_id"))))
        light = f"  light {key[4]}" if key[4] is not None else ""
        light += " (area)" if kind == "soft" else ""
        title = f"{key[0]}: {key[1]}  sensor {key[3]}{light}  {key[5]}x{key[6]}"
        if only_front:
            title += f"  ({len(shown)} of {len(members)} configs on a Pareto front)"
        blind = sum(metric_names.unevaluated(r) for r in members)
        if blind:
            title += f"  ({blind} evaluated no pixel: no score)"
        table = Table(title=title, header_style="bold")
        table.add_column("config", no_wrap=True)
        table.add_column("ms", justify="right")
        columns = SUMMARY_COLUMNS.get(kind, ())
        for name in columns:
            table.add_column(metric_names.label(name), justify="right")
        table.add_column("front", justify="center")
        for r in shown:
            p = r.get("pareto") or {}
            marks = " ".join(label for f, label in FRONT_LETTERS if p.get(f))
            cells = [config_label(r, options.get(kind, [])), f"{float(_get(r, TIME)) * 1e3:.2f}"]
            cells += [_cell(r, name) for name in columns]
            table.add_row(*cells, marks)
        console.print(table)
    if rows:
        shown = dict.fromkeys(name for kind in by_kind for name in SUMMARY_COLUMNS.get(kind, ()))
        units = ", ".join(f"{metric_names.label(n)} [{_unit(n)}]" for n in shown)
        letters = "M = time vs misclassified, S = time vs SSIM, R = time vs RMSE (AO)"
        if "soft" in by_kind:
            letters += ", V = time vs visibility RMSE (area lights)"
        if "path" in by_kind:
            letters += ", F = time vs flicker toggle rate, E = time vs per-frame error (camera paths)"
        console.print(f"ms: raster time; {units}; front: {letters}", highlight=False, markup=False)


# Front field -> the letter the summary shows.
FRONT_LETTERS = (("time_vs_misclassified", "M"), ("time_vs_rmse", "R"), ("time_vs_ssim", "S"),
                 ("time_vs_soft_rmse", "V"), ("time_vs_toggle_rate", "F"), ("time_vs_frame_misclassified", "E"))
# The metrics of the summary table per kind (labels and units: shadowcheck.metrics.names); "soft": the
# shadow runs of an area light.
SUMMARY_COLUMNS = {
    "shadow": ("misclassified_fraction", "ssim", "acne", "peter_panning", "aliasing"),
    "ao": ("rmse", "ssim"),
    "path": ("flicker_toggle_rate", "flicker_mean_abs_delta", "frame_misclassified_fraction_mean"),
    "soft": ("soft_rmse", "soft_rmse_floor", "soft_ssim", "soft_light_leak_rate", "soft_over_darkening_rate",
             "soft_penumbra_width_error"),
}
_PERCENT = ("misclassified_fraction",)  # shown as % (of evaluated pixels)


def _unit(name: str) -> str:
    return "% of evaluated pixels" if name in _PERCENT else metric_names.unit(name)


def _cell(row: dict, name: str) -> str:
    v = _get(row, name if "." in name else f"metrics.{name}")
    if metric_names.unit(name) == "pixels":  # a count: as it is, blank when missing
        return "" if isinstance(v, float) and math.isnan(v) else str(v)
    if isinstance(v, float) and math.isnan(v):
        return "n/a"  # no score
    if name in _PERCENT:
        return f"{float(v) * 100:.3f}%"
    return f"{float(v):.4f}"
