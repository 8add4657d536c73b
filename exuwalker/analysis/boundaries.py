"""Stability boundaries in the (parameter, slope) plane (``method: boundaries``).

Per parameter value (one task, :func:`trace_value`), from the coarse slope scan of the grid
algorithm (continuation along the slope grid and seeds, :mod:`.worker`):

1. **points**: every coarse gait is classified (:func:`point_of`): ``stable`` (max |lambda| < 1),
   ``unstable``, ``unknown`` (converged, multipliers not computable) or ``no_gait`` with the
   failure code of the step map (``scuffing``, ``knee_collapse``, ``slip``, ``fall``, ...) or
   ``no_convergence`` (Newton found no fixed point while every step succeeded);
2. **narrow windows**: along a run of unstable gaits, an interior minimum of max |lambda| that
   comes within ``dip_margin`` of 1 (at a coarse point, or at the vertex of the parabola
   through it and its neighbours) is searched (golden section) for a stable gait the coarse
   grid stepped over;
3. **location**: the two coarse points around each end of a stable run bracket a boundary;
   the bracket is shrunk to ``slope_tol_deg`` by regula falsi (Illinois) on max |lambda| - 1
   where both ends have multipliers, by bisection otherwise, each new gait warm-started from
   the stable end (:func:`locate`);
4. **type** of the boundary from the final bracket (:func:`crossing_type`): the stable end's
   neighbour is unstable with a real multiplier below -1 (``period_doubling``), above +1
   (``fold``) or a complex pair outside the unit circle (``neimark_sacker``); or there is no
   gait beyond, because a constraint monitor of the step map (:data:`MONITORS`: swing-foot
   clearance, stance-knee margin) reaches zero there (``scuffing``, ``knee_collapse``: the
   secant through the two stable gaits nearest the end puts its zero inside the final bracket,
   or at most one bracket width beyond it; this comes first: the failure code beyond is that of
   a Newton iterate), because the step map fails (its failure code:
   ``scuffing``, ``knee_collapse``, ``slip``, ...; not where that constraint's monitor is
   still clear and falls too slowly to reach it: then the code is a Newton iterate's,
   :func:`_iterates_failure`), because the branch turns back (``fold``:
   Newton finds no fixed point and the stable end's leading multiplier is real and near +1) or
   because it ends otherwise (``branch_end``); ``slope_range``: the window reaches the end of
   the studied slopes;
5. **narrow unstable gaps**: among all the stable gaits solved (coarse and located), an
   interior maximum of max |lambda| that comes within ``PEAK_MARGIN`` of 1 is searched
   (golden section) for a gait that is not stable; one found splits its window, and 3.-4.
   run again through every gait solved (the ends already located are kept);
6. **slivers at a branch's end**: beyond a window's end, over gaits that are not stable (at
   least one of them unstable), where the next point has no gait, the unstable branch ends
   in between; that end is located (constraint monitor secant, bisection) and its gait
   solved with multipliers; if it is stable, it and the failure beyond form a new stable
   run, traced by 3.-4. (seen: windows 0.01-0.05 deg wide at a grazing end past a
   Neimark-Sacker band); a failure beyond that Newton met from a distant warm start is
   first solved again from the branch's last gait (:func:`_branch_resolve`).

Where no gait lies beyond the bracket, regula falsi has nothing to work on there; the
constraint monitors of the stable gaits do: a monitor that falls toward zero is extrapolated
by the secant through the two stable gaits nearest the end, and its zero (stepped over by
0.45 tol, as in regula falsi) is the next slope tried; bisection where no monitor predicts a
zero inside the bracket.

Across values (:func:`assemble`), windows of neighbouring values are matched by overlap into
regions; the lower and the upper ends of a region's windows are the boundary curves, split
where the type changes. A window seen at one value and not at its neighbour is searched for
there from the neighbour's gaits (the driver's seed pass, :func:`missing_windows`), so that a
window the coarse grid steps over at one value is found from either side.

At every value the slope is the free variable (natural-parameter location, predicted by the
neighbours' windows); between the values the driver's arclength pass follows each stability
and constraint curve by pseudo-arclength continuation (:mod:`.arclength`, :func:`arc_segments`)
and checks that it lands on the end located at the next value (:func:`arc_agrees`).
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from typing import Callable, Optional

import numpy as np

from ..walker.guards import MONITORS

__all__ = ["Point", "point_of", "crossing_type", "locate", "trace_value", "assemble", "missing_windows",
           "window_contains", "STABILITY_TYPES", "BOUNDARY_TYPES"]

#: boundaries where a multiplier leaves the unit circle
STABILITY_TYPES = ("fold", "period_doubling", "neimark_sacker")
#: every label a boundary can carry (failure codes of the step map besides these are kept as they are)
BOUNDARY_TYPES = STABILITY_TYPES + ("scuffing", "knee_collapse", "slip", "fall", "stance_liftoff",
                                    "no_heel_strike", "branch_end", "unknown", "slope_range")

_FAILURE = re.compile(r"^(?:initial guess: |the step from the converged x failed: |Newton step failed \(|"
                      r"stability unknown: a perturbed step failed \()([a-z_]+):")


@dataclass
class Point:
    """A gait solve at one slope [deg]: ``cls`` stable/unstable/unknown/no_gait, ``lam`` max
    |multiplier| (NaN unknown), ``lead`` the leading multiplier, ``failure`` the code of a
    no_gait (step-map failure code or ``no_convergence``), ``reason``, ``presumed``: stable
    only presumed (converged, multipliers not computed: see :func:`locate`), ``gait`` the
    GaitResult (warm starts), ``row`` its table row, ``monitors`` the constraint monitors of
    its step (finite values of :data:`~exuwalker.walker.guards.MONITORS`; empty without a
    converged step), ``warm_distance`` [deg] how far from its warm start it was solved (inf:
    a coarse point, or not known)."""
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
        return self.cls == "stable"

    @property
    def converged(self) -> bool:
        return self.cls != "no_gait"


def failure_code(reason: str) -> str:
    """The step map's failure code in a shooting failure's reason, else ``no_convergence``."""
    m = _FAILURE.match(reason or "")
    return m.group(1) if m else "no_convergence"


def _monitors_of(g) -> dict:
    st = getattr(g, "step", None)
    mon = (st.info.get("monitors") if st is not None and st.ok else None) or {}
    return {k: float(v) for k, v in mon.items() if math.isfinite(v)}


def point_of(slope: float, g, with_stability: bool = True, row=None) -> Point:
    """Classify a GaitResult at ``slope`` [deg]; without stability a converged gait is stable
    by presumption (``presumed``)."""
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
    """The slope [deg] where constraint monitor ``key`` reaches zero, by the secant through
    two gaits ``inner`` and ``a`` (``a`` nearer the boundary); None unless both have it, it is
    positive at ``inner`` and falls from ``inner`` to ``a`` (at ``a`` it may be touching or
    below: then the zero lies between them)."""
    if inner is None or inner.slope == a.slope:
        return None
    m0, m1 = inner.monitors.get(key), a.monitors.get(key)
    if m0 is None or m1 is None or not m0 > TOUCH or not m0 > m1:
        return None
    return a.slope + m1 * (a.slope - inner.slope) / (m0 - m1)


def monitor_zeros(inner: Optional[Point], a: Point) -> list[float]:
    """The slopes [deg] of :func:`monitor_zero` for every constraint monitor that has one."""
    return [z for z in (monitor_zero(inner, a, k) for k in MONITORS) if z is not None]


def constraint_zero(inner: Optional[Point], inside: Point, outside: Point) -> Optional[tuple[str, float]]:
    """(boundary type, slope [deg]) of the constraint monitor whose secant zero lies between
    ``inside`` and at most one bracket width beyond ``outside`` (the nearest such), else None."""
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
    """The type of the boundary between a stable gait ``inside`` and ``outside`` (module doc);
    ``inner``: the stable gait solved next to ``inside``, farther from the boundary (for the
    constraint monitors' secant)."""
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
    """Shrink the bracket (a stable, b not) to |b - a| <= tol [deg]. Regula falsi (Illinois) on
    max |lambda| - 1 while both ends have multipliers; where b has no gait, the nearest zero of
    a constraint monitor falling toward it (secant through ``inner``, a stable gait farther
    from the boundary, and a; both move as stable gaits are found) if it lies inside the
    bracket; bisection otherwise. A new gait is
    warm-started from the stable end. Every point is solved with multipliers, also toward an
    end without a gait: a converged gait is not presumed stable (it was, where the stable
    end's max |lambda| was below 0.85, and the first design's l_bx = 0.04 m then had a window
    across an unstable band: max |lambda| 0.60 at -2.5 deg, 1.41 at -1.8, below 1 again from
    -1.65 to the scuffing end at -1.515; only the last point was checked). An outside end
    without a gait that was solved from farther than twice the final bracket is solved again
    from the final stable end (Newton from a distant warm start can fail where a gait exists:
    seen 0.04 deg short of a grazing end, and a whole coarse step short of a steep end); if a
    stable gait is found there, the bracket goes on to the outside end before it, or, if it
    was the first, :class:`_OutsideStable` is raised. Each solve's guess comes from the gaits
    of the branch around it (``behind``: the two stable gaits before ``a``, ``inner`` and then
    ``further``, and ``b`` where it is a gait). Returns (inside, outside, every point
    solved)."""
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


@dataclass
class End:
    """One end of a stable window: located ``slope`` [deg] (middle of the final bracket, or see
    ``monitor_zero``),
    ``type``, ``bracket`` [inside, outside] slopes, ``lam_inside`` / ``lam_outside``, the
    estimated integration ``error_deg`` of the slope (stability types, from the multiplier's
    error estimate; None where not estimable), ``period_two`` (past a period doubling: the
    stability of the period-two gait found there, or "none"), ``x_inside`` the fixed point at
    the stable end (seeds of the neighbouring values), ``monitors_inside`` its constraint
    monitors (``clearance`` [m], ``knee_margin`` [rad]); at a constraint end typed by its
    monitor, ``monitor_zero`` [deg] the monitor's secant zero, and ``slope`` that zero
    (clipped to the bracket; where the stable end already touches the constraint, the zero
    before it, inside the window) instead of the bracket's middle."""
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
        return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in self.__dict__.items()}


