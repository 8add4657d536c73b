"""Pseudo-arclength continuation of a boundary in the (parameter, slope) plane
(exuwalker.analysis.arclength) on boundary functions with known curves: every traced point lies
on the curve to the slope tolerance, the trace lands on the known slope at the next
parameter value, follows a curve that turns back in p (and says so), and finds a constraint
boundary at the edge of the admissible gaits (no boundary value beyond it)."""
import math

import numpy as np
import pytest

from exuwalker.analysis.arclength import ArcPoint, trace_arc

TOL = 0.01     # deg


def _counted(f):
    calls = []

    def boundary(p, s, warm):
        calls.append((p, s))
        v = f(p, s)
        return None if v is None else (v, (p, s))
    return boundary, calls


@pytest.mark.parametrize("curve", [lambda p: -3.0 + 0.5 * p, lambda p: -3.0 + 0.8 * math.sin(2.5 * p)])
def test_points_lie_on_the_curve_and_the_trace_lands_on_the_next_value(curve):
    """A stability-type boundary (B = max|lambda| - 1 like: negative on the stable side,
    here above the curve) from p = 0 to p = 1."""
    boundary, calls = _counted(lambda p, s: 0.3 * (curve(p) - s))
    tr = trace_arc(boundary, ArcPoint(0.0, curve(0.0)), (1.0, curve(1.0)), dB_ds=-0.3, tol=TOL)
    assert tr.end == "reached", tr.reason
    assert abs(tr.landing - curve(1.0)) < TOL
    for pt in tr.points:
        assert abs(pt.slope - curve(pt.p)) < TOL, (pt.p, pt.slope)
    assert len(tr.points) >= 3                    # it traced between the values
    assert tr.evals <= 3 * len(tr.points)         # a few solves per point (measured: 27 for 11 on the sine)


def test_a_curve_that_turns_back_in_p_is_followed_to_its_turning_point():
    """An ellipse (p - 0.5)^2 / 0.25 + (s + 3)^2 = 1 traced from its top (0.5, -2) toward
    p = 1.5: the curve turns at p = 1 (s = -3) before reaching it."""
    B = lambda p, s: (p - 0.5) ** 2 / 0.25 + (s + 3.0) ** 2 - 1.0
    boundary, calls = _counted(B)
    tr = trace_arc(boundary, ArcPoint(0.5, -2.0), (1.5, -2.5), dB_ds=2.0, tol=TOL, n_sub=4, max_points=30)
    assert tr.end == "turned", (tr.end, tr.reason)
    assert tr.points[-1].p > 0.9
    for pt in tr.points:
        r = math.hypot((pt.p - 0.5) / 0.5, pt.slope + 3.0)
        assert abs(r - 1.0) < 2 * TOL, (pt.p, pt.slope, r)


def test_a_constraint_boundary_is_found_at_the_edge_of_the_gaits():
    """A constraint-type boundary: the monitor (positive inside, zero on the curve) exists
    only on the admissible side; beyond it there is no gait (None). The trace stays on the
    curve from inside and never reports a point beyond it."""
    curve = lambda p: -1.5 + 0.3 * p * p
    B = lambda p, s: (s - curve(p)) * 0.02 if s >= curve(p) else None      # inside: s above the curve
    boundary, calls = _counted(B)
    tr = trace_arc(boundary, ArcPoint(0.0, curve(0.0)), (1.0, curve(1.0)), dB_ds=0.02, tol=TOL, inside=1.0)
    assert tr.end == "reached", tr.reason
    assert abs(tr.landing - curve(1.0)) < TOL
    for pt in tr.points:
        assert -TOL < pt.slope - curve(pt.p) < TOL


def test_no_gait_anywhere_near_the_predictor_is_lost_with_a_reason():
    boundary, _ = _counted(lambda p, s: None if p > 0.2 else 0.3 * (-3.0 - s))
    tr = trace_arc(boundary, ArcPoint(0.0, -3.0), (1.0, -3.0), dB_ds=-0.3, tol=TOL)
    assert tr.end == "lost" and tr.reason
    assert all(pt.p <= 0.2 for pt in tr.points)


def _end(slope, kind, x=(0.0,) * 8):
    return dict(slope=slope, type=kind, bracket=[slope + 0.005, slope - 0.005], x_inside=list(x))


def _win(lo, hi, lo_type="period_doubling", hi_type="scuffing"):
    return dict(lo=_end(lo, lo_type), hi=_end(hi, hi_type))


def test_arc_segments_pair_neighbouring_ends_of_one_traceable_type():
    """Pieces between neighbouring values of a region, per side, only where both ends have
    the same traceable type (not slope_range, not a type change) and a gait to start from."""
    from exuwalker.study.boundary_documents import arc_segments
    per_value = [[_win(-3.3, -1.4)], [_win(-3.1, -1.3)], [_win(-2.9, -1.2, hi_type="slope_range")], None]
    segs = arc_segments([1.0, 2.0, 3.0, 4.0], per_value, slack=1.0)
    got = sorted((s_["side"], s_["type"], tuple(s_["p"])) for s_ in segs)
    assert got == [("hi", "scuffing", (1.0, 2.0)), ("lo", "period_doubling", (1.0, 2.0)),
                   ("lo", "period_doubling", (2.0, 3.0))]


