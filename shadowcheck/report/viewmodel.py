"""Results -> view model: plain dicts that the templates and plots read.

Data first (pytest-mpl style): a results folder (or one compare record) is read
and turned into JSON-able dicts here; `plots` draws charts from them and
`render` fills the templates. Nothing in this module draws or writes HTML.

Results folder (written by sweeps)::

    DIR/format.json      {"format": "shadowcheck-results", "version": 1}
    DIR/results.jsonl    one JSON object per run: the compare record plus
                         run_id, kind ("shadow" | "ao"), command, pareto
    DIR/runs/<run_id>/   truth.png raster.png error.png classes.png
                         aliasing_factor.png result.json (pipeline.outputs.write_run)
"""

from __future__ import annotations

import json
import math
import re
from collections import Counter, defaultdict
from pathlib import Path

from shadowcheck.errors import InputError
from shadowcheck.metrics import names as metric_names
from shadowcheck.metrics import shadow as sm
from shadowcheck.metrics import tolerances as tol
from shadowcheck.pipeline import images as pipeline_images
from shadowcheck.pipeline.results_folder import read_rows
from shadowcheck.model.options import AO_RUN_OPTIONS, reproduce_command
from shadowcheck.catalogue import METHODS, ShadowConfig
from shadowcheck.pipeline.shadow import area_run_options

_RUN_ID = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]{0,127}$")

# Units of every metric a record may carry (shown in tables, charts and run pages): the metric table.
METRIC_UNITS = {m.name: m.unit for m in metric_names.METRICS if m.in_metrics}

# Bias knobs of a shadow-map configuration and the unit each is measured in (the option schema).
BIAS_KNOBS = {name: ShadowConfig.schema[name].unit for name in ("bias_constant", "bias_slope", "bias_world", "bias_normal")}

# Image roles of a run folder, in display order: (file, caption, legend kind).
RUN_IMAGES = (
    ("truth.png", "Truth (ray traced)", None),
    ("raster.png", "Raster (shadow map)", None),
    ("classes.png", "Error classes", "classes"),
    ("error.png", "Errors: false light / false shadow", "error"),
    ("aliasing_factor.png", "Perspective aliasing factor m", None),
    ("ao_truth.png", "AO truth (ray traced)", None),
    ("ao_raster.png", "SSAO (raster)", None),
    ("ao_diff.png", "SSAO − truth (signed, AO units)", None),
    ("truth_visibility.png", "Truth visibility (visible fraction of the emitter, ray traced)", "visibility"),
    ("raster_visibility.png", "Raster visibility (shadow map of the proxy)", "visibility"),
    ("regions.png", "Truth regions: umbra / penumbra / lit", "regions"),
    ("soft_errors.png", "Light leaks / over-darkening", "soft_errors"),
    ("visibility_diff.png", "Raster − truth visibility (signed)", None),
)
#: A score run's captions (its raster.png / raster_visibility.png are the engine's image).
ENGINE_CAPTIONS = {"raster.png": "Engine image (scored)", "raster_visibility.png": "Engine visibility",
                   "ao_raster.png": "Engine AO"}
SIDE_BY_SIDE = {"truth.png", "raster.png", "classes.png", "error.png", "ao_truth.png", "ao_raster.png",
                "truth_visibility.png", "raster_visibility.png", "regions.png", "soft_errors.png"}
# Colour-mapped images with their own colour bar (shown at their own size), and what they mean.
HEATMAPS = {
    "aliasing_factor.png": "m = screen pixels covered by one shadow-map texel along its longest direction "
                           "(Lloyd et al. 2006); m > 1 is undersampling. Log colour scale; dark background: not evaluated.",
    "ao_diff.png": "SSAO minus ray-traced AO per pixel (AO units; red: SSAO lighter, blue: SSAO darker); "
                   "grey: not evaluated.",
    "visibility_diff.png": "Raster minus truth visibility per pixel (fraction of the emitter; red: raster lighter, "
                           f"light leaks; blue: darker; clipped at ±{pipeline_images.SOFT_DIFF_RANGE:g}); grey: not "
                           "evaluated.",
}
# (truth, raster) image pairs for the flip / slide control, first found wins (an area light's visibility images first).
COMPARE_PAIRS = (("truth_visibility.png", "raster_visibility.png"), ("truth.png", "raster.png"),
                 ("ao_truth.png", "ao_raster.png"), ("truth_ao.png", "raster_ao.png"))


# ---------------------------------------------------------------- reading


def read_results(results_dir) -> list[dict]:
    """The rows of a results folder (`shadowcheck.pipeline.results_folder.read_rows`), checked for
    what the report needs; InputError (one line naming results.jsonl and the line) when it is not one."""
    root = Path(results_dir)
    if not root.is_dir():
        raise InputError(f"{root}: no such results folder")
    rows = [dict(r) for r in read_rows(root)]
    path = root / "results.jsonl"
    lines = _line_numbers(path) if rows else {}
    for i, row in enumerate(rows):
        _check_row(path, lines.get(row.get("run_id") if isinstance(row.get("run_id"), str) else None, i + 1), row)
    seen = Counter(r["run_id"] for r in rows)
    dup = [k for k, n in seen.items() if n > 1]
    if dup:
        raise InputError(f"{path}: duplicate run_id {dup[0]!r}")
    return rows


def _line_numbers(path: Path) -> dict[str, int]:
    """run_id -> the line of its first row in results.jsonl (the row read_rows keeps; blank lines count)."""
    out: dict[str, int] = {}
    with open(path, "rb") as f:
        for number, line in enumerate(f, start=1):
            try:
                run_id = json.loads(line).get("run_id")
            except (ValueError, AttributeError):
                continue
            if isinstance(run_id, str):
                out.setdefault(run_id, number)
    return out