def window_uncertain(w: dict) -> bool:
    """Whether a window (dict) may not exist: it is no wider than its ends' brackets and
    estimated slope errors together (seen once: a 0.008 deg window between two period
    doublings, from a finite-difference Jacobian spoilt by a kneecap sitting on its cap angle,
    |lambda| 0.84 with an estimated error of 1.4 between neighbours at 1.5)."""
    lo, hi = w["lo"], w["hi"]
    if "slope_range" in (lo["type"], hi["type"]):
        return False
    err = sum(abs(e["bracket"][1] - e["bracket"][0]) / 2 + (e.get("error_deg") or 0.0) for e in (lo, hi))
    return abs(hi["slope"] - lo["slope"]) <= err


@dataclass
class Window:
    """A stable window [deg] between its two located ends (``uncertain``: window_uncertain)."""
    lo: End
    hi: End

    def to_dict(self):
        d = {"lo": self.lo.to_dict(), "hi": self.hi.to_dict()}
        d["uncertain"] = window_uncertain(d)
        return d


@dataclass
class ValueTrace:
    """The stable windows at one parameter value and every point solved on the way."""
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
    """The stable windows at one parameter value from its coarse points (any order): narrow
    windows in the dips of max |lambda|, then every window end located to ``tol`` [deg] and
    typed. ``estimate(point) -> error_estimate dict`` (optional) gives the integration error
    of the final stable end; ``period_two(point) -> str`` (optional) the stability of a
    period-two gait past a period doubling ("stable", "unstable", "uncertain", "none");
    ``done``: the ends located by earlier calls on the same value's points, by the slopes of
    their coarse bracket (reused; updated); ``peak_margin``: see step 5 of the module doc."""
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
            # here (worker._Traced, the branch-end search) has as neighbours, and under the
            # bracket location closed before a gait past a Newton band took its outside end's
            # place (traced again from there, the band's search starts from other guesses and
            # can miss the gait: seen at l_bx = 0.04 m, -2.045 deg, typed branch_end)
            done.setdefault(tuple(done[key].bracket), done[key])
            done.setdefault(located, done[key])
        ends.append(done[key])
    return Window(ends[0], ends[1])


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
def window_contains(w: dict, s: float) -> bool:
    """Whether slope ``s`` [deg] lies in window ``w`` (a dict of Window.to_dict)."""
    return min(w["lo"]["slope"], w["hi"]["slope"]) <= s <= max(w["lo"]["slope"], w["hi"]["slope"])


