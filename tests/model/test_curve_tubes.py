"""Curve tubes (model/tessellate.py `curve_tubes`) against closed forms: a straight B-spline
tube is a prism of known cross-section and length with flat ends, a linear curve is spheres
joined by cones tangent to them, and every tube is closed and wound outward."""

from collections import Counter

import numpy as np
import pytest

from shadowcheck.model.tessellate import BSPLINE_SAMPLES, CURVE_SIDES, curve_tubes

#: float64 geometry built from closed forms: agreement to rounding.
TOL = 1e-9


def _edges_balanced(faces) -> bool:
    """Every directed edge appears once and its reverse once: a closed, consistently wound surface."""
    e = Counter(map(tuple, np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])))
    return all(n == 1 and e.get((b, a)) == 1 for (a, b), n in e.items())


def _volume(v, f) -> float:
    return float(np.einsum("ij,ij->i", v[f[:, 0]], np.cross(v[f[:, 1]], v[f[:, 2]])).sum() / 6.0)


def test_straight_bspline_is_a_closed_prism_between_its_end_points():
    # collinear control points 1 apart along x, constant radius: the uniform cubic B-spline runs
    # from (p0 + 4 p1 + p2) / 6 = p1 to p_{n-2} at unit speed; the tube is a prism of the regular
    # CURVE_SIDES-gon inscribed in the circle of radius r, of that length, with flat ends
    r, n = 0.25, 6
    cp = np.array([[k, 2.0, -1.0, r] for k in range(n)], float)
    v, f = curve_tubes("bsplinecurve", cp, np.arange(n - 3))
    assert _edges_balanced(f)
    np.testing.assert_allclose([v[:, 0].min(), v[:, 0].max()], [1.0, n - 2.0], atol=TOL)
    side = v[(v[:, 0] > 1.0 + TOL) & (v[:, 0] < n - 2.0 - TOL)]
    np.testing.assert_allclose(np.hypot(side[:, 1] - 2.0, side[:, 2] + 1.0), r, atol=TOL)
    polygon = 0.5 * CURVE_SIDES * r * r * np.sin(2 * np.pi / CURVE_SIDES)
    assert _volume(v, f) == pytest.approx(polygon * (n - 3.0), rel=1e-9)  # > 0: outward
    # 2 * sides per ring gap, BSPLINE_SAMPLES gaps per segment, one fan of `sides` per end
    assert len(f) == 2 * CURVE_SIDES * BSPLINE_SAMPLES * (n - 3) + 2 * CURVE_SIDES


def test_bspline_follows_the_cubic_not_its_control_polygon():
    # a zig-zag control polygon: the curve passes (p_{i-1} + 4 p_i + p_{i+1}) / 6 at the joints,
    # well inside the polygon's corners (y = +-1 there, +-1/3 on the curve)
    r = 0.05
    cp = np.array([[k, (-1.0) ** k, 0.0, r] for k in range(6)], float)
    v, f = curve_tubes("bsplinecurve", cp, np.arange(3))
    assert _edges_balanced(f)
    assert np.abs(v[:, 1]).max() == pytest.approx(1 / 3 + r, abs=0.01)


def test_linear_curve_is_spheres_and_tangent_cones():
    # two control points of different radii: spheres at both ends, and a cone whose rings lie
    # on the two spheres where the cone's generators touch them (generator _|_ radius there)
    p0, p1, r0, r1 = np.array([0.0, 0.0, 0.0]), np.array([2.0, 0.0, 0.0]), 0.5, 0.2
    cp = np.array([[*p0, r0], [*p1, r1]])
    v, f = curve_tubes("linearcurve", cp, np.array([0]))
    np.testing.assert_allclose([v[:, 0].min(), v[:, 0].max()], [-r0, 2.0 + r1], atol=TOL)
    cone = v[-2 * CURVE_SIDES:]  # the segment's two rings come after the spheres
    q0, q1 = cone[:CURVE_SIDES], cone[CURVE_SIDES:]
    np.testing.assert_allclose(np.linalg.norm(q0 - p0, axis=1), r0, atol=TOL)
    np.testing.assert_allclose(np.linalg.norm(q1 - p1, axis=1), r1, atol=TOL)
    np.testing.assert_allclose(np.einsum("ij,ij->i", q1 - q0, q0 - p0), 0.0, atol=TOL)
    np.testing.assert_allclose(np.einsum("ij,ij->i", q1 - q0, q1 - p1), 0.0, atol=TOL)


def test_curves_split_where_segment_indices_jump():
    # two linear curves of 2 points each (segment starts 0 and 2): 4 spheres, 2 cones, no cone
    # between points 1 and 2
    cp = np.array([[0, 0, 0, 0.1], [1, 0, 0, 0.1], [0, 5, 0, 0.1], [1, 5, 0, 0.1]], float)
    v, f = curve_tubes("linearcurve", cp, np.array([0, 2]))
    assert v[:, 1].max() == pytest.approx(5.1, abs=TOL)
    between = v[(v[:, 1] > 0.2) & (v[:, 1] < 4.8)]
    assert len(between) == 0


def test_out_of_range_segments_are_refused():
    with pytest.raises(ValueError):
        curve_tubes("bsplinecurve", np.zeros((4, 4)), np.array([1]))