# What the report reads of a row and the JSON types it accepts for each (a key may be absent,
# except scene and metrics); a hand-edited row of another type is an error naming its line.
_INT, _NUMBER, _STR, _NULL, _OBJECT = "an integer", "a number", "a string", "null", "an object"
_ROW_FIELDS = {
    "scene": (_STR,), "scene_hash": (_STR,), "sensor": (_INT,), "light": (_INT, _NULL),
    "light_type": (_STR, _NULL), "light_name": (_STR, _NULL), "width": (_INT,), "height": (_INT,),
    "config": (_OBJECT,), "metrics": (_OBJECT,), "timing": (_OBJECT,), "alignment": (_OBJECT,),
    "truth": (_OBJECT,), "versions": (_OBJECT,), "command": (_STR, _NULL),
}
_TIMING_FIELDS = {"raster_s": (_NUMBER, _NULL), "truth_s": (_NUMBER, _NULL), "raster_passes": (_OBJECT,),
                  "timer": (_STR, _NULL), "device": (_STR, _NULL)}


def _json_kind(value) -> str:
    if value is None:
        return _NULL
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return _INT
    if isinstance(value, float):
        return _NUMBER
    if isinstance(value, str):
        return _STR
    return _OBJECT if isinstance(value, dict) else "an array"


def _fits(value, kinds: tuple[str, ...]) -> bool:
    kind = _json_kind(value)
    return kind in kinds or (kind == _INT and _NUMBER in kinds)


def _check_row(path: Path, n: int, row: dict) -> None:
    run_id = row.get("run_id")
    if not isinstance(run_id, str) or not _RUN_ID.match(run_id):
        raise InputError(f"{path}:{n}: run_id {run_id!r} missing or not a plain name ([A-Za-z0-9._-])")
    kind = row.setdefault("kind", "shadow")
    if kind not in ("shadow", "ao", "path"):
        raise InputError(f"{path}:{n}: kind {kind!r} is not 'shadow', 'ao' or 'path'")
    for key in ("scene", "metrics"):
        if key not in row:
            raise InputError(f"{path}:{n}: run {run_id!r} has no {key!r}")

    def check(name, value, kinds):
        if not _fits(value, kinds):
            raise InputError(f"{path}:{n}: run {run_id!r}: {name} is {_json_kind(value)}, not {' or '.join(kinds)}")

    for key, kinds in _ROW_FIELDS.items():
        if key in row:
            check(key, row[key], kinds)
    for key, value in row.get("config", {}).items():
        check(f"config.{key}", value, (_STR,) if key == "method" else (_STR, _NUMBER, "true", "false", _NULL))
    for key, value in row["metrics"].items():
        check(f"metrics.{key}", value, (_NUMBER, _NULL))
    timing = row.get("timing", {})
    for key, kinds in _TIMING_FIELDS.items():
        if key in timing:
            check(f"timing.{key}", timing[key], kinds)
    for key, value in timing.get("raster_passes", {}).items():
        check(f"timing.raster_passes.{key}", value, (_NUMBER, _NULL))


# ---------------------------------------------------------------- small helpers


def num(value) -> float:
    """A float, nan for anything missing or not numeric."""
    if isinstance(value, bool) or value is None:
        return math.nan
    try:
        return float(value)
    except (TypeError, ValueError):
        return math.nan


def raster_ms(row: dict) -> float:
    return num((row.get("timing") or {}).get("raster_s")) * 1e3


def fmt(value, digits: int = 4) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "n/a"
        if value != 0 and (abs(value) < 1e-3 or abs(value) >= 1e6):
            return f"{value:.{digits - 1}e}"
        return f"{value:.{digits}g}"
    return str(value)


def scene_name(row: dict) -> str:
    return Path(str(row.get("scene", "?"))).name


def config_summary(row: dict) -> str:
    """Short, human text of a configuration: 'uniform 1024² · bias 2/2 · hard'."""
    cfg = row.get("config") or {}
    if row.get("kind") == "ao":
        parts = [str(cfg.get("method", "?"))]
        for key, label in (("radius", "R"), ("samples", "n"), ("bias", "bias"), ("blur", "blur")):
            if key in cfg:
                parts.append(f"{label} {fmt(cfg[key])}")
        return " · ".join(parts)
    if cfg.get("source") == "engine image":  # `shadowcheck score`: an engine's image, not a shadow-map config
        image = str((row.get("engine") or {}).get("image", "?")).replace("\\", "/").rsplit("/", 1)[-1]
        return f"engine image {image} · threshold {fmt(cfg.get('threshold'))}"
    method = cfg.get("method", "?")
    if getattr(METHODS.get(str(method)), "technique", None) is not None:
        return f"{method} (no shadow map)"  # drawn by its own technique (shadow volumes): no map, bias or filter
    parts = [f"{method} {cfg.get('resolution', '?')}²"]
    if "pssm" in str(method) or "sdsm" in str(method):
        parts.append(f"{cfg.get('cascades', '?')} cascades λ{fmt(cfg.get('split_lambda'))}")
    if cfg.get("lispsm_n") is not None:
        parts.append(f"n {fmt(cfg['lispsm_n'])}")
    bias = f"bias {fmt(cfg.get('bias_constant'))}/{fmt(cfg.get('bias_slope'))}"
    if cfg.get("bias_world"):
        bias += f" w{fmt(cfg['bias_world'])}"
    if cfg.get("bias_normal"):
        bias += f" n{fmt(cfg['bias_normal'])}"
    parts.append(bias)
    filt = cfg.get("filter", "hard")
    parts.append(f"pcf {cfg.get('pcf_size')}×{cfg.get('pcf_size')}" if filt == "pcf" else str(filt))
    if cfg.get("receiver_plane"):
        parts.append("receiver-plane")
    if cfg.get("snap_texels"):
        parts.append("snapped")
    if cfg.get("cascade_fit", "tight") != "tight":  # issue 19: cascades as engines ship them
        parts.append(f"{cfg['cascade_fit']} fit")
    if cfg.get("light_rotation", "fixed") != "fixed":
        parts.append(f"{cfg['light_rotation']}-aligned")
    if cfg.get("blend_width"):
        parts.append(f"blend {fmt(cfg['blend_width'])} {cfg.get('blend_mode', 'dither')}")
    if cfg.get("sdsm_tight_xy"):
        parts.append("tight x/y")
    if soft_row(row):
        size = (row.get("proxy") or {}).get("light_size")
        light = f"{cfg.get('light_model', 'area')} light model"
        if isinstance(size, (int, float)) and not isinstance(size, bool) and filt not in ("hard", "pcf"):
            light += f" (light size {fmt(float(size), 3)})"
        parts.append(light)
    return " · ".join(parts)


