"""Tracing the stability windows of one parameter value along the slope.

Steps 1-6 of :mod:`exuwalker.analysis.boundaries`: :func:`trace_value` finds the stable runs
among the coarse gaits, the narrow windows and gaps, and locates and types every end
(:class:`End`, :class:`Window`). Pure logic on an ``evaluate(slope, warm, full)`` callback.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Optional

import numpy as np


from .boundaries import Evaluate, Point, STABILITY_TYPES, _OutsideStable, _constraint_end, _golden_extremum, _type_without_monitors, _vertex, locate, monitor_zeros


@dataclass
class End:
    """One end of a stable window.

    Attributes
    ----------
    slope : float
        The located slope [deg]: the middle of the final bracket; at a constraint end typed
        by its monitor, ``monitor_zero`` instead (clipped to the bracket; where the stable end
        already touches the constraint, the zero before it, inside the window); across a band
        past a period doubling where Newton fails, the zero of ``max|lambda| - 1`` on the
        secant of the bracket's ends.
    type : str
        The boundary type (:data:`~exuwalker.analysis.boundaries.BOUNDARY_TYPES` or a failure
        code of the step map).
    bracket : list of float
        ``[inside, outside]`` slopes [deg].
    lam_inside, lam_outside : float
        Max ``|lambda|`` at the bracket's ends.
    error_deg : float or None
        The estimated integration error of the slope [deg] (stability types, from the
        multiplier's error estimate; None where not estimable).
    multiplier_error : float or None
        The estimated error of the stable end's leading multiplier (stability types, and
        constraint ends whose stable end has max ``|lambda|`` > 0.9; None where not
        estimated).
    period_two : str or None
        Past a period doubling: the stability of the period-two gait found there, or "none".
    x_inside : list of float or None
        The fixed point at the stable end (seeds of the neighbouring values) [rad, rad/s].
    monitors_inside : dict or None
        Its constraint monitors (``clearance`` [m], ``knee_margin`` [rad]).
    monitor_zero : float or None
        At a constraint end typed by its monitor, the monitor's secant zero [deg].
    jacobian_inside : list of list of float or None
        The step map's Jacobian at the stable end as nested lists (Newton's warm start at the
        neighbouring values).
    """
    slope: float
    type: str
    bracket: list
    lam_inside: float = float("nan")
    lam_outside: float = float("nan")
    error_deg: Optional[float] = None
    multiplier_error: Optional[float] = None
    period_two: Optional[str] = None
    x_inside: Optional[list] = None
    monitors_inside: Optional[dict] = None
    monitor_zero: Optional[float] = None
    jacobian_inside: Optional[list] = None

    def to_dict(self):
        """The end as plain values.

        Returns
        -------
        dict
            Its attributes by name, non-finite floats as None.
        """
        return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in self.__dict__.items()}


def window_uncertain(w: dict) -> bool:
    """Whether a window may not exist.

    It may not where it is no wider than its ends' half brackets and estimated slope errors
    together (seen once: a 0.008 deg window between two period doublings, from a
    finite-difference Jacobian spoilt by a kneecap sitting on its cap angle, ``|lambda|`` 0.84
    with an estimated error of 1.4 between neighbours at 1.5). A window reaching the end of
    the studied slopes (``slope_range``) is never uncertain.

    Parameters
    ----------
    w : dict
        A window as :meth:`Window.to_dict` writes it (``lo``, ``hi``: :meth:`End.to_dict`).

    Returns
    -------
    bool
        True where the window may not exist.
    """
    lo, hi = w["lo"], w["hi"]
    if "slope_range" in (lo["type"], hi["type"]):
        return False
    err = sum(abs(e["bracket"][1] - e["bracket"][0]) / 2 + (e.get("error_deg") or 0.0) for e in (lo, hi))
    return abs(hi["slope"] - lo["slope"]) <= err


@dataclass
class Window:
    """A stable window between its two located ends.

    Attributes
    ----------
    lo, hi : End
        The ends at the lower and the upper slope [deg].
    """
    lo: End
    hi: End

    def to_dict(self):
        """The window as plain values.

        Returns
        -------
        dict
            ``lo``, ``hi`` (:meth:`End.to_dict`) and ``uncertain`` (:func:`window_uncertain`).
        """
        d = {"lo": self.lo.to_dict(), "hi": self.hi.to_dict()}
        d["uncertain"] = window_uncertain(d)
        return d


@dataclass
class ValueTrace:
    """The stable windows at one parameter value and every point solved on the way.

    Attributes
    ----------
    windows : list of Window
        The stable windows, by slope.
    points : list of Point
        Every point solved beyond the coarse ones (narrow windows, location, searches).
    notes : list of str
        What the searches found, in words.
    """
    windows: list = field(default_factory=list)
    points: list = field(default_factory=list)
    notes: list = field(default_factory=list)


def _runs(points):
    """Maximal runs of stable points [(i_first, i_last)] of a slope-sorted point list."""
    out, start = [], None
    for i, p in enumerate(points):
        if p.stable and start is None:
            start = i
        if not p.stable and start is not None:
            out.append((start, i - 1))
            start = None
    if start is not None:
        out.append((start, len(points) - 1))
    return out


#: an interior maximum of max |lambda| this close to 1 inside a stable run is searched for an
#: unstable gap (module doc, step 5)
PEAK_MARGIN = 0.01
#: how far above both neighbours max |lambda| must be for a peak (the multipliers' noise:
#: finite-difference steps 1e-5 and 3e-6 agree to ~5e-4 on smooth gaits)
PEAK_ABOVE_NOISE = 2e-3


def trace_value(coarse: list[Point], evaluate: Evaluate, tol: float, dip_margin: float = 0.05,
                estimate: Optional[Callable] = None, period_two: Optional[Callable] = None,
                done: Optional[dict] = None, peak_margin: float = PEAK_MARGIN) -> ValueTrace:
    """The stable windows at one parameter value from its coarse points.

    Narrow windows in the dips of max ``|lambda|``, then every window end located to ``tol``
    and typed, then the narrow unstable gaps and the slivers at a branch's end (steps 2-6 of
    :mod:`exuwalker.analysis.boundaries`), the windows traced again after each find.

    Parameters
    ----------
    coarse : list of Point
        The coarse points (any order).
    evaluate : callable
        ``evaluate(slope_deg, warm, full, source, behind=None) -> Point`` (see
        :func:`~exuwalker.analysis.boundaries.locate`).
    tol : float
        The location accuracy of each end [deg].
    dip_margin : float, optional
        A dip of max ``|lambda|`` among unstable gaits (at the point or the vertex of its
        parabola) below ``1 + dip_margin`` is searched for a narrow window.
    estimate : callable, optional
        ``estimate(point) -> error_estimate dict``: the integration error of the final stable
        end.
    period_two : callable, optional
        ``period_two(point) -> str``: the stability of a period-two gait past a period
        doubling ("stable", "unstable", "uncertain", "none").
    done : dict, optional
        The ends located by earlier calls on the same value's points, by the slopes of their
        coarse bracket (reused; updated).
    peak_margin : float, optional
        See step 5 of the module doc of :mod:`exuwalker.analysis.boundaries`.

    Returns
    -------
    ValueTrace
        The windows, the points solved and the notes.
    """
    out = ValueTrace()
    pts = _one_per_slope(coarse)
    # 2. narrow windows: interior minima of max |lambda| on runs of unstable gaits
    extra = []
    for i in range(1, len(pts) - 1):
        l, m, r = pts[i - 1], pts[i], pts[i + 1]
        if all(p.cls == "unstable" for p in (l, m, r)) and m.lam <= l.lam and m.lam <= r.lam \
                and min(m.lam, _vertex(l, m, r)) < 1.0 + dip_margin:
            found = _golden_extremum(evaluate, l, m, r)
            extra.extend(found)
            out.notes.append(f"dip of max|lambda| to {m.lam:.3f} at {m.slope:g} deg searched: "
                             + ("stable gait found" if any(p.stable for p in found) else "no stable gait"))
    out.points.extend(extra)
    pts = _one_per_slope(pts + extra)
    # 3.-4. every end of a stable run (again where a coarse point beyond proves stable)
    done = {} if done is None else done
    searched: set = set()
    while True:
        try:
            out.windows = [_window(pts, i0, i1, done, evaluate, tol, out, estimate, period_two)
                           for i0, i1 in _runs(pts)]
        except _OutsideStable as e:
            out.points.extend(e.solved)
            k = next(k for k, p in enumerate(pts) if p.slope == e.point.slope and not p.stable)
            out.notes.append(f"the coarse solve at {pts[k].slope:g} deg found no gait ({pts[k].failure}), "
                             f"but solved from {e.point.warm_distance:.3g} deg inside there is a stable gait: "
                             "the window goes on")
            pts[k] = e.point
            continue
        # 5. narrow unstable gaps (module doc): an interior maximum of max |lambda| among the stable gaits
        # solved (coarse and located) that comes within peak_margin of 1 (or whose parabola
        # does) is searched for a gait that is not stable; if one is found, the windows are
        # traced again through every gait solved (seen: the consistent nominal at c = 0.5
        # N m s/rad, 0.9992 at -1.5 deg between 0.970 and 0.911 0.25 deg either side, and
        # period doubled, up to 1.006, from -1.608 to -1.505 deg)
        found = _peak_search(_one_per_slope(pts + out.points), evaluate, peak_margin, searched, out.notes, 3.0 * tol)
        if not found:
            # 6. stable slivers at a branch's end (module doc)
            found = _branch_end_search(_one_per_slope(pts + [p for p in out.points if not p.presumed]), evaluate,
                                       tol, done, out.notes)
            if not found:
                return out
        out.points.extend(found)
        pts = _one_per_slope(pts + [p for p in out.points if not p.presumed])


def _peak_search(pts, evaluate, margin, searched: set, notes: list, min_gap: float) -> list:
    """The gaits solved by a golden-section search for the maximum of max |lambda| between
    the neighbours of every interior maximum among three consecutive stable gaits with
    multipliers (``pts`` sorted by slope) that comes within ``margin`` of 1 (at the gait or the
    vertex of the parabola through the three), not ``searched`` yet (slopes; updated), until
    one finds a gait that is not stable. Only a peak above the multipliers' noise counts: the
    middle gait PEAK_ABOVE_NOISE above both neighbours, each at least ``min_gap`` [deg] from
    it (near an end, located gaits 0.01 deg apart differ by ~1e-3 from the Jacobians' noise,
    and a search there could split off a sliver on a noisy multiplier)."""
    for i in range(1, len(pts) - 1):
        l, m, r = pts[i - 1], pts[i], pts[i + 1]
        if m.slope in searched or not all(p.stable and not p.presumed and math.isfinite(p.lam) for p in (l, m, r)):
            continue
        if min(m.slope - l.slope, r.slope - m.slope) < min_gap:
            continue
        if m.lam >= max(l.lam, r.lam) + PEAK_ABOVE_NOISE \
                and max(m.lam, _vertex(l, m, r, peak=True)) > 1.0 - margin:
            searched.add(m.slope)
            found = _golden_extremum(evaluate, l, m, r, peak=True)
            gap = any(not p.stable for p in found)
            notes.append(f"peak of max|lambda| to {m.lam:.4f} at {m.slope:g} deg searched: "
                         + ("a gait that is not stable found" if gap else "every gait stable"))
            if gap:
                return found
    return []


#: most solves of one branch-end search (step 6 of the module doc): from a coarse step of
#: 1 deg to the location tolerance 0.01 deg the monitor's secant takes 2-4, bisection 7
BRANCH_END_EVALS = 10
#: where the branch's end lies more than this many location tolerances beyond its last gait
#: with multipliers, the gait midway between them is solved with multipliers too
BRANCH_MID_GAP = 5.0


def _branch_end_search(pts, evaluate, tol, done: dict, notes: list) -> list:
    """Step 6 of the module doc. Beyond each end of a stable run (``pts``: every gait solved
    with multipliers and the failures, sorted by slope), over gaits that are not stable (of
    unknown stability too: near a constraint the perturbed steps cross it; at least one
    unstable), to the first point without a gait: the unstable branch ends in between. Where
    a constraint monitor (clearance, knee margin) of its last two gaits falls to zero in that
    gap, the branch ends at the constraint, and gaits near such an end can be stable again
    where no coarse point lies (seen on the consistent nominal, l_bx = 0.04 m and I_b =
    0.00199: 0.01 and 0.05 deg wide past a Neimark-Sacker band). The end is located by
    :func:`_branch_end`. Returns its points if one of its gaits with multipliers is stable
    and not among ``pts`` (a sliver to trace), else []. Searches are cached in ``done``
    (trace_value's cache of located ends) under ("branch_end", last gait's slope, failure's
    slope)."""
    have = {p.slope for p in pts}
    for i0, i1 in _runs(pts):
        for i_in, d in ((i0, -1), (i1, 1)):
            j = _branch_failure(pts, i_in, d)
            if not 0 <= j < len(pts) or pts[j].cls != "no_gait" \
                    or not any(p.cls == "unstable" for p in pts[min(i_in, j):max(i_in, j) + 1]):
                continue        # (only gaits of unknown stability beyond: a constraint's end)
            last, fail = pts[j - d], pts[j]
            found = _branch_resolve(evaluate, pts, j, d, done, notes)
            if found:
                return found
            key = ("branch_end", last.slope, fail.slope)
            if key not in done:
                if last.gait is None:           # a point restored from a row: no warm start
                    continue
                inner = pts[j - 2 * d] if pts[j - 2 * d].converged else None
                lo, hi = sorted((last.slope, fail.slope))
                if not any(lo < z <= hi for z in monitor_zeros(inner, last)):
                    # no constraint in sight: the failure beyond is not where the branch meets
                    # one (on the first design: Newton from a distant warm start failing at a
                    # coarse slope the unstable branch reaches; bisection took 8 solves to get
                    # there, in 13 of 14 searches, for nothing)
                    continue
                done[key] = found = _branch_end(evaluate, last, fail, tol, inner, d, pts[i_in + d].slope)
                end = max([last.slope] + [p.slope for p in found if p.converged], key=lambda v: v * d)
                full = ", ".join(f"{p.slope:.3f} {p.cls}" for p in found if p.converged and not p.presumed)
                notes.append(f"the branch beyond the window end at {pts[i_in].slope:g} deg ends near {end:.3f} "
                             f"deg; gaits with multipliers there: {full or 'none'}")
            found = done[key]
            if any(p.stable and not p.presumed and p.slope not in have for p in found):
                return found
    return []


def _branch_resolve(evaluate, pts, j: int, d: int, done: dict, notes: list) -> list:
    """The failure ``pts[j]`` ending a branch (direction ``d``) whose last gait ``pts[j - d]``
    is unstable, solved again from that gait where the failure was solved from farther than
    twice the gap between them (a coarse point from its coarse neighbour or the anchor, or a
    locate solve from the window's stable end: Newton from a distant warm start can fail where
    the branch goes on). Seen: the consistent nominal at c = 0.5 N m s/rad, period doubled with
    max|lambda| <= 1.006 from -1.608 to -1.505 deg, then stable to -1.103; the coarse solve at
    -1.5 deg from -2.6 deg met knee collapse, solved from the branch's last gait 0.06-0.09 deg
    away it is stable, 0.9992. And the first design at l_bx = 0.04 m, strongly unstable: past
    the period doubling at -2.045 deg (max|lambda| 1.16 at -2.0025) a locate solve from -2.5
    deg failed at -2.0; from -2.0025 the branch goes on, unstable up to 1.41, to a second
    window -1.654..-1.514 deg before its end. (This re-solve was once spent only on weakly
    unstable branches, max|lambda| < 1.05, for its cost: on the first design it is one solve
    per branch end, 15 of them, and it lost that window.) Returns [the new point] if it has a
    gait, else [] (cached in ``done`` under ("resolve", last's slope, failure's slope))."""
    last, fail = pts[j - d], pts[j]
    gap = abs(fail.slope - last.slope)
    if last.cls != "unstable" or last.gait is None or not fail.warm_distance > 2.0 * gap + 1e-12:
        return []
    key = ("resolve", last.slope, fail.slope)
    if key not in done:
        behind = pts[j - 2 * d] if 0 <= j - 2 * d < len(pts) and pts[j - 2 * d].gait is not None \
            and pts[j - 2 * d].converged else None
        c = evaluate(fail.slope, last, True, "resolve", behind=behind)
        c.warm_distance = gap
        done[key] = c
        notes.append(f"the failure at {fail.slope:g} deg beyond an unstable branch (max|lambda| "
                     f"{last.lam:.4f} at {last.slope:g} deg) solved again from there: "
                     + (f"{c.cls} gait" + (f" ({c.lam:.4f})" if math.isfinite(c.lam) else "")
                        if c.converged else f"no gait ({c.failure})"))
    c = done[key]
    return [c] if c.converged and c.slope == fail.slope and all(c is not p for p in pts) else []


def _branch_failure(pts, i_in: int, d: int) -> int:
    """Index of the failure that ends the branch beyond the stable run end ``pts[i_in]`` in
    direction ``d``: the first point without a gait, over gaits that are not stable, after
    which (past any further failures) no such gait follows. A failure with unstable gaits
    beyond it is a Newton solve that missed the branch, not its end (seen: the first design's
    l_bx = 0.04 m, a solve 0.04 deg from its warm start failing at -2.042 deg between the
    window's end at -2.065 and unstable gaits at -1.98 and -1.78 deg)."""
    j = i_in + d
    while 0 <= j < len(pts) and pts[j].cls != "stable":
        if pts[j].cls == "no_gait":
            k = j
            while 0 <= k < len(pts) and pts[k].cls == "no_gait":
                k += d
            if not (0 <= k < len(pts) and pts[k].cls in ("unstable", "unknown")):
                return j                    # no gait of the branch beyond: its end
            j = k                           # a solve that missed the branch: walk on
        else:
            j += d
    return j


def _branch_end(evaluate, a: Point, b: Point, tol: float, inner: Optional[Point], d: float,
                limit: float) -> list:
    """The points solved locating where the branch through the gait ``a`` ends before ``b``
    (no gait; ``d`` = +-1 the slope direction from a to b) to ``tol`` [deg]: gaits without
    multipliers (next slope: the nearest monitor zero of the secant through ``inner`` and a,
    stepped 0.45 tol toward a after a failure and past it after a gait, else the bracket's
    middle), then the last one with multipliers (if they are unknown, ``tol`` farther toward
    ``a``, twice at most, not past ``limit``: the first gait beyond the window's end); if
    that gait is not stable and lies more than BRANCH_MID_GAP tol from ``a``, also the gait
    midway between them with multipliers."""
    solved = []
    side = -1.0
    first = a
    for _ in range(BRANCH_END_EVALS):
        if abs(b.slope - a.slope) <= tol:
            break
        lo, hi = sorted((a.slope, b.slope))
        zs = [z for z in monitor_zeros(inner, a) if lo < z < hi]
        s = min(zs, key=lambda z: abs(z - a.slope)) + 0.45 * tol * d * side if zs else 0.5 * (lo + hi)
        if not lo + 0.05 * tol < s < hi - 0.05 * tol:
            s = 0.5 * (lo + hi)
        c = evaluate(s, a, False, "branch_end", behind=inner)
        solved.append(c)
        if c.converged:
            inner, a, side = a, c, 1.0
        else:
            b, side = c, -1.0
    for k in range(3):
        if k and (a.slope - k * tol * d - limit) * d < 0:
            break
        c = evaluate(a.slope - k * tol * d, a, True, "branch_end", behind=inner)
        solved.append(c)
        if c.cls != "unknown":
            break
    if not solved[-1].stable and abs(a.slope - first.slope) > BRANCH_MID_GAP * tol:
        # the gaits between the last one with multipliers and the end: their middle (seen:
        # I_b = 0.00199 on the consistent nominal, max|lambda| 1.04 at -3.0 deg, stable gaits
        # at -2.95..-2.93, the end at -2.84 with unknown stability)
        solved.append(evaluate(0.5 * (a.slope + first.slope), first, True, "branch_end"))
    return solved


def _one_per_slope(points) -> list[Point]:
    """The points sorted by slope, one per slope: where two were solved at one slope, a gait
    is kept before none (a seed's gait where the first pass found none), one with multipliers
    before a presumed-stable one (which proved unstable), a stable one before one that is not.
    (Both kept, the window had a zero-width bracket whose outside end, solved again, proved
    stable, and the point replaced was the stable one: the trace never ended; seen on the
    consistent nominal, c = 0.5 N m s/rad.)"""
    best: dict = {}
    for p in points:
        q = best.get(p.slope)
        if q is None or (p.converged, not p.presumed, p.stable) > (q.converged, not q.presumed, q.stable):
            best[p.slope] = p
    return [best[s] for s in sorted(best)]


def _window(pts, i0, i1, done, evaluate, tol, out, estimate, period_two) -> Window:
    """The located window of the stable run pts[i0..i1] (ends cached in ``done``)."""
    ends = []
    for i_in, i_out in ((i0, i0 - 1), (i1, i1 + 1)):
        if i_out < 0 or i_out >= len(pts):
            s = pts[i_in].slope
            ends.append(End(s, "slope_range", [s, s], lam_inside=pts[i_in].lam, x_inside=_x(pts[i_in]),
                            jacobian_inside=_jac(pts[i_in])))
            continue
        key = (pts[i_in].slope, pts[i_out].slope)
        if key not in done:
            i_behind = 2 * i_in - i_out         # the coarse neighbour farther inside, if stable
            inner = pts[i_behind] if 0 <= i_behind < len(pts) and pts[i_behind].stable and i1 > i0 else None
            i_further = 2 * i_behind - i_in     # and the one before it (the guesses' parabola)
            further = pts[i_further] if inner is not None and 0 <= i_further < len(pts) \
                and pts[i_further].stable and min(i0, i1) <= i_further <= max(i0, i1) else None
            done[key], located = _locate_end(evaluate, pts[i_in], pts[i_out], tol, out, estimate, period_two,
                                             inner, further)
            # also under its final bracket, which a later trace through the points solved
            # here (boundary_tasks._Traced, the branch-end search) has as neighbours, and under the
            # bracket location closed before a gait past a Newton band took its outside end's
            # place (traced again from there, the band's search starts from other guesses and
            # can miss the gait: seen at l_bx = 0.04 m, -2.045 deg, typed branch_end)
            done.setdefault(tuple(done[key].bracket), done[key])
            done.setdefault(located, done[key])
        ends.append(done[key])
    return Window(ends[0], ends[1])


#: a stable end whose leading multiplier is real and below -PAST_BAND_LAM, with no fixed point
#: found beyond (every step succeeding), is solved again farther out (PAST_BAND_STEPS location
#: tolerances past it): Newton can fail in a narrow band around a period doubling where the
#: branch goes on
PAST_BAND_LAM = 0.9
PAST_BAND_STEPS = (3, 6, 12)


#: a stability end whose max|lambda| rises faster than this across its final bracket [1/deg]
#: is not a smooth crossing of the unit circle. Measured: the first design's crossings rise
#: at most 1.3 per deg; on the consistent nominal (tangent Jacobians, 2026-12-21) 123 ends
#: rise at up to 37 per deg where the checked forward differences confirm the stable side,
#: and at 50-195 per deg at the five ends where they find the map not smooth (the leading
#: eigenpair inconsistent at 1e-5 and 1e-6: studies/audit_multipliers.py)
JUMP_RATE = 40.0


def _multiplier_jump(a: Point, b: Point) -> bool:
    """Whether max|lambda| jumps across the final bracket (a stable, b unstable) instead of
    crossing 1 smoothly: seen on the consistent nominal with the tangent Jacobian, 0.54 ->
    1.29 within 0.0095 deg (I_b = 0.00167, -2.006 deg), which forward differences had typed
    unknown (the tangent differentiates the map on one sequence of events, and cannot see
    that a nearby event changes it)."""
    if b.cls != "unstable" or not (math.isfinite(a.lam) and math.isfinite(b.lam)) or b.slope == a.slope:
        return False
    return (b.lam - a.lam) / abs(b.slope - a.slope) > JUMP_RATE


def _past_newton_band(evaluate, a: Point, b: Point, tol: float, inner: Optional[Point]) -> Optional[Point]:
    """The first gait found PAST_BAND_STEPS tol beyond the stable end ``a`` (toward ``b``, no
    gait there), warm-started from ``a`` (secant through ``inner``), or None. Seen on the first
    design at l_bx = 0.04 m: max|lambda| 0.93, 0.96, 0.97 at -2.063, -2.055, -2.053 deg (a real
    negative multiplier), Newton failing from either side at -2.051..-2.045 deg (no decrease of
    |P(x) - x|), and the period-one branch going on beyond, unstable (1.02 at -2.04 deg), to a
    second stable window at -1.65..-1.54 deg; the end was typed branch_end and the second
    window was missed."""
    d = math.copysign(1.0, b.slope - a.slope)
    for k in PAST_BAND_STEPS:
        c = evaluate(a.slope + k * tol * d, a, True, "past_band", behind=inner)
        c.warm_distance = k * tol
        if c.converged:
            return c
    return None


def _locate_end(evaluate, a, b, tol, out, estimate, period_two, inner=None, further=None) -> tuple[End, tuple]:
    """The located and typed end between the stable ``a`` and ``b`` (coarse neighbours) and
    the bracket (slopes) the location closed, before a gait past a Newton band replaced its
    outside end."""
    first = a
    a, b, solved = locate(evaluate, a, b, tol, inner=inner, further=further)
    located = (a.slope, b.slope)
    past = None
    if b.cls == "no_gait" and b.failure == "no_convergence" and a.lead is not None \
            and abs(a.lead.imag) <= 1e-6 * abs(a.lead) and a.lead.real < -PAST_BAND_LAM:
        past = _past_newton_band(evaluate, a, b, tol, inner)
        if past is not None:
            solved.append(past)
            out.notes.append(f"no gait found {abs(b.slope - a.slope):.3g} deg past the stable end at {a.slope:.4f} deg "
                             f"(max|lambda| {a.lam:.4f}, real negative), but {abs(past.slope - a.slope):.3g} deg past it "
                             f"a {past.cls} gait" + (f" ({past.lam:.4f})" if math.isfinite(past.lam) else ""))
            if past.cls == "unstable":
                b = past            # (a stable one past the band: the notes say so, the end stays)
    # the gaits behind the end for the monitors' secant: also those solved before at this
    # value (a window of one stable gait, a sliver found at a branch's end, has no inner
    # neighbour; its other end's location solved the gaits behind it: seen at l_bx = 0.04 m,
    # its second window's shallow end typed branch_end 0.006 deg short of the clearance's zero)
    behind = [inner, first] + solved + [p for p in out.points if p.stable]
    out.points.extend(solved)
    placed = _constraint_end(a, b, behind)
    kind = placed[0] if placed is not None else _type_without_monitors(a, b, behind)
    if kind in STABILITY_TYPES and _multiplier_jump(a, b):
        out.notes.append(f"max|lambda| jumps from {a.lam:.3f} at {a.slope:.4f} deg to {b.lam:.3f} at {b.slope:.4f} deg: "
                         f"not a smooth {kind.replace('_', ' ')}; typed unknown")
        kind = "unknown"
    mid = 0.5 * (a.slope + b.slope)
    if b is past and b.cls == "unstable" and math.isfinite(a.lam) and b.lam != a.lam:
        # across the band where Newton fails: the zero of max|lambda| - 1 on their secant
        mid = a.slope - (a.lam - 1.0) * (b.slope - a.slope) / (b.lam - a.lam)
    end = End(mid if placed is None else placed[2], kind, [a.slope, b.slope],
              lam_inside=a.lam, lam_outside=b.lam, x_inside=_x(a), monitors_inside=dict(a.monitors) or None,
              monitor_zero=None if placed is None else placed[1], jacobian_inside=_jac(a))
    if estimate is not None and (kind in STABILITY_TYPES or a.lam > 0.9):
        # (a constraint boundary's slope error is not estimated: the step map's failure
        # rules decide it, not the multiplier; its bracket is what is known. The multiplier
        # error of its stable end is, where |lambda| > 0.9, for Window.uncertain)
        err = estimate(a) or {}
        e_lam = err.get("multipliers")
        end.multiplier_error = e_lam if e_lam is not None and math.isfinite(e_lam) else None
        if kind in STABILITY_TYPES and end.multiplier_error is not None and b.cls == "unstable" \
                and b.slope != a.slope and b.lam != a.lam:
            end.error_deg = end.multiplier_error * abs((b.slope - a.slope) / (b.lam - a.lam))
    if kind == "period_doubling" and period_two is not None:
        end.period_two = period_two(b)
    return end, located


def _x(p: Point):
    x = getattr(p.gait, "fixed_point", None)
    return None if x is None else [float(v) for v in x]


def _jac(p: Point):
    """The step map's Jacobian at a point's gait as a nested list (None without one)."""
    J = getattr(p.gait, "jacobian", None)
    return None if J is None else np.asarray(J, float).tolist()


def _hint(slope: float, x, x_slope: float, jacobian=None, **more) -> dict:
    """A seed hint: the fixed point x found at x_slope [deg], to be turned to ``slope``, and
    the step map's Jacobian there (Newton's warm start; None: differenced afresh)."""
    h = dict(slope=slope, x=x, x_slope=x_slope, **more)
    if jacobian is not None:
        h["jacobian"] = jacobian
    return h


# ------------------------------------------------------------------ across the values of a sweep
