"""Charts of the report (matplotlib, Agg): each a PNG (shown) and an SVG (linked).

Every chart has axis labels with units and a legend. Colours that mean an error
class are the ones of `shadowcheck.pipeline.images` (acne magenta, peter-panning green,
false light orange, false shadow blue), so charts and images read the same.
Input is the chart specs of `viewmodel.build_view` (plain data).
"""

from __future__ import annotations

import io
import math
import textwrap
from pathlib import Path

from shadowcheck.model.options import SSAO_OPTIONS

from shadowcheck.catalogue import ShadowConfig
from shadowcheck.files import write_atomic
from shadowcheck.metrics import shadow as sm
from shadowcheck.metrics.names import label, unit
from shadowcheck.pipeline import images

DPI = 100
FIGSIZE = (6.4, 4.0)  # inches: 640 x 400 px PNGs
_METHOD_COLOURS = ("#4c72b0", "#dd8452", "#55a868", "#c44e52", "#8172b3", "#937860", "#da8bc3", "#8c8c8c")
_LINESTYLES = ("-", "--", ":", "-.")
_MARKERS = ("o", "s", "^", "D", "v", "P", "X")
# Axis labels with units (names from shadowcheck.metrics.names; shown scaled: time in ms, fractions in %).
TIME_AXIS = f"{label('timing.raster_s')} per frame [ms]"
MISCLASSIFIED_AXIS = f"{label('misclassified_fraction')} pixels [% of evaluated]"


def _plt():
    import matplotlib  # matplotlib: only when a chart is drawn

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _literal_text():
    """Every text of a chart drawn as written: scene and method names are data, and a `$`
    in them must not start matplotlib's math text (an unbalanced one makes it raise)."""
    return _plt().rc_context({"text.parse_math": False})


def _draw_front(ax, pts: list[dict], front_ids, y: str) -> None:
    """The Pareto front of time against `y` as a staircase through its runs (circled)."""
    by_id = {p["id"]: p for p in pts}
    front = [by_id[i] for i in front_ids if i in by_id]
    if not front:
        return
    xs, ys = [front[0]["time_ms"]], [front[0][y]]
    for p in front[1:]:
        xs += [p["time_ms"], p["time_ms"]]
        ys += [ys[-1], p[y]]
    ax.plot(xs, ys, color="black", lw=1.2, zorder=2, label="Pareto front (no run is faster and better)")
    ax.scatter([p["time_ms"] for p in front], [p[y] for p in front], s=70, facecolors="none", edgecolors="black",
               zorder=4)


def method_colour(method: str) -> str:
    order = list(ShadowConfig.schema["method"].choices) + list(SSAO_OPTIONS["method"].choices)
    i = order.index(method) if method in order else (sum(map(ord, method)) % len(_METHOD_COLOURS))
    return _METHOD_COLOURS[i % len(_METHOD_COLOURS)]


def _rgb(rgb) -> tuple[float, float, float]:
    return tuple(c / 255.0 for c in rgb)


def _save(fig, out_dir: Path, stem: str) -> dict:
    out = {}
    for ext in ("png", "svg"):
        buf = io.BytesIO()
        fig.savefig(buf, format=ext, dpi=DPI, bbox_inches="tight", metadata={"Date": None} if ext == "svg" else None)
        path = out_dir / f"{stem}.{ext}"
        data = buf.getvalue()
        write_atomic(path, lambda f, data=data: f.write(data))
        out[ext] = path
    _plt().close(fig)
    return out


def _finite(*values) -> bool:
    return all(isinstance(v, (int, float)) and math.isfinite(v) for v in values)


def _log_time_axis(ax) -> None:
    """A logarithmic x axis whose tick labels are plain numbers: the default log formatter
    writes math text ($10^{2}$), which `_literal_text` would print as it is."""
    from matplotlib.ticker import FuncFormatter, LogLocator

    ax.set_xscale("log")
    plain = FuncFormatter(lambda v, _: f"{v:g}")
    ax.xaxis.set_major_formatter(plain)
    ax.xaxis.set_minor_locator(LogLocator(subs=(2.0, 5.0)))
    ax.xaxis.set_minor_formatter(plain)


def _log_time_axis_if_wide(ax, pts: list[dict]) -> None:
    """Time on x goes logarithmic when the runs' times span more than a decade."""
    times = [p["time_ms"] for p in pts if p["time_ms"] > 0]
    if times and max(times) / min(times) > 10:
        _log_time_axis(ax)


def _scatter_groups(ax, pts: list[dict], key: str, x: str, y: str, colour, *, size: float = 28, alpha: float = 0.8,
                    marker=lambda name: "o") -> None:
    """One scatter per value of p[key] (sorted: a stable legend), coloured by colour(value),
    labelled with its number of runs."""
    for name in sorted({p[key] for p in pts}):
        mine = [p for p in pts if p[key] == name]
        ax.scatter([p[x] for p in mine], [p[y] for p in mine], s=size, alpha=alpha, color=colour(name),
                   marker=marker(name), label=f"{name} ({len(mine)} runs)", zorder=3)


