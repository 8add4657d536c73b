"""Foot curves: the smooth point-set foot reproduces an exact arc; rolling geometry."""
import math

import numpy as np
import pytest

from exuwalker.walker.feet import ArcChainFoot, ArcFoot, PointsFoot, FootError

from conftest import wavy_sole_points


def arc_points(r=0.11, c=(0.032, -0.165), a0=-0.5, a1=0.6, n=15):
    a = np.linspace(a0, a1, n)
    return np.column_stack([c[0] + r * np.sin(a), c[1] - r * np.cos(a)])


def test_points_foot_matches_arc():
    arc = ArcFoot(0.11, (0.032, -0.165), -0.5, 0.6)
    pts = PointsFoot(arc_points())
    for phi in np.linspace(-0.45, 0.35, 41):
        pa, pp = arc.contact(phi), pts.contact(phi)
        assert np.allclose(pa[:2], pp[:2], atol=2e-6)      # spline through 15 points of an arc
        assert pa[2] == pytest.approx(pp[2], abs=2e-6)      # rolled arc length


def test_arc_length_is_consistent_with_contact_point():
    """dS/da = |dp/da|: rolling without slip needs S to be the true arc length."""
    f = PointsFoot(arc_points(n=25))
    phis = np.linspace(-0.4, 0.3, 400)
    P = np.array([f.contact(p) for p in phis])
    ds = np.hypot(*np.diff(P[:, :2], axis=0).T)
    assert np.allclose(np.abs(np.diff(P[:, 2])), ds, rtol=1e-4)


def test_contact_is_c1_in_angle():
    """Contact point and its derivative continuous across spline knots (C2 curve)."""
    f = PointsFoot(arc_points(n=9))
    phis = np.linspace(-0.4, 0.3, 20001)
    P = np.array([f.contact(p)[:2] for p in phis])
    d1 = np.diff(P, axis=0) / np.diff(phis)[:, None]
    assert np.max(np.abs(np.diff(d1, axis=0))) < 1e-4      # no jumps in dp/dphi


def test_clamped_outside_the_sole_pivots_about_the_end():
    f = ArcFoot(0.1, (0.0, -0.2), -0.3, 0.3)
    toe = f.contact(-math.pi / 2 + (-math.pi / 2 + 0.3) * 0 - 0.3)    # beyond the toe
    assert toe == f.contact(-1.0)


def test_reversed_order_accepted_and_nonconvex_rejected():
    P = arc_points()
    assert PointsFoot(P[::-1]).contact(0.0) == pytest.approx(PointsFoot(P).contact(0.0))
    bad = P.copy()
    bad[7, 1] += 0.02
    with pytest.raises(FootError, match="not convex"):
        PointsFoot(bad)


# --------------------------------------------------------------------------- arc chains
def test_arc_chain_of_a_circle_is_the_circle():
    arc = ArcFoot(0.11, (0.032, -0.165), -0.5, 0.6)
    ch = ArcChainFoot.fit(arc, 7)
    assert np.allclose(ch.radii, 0.11, rtol=1e-12)
    assert np.allclose(ch.centers, [0.032, -0.165], atol=1e-14)
    assert ch.deviation(arc) < 1e-14


def test_arc_chain_is_tangent_continuous_and_rolls_its_arc_length():
    """Across every bound the contact point is continuous (no jump in the rolled position) and
    S grows by |dp| (the chain's own arc length: no slip)."""
    ch = ArcChainFoot.fit(PointsFoot(wavy_sole_points()), 9)
    for b in ch.bounds[1:-1]:
        lo, hi = ch.contact(-math.pi / 2 - (b - 1e-9)), ch.contact(-math.pi / 2 - (b + 1e-9))
        assert math.hypot(lo[0] - hi[0], lo[1] - hi[1]) < 1e-9
        assert hi[2] - lo[2] == pytest.approx(0.0, abs=1e-9)
    phis = np.linspace(-0.4, 0.3, 2001)
    P = np.array([ch.contact(p) for p in phis])
    ds = np.hypot(*np.diff(P[:, :2], axis=0).T)
    assert np.allclose(np.abs(np.diff(P[:, 2])), ds, rtol=1e-5)


def test_arc_chain_fit_converges_to_the_sole():
    """Fit error (largest contact-point distance) falls at least ~n^-1.5 with the number of
    arcs (measured 3.1e-4, 7.9e-5, 2.4e-5, 6.6e-6 m for 4, 8, 16, 32 arcs on this sole)."""
    sole = PointsFoot(wavy_sole_points())
    d = [ArcChainFoot.fit(sole, n).deviation(sole) for n in (4, 8, 16, 32)]
    assert all(a / b > 2.8 for a, b in zip(d, d[1:])), d
    assert d[-1] < 2e-5