def test_only_agreeing_pieces_add_points_to_the_drawn_curves():
    """A piece that reached the next value within 2 tol adds its interior points to the
    curve's path and the region's side; one that landed 0.05 deg off (or was lost) adds none."""
    from exuwalker.study.boundary_documents import _apply_arcs, assemble
    per_value = [[_win(-3.3, -1.4)], [_win(-3.1, -1.3)], [_win(-2.9, -1.2)]]
    traced = assemble([1.0, 2.0, 3.0], per_value, slack=1.0)
    good = dict(region=0, side="lo", type="period_doubling", p=[1.0, 2.0], end="reached", landing_error=0.004,
                points=[[1.0, -3.3], [1.5, -3.22], [2.0, -3.104]])
    off = dict(good, p=[2.0, 3.0], landing_error=0.05, points=[[2.0, -3.1], [2.5, -2.95], [3.0, -2.95]])
    checks = _apply_arcs(traced, [good, off], tol=0.01)
    assert [c["agrees"] for c in checks] == [True, False]
    reg = traced["regions"][0]
    assert reg["lo_path"] == [[1.0, -3.3], [1.5, -3.22], [2.0, -3.1], [3.0, -2.9]]
    assert reg["hi_path"] == [[1.0, -1.4], [2.0, -1.3], [3.0, -1.2]]
    pd = next(c for c in traced["curves"] if c["type"] == "period_doubling")
    assert pd["path"] == reg["lo_path"] and len(pd["points"]) == 3


def test_a_landing_predictor_far_beyond_a_constraint_still_lands():
    """A strongly bent constraint curve: the secant predictor of the landing lies ~1 deg
    beyond it, where no gait exists; the corrector's inward search needs 7 evaluations there
    (no gait: cheap, the step map fails in its first step) before it finds gaits, and those
    do not count against its budget of solves with a gait (before they did: lost)."""
    curve = lambda p: -1.5 + 2.0 * p * p
    B = lambda p, s: (s - curve(p)) * 0.02 if s >= curve(p) else None
    boundary, calls = _counted(B)
    tr = trace_arc(boundary, ArcPoint(0.0, curve(0.0)), (1.0, curve(1.0)), dB_ds=0.02, tol=TOL, inside=1.0)
    assert tr.end == "reached", tr.reason
    assert abs(tr.landing - curve(1.0)) < TOL
    at_landing = [(p, s) for p, s in calls if p == 1.0]
    assert sum(B(p, s) is None for p, s in at_landing) > 6       # more than the old budget was spent without gaits
    for pt in tr.points:
        assert -TOL < pt.slope - curve(pt.p) < TOL


def test_confirm_ends_the_trace_where_the_constraint_stops_bounding_stable_gaits():
    """``confirm``: a constraint curve whose gaits are unstable beyond p = 0.6 (there the
    monitor still has a zero, but it no longer bounds stable gaits): the trace ends before
    the first point that fails the check, and says why."""
    curve = lambda p: -1.5 + 0.3 * p
    boundary, _ = _counted(lambda p, s: (s - curve(p)) * 0.02 if s >= curve(p) else None)
    checked = []

    def confirm(pt):
        checked.append(pt.p)
        return "unstable there" if pt.p > 0.6 else ""
    tr = trace_arc(boundary, ArcPoint(0.0, curve(0.0)), (1.0, curve(1.0)), dB_ds=0.02, tol=TOL, inside=1.0,
                   n_sub=5, confirm=confirm)
    assert tr.end == "lost" and tr.reason == "unstable there"
    assert all(pt.p <= 0.6 for pt in tr.points) and len(tr.points) >= 3
    assert max(checked) > 0.6


@pytest.mark.parametrize("bend, near", [(0.5, 0.2), (1.0, 0.4)])
def test_no_point_is_taken_at_an_edge_where_newton_failed_from_afar(bend, near):
    """A constraint curve whose gaits within ``near`` deg of it are found only from a warm
    start within 0.2 (Newton from afar fails there, as the walker's does near a grazing swing
    foot): the solves from the previous curve point fail short of the curve. The corrector
    once took the edge of those failures for the curve (points and a landing 0.2-0.4 deg off,
    their monitor far from zero); every point it takes now lies on the curve, whether the trace
    reaches the next value or is lost on the way."""
    curve = lambda p: -1.5 + bend * p * p

    def boundary(p, s, warm):
        if s < curve(p):
            return None
        if s - curve(p) < near and warm is not None and math.hypot(p - warm[0], s - warm[1]) > 0.2:
            return None
        return 0.02 * (s - curve(p)), (p, s)
    tr = trace_arc(boundary, ArcPoint(0.0, curve(0.0), warm=(0.0, curve(0.0))), (1.0, curve(1.0)), dB_ds=0.02,
                   tol=TOL, inside=1.0)
    for pt in tr.points:
        assert -TOL < pt.slope - curve(pt.p) < TOL, (pt.p, pt.slope, curve(pt.p))
    if tr.end == "reached":
        assert abs(tr.landing - curve(1.0)) < TOL


def test_a_constraint_curves_landing_on_the_located_end_is_that_end():
    """The stability check of a scuffing curve's points (boundary_tasks._arc's confirm) is not solved
    again where the point is the end located at the target value: at that value, within the
    location tolerance of that end, of the curve's type, with a stable inside gait."""
    from exuwalker.study.boundary_tasks import landing_at_located_end
    end = dict(slope=-1.3285, type="scuffing", lam_inside=0.62)
    chord = (3.0, 3.1)
    assert landing_at_located_end(3.1, -1.3301, chord, end, "scuffing", 0.01)
    assert not landing_at_located_end(3.05, -1.3301, chord, end, "scuffing", 0.01)      # between the values
    assert not landing_at_located_end(3.1, -1.35, chord, end, "scuffing", 0.01)         # beside the end
    assert not landing_at_located_end(3.1, -1.3301, chord, end, "period_doubling", 0.01)
    assert not landing_at_located_end(3.1, -1.3301, chord, dict(end, lam_inside=None), "scuffing", 0.01)