def _scatter_frame(ax, spec: dict, pts: list[dict], xlabel: str, ylabel: str, nothing: str) -> None:
    """The scatter charts' frame: axis labels, the wrapped title, a light grid, and `nothing`
    in the middle when no run could be drawn (an empty chart must say why it is empty)."""
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(_wrap(spec["title"]), fontsize=9)
    ax.grid(True, alpha=0.3)
    if not pts:
        ax.text(0.5, 0.5, nothing, ha="center", va="center", transform=ax.transAxes)


def pareto_chart(spec: dict, out_dir: Path) -> dict:
    plt = _plt()
    fig, ax = plt.subplots(figsize=FIGSIZE)
    pts = [p for p in spec["points"] if _finite(p["time_ms"], p["misclassified_pct"])]
    _scatter_groups(ax, pts, "method", "time_ms", "misclassified_pct", method_colour)
    _draw_front(ax, pts, spec["front"], "misclassified_pct")
    _log_time_axis_if_wide(ax, pts)
    _scatter_frame(ax, spec, pts, TIME_AXIS, MISCLASSIFIED_AXIS, "no run with a finite time and error")
    ax.legend(fontsize=8, loc="best")
    return _save(fig, out_dir, spec["stem"])


def resolution_chart(spec: dict, out_dir: Path) -> dict:
    plt = _plt()
    fig, ax = plt.subplots(figsize=FIGSIZE)
    all_x = set()
    for i, (method, pts) in enumerate(spec["series"].items()):
        xs, ys = [p[0] for p in pts], [p[1] for p in pts]
        all_x.update(xs)
        ax.plot(xs, ys, marker=_MARKERS[i % len(_MARKERS)], color=method_colour(method), label=method)
    ax.set_xscale("log", base=2)
    ticks = sorted(all_x)
    ax.set_xticks(ticks)
    ax.set_xticklabels([str(t) for t in ticks])
    ax.minorticks_off()
    ax.set_xlabel("shadow-map resolution [texels per side]")
    ax.set_ylabel(MISCLASSIFIED_AXIS)
    ax.set_title(_wrap(spec["title"] + " (best run over the other options)"), fontsize=9)
    ax.grid(True, alpha=0.3)
    ax.legend(title="method", fontsize=8, title_fontsize=8)
    return _save(fig, out_dir, spec["stem"])


def bias_chart(spec: dict, out_dir: Path) -> dict:
    plt = _plt()
    acne_c = _rgb(images.CLASS_RGB[sm.CLASS_ACNE])
    peter_c = _rgb(images.CLASS_RGB[sm.CLASS_PETER_PAN])
    fig, ax = plt.subplots(figsize=FIGSIZE)
    xs_all = []
    for i, s in enumerate(spec["series"]):
        ls = _LINESTYLES[i % len(_LINESTYLES)]
        mk = _MARKERS[i % len(_MARKERS)]
        xs_all += s["x"]
        ax.plot(s["x"], s["acne_pct"], ls=ls, marker=mk, color=acne_c,
                label=f"{label('acne')} (false shadow) — {s['method']}")
        ax.plot(s["x"], s["peter_pct"], ls=ls, marker=mk, color=peter_c, mfc="white",
                label=f"{label('peter_panning')} (false light) — {s['method']}")
    pos = [x for x in xs_all if x > 0]
    if pos and min(xs_all) >= 0 and max(pos) / min(pos) > 50:
        ax.set_xscale("symlog", linthresh=min(pos))
    ys = [y for s in spec["series"] for y in s["acne_pct"] + s["peter_pct"] if _finite(y) and y > 0]
    if ys and max(ys) / min(ys) > 30:  # acne dwarfs peter-panning: a log scale shows both (0 stays 0)
        ax.set_yscale("symlog", linthresh=max(min(ys), 1e-3), linscale=0.5)
    ax.set_xlabel(f"{spec['knob']} [{spec['unit']}]")
    ax.set_ylabel("pixels [% of evaluated]" + (" (log above the smallest)" if ax.get_yscale() == "symlog" else ""))
    ax.set_title(_wrap(spec["title"]), fontsize=9)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    fixed = "; ".join(f"{s['method']}: {s['fixed']}" for s in spec["series"] if s["fixed"])
    if fixed:
        fig.text(0.01, -0.02, _wrap("fixed: " + fixed, 110), fontsize=7, va="top")
    return _save(fig, out_dir, spec["stem"])