def _overlap(w1, w2, slack):
    """Whether two windows overlap within ``slack`` [deg] (windows of a coexisting branch
    overlap only each other)."""
    if w1.get("branch") != w2.get("branch"):
        return False
    return min(w1["hi"]["slope"], w2["hi"]["slope"]) + slack >= max(w1["lo"]["slope"], w2["lo"]["slope"])


def spans_two_windows(w: dict, end: dict, others: list) -> bool:
    """Whether the window ``w`` (found beyond a region's end window ``end``, at a neighbouring
    or intermediate value) spans ``end`` and one of ``others`` (the other windows at the end's
    value), strictly overlapping both: the two regions' merged window (the closing pass)."""
    return _overlap(w, end, 0.0) and any(_overlap(w, o, 0.0) for o in others)


def _overlap_length(w1, w2) -> float:
    """How far two windows overlap [deg] (negative: the gap between them)."""
    return min(w1["hi"]["slope"], w2["hi"]["slope"]) - max(w1["lo"]["slope"], w2["lo"]["slope"])


def match_windows(per_value: list[list[dict]], slack: float) -> list[list[tuple[int, int]]]:
    """Regions: chains [(value index, window index), ...] of windows of neighbouring values
    that overlap (within ``slack`` [deg]); each window belongs to one region, the pairs with
    the longest overlap matched first (taken in slope order, a 0.03 deg window at the steep
    end of the consistent nominal's L_b = 0.335 m took the region of its neighbours' wide
    windows, and its own wide window began a region of its own: the map had notches)."""
    regions: list[list[tuple[int, int]]] = []
    open_: dict[int, int] = {}          # window index at the previous value -> region
    for j, ws in enumerate(per_value):
        prev = per_value[j - 1] if j else []
        pairs = sorted(((_overlap_length(w, wp), k, kp) for k, w in enumerate(ws) for kp, wp in enumerate(prev)
                        if kp in open_ and _overlap(w, wp, slack)), key=lambda t: (-t[0], t[1], t[2]))
        now: dict[int, int] = {}
        used = set()
        for _, k, kp in pairs:
            if k not in now and open_[kp] not in used:
                now[k] = open_[kp]
                used.add(open_[kp])
        for k in range(len(ws)):
            if k not in now:
                regions.append([])
                now[k] = len(regions) - 1
            regions[now[k]].append((j, k))
        open_ = now
    return regions