def soft_row(row: dict) -> bool:
    """A soft run: a shadow run of an area light (its metrics are the soft ones; `sweep.pareto.soft_row`)."""
    return row.get("kind", "shadow") == "shadow" and row.get("light_type") == "area"


def technique_of(row: dict) -> str:
    """What a soft run's chart and tables call its method: the technique (--filter), and the
    light model when it is not the default (the hard proxy 'centroid')."""
    cfg = row.get("config") or {}
    name = str(cfg.get("filter", "hard"))
    return name + (" (centroid)" if cfg.get("light_model") == "centroid" else "")


def command_for(row: dict) -> str:
    """The stored `command` of a row, or one rebuilt from its record (every option explicit)."""
    if isinstance(row.get("command"), str) and row["command"].strip():
        return row["command"]
    cfg = row.get("config") if isinstance(row.get("config"), dict) else {}
    ao = row.get("kind", "shadow") == "ao"
    # a shadow run's config may hold the area-light options (only where they are not at their defaults)
    schema = AO_RUN_OPTIONS if ao else area_run_options()
    return reproduce_command("ao" if ao else "compare", row.get("scene", "SCENE"), schema,
                             cfg, sensor=row.get("sensor", 0), light=None if ao else row.get("light", 0),
                             width=row.get("width"), height=row.get("height"), scene_params=record_scene_params(row))


def record_scene_params(row: dict):
    """The SceneParams a record names (`scene_defines`, `scene_search_path`), or None."""
    from shadowcheck.model.scene_params import SceneParams

    defines = row.get("scene_defines") if isinstance(row.get("scene_defines"), dict) else {}
    folders = row.get("scene_search_path") if isinstance(row.get("scene_search_path"), list) else []
    params = SceneParams(tuple(sorted((str(k), str(v)) for k, v in defines.items())), tuple(str(p) for p in folders))
    return params or None


def group_key(row: dict) -> tuple:
    """Runs of one picture: kind, scene (and its content hash), sensor, light, film size."""
    return (row.get("kind", "shadow"), str(row.get("scene")), str(row.get("scene_hash", "")), row.get("sensor", 0),
            row.get("light") if row.get("kind", "shadow") == "shadow" else None, row.get("width"), row.get("height"))


def group_title(row: dict) -> str:
    size = f"{row.get('width', '?')}×{row.get('height', '?')}"
    if row.get("kind") == "ao":
        return f"{scene_name(row)} · sensor {row.get('sensor', 0)} · ambient occlusion · {size}"
    light = f"light {row.get('light', '?')}"
    if row.get("light_type"):
        light += f" ({row['light_type']}{', ' + row['light_name'] if row.get('light_name') else ''})"
    return f"{scene_name(row)} · sensor {row.get('sensor', 0)} · {light} · {size}"


def pareto_front(points: list[tuple[float, float, str]]) -> list[str]:
    """Ids of the points that no other point dominates (both coordinates minimised).

    points: (time, error, id). A point is dominated when another is at least as
    good on both and strictly better on one, so identical points are all on the
    front (the rule of shadowcheck.sweep.pareto). Points with a nan coordinate are never
    on the front and dominate nothing. Returned in increasing time.
    """
    good = sorted((t, e, i) for t, e, i in points if math.isfinite(t) and math.isfinite(e))
    front = []
    for t, e, i in good:
        dominated = any((t2 <= t and e2 <= e) and (t2 < t or e2 < e) for t2, e2, _ in good)
        if not dominated:
            front.append(i)
    return front


def time_budgets(times_ms: list[float]) -> list[float]:
    """Doubling budgets in ms (…, 0.5, 1, 2, 4, …) that cover the measured times."""
    finite = [t for t in times_ms if math.isfinite(t) and t > 0]
    if not finite:
        return []
    lo = math.floor(math.log2(min(finite)))
    hi = math.ceil(math.log2(max(finite)))
    if hi - lo > 14:  # keep the table short: widen the steps
        step = math.ceil((hi - lo) / 14)
    else:
        step = 1
    out = [2.0 ** e for e in range(lo, hi + 1, step)]
    if out[-1] < max(finite):
        out.append(2.0 ** hi)
    return out


def misclassified_pct(row: dict) -> float:
    return num(row["metrics"].get("misclassified_fraction")) * 100.0


def ssim_of(row: dict) -> float:
    return num(row["metrics"].get("ssim"))


