"""Stability boundaries in the (parameter, slope) plane (``method: boundaries``).

Per parameter value (one task, :func:`~exuwalker.analysis.boundary_trace.trace_value`), from
the coarse slope scan of the grid algorithm (continuation along the slope grid and seeds,
:mod:`exuwalker.study.scan`):

1. **points**: every coarse gait is classified (:func:`point_of`): ``stable``
   (``max |lambda| < 1``), ``unstable``, ``unknown`` (converged, multipliers not computable)
   or ``no_gait`` with the failure code of the step map (``scuffing``, ``knee_collapse``,
   ``slip``, ``fall``, ...) or ``no_convergence`` (Newton found no fixed point while every
   step succeeded);
2. **narrow windows**: along a run of unstable gaits, an interior minimum of max ``|lambda|``
   that comes within ``dip_margin`` of 1 (at a coarse point, or at the vertex of the parabola
   through it and its neighbours) is searched (golden section) for a stable gait the coarse
   grid stepped over;
3. **location**: the two coarse points around each end of a stable run bracket a boundary;
   the bracket is shrunk to ``slope_tol_deg`` by regula falsi (Illinois) on ``max |lambda| - 1``
   where both ends have multipliers, by bisection otherwise, each new gait warm-started from
   the stable end (:func:`locate`);
4. **type** of the boundary from the final bracket (:func:`crossing_type`): the stable end's
   neighbour is unstable with a real multiplier below -1 (``period_doubling``), above +1
   (``fold``) or a complex pair outside the unit circle (``neimark_sacker``); or there is no
   gait beyond, because a constraint monitor of the step map
   (:data:`~exuwalker.walker.guards.MONITORS`: swing-foot
   clearance, stance-knee margin) reaches zero there (``scuffing``, ``knee_collapse``: the
   secant through the two stable gaits nearest the end puts its zero inside the final bracket,
   or at most one bracket width beyond it; this comes first: the failure code beyond is that of
   a Newton iterate), because the step map fails (its failure code:
   ``scuffing``, ``knee_collapse``, ``slip``, ...; not where that constraint's monitor is
   still clear and falls too slowly to reach it: then the code is a Newton iterate's,
   ``_iterates_failure``), because the branch turns back (``fold``:
   Newton finds no fixed point and the stable end's leading multiplier is real and near +1) or
   because it ends otherwise (``branch_end``); ``slope_range``: the window reaches the end of
   the studied slopes;
5. **narrow unstable gaps**: among all the stable gaits solved (coarse and located), an
   interior maximum of max ``|lambda|`` that comes within ``PEAK_MARGIN`` of 1 is searched
   (golden section) for a gait that is not stable; one found splits its window, and 3.-4.
   run again through every gait solved (the ends already located are kept);
6. **slivers at a branch's end**: beyond a window's end, over gaits that are not stable (at
   least one of them unstable), where the next point has no gait, the unstable branch ends
   in between; that end is located (constraint monitor secant, bisection) and its gait
   solved with multipliers; if it is stable, it and the failure beyond form a new stable
   run, traced by 3.-4. (seen: windows 0.01-0.05 deg wide at a grazing end past a
   Neimark-Sacker band); a failure beyond that Newton met from a distant warm start is
   first solved again from the branch's last gait (``boundary_trace._branch_resolve``).

Where no gait lies beyond the bracket, regula falsi has nothing to work on there; the
constraint monitors of the stable gaits do: a monitor that falls toward zero is extrapolated
by the secant through the two stable gaits nearest the end, and its zero (stepped over by
0.45 tol, as in regula falsi) is the next slope tried; bisection where no monitor predicts a
zero inside the bracket.

Across values (:func:`~exuwalker.study.boundary_documents.assemble`), windows of neighbouring
values are matched by overlap into regions; the lower and the upper ends of a region's windows
are the boundary curves, split where the type changes. A window seen at one value and not at
its neighbour is searched for there from the neighbour's gaits (the driver's seed pass,
:func:`~exuwalker.study.boundary_documents.missing_windows`), so that a window the coarse grid
steps over at one value is found from either side.

At every value the slope is the free variable (natural-parameter location, predicted by the
neighbours' windows); between the values the driver's arclength pass follows each stability
and constraint curve by pseudo-arclength continuation (:mod:`exuwalker.analysis.arclength`,
:func:`~exuwalker.study.boundary_documents.arc_segments`) and checks that it lands on the end
located at the next value (:func:`~exuwalker.study.boundary_documents.arc_agrees`).
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from typing import Callable, Optional

import numpy as np

from ..walker.guards import MONITORS

__all__ = ["Point", "point_of", "crossing_type", "locate", "failure_code", "STABILITY_TYPES", "BOUNDARY_TYPES"]

#: boundaries where a multiplier leaves the unit circle
STABILITY_TYPES = ("fold", "period_doubling", "neimark_sacker")
#: every label a boundary can carry (failure codes of the step map besides these are kept as they are)
BOUNDARY_TYPES = STABILITY_TYPES + ("scuffing", "knee_collapse", "slip", "fall", "stance_liftoff",
                                    "no_heel_strike", "branch_end", "unknown", "slope_range")

_FAILURE = re.compile(r"^(?:initial guess: |the step from the converged x failed: |Newton step failed \(|"
                      r"stability unknown: a perturbed step failed \()([a-z_]+):")


@dataclass
class Point:
    """A gait solve at one slope.

    Attributes
    ----------
    slope : float
        The slope [deg].
    cls : str
        ``stable``, ``unstable``, ``unknown`` or ``no_gait``.
    lam : float
        Max ``|multiplier|`` (NaN unknown).
    lead : complex or None
        The leading multiplier.
    failure : str
        The code of a no_gait (step-map failure code or ``no_convergence``); for ``unknown``
        the step-map failure code in the reason, if any.
    reason : str
        The solve's reason (why no gait, or why stability is unknown).
    presumed : bool
        Stable only presumed (converged, multipliers not computed: see :func:`locate`).
    gait : GaitResult or None
        The GaitResult (warm starts).
    row : dict or None
        Its table row.
    monitors : dict
        The constraint monitors of its step (finite values of
        :data:`~exuwalker.walker.guards.MONITORS` [m or rad]; empty without a converged step).
    warm_distance : float
        How far from its warm start it was solved [deg] (inf: a coarse point, or not known).
    """
    slope: float
    cls: str
    lam: float = float("nan")
    lead: Optional[complex] = None
    failure: str = ""
    reason: str = ""
    presumed: bool = False
    gait: object = None
    row: Optional[dict] = None
    monitors: dict = field(default_factory=dict)
    warm_distance: float = math.inf

    @property
    def stable(self) -> bool:
        """Whether the point is a stable gait (``cls == "stable"``, presumed or not)."""
        return self.cls == "stable"

    @property
    def converged(self) -> bool:
        """Whether a gait was found (``cls`` other than ``no_gait``)."""
        return self.cls != "no_gait"


def failure_code(reason: str) -> str:
    """The step map's failure code in a shooting failure's reason, else ``no_convergence``.

    Parameters
    ----------
    reason : str
        A :class:`~exuwalker.analysis.shooting.GaitResult`'s reason (None or empty allowed).

    Returns
    -------
    str
        The code (e.g. ``scuffing``) after "initial guess: ", "the step from the converged x
        failed: ", "Newton step failed (" or "stability unknown: a perturbed step failed (",
        else ``no_convergence``.
    """
    m = _FAILURE.match(reason or "")
    return m.group(1) if m else "no_convergence"


def _monitors_of(g) -> dict:
    st = getattr(g, "step", None)
    mon = (st.info.get("monitors") if st is not None and st.ok else None) or {}
    return {k: float(v) for k, v in mon.items() if math.isfinite(v)}


def point_of(slope: float, g, with_stability: bool = True, row=None) -> Point:
    """Classify a GaitResult at ``slope``.

    Parameters
    ----------
    slope : float
        The slope [deg].
    g : GaitResult
        The solve there.
    with_stability : bool, optional
        False: a converged gait is stable by presumption (``presumed``), whatever its
        multipliers.
    row : dict, optional
        Its table row, kept in the Point.

    Returns
    -------
    Point
        ``no_gait`` (with the failure code) unless converged; else stable (presumed),
        ``unknown`` (no multipliers), ``stable`` or ``unstable`` (max ``|lambda|`` below 1 or
        not), with the step's finite constraint monitors.
    """
    if not g.converged:
        return Point(slope, "no_gait", failure=failure_code(g.reason), reason=g.reason, gait=g, row=row)
    mon = _monitors_of(g)
    if not with_stability:
        return Point(slope, "stable", presumed=True, gait=g, row=row, monitors=mon)
    if g.multipliers is None:
        code = failure_code(g.reason)
        return Point(slope, "unknown", reason=g.reason, gait=g, row=row,
                     failure="" if code == "no_convergence" else code, monitors=mon)
    lead = complex(g.multipliers[0])
    lam = float(abs(lead))
    return Point(slope, "stable" if lam < 1.0 else "unstable", lam=lam, lead=lead, gait=g, row=row,
                 monitors=mon)


#: a monitor at most this small [m or rad] is touching its constraint (a swing foot brushing
#: the ground: Newton finds gaits whose dip sits on the ground to 1e-12 m, the touch-down
#: guard there firing and being discarded as spurious in turn)
TOUCH = 1e-9
#: within this of its constraint [m or rad] a monitor makes the finite-difference multipliers
#: meaningless: the perturbed steps (relative step 1e-5) cross the constraint (seen: |lambda|
#: 3096 at a clearance of 0.17 um, 0.003 deg past a stable gait at 0.58)
FD_REACH = 1e-5


def monitor_zero(inner: Optional[Point], a: Point, key: str) -> Optional[float]:
    """The slope where constraint monitor ``key`` reaches zero, by the secant through two gaits.

    Parameters
    ----------
    inner : Point or None
        The gait farther from the boundary.
    a : Point
        The gait nearer the boundary.
    key : str
        A monitor's name (a key of :data:`~exuwalker.walker.guards.MONITORS`).

    Returns
    -------
    float or None
        The slope [deg]; None unless both have the monitor, it is positive (above ``TOUCH``)
        at ``inner`` and falls from ``inner`` to ``a`` (at ``a`` it may be touching or below:
        then the zero lies between them).
    """
    if inner is None or inner.slope == a.slope:
        return None
    m0, m1 = inner.monitors.get(key), a.monitors.get(key)
    if m0 is None or m1 is None or not m0 > TOUCH or not m0 > m1:
        return None
    return a.slope + m1 * (a.slope - inner.slope) / (m0 - m1)


def monitor_zeros(inner: Optional[Point], a: Point) -> list[float]:
    """The slopes of :func:`monitor_zero` for every constraint monitor that has one.

    Parameters
    ----------
    inner : Point or None
        The gait farther from the boundary.
    a : Point
        The gait nearer the boundary.

    Returns
    -------
    list of float
        The zeros [deg], in the order of :data:`~exuwalker.walker.guards.MONITORS`.
    """
    return [z for z in (monitor_zero(inner, a, k) for k in MONITORS) if z is not None]


def constraint_zero(inner: Optional[Point], inside: Point, outside: Point) -> Optional[tuple[str, float]]:
    """The constraint whose monitor's secant zero lies in or just beyond a bracket.

    Parameters
    ----------
    inner : Point or None
        The stable gait behind ``inside`` (the secant's second point).
    inside : Point
        The stable end of the bracket.
    outside : Point
        The other end.

    Returns
    -------
    tuple or None
        (boundary type, slope [deg]) of the constraint monitor whose secant zero lies between
        ``inside`` and at most one bracket width beyond ``outside`` (the nearest such), else
        None.
    """
    width = outside.slope - inside.slope
    best = None
    for key, kind in MONITORS.items():
        z = monitor_zero(inner, inside, key)
        if z is None or not width:
            continue
        f = (z - inside.slope) / width
        if 0.0 <= f <= 2.0 and (best is None or f < best[0]):
            best = (f, kind, z)
    return None if best is None else (best[1], best[2])


def crossing_type(inside: Point, outside: Point, inner: Optional[Point] = None) -> str:
    """The type of the boundary between a stable gait ``inside`` and ``outside``.

    The rules are those of step 4 of the module's description. A constraint monitor decides
    first where it can (``_constraint_end``: an unstable ``outside`` within ``FD_REACH`` of a
    constraint, an ``inside`` touching one, or a monitor's secant zero at most one bracket
    width beyond ``outside``); else the multipliers and the failure code decide.

    Parameters
    ----------
    inside : Point
        The stable end of the bracket.
    outside : Point
        The other end (not stable).
    inner : Point, optional
        The stable gait solved next to ``inside``, farther from the boundary (for the
        constraint monitors' secant).

    Returns
    -------
    str
        One of :data:`BOUNDARY_TYPES` or a failure code of the step map.

    Raises
    ------
    ValueError
        Both ends of the bracket are stable.
    """
    placed = _constraint_end(inside, outside, [inner])
    return placed[0] if placed is not None else _type_without_monitors(inside, outside, [inner])


def _iterates_failure(inside: Point, outside: Point, candidates) -> bool:
    """Whether the constraint failure code of ``outside`` (no gait: scuffing, knee collapse)
    is that of a Newton iterate rather than the gait family's: the stable end's monitor of that
    constraint is clear of it (above TOUCH) and falls toward the end, but by the secant
    through the nearest stable gait behind it reaches zero only more than two bracket widths
    beyond (the family did not reach its constraint; a monitor that does not fall, e.g. the
    knee margin of a knee held on its cap, leaves the code: such a knee collapses without a
    warning in its margin). Seen on
    the first design at l_bx = 0.02 m: a fold (max|lambda| 0.94, 0.96, 0.99 at -0.875,
    -0.872, -0.869 deg, no gait beyond) typed 'scuffing' from the iterates of the failed solve
    beyond, with 5 mm of clearance at the end."""
    key = next((k for k, kind in MONITORS.items() if kind == outside.failure), None)
    m = inside.monitors.get(key) if key is not None else None
    if m is None or not m > TOUCH:
        return False
    behind = _behind(inside, outside, candidates)
    if behind is None or key not in behind.monitors:
        return False
    z = monitor_zero(behind, inside, key)
    return z is not None and abs(z - inside.slope) > 2.0 * abs(outside.slope - inside.slope)


def _type_without_monitors(inside: Point, outside: Point, candidates=()) -> str:
    """The type from the multipliers and the failure code alone (module doc); ``candidates``:
    stable gaits solved behind ``inside`` (:func:`_iterates_failure`)."""
    if outside.cls == "unstable":
        z = outside.lead
        if abs(z.imag) > 1e-6 * max(abs(z), 1e-300):
            return "neimark_sacker"
        return "period_doubling" if z.real < 0 else "fold"
    if outside.cls == "unknown":
        # a gait whose perturbed steps fail lies within the finite-difference step (1e-5) of
        # that failure's constraint: the boundary is the constraint's
        return outside.failure or "unknown"
    if outside.cls == "stable":
        raise ValueError("both ends of the bracket are stable")
    if outside.failure not in ("no_convergence", "invalid_state") \
            and not _iterates_failure(inside, outside, candidates):
        # (invalid_state: a Newton iterate put a foot below the ground; that says nothing
        # about the walker)
        return outside.failure
    z = inside.lead
    if z is not None and abs(z.imag) <= 1e-6 * abs(z) and z.real > 0.8:
        return "fold"
    return "branch_end"


Evaluate = Callable[..., Point]      # evaluate(slope_deg, warm: Point, full: bool, source: str,
                                    #          behind: Optional[Point] = None) -> Point (behind:
                                    #          a gait farther from the target, for a secant guess)


def locate(evaluate: Evaluate, a: Point, b: Point, tol: float,
           max_evals: int = 40, inner: Optional[Point] = None,
           further: Optional[Point] = None) -> tuple[Point, Point, list[Point]]:
    """Shrink the bracket (a stable, b not) to ``|b - a| <= tol``.

    Regula falsi (Illinois) on ``max |lambda| - 1`` while both ends have multipliers (the zero
    of the parabola through ``inner``, a and b where ``inner`` has multipliers); where b has no
    gait, the nearest zero of a constraint monitor falling toward it (secant through
    ``inner``, a stable gait farther from the boundary, and a; both move as stable gaits are
    found) if it lies inside the bracket; bisection otherwise. A new gait is warm-started from
    the stable end. Every point is solved with multipliers, also toward an end without a gait
    (see Notes).

    Parameters
    ----------
    evaluate : callable
        ``evaluate(slope_deg, warm, full, source, behind=None) -> Point``: the gait solved at
        a slope [deg] from the warm start ``warm`` (a Point), with multipliers if ``full``;
        ``behind`` the gaits of the branch around it, for the guess.
    a : Point
        The stable end.
    b : Point
        The other end (not stable).
    tol : float
        The final bracket width [deg].
    max_evals : int, optional
        Gait solves at most.
    inner : Point, optional
        A stable gait farther from the boundary than ``a`` (the secants' second point).
    further : Point, optional
        The stable gait before ``inner``.

    Returns
    -------
    inside : Point
        The final stable end.
    outside : Point
        The final non-stable end.
    solved : list of Point
        Every point solved.

    Raises
    ------
    ValueError
        ``a`` is not stable or ``b`` is.
    _OutsideStable
        The re-solve of the outside end found a stable gait and there is no earlier outside
        end to go on to (its ``point`` and the points ``solved`` so far).

    Notes
    -----
    A converged gait is not presumed stable (it was, where the stable end's max ``|lambda|``
    was below 0.85, and the first design's l_bx = 0.04 m then had a window across an unstable
    band: max ``|lambda|`` 0.60 at -2.5 deg, 1.41 at -1.8, below 1 again from -1.65 to the
    scuffing end at -1.515; only the last point was checked). An outside end without a gait
    that was solved from farther than twice the final bracket is solved again from the final
    stable end (Newton from a distant warm start can fail where a gait exists: seen 0.04 deg
    short of a grazing end, and a whole coarse step short of a steep end); if a stable gait is
    found there, the bracket goes on to the outside end before it, or, if it was the first,
    ``_OutsideStable`` is raised. Each solve's guess comes from the gaits of the branch around
    it (``behind``: the two stable gaits before ``a``, ``inner`` and then ``further``, and
    ``b`` where it is a gait).
    """
    solved = []
    outs = []                       # the earlier outside ends, the nearest last
    if not a.stable or b.stable:
        raise ValueError("locate needs a stable and a non-stable end")
    side = 0
    fa = a.lam - 1.0
    fb = b.lam - 1.0
    for _ in range(max_evals):
        if abs(b.slope - a.slope) <= tol:
            if not (b.cls == "no_gait" and b.warm_distance > 2.0 * abs(b.slope - a.slope) + 1e-12):
                break
            c = evaluate(b.slope, a, True, "verify", behind=(inner, further))
            c.warm_distance = abs(b.slope - a.slope)
            solved.append(c)
            if not c.stable:
                b, fb = c, c.lam - 1.0
                break
            further, inner, a, fa = inner, a, c, c.lam - 1.0
            if not outs:
                raise _OutsideStable(c, solved)
            b = outs.pop()
            fb, side = b.lam - 1.0, 0
            continue
        width = b.slope - a.slope
        s = a.slope + 0.5 * width
        s_rf = None
        if math.isfinite(fa) and math.isfinite(fb) and fb != fa and b.cls == "unstable":
            s_rf = a.slope - fa * width / (fb - fa)
            third = inner if inner is not None and not inner.presumed and math.isfinite(inner.lam) else None
            s_q = _quadratic_zero(third, a, b, 3.0 * tol)
            if s_q is not None:
                s_rf = s_q
        elif b.cls in ("no_gait", "unknown"):
            zs = monitor_zeros(inner, a)
            fs = [(z - a.slope) / width for z in zs]
            if any(0.0 < f < 1.0 for f in fs):
                s_rf = min((z for z, f in zip(zs, fs) if 0.0 < f < 1.0), key=lambda z: abs(z - a.slope))
            elif b.monitors and abs(width) > tol and any(1.0 <= f <= 2.0 for f in fs):
                # b is a gait whose multipliers failed (its perturbed steps reach the
                # constraint, seen: 27 um of clearance) and the constraint's zero lies beyond
                # it: the window reaches b; the next solve closes the bracket beside it
                # (bisection took 3-4 solves there)
                s_rf, side = b.slope - 0.9 * tol * math.copysign(1.0, width), 0
        if s_rf is not None:
            d = math.copysign(1.0, width)
            if abs(s_rf - a.slope) < 0.9 * tol:
                s_rf = a.slope + 0.95 * tol * d      # just past an estimate this near an end: a
            elif abs(b.slope - s_rf) < 0.9 * tol:    # good one closes the bracket with this solve
                s_rf = b.slope - 0.95 * tol * d
            else:
                # step over the estimate by 0.45 tol to the side that did not move last, so
                # that a good estimate closes the bracket with the next solve
                s_rf += 0.45 * tol * d * side
            lo, hi = sorted((a.slope, b.slope))
            if lo + 0.05 * tol < s_rf < hi - 0.05 * tol:
                s = s_rf
        c = evaluate(s, a, True, "locate", behind=(inner, further, b))
        c.warm_distance = abs(s - a.slope)
        solved.append(c)
        if c.stable:
            further, inner = inner, a
            a, fa = c, c.lam - 1.0
            if side == 1:
                fb *= 0.5
            side = 1
        else:
            outs.append(b)
            b, fb = c, c.lam - 1.0
            if side == -1:
                fa *= 0.5
            side = -1
    return a, b, solved


def _quadratic_zero(p0: Optional[Point], a: Point, b: Point, min_gap: float) -> Optional[float]:
    """The zero of max |lambda| - 1 on the parabola through three gaits (``p0`` farther
    inside than the stable ``a``, ``b`` unstable) if it lies inside (a, b), else None; only
    with the points at least ``min_gap`` [deg] apart (the multipliers' ~1e-3 noise would tilt
    a parabola through close points). A 1 deg coarse bracket of a period doubling closes to
    ~0.01 deg in one solve this way (secant: ~0.03 deg)."""
    if p0 is None or not all(math.isfinite(p.lam) for p in (p0, a, b)):
        return None
    x = [p0.slope, a.slope, b.slope]
    if min(abs(x[0] - x[1]), abs(x[1] - x[2]), abs(x[0] - x[2])) < min_gap:
        return None
    c = np.polyfit(x, [p0.lam - 1.0, a.lam - 1.0, b.lam - 1.0], 2)      # exact through 3 points
    lo, hi = sorted((a.slope, b.slope))
    roots = [float(z.real) for z in np.roots(c) if abs(z.imag) < 1e-12 and lo < z.real < hi]
    return roots[0] if len(roots) == 1 else None


class _OutsideStable(Exception):
    """The coarse point outside a window had no gait from its distant warm start, but solved
    from within the final bracket it is a stable gait (``point``): the window goes on."""

    def __init__(self, point, solved):
        super().__init__("the coarse point beyond the window is a stable gait")
        self.point, self.solved = point, solved


def _vertex(l: Point, m: Point, r: Point, peak: bool = False) -> float:
    """Minimum (``peak``: maximum) of the parabola through max |lambda| at three slopes (a
    V-shaped dip between coarse points lies below it, a peak above); m's value where the
    parabola opens the other way."""
    x = [l.slope, m.slope, r.slope]
    y = [l.lam, m.lam, r.lam]
    d = (x[0] - x[1]) * (x[0] - x[2]) * (x[1] - x[2])
    if d == 0:
        return m.lam
    a = (x[2] * (y[1] - y[0]) + x[1] * (y[0] - y[2]) + x[0] * (y[2] - y[1])) / d
    b = (x[2] ** 2 * (y[0] - y[1]) + x[1] ** 2 * (y[2] - y[0]) + x[0] ** 2 * (y[1] - y[2])) / d
    c = y[1] - a * x[1] ** 2 - b * x[1]
    if (a >= 0) if peak else (a <= 0):
        return m.lam
    return c - b * b / (4 * a)


def _golden_extremum(evaluate, left: Point, mid: Point, right: Point, n: int = 6, peak: bool = False) -> list[Point]:
    """Golden-section search for the minimum of max |lambda| between two unstable neighbours
    of ``mid``, stopping at the first stable gait; with ``peak``, for the maximum between two
    stable neighbours, stopping at the first gait that is not stable. Returns the points
    solved."""
    g = (math.sqrt(5.0) - 1.0) / 2.0
    a, b = left.slope, right.slope
    source = "peak" if peak else "dip"

    def found(p):
        return not p.stable if peak else p.stable

    def f(p):                       # minimized
        if peak:
            return -p.lam
        return p.lam if p.cls == "unstable" else math.inf
    best = mid
    solved = []
    c_s = b - g * (b - a)
    d_s = a + g * (b - a)
    pc = evaluate(c_s, best, True, source)
    solved.append(pc)
    if found(pc):
        return solved
    pd = evaluate(d_s, pc if f(pc) < f(best) else best, True, source)
    solved.append(pd)
    for _ in range(n):
        if found(pd) or found(pc):
            break
        if f(pc) < f(pd):
            b, d_s, pd = d_s, c_s, pc
            c_s = b - g * (b - a)
            pc = evaluate(c_s, pd, True, source)
            solved.append(pc)
        else:
            a, c_s, pc = c_s, d_s, pd
            d_s = a + g * (b - a)
            pd = evaluate(d_s, pc, True, source)
            solved.append(pd)
    return solved


def _behind(a: Point, b: Point, candidates, clear_of: Optional[str] = None) -> Optional[Point]:
    """The stable gait with monitors nearest ``a`` on its side away from ``b`` (``clear_of``:
    one whose monitor of that name is not touching)."""
    d = math.copysign(1.0, b.slope - a.slope)
    best = None
    for c in candidates:
        if c is not None and c.stable and c.monitors and (a.slope - c.slope) * d > 0 \
                and (clear_of is None or c.monitors.get(clear_of, 0.0) > TOUCH) \
                and (best is None or abs(a.slope - c.slope) < abs(a.slope - best.slope)):
            best = c
    return best


def _grazing_unstable(a: Point, b: Point, candidates) -> Optional[tuple[str, float]]:
    """(type, slope [deg]) where an unstable outside end ``b`` lies within FD_REACH of a
    constraint that falls from ``a`` to ``b`` (or that ``a`` touches too): the constraint's
    monitor zero, by the secant through a and b, or where ``a`` touches it, through the two
    nearest gaits clear of it (:func:`_touching_zero`); ``b``'s slope if neither gives one."""
    if b.cls != "unstable":
        return None
    for key, kind in MONITORS.items():
        mb, ma = b.monitors.get(key), a.monitors.get(key)
        if mb is None or ma is None or not mb < FD_REACH:
            continue
        if ma <= TOUCH:
            tz = _touching_zero(a, b, candidates)
            return kind, (b.slope if tz is None else tz[1])
        if ma > mb:
            z = monitor_zero(a, b, key)
            return kind, (b.slope if z is None else z)
    return None


def _touching_zero(a: Point, b: Point, candidates) -> Optional[tuple[str, float]]:
    """Where the stable end ``a`` touches a constraint (its monitor <= TOUCH: gaits pinned on
    the grazing surface past the real end): (type, slope [deg]) of the zero of that monitor by
    the secant through the two nearest stable gaits clear of it, between them and ``a``."""
    for key, kind in MONITORS.items():
        if a.monitors.get(key, math.inf) > TOUCH:
            continue
        p1 = _behind(a, b, candidates, clear_of=key)
        p0 = None if p1 is None else _behind(p1, b, candidates, clear_of=key)
        z = monitor_zero(p0, p1, key)
        if z is not None and (z - p1.slope) * (b.slope - a.slope) > 0:
            lo, hi = sorted((p1.slope, a.slope))
            return kind, min(max(z, lo), hi)
    return None


def _constraint_end(a: Point, b: Point, candidates) -> Optional[tuple[str, float, float]]:
    """(type, monitor zero [deg], end slope [deg]) of a window end that a constraint monitor
    decides, from the final bracket (a stable, b not) and the stable gaits solved
    (``candidates``), else None (the multipliers and the failure code decide; the monitors
    come first because the failure code beyond is that of a Newton iterate):

    * b "unstable" with a monitor within FD_REACH of its constraint: the multipliers jumped
      because the perturbed steps cross it; the end is the monitor's zero (clipped to the
      bracket);
    * no gait beyond and a touching a constraint (gaits pinned on the grazing surface past
      the real end: seen for 0.015 deg, then no gait): the zero of that monitor through the
      two nearest gaits clear of it, inside the window;
    * no gait beyond and a monitor whose secant zero lies inside the bracket or at most one
      bracket width beyond it (:func:`constraint_zero`): that zero, clipped to the bracket
      (the solve beyond can fail short of it, Newton's iterates grazing first: seen 0.006 deg
      short)."""
    lo, hi = sorted((a.slope, b.slope))
    fz = _grazing_unstable(a, b, candidates)
    if fz is not None:
        touching = (fz[1] - a.slope) * (b.slope - a.slope) < 0.0     # the zero lies inside
        return fz[0], fz[1], fz[1] if touching else min(max(fz[1], lo), hi)
    if b.cls not in ("no_gait", "unknown"):
        return None
    tz = _touching_zero(a, b, candidates)
    if tz is not None:
        return tz[0], tz[1], tz[1]
    cz = constraint_zero(_behind(a, b, candidates), a, b)
    if cz is not None:
        return cz[0], cz[1], min(max(cz[1], lo), hi)
    return None