def _segments(values, ends):
    """Split one side of a region [(value, End dict)] into curves of one type each."""
    curves, cur = [], None
    for v, e in zip(values, ends):
        if cur is None or cur["type"] != e["type"]:
            cur = {"type": e["type"], "points": []}
            curves.append(cur)
        cur["points"].append([v, e["slope"]])
    return curves


def assemble(values: list[float], per_value: list[Optional[list[dict]]], slack: float,
             extensions: Optional[dict] = None) -> dict:
    """Regions and labelled boundary curves of one sweep from its windows per value (dicts of
    :meth:`Window.to_dict`; None: task failed), values in increasing order. ``extensions``
    {(value index, window index): [(value, window), ...]} adds windows found between values
    (closing probes) to the region of that window. Curves: {type, side (lo: the steeper end,
    hi: the end nearer level ground), region, points [[value, slope_deg], ...]}."""
    curves, regs = [], []
    for r, chain, members in _region_members(values, per_value, slack, extensions):
        vals = [v for v, _ in members]
        los = [w["lo"] for _, w in members]
        his = [w["hi"] for _, w in members]
        regs.append({"id": r, "values": vals, "lo": [e["slope"] for e in los], "hi": [e["slope"] for e in his],
                     "uncertain": [window_uncertain(w) for _, w in members], "chain": [list(c) for c in chain]})
        for side, ends in (("lo", los), ("hi", his)):
            for c in _segments(vals, ends):
                curves.append({**c, "side": side, "region": r})
    return {"regions": regs, "curves": curves}