def _score(row: dict) -> tuple:
    """Lower is better: misclassified first, then higher SSIM, then time."""
    e = misclassified_pct(row)
    s = ssim_of(row)
    return (e if math.isfinite(e) else math.inf, -s if math.isfinite(s) else math.inf, raster_ms(row))


# ---------------------------------------------------------------- run pages


def kind_of(record: dict) -> str:
    """'shadow' or 'ao': the row's kind, else inferred (a bare `ao --json` record has AO truth and no light)."""
    if record.get("kind") in ("shadow", "ao", "path"):
        return record["kind"]
    return "ao" if isinstance(record.get("truth"), dict) and "light" not in record else "shadow"


def run_view(record: dict, folder: Path, *, run_id: str | None = None, back_href: str | None = None) -> dict:
    """View model of one run page, from a record and the folder holding its PNGs.

    Image paths are relative to `folder` (where the page's index.html goes)."""
    folder = Path(folder)
    record = {**record, "kind": kind_of(record)}
    kind = record["kind"]
    metrics = record.get("metrics") or {}
    present = {p.name for p in folder.glob("*.png")} if folder.is_dir() else set()
    images = []
    known = set()
    engine = record.get("source") == "engine"  # `shadowcheck score`: raster.png is the engine's image
    for name, caption, legend in RUN_IMAGES:
        known.add(name)
        if name in present:
            if engine and name in ENGINE_CAPTIONS:
                caption = ENGINE_CAPTIONS[name]
            images.append({"src": name, "caption": caption, "legend": legend, "alt": caption})
    for name in sorted(present - known):
        images.append({"src": name, "caption": name[:-4].replace("_", " "), "legend": None, "alt": name})
    pair = None
    for a, b in COMPARE_PAIRS:
        if a in present and b in present:
            pair = {"a": a, "b": b, "a_label": "truth", "b_label": "engine" if engine else "raster"}
            break
    side = [im for im in images if im["src"] in SIDE_BY_SIDE]
    heat = [dict(im, note=HEATMAPS[im["src"]]) for im in images if im["src"] in HEATMAPS]
    other = [im for im in images if im["src"] not in SIDE_BY_SIDE and im["src"] not in HEATMAPS]
    width, height = record.get("width"), record.get("height")
    metric_rows = [
        {"name": k, "value": fmt(v) if not isinstance(v, (dict, list)) else json.dumps(v), "unit": METRIC_UNITS.get(k, "")}
        for k, v in metrics.items()
    ]
    if "misclassified_fraction" in metrics:
        metric_rows.insert(0, {"name": "misclassified (percent)", "value": fmt(misclassified_pct(record)),
                               "unit": "% of evaluated pixels"})
    timing = record.get("timing") or {}
    timing_rows = []
    for k, v in timing.items():
        if isinstance(v, dict):
            for kk, vv in v.items():
                timing_rows.append({"name": f"{k}.{kk}", "value": fmt(num(vv) * 1e3) if isinstance(vv, (int, float)) else fmt(vv),
                                    "unit": "ms" if isinstance(vv, (int, float)) else ""})
        elif k.endswith("_s") and isinstance(v, (int, float)):
            timing_rows.append({"name": k[:-2] + " time", "value": fmt(num(v) * 1e3), "unit": "ms"})
        else:
            timing_rows.append({"name": k, "value": fmt(v), "unit": ""})
    info = []
    for key in ("scene", "scene_hash", "sensor", "light", "light_name", "light_type", "width", "height", "truth_key", "machine"):
        if key in record:
            info.append({"name": key, "value": fmt(record[key])})
    for key, value in (record.get("alignment") or {}).items():
        info.append({"name": f"alignment.{key}", "value": fmt(value)})
    for section in ("truth", "proxy"):  # proxy: what the raster drew for an area light
        values = record.get(section)
        if isinstance(values, dict):
            for key, value in values.items():
                info.append({"name": f"{section}.{key}",
                             "value": fmt(value) if not isinstance(value, (dict, list)) else json.dumps(value)})
    rid = run_id or record.get("run_id") or ""
    return {
        "run_id": rid,
        "kind": kind,
        "title": f"{group_title(record)} — {config_summary(record)}",
        "group_title": group_title(record),
        "config_summary": config_summary(record),
        "back_href": back_href,
        "side": side,
        "heat": heat,
        "other": other,
        "pair": pair,
        "width": width,
        "height": height,
        "display_width": _display_width(width, 300),
        "compare_width": _display_width(width, 640),
        "metrics": metric_rows,
        "config": [{"name": k, "value": fmt(v)} for k, v in (record.get("config") or {}).items()],
        "timing": timing_rows,
        "info": info,
        "versions": [{"name": k, "value": str(v)} for k, v in (record.get("versions") or {}).items()],
        "command": command_for(record),
        "json_href": "result.json" if (folder / "result.json").exists() else None,
        "legends": legends(),
    }


