"""PNG pictures of truth, raster and their errors (numpy + Pillow + matplotlib); for area lights the
visibility images, their signed difference, the truth's regions and the leak / over-darkening overlay."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from shadowcheck.model.buffers import LIT, PENUMBRA, SHADOWED, GBuffer
from shadowcheck.metrics import shadow as sm
from shadowcheck.files import write_atomic

BACKGROUND_RGB = (24, 26, 32)
FALSE_LIGHT_RGB = (255, 140, 0)  # orange: raster lit where the truth is in shadow
FALSE_SHADOW_RGB = (0, 110, 255)  # blue: raster shadowed where the truth is lit
CLASS_RGB = {
    sm.CLASS_ACNE: (230, 0, 230),
    sm.CLASS_PETER_PAN: (0, 200, 80),
    sm.CLASS_ALIAS_SHADOW: FALSE_SHADOW_RGB,
    sm.CLASS_ALIAS_LIGHT: FALSE_LIGHT_RGB,
}
AMBIENT = 0.18


def _lambert(gb: GBuffer, light) -> np.ndarray:
    l = sm.light_vectors(np.nan_to_num(gb.position), light)
    return np.clip(np.sum(gb.normal * l, axis=-1), 0.0, 1.0)


def shaded(gb: GBuffer, visibility: np.ndarray, light) -> np.ndarray:
    """(H, W, 3) uint8: ambient + Lambert * visibility, grey."""
    v = np.nan_to_num(visibility, nan=0.0)
    grey = AMBIENT + (1.0 - AMBIENT) * _lambert(gb, light) * v
    return _compose(gb, grey)


def truth_visibility(state: np.ndarray) -> np.ndarray:
    return np.where(state == LIT, 1.0, 0.0)


def _compose(gb: GBuffer, grey: np.ndarray) -> np.ndarray:
    img = np.empty(gb.shape + (3,), np.uint8)
    img[:] = np.clip(grey * 255.0, 0, 255).astype(np.uint8)[..., None]
    img[~gb.covered] = BACKGROUND_RGB
    return img


def overlay(gb: GBuffer, colours: dict[int, tuple[int, int, int]], codes: np.ndarray, light) -> np.ndarray:
    """Colour-coded pixels over a dim, shadow-free grey rendering."""
    grey = 0.25 + 0.45 * _lambert(gb, light)
    img = _compose(gb, grey)
    for code, rgb in colours.items():
        img[codes == code] = rgb
    return img


def error_overlay(gb: GBuffer, truth_state: np.ndarray, visibility: np.ndarray, mask: np.ndarray, light) -> np.ndarray:
    raster_lit = np.nan_to_num(visibility, nan=0.0) >= 0.5
    codes = np.zeros(gb.shape, np.uint8)
    codes[mask & (truth_state == SHADOWED) & raster_lit] = 1
    codes[mask & (truth_state == LIT) & ~raster_lit] = 2
    return overlay(gb, {1: FALSE_LIGHT_RGB, 2: FALSE_SHADOW_RGB}, codes, light)


def class_overlay(gb: GBuffer, classes: np.ndarray, light) -> np.ndarray:
    return overlay(gb, CLASS_RGB, classes, light)


def save_png(path: Path, rgb: np.ndarray) -> None:
    from PIL import Image

    write_atomic(Path(path), lambda f: Image.fromarray(rgb).save(f, format="PNG"))


def save_heatmap(path: Path, values: np.ndarray, *, label: str, log: bool = True, cmap: str = "inferno",
                 symmetric: float | None = None, bad_rgb=(0.35, 0.35, 0.35),
                 limits: tuple[float, float] | None = None) -> None:
    """A colour-mapped image with a colour bar and units (matplotlib, Agg).

    log: logarithmic colour scale over the finite values (ignored with `symmetric`);
    symmetric: a diverging scale fixed to [-symmetric, symmetric]; limits: a linear scale
    fixed to (vmin, vmax) (so an all-zero image draws as zero, not mid-scale). Non-finite
    pixels (not evaluated) are drawn in `bad_rgb`. Small images are drawn larger.
    """
    import io

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import LogNorm, Normalize

    finite = values[np.isfinite(values)]
    h, w = values.shape
    zoom = max(1.0, 480.0 / w)  # nearest-neighbour enlargement of small images
    fig, ax = plt.subplots(figsize=(w * zoom / 100 + 1.6, h * zoom / 100 + 0.4), dpi=100)
    colours = plt.get_cmap(cmap).with_extremes(bad=bad_rgb)
    if symmetric is not None:
        norm = Normalize(vmin=-symmetric, vmax=symmetric)
    elif limits is not None:
        norm = Normalize(vmin=limits[0], vmax=limits[1])
    elif finite.size and log:
        lo = max(float(finite.min()), 1e-3)
        norm = LogNorm(vmin=lo, vmax=max(float(finite.max()), lo * 1.01))
    else:
        norm = None
    if finite.size or symmetric is not None:
        im = ax.imshow(np.ma.masked_invalid(values), cmap=colours, norm=norm, interpolation="nearest")
        fig.colorbar(im, ax=ax, label=label, fraction=0.046, pad=0.02)
    ax.set_axis_off()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", bbox_inches="tight")
    plt.close(fig)
    write_atomic(Path(path), lambda f: f.write(buf.getvalue()))


# ------------------------------------------------------------------ soft shadows (area lights)
#: Pixels of the emitter itself (the truth evaluates nothing there).
EMITTER_RGB = (255, 226, 150)
#: Covered pixels without a visibility (facing away, outside the proxy's cone, the other side's shape).
NOT_EVALUATED_RGB = (64, 52, 84)
#: The truth's regions (codes of model.buffers: 4 umbra, 5 penumbra, 3 lit).
REGION_RGB = {SHADOWED: (46, 52, 140), PENUMBRA: (235, 150, 30), LIT: (250, 246, 225)}
REGION_NAMES = {SHADOWED: "umbra (no part of the emitter visible)", PENUMBRA: "penumbra (part visible)",
                LIT: "lit (all of the emitter visible)"}
#: Light leak (truth umbra, raster visibility > 0.25) and over-darkening (truth lit, raster < 0.75).
LEAK_RGB = FALSE_LIGHT_RGB
OVER_DARK_RGB = FALSE_SHADOW_RGB
#: The signed visibility difference is drawn on this symmetric range (clipped beyond it).
SOFT_DIFF_RANGE = 0.5
SOFT_DIFF_LABEL = f"raster - truth visibility (+: raster lighter, leaks; clipped at +-{SOFT_DIFF_RANGE:g})"


def visibility_png(gb: GBuffer, visibility: np.ndarray, *, emitter_shape: int | None = None) -> np.ndarray:
    """(H, W, 3) uint8 visibility as grey (white = all of the emitter visible): background in
    BACKGROUND_RGB, the emitter's own pixels in EMITTER_RGB, covered pixels without a
    visibility in NOT_EVALUATED_RGB."""
    v = np.asarray(visibility, np.float64)
    grey = np.clip(np.nan_to_num(v, nan=0.0) * 255.0 + 0.5, 0, 255).astype(np.uint8)
    img = np.repeat(grey[..., None], 3, axis=-1)
    img[gb.covered & ~np.isfinite(v)] = NOT_EVALUATED_RGB
    if emitter_shape is not None:
        img[gb.shape_id == emitter_shape] = EMITTER_RGB
    img[~gb.covered] = BACKGROUND_RGB
    return img


def region_overlay(gb: GBuffer, regions: np.ndarray, light) -> np.ndarray:
    """The truth's umbra / penumbra / lit regions on the evaluated pixels (`soft_metrics`'
    'regions' image), over the dim grey rendering of `overlay`."""
    return overlay(gb, REGION_RGB, regions, light)


def soft_error_overlay(gb: GBuffer, leak: np.ndarray, over_dark: np.ndarray, light) -> np.ndarray:
    """Light leaks (orange) and over-darkened pixels (blue) over the dim grey rendering."""
    codes = np.zeros(gb.shape, np.uint8)
    codes[leak] = 1
    codes[over_dark] = 2
    return overlay(gb, {1: LEAK_RGB, 2: OVER_DARK_RGB}, codes, light)


def draw_soft_images(out_dir: Path, truth_gb: GBuffer, truth, raster, pixel_images: dict, *, light,
                     emitter_shape: int | None = None) -> list[Path]:
    """The PNGs of an area-light run in out_dir: truth.png and raster.png (shaded as a hard
    run's, ambient + Lambert from the proxy x visibility), truth_visibility.png and
    raster_visibility.png (visibility alone, same grey scale: the flip / slide pair),
    visibility_diff.png (signed, colour bar),
    regions.png (the truth's umbra / penumbra / lit) and soft_errors.png (leaks and
    over-darkening). light: the light the overlays are shaded by (the proxy)."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []

    def png(name, rgb):
        save_png(out_dir / name, rgb)
        written.append(out_dir / name)

    png("truth.png", shaded(truth_gb, truth.visibility, light))
    png("raster.png", shaded(raster.gbuffer, raster.visibility, light))
    png("truth_visibility.png", visibility_png(truth_gb, truth.visibility, emitter_shape=emitter_shape))
    png("raster_visibility.png", visibility_png(raster.gbuffer, raster.visibility, emitter_shape=emitter_shape))
    save_heatmap(out_dir / "visibility_diff.png", pixel_images["diff"], label=SOFT_DIFF_LABEL, cmap="RdBu_r",
                 symmetric=SOFT_DIFF_RANGE)
    written.append(out_dir / "visibility_diff.png")
    png("regions.png", region_overlay(truth_gb, pixel_images["regions"], light))
    png("soft_errors.png", soft_error_overlay(truth_gb, pixel_images["leak"], pixel_images["over_dark"], light))
    return written