def _region_members(values, per_value, slack, extensions=None):
    """(region id, chain of (value index, window index), [(value, window), ...] by value) of
    one sweep, as :func:`assemble` matches them."""
    ws = [w or [] for w in per_value]
    for r, chain in enumerate(match_windows(ws, slack)):
        members = [(values[j], ws[j][k]) for j, k in chain]
        for key in chain:
            members += (extensions or {}).get(key, [])
        members.sort(key=lambda m: m[0])
        yield r, chain, members


#: the boundary types a curve is traced for between values (:mod:`.arclength`), and the
#: constraint monitor of each constraint type
ARC_TYPES = STABILITY_TYPES + ("scuffing", "knee_collapse")
ARC_MONITOR = {"scuffing": "clearance", "knee_collapse": "knee_margin"}


def arc_segments(values: list[float], per_value: list[Optional[list[dict]]], slack: float,
                 extensions: Optional[dict] = None, types=ARC_TYPES) -> list[dict]:
    """The curve pieces to trace by pseudo-arclength continuation between neighbouring values
    of one sweep (values in increasing order): per region and side, each pair of neighbouring
    members whose ends have the same traceable type (``types``, of :data:`ARC_TYPES`) and a stable gait at
    the start ({region, side, type, p: [p_a, p_b], ends: [end_a, end_b]}), both directions'
    start the lower value."""
    out = []
    for r, _, members in _region_members(values, per_value, slack, extensions):
        for side in ("lo", "hi"):
            for (va, wa), (vb, wb) in zip(members, members[1:]):
                ea, eb = wa[side], wb[side]
                if va == vb or ea["type"] != eb["type"] or ea["type"] not in types or ea.get("x_inside") is None:
                    continue
                out.append(dict(region=r, side=side, type=ea["type"], p=[va, vb], ends=[ea, eb]))
    return out


def missing_windows(per_value: list[Optional[list[dict]]], slack: float) -> dict[int, list[dict]]:
    """Seed hints of the driver's second pass: for value j, the windows of its neighbours
    j - 1 and j + 1 that overlap no window at j ({j: [{"from": j_n, "window": w}, ...]})."""
    hints: dict[int, list[dict]] = {}
    for j, ws in enumerate(per_value):
        if ws is None:
            continue
        for jn in (j - 1, j + 1):
            if 0 <= jn < len(per_value) and per_value[jn]:
                for w in per_value[jn]:
                    if not any(_overlap(w, x, slack) for x in ws):
                        hints.setdefault(j, []).append({"from": jn, "window": w})
    return hints


def coexistence_hints(per_value: list, records: list, slack: float) -> dict[int, list[dict]]:
    """Seeds that look for a second gait: for value j, each window of a neighbour that
    overlaps one of j's windows gives one seed at the coarse slope inside both that is nearest
    the neighbour window's centre and where j's first pass has a converged gait
    ({j: [{"slope", "x", "x_slope", "from", "kind": "coexistence"}]}): the neighbour's own
    stable gait at that slope where its first pass has one (then the seed needs no solve at
    the neighbour's parameters: worker._from_neighbour), else the gait of the window's end
    nearest to it."""
    out: dict[int, list[dict]] = {}
    for j, ws in enumerate(per_value):
        rec = records[j]
        if not ws or rec is None or rec["status"] != "ok":
            continue
        have = [r["slope_deg"] for r in rec["rows"] if r.get("converged") and r.get("fixed_point")]
        for jn in (j - 1, j + 1):
            if not (0 <= jn < len(per_value)) or not per_value[jn]:
                continue
            for w in per_value[jn]:
                if w.get("branch") or not any(_overlap(w, x, 0.0) for x in ws):
                    continue
                lo, hi = sorted((w["lo"]["slope"], w["hi"]["slope"]))
                cands = [s for s in have if lo <= s <= hi and any(window_contains(x, s) for x in ws)]
                ends = [w[e] for e in ("lo", "hi") if w[e].get("x_inside") is not None]
                if not cands or not ends:
                    continue
                s = min(cands, key=lambda c: abs(c - 0.5 * (lo + hi)))
                own = _stable_row_at(records[jn], s)
                if own is not None:     # the neighbour's own gait at s: no solve at its parameters
                    x, x_slope, J = own["fixed_point"], s, own.get("jacobian")
                else:
                    e = min(ends, key=lambda e_: abs(e_["bracket"][0] - s))
                    x, x_slope, J = e["x_inside"], e["bracket"][0], e.get("jacobian_inside")
                out.setdefault(j, []).append(_hint(s, x, x_slope, J, kind="coexistence", **{"from": jn}))
    return out


