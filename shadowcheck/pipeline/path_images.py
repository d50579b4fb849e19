"""The images of a camera path (`compare --path ... --out DIR`): a flip-book of truth,
raster and error side by side across the frames (one animated PNG), and on the
reference frame the flicker heat maps (toggles per point, temporal std)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from shadowcheck.metrics.shadow import evaluation_mask
from shadowcheck.pipeline import images

#: Milliseconds per frame of the flip-book.
FLIPBOOK_FRAME_MS = 125


def flipbook_frame(light, truth_gb, truth_light, raster) -> np.ndarray:
    """One frame of the flip-book: truth | raster | error, (H, 3 W, 3) uint8."""
    mask = evaluation_mask(truth_gb, truth_light, raster)
    return np.concatenate([
        images.shaded(truth_gb, images.truth_visibility(truth_light.state), light),
        images.shaded(raster.gbuffer, raster.visibility, light),
        images.error_overlay(truth_gb, truth_light.state, raster.visibility, mask, light),
    ], axis=1)


def save_flipbook(path: Path, frames: list[np.ndarray]) -> None:
    """An animated PNG (APNG, looping) of (H, W, 3) uint8 frames, written atomically."""
    import io

    from PIL import Image

    from shadowcheck.files import write_atomic

    pictures = [Image.fromarray(np.ascontiguousarray(f)) for f in frames]
    buf = io.BytesIO()
    pictures[0].save(buf, format="PNG", save_all=len(pictures) > 1, append_images=pictures[1:],
                     duration=FLIPBOOK_FRAME_MS, loop=0)
    data = buf.getvalue()
    write_atomic(Path(path), lambda f: f.write(data))


def draw_path_images(out_dir, run) -> list[Path]:
    """flipbook.png (every kept frame), flicker_toggles.png and flicker_std.png (the
    reference frame's points; grey: not a flicker point) in out_dir."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    if run.frames:
        save_flipbook(out_dir / "flipbook.png", run.frames)
        written.append(out_dir / "flipbook.png")
    toggles = np.where(run.points, run.point_images["toggles"], np.nan)
    # fixed scales from 0: a path without flicker draws black, not mid-scale
    top = max(1.0, float(np.nanmax(toggles)) if np.isfinite(toggles).any() else 1.0)
    images.save_heatmap(out_dir / "flicker_toggles.png", toggles, log=False, limits=(0.0, top),
                        label="lit <-> shadowed toggles over the path, per fixed point")
    images.save_heatmap(out_dir / "flicker_std.png", run.point_images["temporal_std"], log=False, limits=(0.0, 0.5),
                        label="temporal std of the visibility, per fixed point (0 .. 0.5)")
    return written + [out_dir / "flicker_toggles.png", out_dir / "flicker_std.png"]
