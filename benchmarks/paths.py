"""Issue 19, speed: frames per second of a whole camera path (truth cached) against single frames.

On scenes/long_view.xml (directional light, 100 shapes), film 256 x 192, a 120-frame path
(a dolly of 3 units with a slow turn; `compare --path`'s composition `pipeline.path.run_path`):

- truth: the first run traces every frame's truth into a fresh reference store (reported,
  not part of the rate);
- path: `run_path` with every truth read from the store: wall seconds of the whole path
  (per frame: the truth read, the raster of the frame, its metrics and record, and the
  technique once more at the fixed flicker points), frames per second;
- single: `run_shadow` of the same frames one by one (truth cached, one GL context shared,
  as a sweep worker runs them): seconds per frame, frames per second.

ratio = path seconds per frame / single seconds per frame (the flicker lookup's extra
pass is what a path frame costs beyond a single frame). Configs: pssm (4 cascades, 2048)
and the same with the snapped sphere fit. Median of the repeats after one warm-up.

    .venv/bin/python benchmarks/paths.py [--quick] [--repeats N] --out FILE.json
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import common  # noqa: E402

PATH_TOML = """frames = {frames}
[[keyframe]]
origin = [0.0, 1.5, 0.0]
target = [0.0, 0.0, -6.0]
up = [0.0, 1.0, 0.0]
[[keyframe]]
origin = [1.5, 1.6, -2.5]
target = [2.5, 0.0, -8.0]
up = [0.0, 1.0, 0.0]
"""


def main(argv=None) -> int:
    p = common.standard_args(__doc__.splitlines()[0])
    p.add_argument("--frames", type=int, default=120)
    p.add_argument("--single-frames", type=int, default=12, help="frames timed one by one")
    args = p.parse_args(argv)
    if args.quick:
        args.frames, args.single_frames = 24, 6
    rec = common.Recorder("paths", argv)

    from shadowcheck.catalogue import ShadowConfig
    from shadowcheck.pipeline.path import run_path
    from shadowcheck.pipeline.path_file import read_path
    from shadowcheck.pipeline.reference_store import ReferenceStore
    from shadowcheck.pipeline.shadow import run_shadow, select
    from shadowcheck.raster.context import gl_context
    from shadowcheck.truth.loader import load_scene

    scene = load_scene(str(common.SCENES / "long_view.xml"))
    view, light = select(scene, 0, 0, 256, 192)
    rows = []
    with tempfile.TemporaryDirectory(prefix="shadowcheck-bench-paths-") as tmp, gl_context() as gl:
        (Path(tmp) / "path.toml").write_text(PATH_TOML.format(frames=args.frames))
        path = read_path(str(Path(tmp) / "path.toml"))
        store = ReferenceStore(str(Path(tmp) / "store"))
        rec["gl_renderer"] = gl.device
        configs = {"pssm 4 x 2048": ShadowConfig(method="pssm", cascades=4, resolution=2048),
                   "pssm 4 x 2048, sphere + snap": ShadowConfig(method="pssm", cascades=4, resolution=2048,
                                                                cascade_fit="sphere", snap_texels=True)}
        t0 = time.perf_counter()
        first = run_path(scene, view, light, configs["pssm 4 x 2048"], path, sensor=0, store=store, gl=gl)
        rec["truth"] = {"frames": args.frames, "seconds": first.record["timing"]["truth_s"],
                        "wall_s": time.perf_counter() - t0}
        views = path.views(scene, view)[: args.single_frames]
        for name, cfg in configs.items():
            holder = {}

            def whole():
                holder["run"] = run_path(scene, view, light, cfg, path, sensor=0, store=store, gl=gl)

            def singles():
                for v in views:
                    run_shadow(scene, v, light, cfg, sensor=0, store=store, gl=gl)

            whole_t = common.measure(whole, repeats=args.repeats)
            single_t = common.measure(singles, repeats=args.repeats)
            assert holder["run"].record["timing"]["truth_cached"]
            per_path = whole_t["median"] / args.frames
            per_single = single_t["median"] / len(views)
            rows.append({"config": name, "frames": args.frames, "path_s": whole_t, "path_fps": 1.0 / per_path,
                         "single_frames": len(views), "single_s": single_t, "single_fps": 1.0 / per_single,
                         "ratio": per_path / per_single,
                         "toggle_rate": holder["run"].record["metrics"]["flicker_toggle_rate"]})
            print(f"{name}: path {args.frames} frames {whole_t['median']:.1f} s ({1 / per_path:.1f} fps), "
                  f"single {1 / per_single:.1f} fps, ratio {per_path / per_single:.2f}, "
                  f"toggle rate {rows[-1]['toggle_rate']:.4g}")
    rec["rows"] = rows
    rec.save(args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