def _stable_row_at(rec, s: float) -> Optional[dict]:
    """The first-pass row of a task record at slope ``s`` [deg] if it is a stable gait."""
    if rec is None or rec.get("status") != "ok":
        return None
    return next((r for r in rec["rows"] if r.get("stable") is True and r.get("fixed_point") is not None
                 and abs(r["slope_deg"] - s) < 1e-9), None)


def window_list(windows: list[dict], digits: int = 3) -> list[list]:
    """[[lo, hi, lo_type, hi_type, uncertain, branch], ...] of a value's windows (branch:
    "" or "coexistence"), slopes rounded to ``digits``."""
    return [[round(w["lo"]["slope"], digits), round(w["hi"]["slope"], digits), w["lo"]["type"], w["hi"]["type"],
             window_uncertain(w), w.get("branch", "")] for w in windows]



# ------------------------------------------------------------------ the results documents
def merged_windows(rec, seed_recs):
    """The windows of one value: its task's, and those its seed passes found that the task
    did not have (None: the task failed or is missing), by the steep end."""
    if rec is None or rec["status"] != "ok":
        return None
    out = [dict(w, uncertain=window_uncertain(w)) for w in rec.get("windows") or []]
    for r in seed_recs:
        for w in (r.get("windows") or []) if r["status"] == "ok" else []:
            if not any(_overlap(w, x, 0.0) for x in out):
                out.append(dict(w, uncertain=window_uncertain(w)))   # missed, or of a second branch
    return sorted(out, key=lambda w: w["lo"]["slope"])


def sweep_windows(study, records: dict, seeds: dict):
    """Per 1-D sweep: (index, axis, task ids, values, axis info, windows per value)."""
    from ..study.schema import axis_values
    from ..study.tasks import axis_info
    for i, (a, tids) in enumerate(zip(study.spec.sweeps, study.sweep_task_ids())):
        vals = axis_values(a)
        yield i, a, tids, vals, axis_info(a, vals, study.base), [merged_windows(records.get(t), seeds.get(t, []))
                                                                 for t in tids]


def _unlocated_range_ends(w: dict, slopes) -> None:
    """An end typed slope_range that is not at the studied slopes' ends is an end a seed or
    probe trace did not locate (its march stopped there): typed ``unknown``, never drawn as
    the slope range."""
    lo, hi = min(slopes), max(slopes)
    for e in (w["lo"], w["hi"]):
        if e["type"] == "slope_range" and min(abs(e["slope"] - lo), abs(e["slope"] - hi)) > 1e-6:
            e["type"] = "unknown"


def arc_agrees(a: dict, tol: float) -> bool:
    """Whether an arclength piece reached the next value within 2 ``tol`` [deg] of the end
    located there (the located end is within tol / 2 of its boundary, the landing within tol)."""
    return a.get("end") == "reached" and a.get("landing_error") is not None and abs(a["landing_error"]) <= 2 * tol


def _with_arcs(values, slopes, pieces: dict, tol: float):
    """The path [[p, slope], ...] through the located points (values, slopes) with the interior
    points of every agreeing arclength piece {(p_a, p_b): arc} inserted between them."""
    path = []
    for j, (v, s_) in enumerate(zip(values, slopes)):
        path.append([v, s_])
        if j + 1 < len(values):
            a = pieces.get((v, values[j + 1]))
            if a is not None and arc_agrees(a, tol):
                path.extend([list(q) for q in a["points"][1:-1]])
    return path