def ao_chart(spec: dict, out_dir: Path) -> dict:
    plt = _plt()
    rows = spec["methods"]
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(FIGSIZE[0] * 1.25, FIGSIZE[1]), layout="constrained")
    names = [r["method"] for r in rows]
    xs = list(range(len(rows)))
    a1.bar(xs, [r["ssim"] if _finite(r["ssim"]) else 0 for r in rows], color=[method_colour(n) for n in names],
           label=f"{label('ssim')} of the best run per method")
    a1.set_xticks(xs)
    a1.set_xticklabels(names)
    a1.set_ylabel(f"{label('ssim')} vs ray-traced AO [{unit('ssim')}]")
    a1.set_xlabel("SSAO method")
    finite = [r["ssim"] for r in rows if _finite(r["ssim"])]
    lo = max(0.0, math.floor((min(finite) - 0.05) * 10) / 10) if finite else 0.0
    a1.set_ylim(min(lo, min(finite, default=lo)), 1.0)  # zoomed on the values: SSIM of SSAO sits near 1
    a1.legend(fontsize=7, loc="lower right")
    w = 0.27
    for k, (key, subset, hatch) in enumerate((("rmse", "all pixels", ""), ("rmse_edges", "edges", "//"),
                                            ("rmse_interior", "interior", ".."))):
        a2.bar([x + (k - 1) * w for x in xs], [r[key] if _finite(r[key]) else 0 for r in rows], width=w,
               color=[method_colour(n) for n in names], hatch=hatch, edgecolor="black", lw=0.5, label=f"{label('rmse')}, {subset}")
    a2.set_xticks(xs)
    a2.set_xticklabels(names)
    a2.set_ylabel(f"{label('rmse')} vs ray-traced AO [{unit('rmse')}]")
    a2.set_xlabel("SSAO method")
    a2.legend(fontsize=7)
    for a in (a1, a2):
        a.grid(True, axis="y", alpha=0.3)
    fig.suptitle(_wrap(spec["title"], 90), fontsize=9)
    return _save(fig, out_dir, spec["stem"])


SOFT_RMSE_AXIS = f"{label('soft_rmse')} against the area-light truth [{unit('soft_rmse')}]"


def technique_colour(name: str) -> str:
    """A soft run's technique (its --filter, maybe with ' (centroid)') in a colour of its own."""
    base = name.split(" ")[0]
    order = list(ShadowConfig.schema["filter"].choices)
    i = order.index(base) if base in order else (sum(map(ord, base)) % len(_METHOD_COLOURS))
    return _METHOD_COLOURS[i % len(_METHOD_COLOURS)]


def soft_pareto_chart(spec: dict, out_dir: Path) -> dict:
    """Raster time vs visibility RMSE of an area light's runs, one colour per technique, the
    Pareto front, and the truth's noise floor (RMSE between two truth estimates: no run can
    be shown better than it)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=FIGSIZE)
    pts = [p for p in spec["points"] if _finite(p["time_ms"], p["rmse"])]
    _scatter_groups(ax, pts, "technique", "time_ms", "rmse", technique_colour,
                    marker=lambda name: "s" if "centroid" in name else "o")
    _draw_front(ax, pts, spec["front"], "rmse")
    if _finite(spec.get("floor")):
        ax.axhline(spec["floor"], color="grey", ls="--", lw=1,
                   label=f"truth noise floor ({label('soft_rmse_floor')}, largest run)")
    _log_time_axis_if_wide(ax, pts)
    ax.set_ylim(bottom=0)
    _scatter_frame(ax, spec, pts, TIME_AXIS, SOFT_RMSE_AXIS, "no run with a finite time and error")
    ax.legend(fontsize=7, loc="best")
    return _save(fig, out_dir, spec["stem"])


def flicker_chart(spec: dict, out_dir: Path) -> dict:
    """Runs along a camera path: mean per-frame misclassified pixels (x) against the flicker
    toggle rate at the fixed points (y), one colour per method (issue 19)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=FIGSIZE)
    pts = [p for p in spec["points"] if _finite(p["misclassified_pct"], p["toggle_rate"])]
    _scatter_groups(ax, pts, "method", "misclassified_pct", "toggle_rate", method_colour, size=30, alpha=0.85)
    for p in pts:  # which configuration each point is
        ax.annotate(_wrap(p.get("label", ""), 40), (p["misclassified_pct"], p["toggle_rate"]), fontsize=6,
                    xytext=(4, 4), textcoords="offset points", color="#444444")
    ax.set_xlim(left=0)
    ax.set_ylim(bottom=0)
    _scatter_frame(ax, spec, pts, f"{label('frame_misclassified_fraction_mean')} [% of evaluated pixels]",
                   f"{label('flicker_toggle_rate')} [{unit('flicker_toggle_rate')}]", "no run with a finite flicker and error")
    if pts:
        ax.legend(fontsize=7, loc="best")
    return _save(fig, out_dir, spec["stem"])


_DRAW = {"pareto": pareto_chart, "resolution": resolution_chart, "bias": bias_chart, "ao": ao_chart,
         "soft_pareto": soft_pareto_chart, "flicker": flicker_chart}


def draw_all(specs: list[dict], out_dir: Path, rel_to: Path) -> None:
    """Draws every spec into out_dir and sets spec['png'] / spec['svg'] to paths relative to rel_to."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    for spec in specs:
        with _literal_text():
            files = _DRAW[spec["kind"]](spec, out_dir)
        spec["png"] = files["png"].relative_to(rel_to).as_posix()
        spec["svg"] = files["svg"].relative_to(rel_to).as_posix()
        spec["alt"] = spec["title"]


def _wrap(text: str, width: int = 80) -> str:
    return "\n".join(textwrap.wrap(text, width)) or text