def _display_width(width, target: int) -> int | None:
    """Whole-number magnification of small images (pixels stay square and sharp)."""
    if not isinstance(width, int) or width <= 0:
        return None
    return width * max(1, target // width)


def legends() -> dict:
    """Colour legends of the error images, straight from pipeline_images.py / metrics.shadow."""
    def entry(name, rgb):
        return {"name": name, "rgb": list(rgb), "hex": "#%02x%02x%02x" % tuple(rgb)}

    classes = [entry(sm.CLASS_NAMES[code], rgb) for code, rgb in pipeline_images.CLASS_RGB.items()]
    classes.append(entry(sm.CLASS_NAMES[sm.CLASS_CORRECT] + " / not evaluated (grey shading)", (140, 140, 140)))
    classes.append(entry("background", pipeline_images.BACKGROUND_RGB))
    error = [
        entry("false light: raster lit, truth in shadow", pipeline_images.FALSE_LIGHT_RGB),
        entry("false shadow: raster shadowed, truth lit", pipeline_images.FALSE_SHADOW_RGB),
        entry("correct / not evaluated (grey shading)", (140, 140, 140)),
        entry("background", pipeline_images.BACKGROUND_RGB),
    ]
    visibility = [
        entry("visible fraction of the emitter: black 0 … white 1", (200, 200, 200)),
        entry("the emitter itself (not evaluated)", pipeline_images.EMITTER_RGB),
        entry("no visibility: facing away, outside the proxy's cone", pipeline_images.NOT_EVALUATED_RGB),
        entry("background", pipeline_images.BACKGROUND_RGB),
    ]
    regions = [entry(pipeline_images.REGION_NAMES[code], rgb) for code, rgb in pipeline_images.REGION_RGB.items()]
    regions.append(entry("not evaluated (grey shading)", (140, 140, 140)))
    regions.append(entry("background", pipeline_images.BACKGROUND_RGB))
    soft_errors = [
        entry(f"light leak: truth umbra, raster visibility > {tol.LEAK_VISIBILITY:g}", pipeline_images.LEAK_RGB),
        entry(f"over-darkening: truth lit, raster visibility < {tol.OVER_DARK_VISIBILITY:g}", pipeline_images.OVER_DARK_RGB),
        entry("neither / not evaluated (grey shading)", (140, 140, 140)),
        entry("background", pipeline_images.BACKGROUND_RGB),
    ]
    return {"classes": classes, "error": error, "visibility": visibility, "regions": regions, "soft_errors": soft_errors}


# ---------------------------------------------------------------- the report


TABLE_COLUMNS = (
    # key, label, unit, numeric
    ("run", "run", "", False),
    ("kind", "kind", "", False),
    ("scene", "scene", "", False),
    ("sensor", "sensor", "", True),
    ("light", "light", "", True),
    ("size", "size", "pixels", False),
    ("method", "method", "", False),
    ("resolution", "resolution", "texels", True),
    ("config", "configuration", "", False),
    # metric columns: label and unit from the metric table (shown scaled: misclassified in %, time in ms)
    ("misclassified", metric_names.label("misclassified_fraction"), "% of evaluated pixels", True),
    ("acne", metric_names.label("acne"), metric_names.unit("acne"), True),
    ("peter_panning", metric_names.label("peter_panning"), metric_names.unit("peter_panning"), True),
    ("aliasing", metric_names.label("aliasing"), metric_names.unit("aliasing"), True),
    ("ssim", metric_names.label("ssim"), metric_names.unit("ssim"), True),
    ("rmse", "AO " + metric_names.label("rmse"), metric_names.unit("rmse"), True),
    ("soft_rmse", metric_names.label("soft_rmse"), metric_names.unit("soft_rmse"), True),
    ("m_max", metric_names.label("aliasing_factor_max"), metric_names.unit("aliasing_factor_max"), True),
    ("time", metric_names.label("timing.raster_s"), "ms", True),
    ("pareto", "Pareto", "", False),
    ("command", "command", "", False),
)


def _cell(value, *, numeric: bool, text: str | None = None) -> dict:
    if numeric:
        v = num(value)
        return {"text": text if text is not None else fmt(value), "sort": repr(v) if math.isfinite(v) else ""}
    s = "" if value is None else str(value)
    return {"text": text if text is not None else s, "sort": s.lower()}


def build_view(rows: list[dict], *, source: str = "") -> dict:
    """The whole report's view model. Chart files are named here and drawn by plots.py.

    Returns a dict with 'groups' (shadow: per scene, sensor, light and size; the
    Pareto front and best configuration per time budget), 'ao_groups', 'soft_groups'
    (the shadow runs of an area light: visibility RMSE against time per technique, the
    best per time budget and per technique), 'columns' and 'rows' (the metric table),
    'runs' (per run, the keys `render` needs) and 'plots' (chart specs: kind, file stem
    and data)."""
    groups: dict[tuple, list[dict]] = defaultdict(list)
    for row in rows:
        groups[group_key(row)].append(row)
    pareto_ids: set[str] = set()
    shadow_groups, ao_groups, soft_groups, path_groups, plots = [], [], [], [], []
    ordered = sorted(groups.items(), key=lambda kv: (kv[0][0] != "shadow",) + tuple(str(x) for x in kv[0]))
    for gi, (key, members) in enumerate(ordered):
        gid = f"g{gi}"
        first = members[0]
        devices = sorted({f"{(r.get('timing') or {}).get('timer', '?')} on {(r.get('timing') or {}).get('device', '?')}"
                          for r in members})
        if key[0] == "ao":
            ao_groups.append(_ao_group(gid, members, devices, plots))
            continue
        if key[0] == "path":  # runs along a camera path: flicker against the per-frame error
            path_groups.append(_path_group(gid, members, devices, plots))
            continue
        if any(soft_row(r) for r in members):
            group = _soft_group(gid, members, devices, plots)
            pareto_ids.update(group["front_ids"])
            soft_groups.append(group)
            continue
        # Runs that evaluated no pixel have no error to rank: never on the front, never "best", not charted.
        scored = [r for r in members if not metric_names.unevaluated(r)]
        points = [(raster_ms(r), misclassified_pct(r), r["run_id"]) for r in scored]
        front = pareto_front(points)
        pareto_ids.update(front)
        by_id = {r["run_id"]: r for r in members}
        budgets = []
        for b in time_budgets([p[0] for p in points]):
            fits = [r for r in scored if raster_ms(r) <= b]
            if not fits:
                continue
            best = min(fits, key=_score)
            budgets.append({
                "budget_ms": b, "budget": fmt(b, 3), "run_id": best["run_id"], "config": config_summary(best),
                "misclassified": fmt(misclassified_pct(best)), "ssim": fmt(ssim_of(best)), "time": fmt(raster_ms(best), 3),
            })
        group_plots = []
        pareto_spec = {
            "kind": "pareto", "stem": f"{gid}-pareto", "title": f"Time vs error: {group_title(first)}",
            "points": [{"id": r["run_id"], "time_ms": raster_ms(r), "misclassified_pct": misclassified_pct(r),
                        "method": (r.get("config") or {}).get("method", "?")} for r in scored],
            "front": front,
        }
        group_plots.append(pareto_spec)
        res_spec = _resolution_spec(gid, first, scored)
        if res_spec:
            group_plots.append(res_spec)
        group_plots.extend(_bias_specs(gid, first, scored))
        plots.extend(group_plots)
        shadow_groups.append({
            "id": gid,
            "title": group_title(first),
            "scene": str(first.get("scene")),
            "count": len(members),
            "devices": devices,
            "mixed_devices": len(devices) > 1,
            "budgets": budgets,
            "unevaluated": [r["run_id"] for r in members if metric_names.unevaluated(r)],
            "front": [{"run_id": i, "config": config_summary(by_id[i]), "time": fmt(raster_ms(by_id[i]), 3),
                       "misclassified": fmt(misclassified_pct(by_id[i]))} for i in front],
            "plots": group_plots,
        })
    table_rows = []
    for row in rows:
        m = row["metrics"]
        cfg = row.get("config") or {}
        shadow = row.get("kind") == "shadow"
        soft = soft_row(row)  # an area light's run: soft metrics, no misclassification
        on_front = row["run_id"] in pareto_ids if shadow else None
        values = {
            "run": _cell(row["run_id"], numeric=False),
            "kind": _cell(row.get("kind"), numeric=False),
            "scene": _cell(scene_name(row), numeric=False),
            "sensor": _cell(row.get("sensor"), numeric=True),
            "light": _cell(row.get("light") if shadow else None, numeric=True, text="" if not shadow else None),
            "size": _cell(f"{row.get('width')}×{row.get('height')}", numeric=False),
            "method": _cell(cfg.get("method"), numeric=False),
            "resolution": _cell(cfg.get("resolution") if shadow else None, numeric=True, text=None if shadow else ""),
            "config": _cell(config_summary(row), numeric=False),
            "misclassified": _cell(misclassified_pct(row) if shadow and not soft else None, numeric=True,
                                   text=None if shadow and not soft else ""),
            "acne": _cell(m.get("acne"), numeric=True, text="" if m.get("acne") is None else None),
            "peter_panning": _cell(m.get("peter_panning"), numeric=True, text="" if m.get("peter_panning") is None else None),
            "aliasing": _cell(m.get("aliasing"), numeric=True, text="" if m.get("aliasing") is None else None),
            "ssim": _cell(m.get("ssim"), numeric=True),
            "rmse": _cell(m.get("rmse"), numeric=True, text="" if m.get("rmse") is None else None),
            "soft_rmse": _cell(m.get("soft_rmse"), numeric=True, text="" if m.get("soft_rmse") is None else None),
            "m_max": _cell(m.get("aliasing_factor_max"), numeric=True, text="" if m.get("aliasing_factor_max") is None else None),
            "time": _cell(raster_ms(row), numeric=True, text=fmt(raster_ms(row), 3)),
            "pareto": _cell("" if on_front is None else ("yes" if on_front else "no"), numeric=False),
            "command": _cell(command_for(row), numeric=False),
        }
        table_rows.append({
            "run_id": row["run_id"],
            "href": f"runs/{row['run_id']}/index.html",
            "cells": [dict(values[k], key=k) for k, *_ in TABLE_COLUMNS],
            "command": command_for(row),
            "pareto": bool(on_front),
        })
    kinds = Counter(r.get("kind") for r in rows)
    return {
        "title": "shadowcheck report",
        "source": source,
        "counts": {"runs": len(rows), "shadow": kinds.get("shadow", 0), "ao": kinds.get("ao", 0)},
        "soft_runs": sum(soft_row(r) for r in rows),  # of the shadow runs: those of area lights
        "groups": shadow_groups,
        "ao_groups": ao_groups,
        "soft_groups": soft_groups,
        "path_groups": path_groups,
        "columns": [{"key": k, "label": label, "unit": unit, "numeric": numeric} for k, label, unit, numeric in TABLE_COLUMNS],
        "rows": table_rows,
        "plots": plots,
        "legends": legends(),
    }


def _resolution_spec(gid: str, first: dict, members: list[dict]) -> dict | None:
    """Misclassified vs resolution, one line per method: the best row over the other knobs."""
    series: dict[str, dict[int, float]] = defaultdict(dict)
    for r in members:
        cfg = r.get("config") or {}
        res, method = cfg.get("resolution"), cfg.get("method", "?")
        e = misclassified_pct(r)
        if not isinstance(res, int) or not math.isfinite(e):
            continue
        series[method][res] = min(e, series[method].get(res, math.inf))
    if not any(len(v) >= 2 for v in series.values()):
        return None
    return {
        "kind": "resolution", "stem": f"{gid}-resolution", "title": f"Error vs shadow-map resolution: {group_title(first)}",
        "series": {m: sorted(v.items()) for m, v in sorted(series.items())},
    }


def _bias_specs(gid: str, first: dict, members: list[dict]) -> list[dict]:
    """Acne and peter-panning vs each bias knob that varies, per method.

    A curve is a slice of runs whose other options are fixed; bias knobs that the
    sweep moved together with this one (one value of theirs per value of this
    one, e.g. bias_slope = bias_constant) may co-vary and are named on the chart.
    Per method the slice with the most distinct knob values (then the highest
    resolution) is drawn. A knob that only ever moves with an earlier one gets no
    chart of its own."""
    specs, charted = [], set()
    non_bias: dict[tuple, list[dict]] = defaultdict(list)
    for r in members:
        cfg = r.get("config") or {}
        non_bias[tuple(sorted((k, repr(v)) for k, v in cfg.items() if k not in BIAS_KNOBS))].append(r)
    for knob, unit in BIAS_KNOBS.items():
        by_method: dict[str, tuple] = {}
        for rest, rows in non_bias.items():
            rows = [r for r in rows if knob in r["config"]]
            if len({num(r["config"][knob]) for r in rows}) < 2:
                continue
            others = [k for k in BIAS_KNOBS if k != knob and all(k in r["config"] for r in rows)]
            dependent = []
            for k in others:
                mapping: dict[float, set] = defaultdict(set)
                for r in rows:
                    mapping[num(r["config"][knob])].add(num(r["config"][k]))
                if all(len(v) == 1 for v in mapping.values()) and len({next(iter(v)) for v in mapping.values()}) > 1:
                    dependent.append(k)
            if any(k in charted for k in dependent):
                continue  # this knob only moves together with one already drawn
            independent = [k for k in others if k not in dependent]
            subs: dict[tuple, list[dict]] = defaultdict(list)
            for r in rows:
                subs[tuple(num(r["config"][k]) for k in independent)].append(r)
            for sub_key, rs in subs.items():
                xs = {num(r["config"][knob]) for r in rs}
                if len(xs) < 2 or len(xs) != len(rs):
                    continue
                method = rs[0]["config"].get("method", "?")
                score = (len(xs), num(rs[0]["config"].get("resolution")))
                if method not in by_method or score > by_method[method][0]:
                    fixed = [f"{k}={v}" for k, v in rest if k in ("resolution", "filter", "pcf_size", "cascades")]
                    fixed += [f"{k}={fmt(v)}" for k, v in zip(independent, sub_key)]
                    by_method[method] = (score, rs, fixed, dependent)
        if not by_method:
            continue
        charted.add(knob)
        series, moved = [], set()
        for method, (_, rs, fixed, dependent) in sorted(by_method.items()):
            rs = sorted(rs, key=lambda r: num(r["config"][knob]))
            moved.update(dependent)

            def pct(r, key):
                return 100.0 * num(r["metrics"].get(key)) / max(num(r["metrics"].get("evaluated_pixels")), 1.0)

            series.append({
                "method": method,
                "fixed": ", ".join(fixed),
                "x": [num(r["config"][knob]) for r in rs],
                "acne_pct": [pct(r, "acne") for r in rs],
                "peter_pct": [pct(r, "peter_panning") for r in rs],
            })
        specs.append({
            "kind": "bias", "stem": f"{gid}-{knob.replace('_', '-')}", "knob": knob, "unit": unit,
            "covarying": sorted(moved),
            "title": f"Acne vs peter-panning over {knob}"
                     + (f" (moved together with {', '.join(sorted(moved))})" if moved else "")
                     + f": {group_title(first)}",
            "series": series,
        })
    return specs


def _ao_group(gid: str, members: list[dict], devices: list[str], plots: list[dict]) -> dict:
    first = members[0]
    best: dict[str, dict] = {}
    for r in members:
        if metric_names.unevaluated(r):  # nothing compared: never the best of its method
            continue
        method = (r.get("config") or {}).get("method", "?")
        s = ssim_of(r)
        if method not in best or (math.isfinite(s) and not s <= ssim_of(best[method])):
            best[method] = r
    rows = []
    for method, r in sorted(best.items()):
        m = r["metrics"]
        rows.append({
            "method": method, "run_id": r["run_id"], "config": config_summary(r),
            "ssim": num(m.get("ssim")), "rmse": num(m.get("rmse")), "mean_bias": num(m.get("mean_bias")),
            "rmse_edges": num(m.get("rmse_edges")), "rmse_interior": num(m.get("rmse_interior")),
            "time_ms": raster_ms(r),
        })
    spec = {"kind": "ao", "stem": f"{gid}-ao", "title": f"SSAO vs ray-traced AO: {group_title(first)}", "methods": rows}
    plots.append(spec)
    return {
        "id": gid, "title": group_title(first), "count": len(members), "devices": devices,
        "mixed_devices": len(devices) > 1,
        "unevaluated": [r["run_id"] for r in members if metric_names.unevaluated(r)],
        "methods": [dict(r, ssim=fmt(r["ssim"]), rmse=fmt(r["rmse"]), mean_bias=fmt(r["mean_bias"]),
                         rmse_edges=fmt(r["rmse_edges"]), rmse_interior=fmt(r["rmse_interior"]), time=fmt(r["time_ms"], 3))
                    for r in rows],
        "plots": [spec],
    }


# ---------------------------------------------------------------- camera paths (issue 19)


def _path_group(gid: str, members: list[dict], devices: list[str], plots: list[dict]) -> dict:
    """Runs along a camera path (sweep [path] sections): per run the flicker at the fixed
    points and the per-frame error, and the chart of one against the other (a method that
    buys stability with blur moves right, not down)."""
    first = members[0]
    rows = []
    for r in sorted(members, key=lambda r: (num(r["metrics"].get("flicker_toggle_rate")), r["run_id"])):
        m = r["metrics"]
        rows.append({"run_id": r["run_id"], "config": config_summary(r),
                     "method": (r.get("config") or {}).get("method", "?"),
                     "toggle_rate": num(m.get("flicker_toggle_rate")), "mean_abs_delta": num(m.get("flicker_mean_abs_delta")),
                     "temporal_std": num(m.get("flicker_temporal_std")),
                     "misclassified_pct": 100.0 * num(m.get("frame_misclassified_fraction_mean")),
                     "frames": len(r.get("frames") or []), "time_ms": raster_ms(r)})
    spec = {"kind": "flicker", "stem": f"{gid}-flicker", "title": f"Flicker vs error along the path: {group_title(first)}",
            "points": [{"id": x["run_id"], "method": x["method"], "label": x["config"], "toggle_rate": x["toggle_rate"],
                        "misclassified_pct": x["misclassified_pct"]} for x in rows]}
    plots.append(spec)
    return {
        "id": gid, "title": group_title(first), "count": len(members), "devices": devices,
        "runs": [dict(x, toggle_rate=fmt(x["toggle_rate"]), mean_abs_delta=fmt(x["mean_abs_delta"]),
                      temporal_std=fmt(x["temporal_std"]), misclassified=fmt(x["misclassified_pct"]),
                      time=fmt(x["time_ms"], 3)) for x in rows],
        "plots": [spec],
    }


# ---------------------------------------------------------------- soft shadows (area lights)


def soft_rmse_of(row: dict) -> float:
    """Visibility RMSE of a soft run (nan when it has none, e.g. nothing evaluated)."""
    return num(row["metrics"].get("soft_rmse"))


def soft_scored(row: dict) -> bool:
    """A soft run with a score: it evaluated pixels and has a finite visibility RMSE."""
    n = num(row["metrics"].get("soft_evaluated_pixels"))
    return math.isfinite(n) and n > 0 and math.isfinite(soft_rmse_of(row))


def _soft_score(row: dict) -> tuple:
    """Lower is better: visibility RMSE, then higher visibility SSIM, then time."""
    s = num(row["metrics"].get("soft_ssim"))
    return (soft_rmse_of(row), -s if math.isfinite(s) else math.inf, raster_ms(row))


def _soft_numbers(r: dict) -> dict:
    m = r["metrics"]
    return {
        "rmse": fmt(soft_rmse_of(r)), "rmse_floor": fmt(num(m.get("soft_rmse_floor"))),
        "ssim": fmt(num(m.get("soft_ssim"))), "ssim_floor": fmt(num(m.get("soft_ssim_floor"))),
        "leak": fmt(num(m.get("soft_light_leak_rate"))), "over_dark": fmt(num(m.get("soft_over_darkening_rate"))),
        "width_error": fmt(num(m.get("soft_penumbra_width_error"))), "time": fmt(raster_ms(r), 3),
    }


def _soft_group(gid: str, members: list[dict], devices: list[str], plots: list[dict]) -> dict:
    """One area light's soft runs: the time vs visibility RMSE chart (per technique, with the
    Pareto front and the truth's noise floor), the best run per time budget and per technique.
    Runs without a score (nothing evaluated) are never on the front nor "best"."""
    first = members[0]
    scored = [r for r in members if soft_scored(r)]
    front = pareto_front([(raster_ms(r), soft_rmse_of(r), r["run_id"]) for r in scored])
    by_id = {r["run_id"]: r for r in members}
    budgets = []
    for b in time_budgets([raster_ms(r) for r in scored]):
        fits = [r for r in scored if raster_ms(r) <= b]
        if fits:
            best = min(fits, key=_soft_score)
            budgets.append({"budget_ms": b, "budget": fmt(b, 3), "run_id": best["run_id"], "config": config_summary(best),
                            "technique": technique_of(best), **_soft_numbers(best)})
    best_per: dict[str, dict] = {}
    for r in scored:
        t = technique_of(r)
        if t not in best_per or _soft_score(r) < _soft_score(best_per[t]):
            best_per[t] = r
    techniques = [{"technique": t, "run_id": r["run_id"], "config": config_summary(r), **_soft_numbers(r)}
                  for t, r in sorted(best_per.items(), key=lambda kv: _soft_score(kv[1]))]
    floors = [num(r["metrics"].get("soft_rmse_floor")) for r in scored]
    floors = [f for f in floors if math.isfinite(f)]
    spec = {
        "kind": "soft_pareto", "stem": f"{gid}-soft", "title": f"Time vs visibility RMSE: {group_title(first)}",
        "points": [{"id": r["run_id"], "time_ms": raster_ms(r), "rmse": soft_rmse_of(r), "technique": technique_of(r)}
                   for r in scored],
        "front": front,
        "floor": max(floors) if floors else math.nan,
    }
    plots.append(spec)
    return {
        "id": gid, "title": group_title(first), "scene": str(first.get("scene")), "count": len(members),
        "devices": devices, "mixed_devices": len(devices) > 1,
        "unevaluated": [r["run_id"] for r in members if not soft_scored(r)],
        "budgets": budgets, "techniques": techniques,
        "front": [{"run_id": i, "config": config_summary(by_id[i]), "time": fmt(raster_ms(by_id[i]), 3),
                   "rmse": fmt(soft_rmse_of(by_id[i]))} for i in front],
        "front_ids": front,
        "floor": fmt(spec["floor"]),
        "plots": [spec],
    }