def _apply_arcs(traced: dict, arcs: list, tol: float) -> list:
    """Densify the regions' sides (``lo_path``, ``hi_path``) and the curves (``path``) of one
    sweep with its arclength pieces; returns the pieces' checks [{region, side, type, between,
    end, landing_error, reason, agrees, points}]."""
    by = {}
    for a in arcs:
        by.setdefault((a["region"], a["side"]), {})[tuple(a["p"])] = a
    for reg in traced["regions"]:
        for side in ("lo", "hi"):
            reg[f"{side}_path"] = _with_arcs(reg["values"], reg[side], by.get((reg["id"], side), {}), tol)
    for c in traced["curves"]:
        pts = c["points"]
        c["path"] = _with_arcs([q[0] for q in pts], [q[1] for q in pts], by.get((c["region"], c["side"]), {}), tol)
    return [dict(region=a["region"], side=a["side"], type=a["type"], between=a["p"], end=a["end"],
                 landing_error=a.get("landing_error"), reason=a.get("reason", ""), agrees=arc_agrees(a, tol),
                 points=len(a["points"]), evals=a.get("evals")) for a in arcs]


def boundaries_document(study, records: dict, seeds: dict, closings: Optional[list] = None,
                        arcs: Optional[list] = None) -> dict:
    """boundaries.json of a study: per sweep the parameter, its values, the windows per value
    (each end with its type, bracket and error; ``uncertain`` windows), the regions and the
    labelled curves (over the values and the closing probes that found the region's window),
    where each region closes (``closings``: side, and the parameter interval between the last
    value with the window and the first without), the arclength pieces (``arcs``: each curve
    piece between neighbouring values traced by pseudo-arclength continuation, whether its
    landing agrees with the end located at the next value; the agreeing pieces' points are in
    the curves' ``path`` and the regions' ``lo_path`` / ``hi_path``), and the notes of the
    tasks (dips searched, windows seeded)."""
    from ..study.maps import LABELS, _SYMBOLS
    from ..study.tasks import canonical_name
    slack = study.spec.slopes.step_deg
    out = []
    for i, a, tids, vals, info, per_value in sweep_windows(study, records, seeds):
        for ws in per_value:
            for w in ws or []:
                _unlocated_range_ends(w, study.slopes)
        name = canonical_name(a.parameter)
        notes = []
        for v, t in zip(vals, tids):
            for r in [records.get(t)] + seeds.get(t, []):
                for n in (r or {}).get("notes", []):
                    notes.append(f"{name} = {v:g}: {n}")
        order = sorted(range(len(vals)), key=lambda j: vals[j])
        mine = [c for c in (closings or []) if c["sweep"] == i]
        ext = {}
        for c in mine:
            ext.setdefault((c["j_in"], c["k_in"]), []).extend((v, w) for v, w in c["found"])
        traced = assemble([vals[j] for j in order], [per_value[j] for j in order], slack, ext)
        checks = _apply_arcs(traced, [r["arc"] for r in (arcs or []) if r["status"] == "ok" and r["arc"]["sweep"] == i],
                             study.spec.boundaries.slope_tol_deg)
        failed_arcs = [f"{r['id']}: {r.get('reason', '')}" for r in (arcs or [])
                       if r["status"] != "ok" and r.get("arc_spec", {}).get("sweep") == i]
        by_key = {tuple(k): reg["id"] for reg in traced["regions"] for k in reg["chain"]}
        out.append(dict(index=i, parameter=a.parameter, symbol=_SYMBOLS.get(name, a.parameter),
                        label=a.label or LABELS.get(name, a.parameter), nominal=info["nominal"], log=info["log"],
                        values=vals, failed=[w is None for w in per_value], windows=[w or [] for w in per_value],
                        **traced, closings=[dict(region=by_key.get((c["j_in"], c["k_in"])), side=c["side"],
                                                 between=c["between"], kind=c.get("kind", "closes"))
                                            for c in mine],
                        arcs=checks, notes=notes + [f"arclength piece failed: {f}" for f in failed_arcs]))
    return dict(method="boundaries", study=study.spec.name, slope_tol_deg=study.spec.boundaries.slope_tol_deg,
                slopes_deg=[study.slopes[0], study.slopes[-1]], coarse_step_deg=study.spec.slopes.step_deg,
                nominal_slope_deg=math.degrees(study.base.slope), types=list(BOUNDARY_TYPES),
                sweeps=_without(out, "jacobian_inside"))


