"""Rerun every benchmark of issue 8 and rewrite the tables of docs/benchmarks.md.

    .venv/bin/python benchmarks/run.py [--quick] [--only a,b] [--out benchmarks/results/DATE.json] [--no-docs]

Each benchmark runs as its own process (benchmarks/<name>.py --out PART.json),
so one's Dr.Jit / GL state does not leak into another's timings. The combined
file (machine, load average at start and end, every part) goes to --out
(default benchmarks/results/<UTC date and time>.json); the generated tables
between the `<!-- BEGIN name -->` / `<!-- END name -->` markers of
docs/benchmarks.md are replaced (prose outside them is kept).

Parts: truth_limit (item 1), truth_vs_embree (2), raster_cost (3),
pyrender_accuracy (4), scaling (5). `--quick`: smaller films and grids, a full
run stays under ~10 minutes on 2 cores. When the load average exceeds 1.5
(other work on the machine) at the end of a part, the part is noted and, with
--rerun-noisy (default on), run once more at the end if the load has dropped;
the quieter of the two is kept.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from datetime import datetime, timezone
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import common  # noqa: E402

PARTS = ["truth_limit", "truth_vs_embree", "raster_cost", "pyrender_accuracy", "scaling"]
DOC = common.ROOT / "docs" / "benchmarks.md"
PY = str(common.ROOT / ".venv" / "bin" / "python")


def run_part(name: str, quick: bool, repeats: int, tmp: Path, env: dict) -> dict:
    out = tmp / f"{name}.json"
    cmd = [PY, str(common.BENCH / f"{name}.py"), "--out", str(out), "--repeats", str(repeats)] + (["--quick"] if quick else [])
    print(f"[run] {' '.join(cmd[1:])}", file=sys.stderr)
    t0 = time.perf_counter()
    p = subprocess.run(cmd, env=env, cwd=common.ROOT)
    if p.returncode != 0 or not out.exists():
        return {"benchmark": name, "error": f"exit code {p.returncode}", "wall_s": time.perf_counter() - t0}
    data = json.loads(out.read_text())
    data["command"] = " ".join([".venv/bin/python", f"benchmarks/{name}.py"] + (["--quick"] if quick else []) + ["--out", "FILE.json"])
    return data


def peak_load(part: dict) -> float:
    return max(part.get("load_start", [0])[0], part.get("load_end", [0])[0])


# --------------------------------------------------------------------------- tables


def md_table(header, rows) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join(" --- " for _ in header) + "|"]
    lines += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(lines)


def f2(x, nd=2):
    return "n/a" if x is None or x != x else f"{x:.{nd}f}"


def pct(x):
    return "n/a" if x is None else f"{100 * x:.3f} %"


def provenance(part: dict) -> str:
    m = part.get("machine", {})
    ls, le = part.get("load_start", ["?"]), part.get("load_end", ["?"])
    gl = m.get("gl_renderer") or part.get("gl", {}).get("renderer") or "-"
    notes = "; ".join(part.get("notes", []))
    return (f"*{part.get('command', '')}* — {m.get('nproc')} × {m.get('cpu_model')}, GL: {gl}, "
            f"load average {ls[0]} → {le[0]}, {part.get('started', '')}, {part.get('wall_s', '?')} s"
            + (f". Notes: {notes}" if notes else ""))


def table_truth_limit(p: dict) -> str:
    s = p["setup"]
    rows = []
    for name, e in p["passes"].items():
        rows.append([name, f"{e['rays']:,}", common.fmt_s(e["pass_s"]["median"]), common.fmt_rate(e["pass_rays_per_s"]),
                     common.fmt_s(e["bare_s"]["median"]), common.fmt_rate(e["bare_rays_per_s"]),
                     e["bare_op"], f"**{f2(e['overhead_ratio'])}×**", f2(e["overhead_ratio_vs_bare_readback"]),
                     f"{e['extra_rays_traced']:,}"])
    t = md_table(["pass", "rays", "pass time", "pass rays/s", "bare loop", "bare rays/s", "bare op", "overhead (goal ≤ 1.25)",
                  "vs bare + readback", "extra rays (leak repair)"], rows)
    bd = []
    for name, b in p["breakdown"].items():
        total = b["total"]
        parts = ", ".join(f"{k} {common.fmt_s(v)} ({100 * v / total:.0f} %)" for k, v in list(b["laps"].items())[:6])
        bd.append([name, common.fmt_s(total), parts])
    t2 = md_table(["pass (instrumented)", "total", "where the time goes (largest first)"], bd)
    pr = p.get("prototype", {})
    prow = []
    for name in ("numpy float32", "Dr.Jit kernels"):
        if name in pr:
            e = pr[name]
            prow.append([f"gbuffer, {name}", common.fmt_s(e["gbuffer_s"]["median"]), common.fmt_rate(e["rays_per_s"]),
                         f"**{f2(e['overhead_ratio'])}×**", f"{f2(e['speedup_vs_gbuffer'], 1)}×",
                         f"{e['leak_suspects']:,} (now {pr.get('leak_suspects_current', 0):,})",
                         f"{e['vs_gbuffer']['shape_id_mismatches']} ids, depth ≤ {e['vs_gbuffer']['depth_rel_max']:.1e}; "
                         f"{e['light_state_mismatches']} light states"])
    if "AO in Dr.Jit" in pr:
        e = pr["AO in Dr.Jit"]
        prow.append(["AO, Dr.Jit kernels", common.fmt_s(e["ao_s"]["median"]), common.fmt_rate(e["rays_per_s"]),
                     f"**{f2(e['overhead_ratio'])}×**", f"{f2(e['speedup_vs_ao'], 1)}×", "-",
                     f"{e['pixels_differing']} pixels differ (max {e['ao_max_abs_diff']:.1e}), stderr max diff {e['stderr_max_abs_diff']:.1e}"])
    for name, e in pr.get("reference", {}).items():
        same = "bit-identical" if e["bit_identical"] else (
            f"{e['pixels_differing']} pixels differ" if "pixels_differing" in e else str(e.get("vs_reference")))
        prow.append([f"{name}: numpy reference `{e['reference']}`", common.fmt_s(e["ref_s"]["median"]), "-",
                     f"**{f2(e['overhead_ratio'])}×**", f"{f2(e['speedup'], 1)}× (the pass's speed-up over it)", "-",
                     f"the pass's answer: {same}"])
    t3 = md_table(["prototype / reference (benchmarks/truth_limit.py)", "time", "rays/s", "overhead vs bare", "speed-up",
                   "leak suspects", "same answer?"], prow)
    head = (f"Scene `{s['scene']}` ({s['triangles']:,} triangles, {s['light']}), primary/shadow at "
            f"{s['width']}x{s['height']}, AO at {s['ao_width']}x{s['ao_height']} with {s['ao_samples']} samples "
            f"(R = {s['ao_radius']}); median of {s['repeats']} after a warm-up.")
    return "\n\n".join([head, t, t2, t3, provenance(p)])


def table_truth_vs_embree(p: dict) -> str:
    out = []
    for name, r in p["scenes"].items():
        tm, pt = r["timing"], r["timing"]["peer"]
        rows = []
        for b, sc_key, bare_key in (("primary", "shadowcheck_gbuffer_s", "mitsuba_bare_primary_s"),
                                    ("shadow", "shadowcheck_light_s", "mitsuba_bare_shadow_s")):
            n = r[f"{b}_rays"]
            sc_t, bare_t = tm[sc_key]["median"], tm[bare_key]["median"]
            e1, en, trm = (pt[f"{b}_{k}_s"]["median"] for k in ("embreex", "embreex_threads", "trimesh"))
            rows.append([b, f"{n:,}", f"{common.fmt_s(sc_t)} ({common.fmt_rate(n / sc_t)})",
                         f"{common.fmt_s(bare_t)} ({common.fmt_rate(n / bare_t)})",
                         f"{common.fmt_s(e1)} ({common.fmt_rate(n / e1)})", f"{common.fmt_s(en)}", f"{common.fmt_s(trm)}",
                         f"**{f2(e1 / sc_t)}×**", f"{f2(trm / sc_t)}×", f"**{f2(e1 / bare_t)}×**"])
        t = md_table(["rays", "count", "shadowcheck pass", "Mitsuba bare loop (+ readback)", "embreex 1 call",
                      f"embreex {pt['threads']} threads", pt["primary_trimesh_call"].split(".")[0] + " (trimesh)",
                      "embreex / shadowcheck", "trimesh / shadowcheck", "embreex / bare Mitsuba"], rows)
        m = r["masks"]
        masks = md_table(["mask", "mismatching rays"], [
            ["primary: triangle, embreex vs Mitsuba raw", m["primary_triangle_mismatch_vs_mitsuba_raw"]],
            ["primary: hit/miss, embreex vs Mitsuba raw", m["primary_hit_miss_mismatch_vs_mitsuba_raw"]],
            ["primary: shape id, embreex vs shadowcheck truth (after leak repair)", m["primary_shape_mismatch_vs_truth"]],
            ["primary: trimesh intersects_first vs embreex", m["primary_trimesh_vs_embreex_mismatch"]],
            ["shadow: occluded, embreex vs Mitsuba raw", m["shadow_mismatch_vs_mitsuba_raw"]],
            ["shadow: occluded, embreex vs shadowcheck truth", m["shadow_mismatch_vs_truth"]],
            ["shadow: trimesh intersects_any vs embreex", m["shadow_trimesh_vs_embreex_mismatch"]],
            ["max relative difference of t (same triangle)", f"{m['primary_t_rel_diff_max']:.1e}"],
        ])
        out.append(f"**{name}** ({r['triangles']:,} triangles, {r['width']}x{r['height']}, {r['light']})\n\n{t}\n\n{masks}")
    v = p.get("peer_versions", {})
    out.append(f"Peers: trimesh {v.get('trimesh')}, embreex {v.get('embreex')}, numpy {v.get('numpy')} "
               f"(benchmarks/.venv-peers). " + provenance(p))
    return "\n\n".join(out)


def table_raster_cost(p: dict) -> str:
    rows = p["rows"]
    res = sorted({r["resolution"] for r in rows})
    techs = list(dict.fromkeys(r["technique"] for r in rows))
    by = {(r["technique"], r["resolution"]): r for r in rows}
    t1 = []
    for tname in techs:
        line = [tname, str(next(r["maps"] for r in rows if r["technique"] == tname))]
        for x in res:
            r = by.get((tname, x))
            line.append("-" if r is None else f"{common.fmt_s(r['shadow_s'])} / **{f2(r['ratio'])}×** / {f2(r['ratio_vs_bare_all_maps'])}×")
        t1.append(line)
    bare_line = ["bare depth pass (spot scene)", "1"] + [common.fmt_s(by[("uniform (spot)", x)]["bare_s"]) if ("uniform (spot)", x) in by else "-" for x in res]
    t1.insert(0, bare_line)
    a = md_table(["technique", "maps"] + [f"{x}²: shadow / ratio / vs all maps" for x in res], t1)
    t2 = []
    for tname in techs:
        line = [tname]
        for x in res:
            r = by.get((tname, x))
            line.append("-" if r is None else f"{common.fmt_s(r['resolve_s'])} / {common.fmt_s(r['call_s'])}")
        t2.append(line)
    b = md_table(["technique"] + [f"{x}²: resolve / whole call" for x in res], t2)
    film = p["setup"]["film"]
    return "\n\n".join([f"Film {film[0]}x{film[1]}; median of {p['setup']['repeats']} (bare and technique runs interleaved). "
                        f"Timer: {p['gl']['timer']} on {p['gl']['renderer']}.", a, b, provenance(p)])


def table_pyrender(p: dict) -> str:
    if "summary" not in p:
        return "pyrender did not run: " + "; ".join(p.get("notes", [])) + "\n\n" + provenance(p)
    s = p["summary"]
    rows = []

    def line(name, frame, m, cfg=""):
        return [name, cfg, common.fmt_s(frame), f"{m['evaluated_pixels']:,}", pct(m["misclassified_fraction"]),
                m["false_lit"], m["false_shadow"], "n/a" if m.get("acne") is None else m["acne"],
                "n/a" if m.get("peter_panning") is None else m["peter_panning"], f2(m["ssim"], 4)]

    py = s["pyrender"]
    rows.append(line("pyrender (stock: 2048 map, its bias, 3x3 PCF, 4x MSAA)", py["frame_s"], py["metrics"]))
    d = s["shadowcheck_default"]
    rows.append(line("shadowcheck default", d["raster_s"], d["metrics"], "uniform 2048, bias 2/2, hard"))
    if s["shadowcheck_best_at_equal_time"]:
        b = s["shadowcheck_best_at_equal_time"]
        rows.append(line("shadowcheck best at ≤ pyrender's time", b["raster_s"], b["metrics"], json.dumps(b["config"]) or "default"))
    b = s["shadowcheck_best_overall"]
    rows.append(line("shadowcheck best of the grid", b["raster_s"], b["metrics"], json.dumps(b["config"]) or "default"))
    t = md_table(["renderer", "configuration", "frame / raster time", "evaluated", "misclassified", "false lit",
                  "false shadow", "acne", "peter-panning", "SSIM"], rows)
    a = p["alignment"]
    al = (f"Alignment: shape ids differ on {a['shape_id_mismatch_pixels']} pixels "
          f"({100 * a['shape_id_mismatch_fraction']:.3f} %); pyrender depth vs truth eye z: median relative error "
          f"{a['depth_rel_error_median']:.1e}, p99 {a['depth_rel_error_p99']:.1e}; "
          f"{a['unknown_pixels_on_truth_lit_or_shadowed']} truth-evaluated pixels too dark to classify in pyrender.")
    ratios = (f"Ratios: pyrender misclassifies **{f2(s['ratio_misclassified_pyrender_over_default'], 1)}×** as many pixels as "
              f"shadowcheck's default" + (f" and **{f2(s['ratio_misclassified_pyrender_over_best_equal_time'], 1)}×** as many as the best "
                                           f"shadowcheck configuration at equal time" if s["ratio_misclassified_pyrender_over_best_equal_time"] else "")
              + f"; its frame takes {f2(s['ratio_time_pyrender_over_default'])}× shadowcheck's default raster time.")
    su = p["setup"]
    head = (f"`{su['scene']}` at {su['width']}x{su['height']}, IntrinsicsCamera fx={su['intrinsics']['fx']:.3f}, "
            f"fy={su['intrinsics']['fy']:.3f}, cx={su['intrinsics']['cx']}, cy={su['intrinsics']['cy']}; "
            f"pyrender {p['pyrender']['meta']['versions']['pyrender']}, PyOpenGL {p['pyrender']['meta']['versions']['PyOpenGL']} "
            f"on {p['pyrender']['meta']['gl']['renderer']}.")
    grid = md_table(["shadowcheck configuration", "raster time", "misclassified", "SSIM"],
                    [[json.dumps(r["config"]) if r["config"] else "default", common.fmt_s(r["raster_s"]),
                      pct(r["metrics"]["misclassified_fraction"]), f2(r["metrics"]["ssim"], 4)] for r in p["shadowcheck"]])
    return "\n\n".join([head, al, t, ratios, "<details><summary>the whole grid</summary>\n\n" + grid + "\n\n</details>", provenance(p)])


def table_scaling(p: dict) -> str:
    sw = p["sweep"]
    w1, w2 = sw["workers"]["1"] if "1" in sw["workers"] else sw["workers"][1], sw["workers"]["2"] if "2" in sw["workers"] else sw["workers"][2]
    a = md_table(["workers", "wall (whole command)", "configs/s"],
                 [["1", common.fmt_s(w1["wall_s"]), f2(w1["configs_per_s"])],
                  ["2", common.fmt_s(w2["wall_s"]), f2(w2["configs_per_s"])]])
    a = (f"Sweep of {sw['runs']} runs at {sw['film'][0]}x{sw['film'][1]}, truth from the store, `--no-images` "
         f"(`{sw['command']}`):\n\n{a}\n\n2 workers / 1 worker: **{f2(sw['speedup_2_over_1'])}×**.")
    b = md_table(["triangles", "load", "BVH build", "truth 512x384 (gbuffer + light)", "raster upload", "raster G-buffer",
                  "shadow pass 2048²", "bare depth 2048²", "shadow / bare"],
                 [[f"{r['triangles']:,}", common.fmt_s(r["load_s"]), common.fmt_s(r["bvh_build_s"]), common.fmt_s(r["truth_s"]),
                   common.fmt_s(r["raster_upload_s"]), common.fmt_s(r["raster_gbuffer_s"]), common.fmt_s(r["shadow_2048_s"]),
                   common.fmt_s(r["bare_depth_2048_s"]), f2(r["shadow_over_bare"])] for r in p["scene_size"]])
    c = md_table(["film", "pixels", "truth gbuffer", "truth light", "truth ns/pixel", "raster (gbuffer + shadow 2048 + resolve)"],
                 [[f"{r['width']}x{r['height']}", f"{r['pixels']:,}", common.fmt_s(r["gbuffer_s"]), common.fmt_s(r["light_s"]),
                   f"{r['truth_ns_per_pixel']:.0f}", common.fmt_s(r["raster_s"])] for r in p["film_size"]])
    return "\n\n".join([a, "Scene size (generated floor + 16 UV spheres, spot light):", b,
                        "Film size (`spot_box_sphere`, uniform 2048 map):", c, provenance(p)])


RENDER = {"truth_limit": table_truth_limit, "truth_vs_embree": table_truth_vs_embree, "raster_cost": table_raster_cost,
          "pyrender_accuracy": table_pyrender, "scaling": table_scaling}


def rewrite_doc(results: dict, doc: Path = DOC) -> None:
    text = doc.read_text() if doc.exists() else ""
    for name, part in results["parts"].items():
        if "error" in part:
            body = f"{name} failed: {part['error']}"
        else:
            try:
                body = RENDER[name](part)
            except Exception as exc:  # noqa: BLE001 - a table bug must not lose the run
                body = f"(table of {name} could not be rendered: {type(exc).__name__}: {exc})"
        pat = re.compile(rf"(<!-- BEGIN {name} -->\n).*?(<!-- END {name} -->)", re.S)
        if pat.search(text):
            text = pat.sub(lambda m: m.group(1) + body + "\n" + m.group(2), text)
        else:
            text += f"\n<!-- BEGIN {name} -->\n{body}\n<!-- END {name} -->\n"
    m = results["machine"]
    summary = (f"Last run: `{results['command']}` on {results['started']}: {m['nproc']} × {m['cpu_model']}, "
               f"GL {results.get('gl', {}).get('renderer')}, Mitsuba {results.get('mitsuba', {}).get('mitsuba')} "
               f"`{results.get('mitsuba', {}).get('variant')}`, load average {results['load_start'][0]} at start, "
               f"{results['load_end'][0]} at end, {results['wall_s']:.0f} s in all; results file `{results['out']}`.")
    pat = re.compile(r"(<!-- BEGIN run -->\n).*?(<!-- END run -->)", re.S)
    text = pat.sub(lambda mm: mm.group(1) + summary + "\n" + mm.group(2), text) if pat.search(text) else text + \
        f"\n<!-- BEGIN run -->\n{summary}\n<!-- END run -->\n"
    doc.write_text(text)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--only", default=",".join(PARTS), help="comma-separated parts")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--out", type=Path)
    ap.add_argument("--no-docs", action="store_true", help="do not rewrite docs/benchmarks.md")
    ap.add_argument("--no-rerun-noisy", action="store_true")
    ap.add_argument("--render-only", type=Path, help="rewrite the doc's tables from an existing results file")
    args = ap.parse_args(argv)
    if args.render_only:
        rewrite_doc(json.loads(args.render_only.read_text()))
        return 0
    parts = [p.strip() for p in args.only.split(",") if p.strip()]
    bad = [p for p in parts if p not in PARTS]
    if bad:
        ap.error(f"unknown part(s) {bad}; choose from {PARTS}")
    stamp = datetime.now(timezone.utc).strftime("%Y-%m-%dT%H%M%SZ")
    out = args.out or common.BENCH / "results" / f"{stamp}{'-quick' if args.quick else ''}.json"
    env = dict(os.environ)
    results = {
        "command": " ".join([".venv/bin/python", "benchmarks/run.py"] + (argv if argv is not None else sys.argv[1:])),
        "started": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "load_start": [round(x, 2) for x in common.loadavg()],
        "machine": common.machine(),
        "versions": common.versions(("scikit-image",)),
        "parts": {},
        "reruns": {},
    }
    try:
        results["gl"] = common.gl_info()
        results["machine"]["gl_renderer"] = results["gl"]["renderer"]
    except Exception as exc:  # noqa: BLE001
        results["gl"] = {"error": str(exc)}
    try:
        results["mitsuba"] = common.mitsuba_info()
    except Exception as exc:  # noqa: BLE001
        results["mitsuba"] = {"error": str(exc)}
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for name in parts:
            results["parts"][name] = run_part(name, args.quick, args.repeats, tmp, env)
        if not args.no_rerun_noisy:
            noisy = [n for n in parts if "error" not in results["parts"][n] and peak_load(results["parts"][n]) > common.NOISY_LOAD]
            for name in noisy:
                if common.loadavg()[0] >= peak_load(results["parts"][name]):
                    results["reruns"][name] = f"not re-run: load still {common.loadavg()[0]:.2f}"
                    continue
                (tmp / "rerun").mkdir(exist_ok=True)
                again = run_part(name, args.quick, args.repeats, tmp / "rerun", env)
                first = results["parts"][name]
                keep = again if "error" not in again and peak_load(again) < peak_load(first) else first
                results["reruns"][name] = (f"re-run (peak load {peak_load(first):.2f} -> {peak_load(again):.2f}); kept the "
                                           f"{'second' if keep is again else 'first'}")
                results["parts"][name] = keep
    results["load_end"] = [round(x, 2) for x in common.loadavg()]
    results["wall_s"] = time.perf_counter() - t0
    try:
        results["out"] = str(out.resolve().relative_to(common.ROOT))
    except ValueError:
        results["out"] = str(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(results, indent=2) + "\n")
    print(f"[run] wrote {out} ({results['wall_s']:.0f} s)", file=sys.stderr)
    if not args.no_docs:
        rewrite_doc(results)
        print(f"[run] rewrote the tables of {DOC}", file=sys.stderr)
    return 0 if all("error" not in p for p in results["parts"].values()) else 1


if __name__ == "__main__":
    sys.exit(main())
