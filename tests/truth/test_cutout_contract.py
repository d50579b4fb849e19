"""`model.scene.Cutout.opacity_at` (the float64 reference lookup every side follows)
against Mitsuba's own bitmap texture (`mi.load_dict({"type": "bitmap", ...}).eval_1`)
for every wrap and filter mode, with a `to_uv`, and against texels picked by hand; and
the content-hash contract (`hash_with_cutouts`)."""

from __future__ import annotations

import numpy as np
import pytest

from shadowcheck.model.scene import CUTOUT_FILTERS, CUTOUT_WRAPS, Cutout, Mesh, hash_with_cutouts

# Mitsuba evaluates in float32; the reference in float64.
FLOAT32_LOOKUP = 2e-6


def _mitsuba_eval(texture: np.ndarray, uv: np.ndarray, **params) -> np.ndarray:
    from shadowcheck.truth import variant

    mi = variant.mitsuba()
    import drjit as dr

    t = mi.load_dict({"type": "bitmap", "data": mi.TensorXf(texture[..., None]), "raw": True, **params})
    si = dr.zeros(mi.SurfaceInteraction3f, len(uv))
    si.uv = mi.Point2f(uv[:, 0].astype(np.float32), uv[:, 1].astype(np.float32))
    return np.array(t.eval_1(si), np.float64)


@pytest.mark.parametrize("filter_mode", CUTOUT_FILTERS)
@pytest.mark.parametrize("wrap", CUTOUT_WRAPS)
def test_opacity_at_matches_mitsuba_bitmap(filter_mode, wrap):
    rng = np.random.default_rng(7)
    tex = rng.random((5, 7)).astype(np.float32)
    uv = rng.uniform(-1.7, 2.6, size=(4000, 2)).astype(np.float32).astype(np.float64)
    got = Cutout(opacity=tex, wrap=wrap, filter=filter_mode).opacity_at(uv)
    want = _mitsuba_eval(tex, uv, filter_type=filter_mode, wrap_mode=wrap)
    np.testing.assert_allclose(got, want, rtol=0, atol=FLOAT32_LOOKUP)


def test_to_uv_matches_mitsuba_bitmap():
    from shadowcheck.truth import variant

    mi = variant.mitsuba()
    rng = np.random.default_rng(3)
    tex = rng.random((4, 6)).astype(np.float32)
    # scale 3 x 2, then shift: Mitsuba's ScalarTransform3f, applied to the uv before the lookup
    m = np.array([[3.0, 0.0, 0.25], [0.0, 2.0, -0.5], [0.0, 0.0, 1.0]])
    uv = rng.uniform(0, 1, size=(2000, 2)).astype(np.float32).astype(np.float64)
    want = _mitsuba_eval(tex, uv, to_uv=mi.ScalarTransform3f(m))
    got = Cutout(opacity=tex, to_uv=m).opacity_at(uv)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-5)


def test_row_order_and_texel_centres_by_hand():
    # 2 x 3 texture; row 0 is v in [0, 1/2), the first row of the image: no flip
    tex = np.array([[0.0, 1.0, 2.0], [3.0, 4.0, 5.0]], np.float32)
    near = Cutout(opacity=tex, filter="nearest")
    np.testing.assert_array_equal(near.opacity_at([[0.1, 0.1], [0.5, 0.1], [0.9, 0.9], [0.1, 0.6]]), [0, 1, 5, 3])
    lin = Cutout(opacity=tex, filter="bilinear", wrap="clamp")
    # at texel centres the value is the texel's; half-way between two centres the mean
    np.testing.assert_allclose(lin.opacity_at([[0.5 / 3, 0.25], [1.5 / 3, 0.75], [1.0 / 3, 0.25], [0.5 / 3, 0.5]]),
                               [0.0, 4.0, 0.5, 1.5])
    assert Cutout(opacity=0.3).cut_at([[0.2, 0.2]]).tolist() == [True]
    assert Cutout(opacity=0.5).cut_at([[0.2, 0.2]]).tolist() == [False]  # opaque at opacity >= cutoff


def test_hash_includes_cutouts_and_their_uvs():
    v = np.zeros((3, 3), np.float32)
    v[1, 0] = v[2, 1] = 1
    f = np.array([[0, 1, 2]], np.int32)
    uv = np.array([[0, 0], [1, 0], [0, 1]], np.float32)
    plain = Mesh("m", 0, v, f, "ply")
    assert hash_with_cutouts("abc", [plain]) == "abc"  # opaque scenes keep today's hashes
    tex = np.eye(2, dtype=np.float32)
    a = Mesh("m", 0, v, f, "ply", uvs=uv, cutout=Cutout(opacity=tex))
    b = Mesh("m", 0, v, f, "ply", uvs=uv * 2, cutout=Cutout(opacity=tex))
    c = Mesh("m", 0, v, f, "ply", uvs=uv, cutout=Cutout(opacity=tex, cutoff=0.4))
    d = Mesh("m", 0, v, f, "ply", uvs=uv, cutout=Cutout(opacity=1 - tex))
    hashes = {hash_with_cutouts("abc", [m]) for m in (a, b, c, d)}
    assert len(hashes) == 4 and "abc" not in hashes
    assert hash_with_cutouts("abc", [a]) == hash_with_cutouts("abc", [Mesh("m", 0, v, f, "ply", uvs=uv.copy(),
                                                                               cutout=Cutout(opacity=tex.copy()))])
    with pytest.raises(ValueError, match="needs uvs"):
        Mesh("m", 0, v, f, "ply", cutout=Cutout(opacity=tex))
    with pytest.raises(ValueError, match="wrap"):
        Cutout(opacity=tex, wrap="border")