def _without(obj, key: str):
    """A copy of nested dicts and lists without the entries ``key`` (the seeds' warm-start
    Jacobians stay in the task records)."""
    if isinstance(obj, dict):
        return {k: _without(v, key) for k, v in obj.items() if k != key}
    if isinstance(obj, list):
        return [_without(v, key) for v in obj]
    return obj


def window_hints(w: dict, rows: Optional[list] = None, solved: Optional[list] = None) -> list[dict]:
    """Seeds from a window ({slope, x, x_slope}: the fixed point x found at x_slope, to be
    turned with the ground to slope): its centre, from the end nearest the middle turned to
    it; the stable gait with multipliers nearest the middle among ``rows`` (the window's
    value's first-pass rows) and ``solved`` (every other row solved there: located ends,
    seeds), at its own slope; and its two ends. The two centre seeds find different windows:
    on the consistent nominal, m_b = 0.094 kg has a window only from the located gait at
    -3.49 deg of m_b = 0.111 (the end's gait turned 1.26 deg to the middle met the ground at
    its first step), and l_bx = 0.0025 m only from the end's gait turned to the middle (the
    coarse gait at -2.5 deg of l_bx = 0.005 scuffs there). With ``rows``, an end where a
    constraint bounds the window is replaced by the stable coarse gait inside the window
    nearest to it: the end's gait sits on the constraint (zero clearance), and continued to
    the next parameter value its first step violates it (seen: the consistent nominal's
    window at c = 0.79 ends in scuffing at -1.063 deg; seeded from there the value c = 0.5
    found no gait, seeded from the coarse gait at -1.5 deg it has a window). A stability end
    and an end at the end of the studied slopes (``slope_range``: no constraint there) keep
    their own gait (replaced, the steep end -5.5 deg of the consistent nominal's window at
    l_bx = 0.04 m became the coarse gait at -2.5 deg, and l_bx = 0.05 m lost its window
    -5.5..-4.02 deg)."""
    ends = [w[e] for e in ("lo", "hi") if w[e].get("x_inside") is not None]
    if not ends:
        return []
    mid = 0.5 * (w["lo"]["bracket"][0] + w["hi"]["bracket"][0])
    lo, hi = sorted((w["lo"]["slope"], w["hi"]["slope"]))

    def inside(rs):
        return [r for r in rs or () if r.get("stable") and r.get("fixed_point") is not None
                and lo < r["slope_deg"] < hi]

    def from_row(r):
        return _hint(r["slope_deg"], r["fixed_point"], r["slope_deg"], r.get("jacobian"))

    near = min(ends, key=lambda e: abs(e["bracket"][0] - mid))
    hints = [_hint(mid, near["x_inside"], near["bracket"][0], near.get("jacobian_inside"))]
    centre = inside(list(rows or ()) + list(solved or ()))
    if centre:
        hints.append(from_row(min(centre, key=lambda r_: abs(r_["slope_deg"] - mid))))
    inner = inside(rows)
    for e in ends:
        h = _hint(e["bracket"][0], e["x_inside"], e["bracket"][0], e.get("jacobian_inside"))
        if inner and e.get("type") not in STABILITY_TYPES + ("slope_range",):
            h = from_row(min(inner, key=lambda r_: abs(r_["slope_deg"] - e["bracket"][0])))
        if h not in hints:
            hints.append(h)
    return hints


def boundaries_summary(doc: dict) -> dict:
    """summary.json of a boundaries study: the stable windows per value [[lo, hi, lo_type,
    hi_type], ...] with slopes to 0.001 deg (located to slope_tol_deg)."""
    return dict(study=doc["study"], method="boundaries", slope_tol_deg=doc["slope_tol_deg"],
                summary=[dict(parameter=s["parameter"], nominal=s["nominal"],
                              values=[dict(value=v, failed=f, windows=window_list(w))
                                      for v, f, w in zip(s["values"], s["failed"], s["windows"])],
                              closings=s.get("closings", []))
                         for s in doc["sweeps"]])
