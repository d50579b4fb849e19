"""Terminal tables (rich): what a person reads after a run."""

from __future__ import annotations

from rich.console import Console
from rich.table import Table

from shadowcheck.metrics import names as metric_names


def make_console() -> Console:
    """The terminal, or for logs and pipes a console wide enough that no column is cut."""
    console = Console()
    return console if console.is_terminal else Console(width=140)


def _fmt(value) -> str:
    if value is None or (isinstance(value, float) and value != value):
        return "n/a"  # no score (e.g. no pixel evaluated)
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)


# The metrics `compare` prints, a row each (several on one row share it: "acne / peter-panning / aliasing");
# labels and units come from the metric table (shadowcheck.metrics.names).
COMPARE_METRICS = (
    ("evaluated_pixels",),
    ("misclassified_fraction",),
    ("false_lit", "false_shadow"),
    ("acne", "peter_panning", "aliasing"),
    ("ssim",),
    ("aliasing_factor_max", "aliasing_factor_mean", "aliasing_factor_p95"),
)


# The soft metrics `compare` prints for an area light: (label, metric, its noise floor or None).
SOFT_COMPARE_METRICS = (
    ("visibility RMSE", "soft_rmse", "soft_rmse_floor"),
    ("visibility RMSE, truth noise removed", "soft_rmse_debiased", None),
    ("visibility RMSE umbra / penumbra / lit", ("soft_rmse_umbra", "soft_rmse_penumbra", "soft_rmse_lit"), None),
    ("visibility SSIM", "soft_ssim", "soft_ssim_floor"),
    ("light leak rate", "soft_light_leak_rate", "soft_light_leak_rate_floor"),
    ("over-darkening rate", "soft_over_darkening_rate", "soft_over_darkening_rate_floor"),
    ("penumbra width error", "soft_penumbra_width_error", "soft_penumbra_width_error_floor"),
    ("truth mean stderr", "soft_truth_mean_stderr", None),
)


def print_compare(record: dict, console: Console | None = None) -> None:
    console = console or make_console()
    if record.get("light_type") == "area":
        print_soft_compare(record, console)
        return
    a, t = record["alignment"], record["timing"]
    cfg = record["config"]
    title = (
        f"{record['scene']}  sensor {record['sensor']}  light {record['light']} ({record['light_type']})  "
        f"{record['width']}x{record['height']}"
    )
    table = Table(title=title, show_header=True, header_style="bold")
    table.add_column("quantity")
    table.add_column("value", justify="right")
    table.add_column("unit")
    drawn = (record.get("shadow_maps") or {}).get("method", cfg["method"])
    method = cfg["method"] if drawn == cfg["method"] else f"{cfg['method']} ({drawn} maps)"
    rows = [
        ("method / resolution", f"{method} / {cfg['resolution']}", ""),
        ("bias constant / slope / normal", f"{cfg['bias_constant']} / {cfg['bias_slope']} / {cfg['bias_normal']}", ""),
        ("filter", cfg["filter"] + (f" {cfg['pcf_size']}x{cfg['pcf_size']}" if cfg["filter"] == "pcf" else ""), ""),
    ]
    for group in COMPARE_METRICS:
        values = [metric_names.value(record, name) for name in group]
        units = list(dict.fromkeys(metric_names.unit(name) for name in group))
        rows.append((" / ".join(metric_names.label(name) for name in group), " / ".join(_fmt(v) for v in values),
                     " / ".join(units)))
    rows += [
        ("alignment mismatch", f"{a['mismatched_pixels']} px ({a['mismatch_fraction']:.2e})",
         f"pixels ({metric_names.unit('alignment.mismatch_fraction')})"),
        ("truth time", f"{t['truth_s']:.3f} s" + (" (from reference store)" if t["truth_cached"] else ""), ""),
        ("raster time", raster_time(t), ""),
        ("device", t["device"], ""),
    ]
    for name, value, unit in rows:
        table.add_row(name, _fmt(value), unit)
    console.print(table)


def print_soft_compare(record: dict, console: Console | None = None) -> None:
    """`compare`'s table for an area light: the soft metrics, each beside its noise floor
    (the same metric between two truth estimates: a value at the floor is truth noise)."""
    console = console or make_console()
    a, t, cfg = record["alignment"], record["timing"], record["config"]
    truth, proxy, m = record.get("truth") or {}, record.get("proxy") or {}, record.get("metrics") or {}
    title = (f"{record['scene']}  sensor {record['sensor']}  light {record['light']} (area)  "
             f"{record['width']}x{record['height']}")
    table = Table(title=title, show_header=True, header_style="bold")
    for name, justify in (("quantity", "left"), ("value", "right"), ("noise floor", "right"), ("unit", "left")):
        table.add_column(name, justify=justify)
    drawn = (record.get("shadow_maps") or {}).get("method", cfg["method"])
    size = proxy.get("light_size")
    rows = [
        ("light model / proxy", f"{cfg.get('light_model', '?')} / {proxy.get('kind', '?')} at the centroid", "", ""),
        ("method / resolution", f"{drawn} / {cfg['resolution']}", "", ""),
        ("filter / light size", f"{cfg['filter']} / {_fmt(size)}", "", "light size in scene units"),
    ]
    for label, name, floor in SOFT_COMPARE_METRICS:
        group = name if isinstance(name, tuple) else (name,)
        value = " / ".join(_fmt(metric_names.value(record, n)) for n in group)
        rows.append((label, value, _fmt(metric_names.value(record, floor)) if floor else "",
                     metric_names.unit(group[0])))
    rows.append(("evaluated pixels (umbra / penumbra / lit)",
                 f"{_fmt(m.get('soft_evaluated_pixels'))} ({_fmt(m.get('soft_umbra_pixels'))} / "
                 f"{_fmt(m.get('soft_penumbra_pixels'))} / {_fmt(m.get('soft_lit_pixels'))})", "", "pixels"))
    samples = truth.get("samples") if truth.get("samples") is not None else truth.get("samples_mean")
    rows += [
        ("truth samples / seeds", f"{_fmt(samples)} / {_fmt(truth.get('seed'))}, {_fmt(truth.get('noise_floor_seed'))}",
         "", "points on the emitter per pixel"),
        ("alignment mismatch", f"{a['mismatched_pixels']} px ({a['mismatch_fraction']:.2e})", "",
         f"pixels ({metric_names.unit('alignment.mismatch_fraction')})"),
        ("truth time", f"{t['truth_s']:.3f} s" + (" (from reference store)" if t["truth_cached"] else ""), "", ""),
        ("raster time", raster_time(t), "", ""),
        ("device", t["device"], "", ""),
    ]
    for row in rows:
        table.add_row(*(_fmt(x) for x in row))
    console.print(table)


def raster_time(t: dict) -> str:
    """A record's raster time as the summary shows it: the median over its timed frames,
    with their range (pipeline/frames.py), and the timer that measured it."""
    text = f"{t['raster_s'] * 1e3:.2f} ms"
    if t.get("frames", 1) > 1 and t.get("raster_s_min") is not None and t.get("raster_s_max") is not None:
        text += f", median of {t['frames']} frames ({t['raster_s_min'] * 1e3:.2f}-{t['raster_s_max'] * 1e3:.2f})"
    return f"{text} ({t['timer']})"
