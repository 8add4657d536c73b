"""The tasks of ``method: boundaries`` (:mod:`exuwalker.analysis.boundary_trace` does the
analysis): the evaluator, error estimator and period-two check handed to ``trace_value``,
the seed pass (windows from the neighbours' gaits), the closing probes and the arclength
pieces between values."""
from __future__ import annotations

import math
from typing import Optional

import numpy as np

from ..analysis.shooting import find_fixed_point
from ..hybrid.stepmap import capability
from .process import _params, check_interrupt, step_map
from .scan import _admissible, _map_at, _row, _shift, _solve, _substep_guess, predict_fixed_point


# ------------------------------------------------------------------ method: boundaries
def _evaluator(spec, map_at, extra_rows):
    """evaluate(slope, warm, full, source) -> Point for boundaries.trace_value: the gait at
    ``slope`` [deg] warm-started from the Point ``warm`` (its fixed point turned with the
    ground, its Jacobian), with multipliers if ``full``; every solve becomes a row."""
    from ..analysis.boundaries import failure_code, point_of
    task, search, record = spec["task"], spec["search"], spec["record"]

    def evaluate(slope, warm, full=True, source="locate", behind=None):
        slope = float(round(slope, 10))
        P = map_at(slope)
        guess = _admissible(P, _predict(slope, warm, behind))
        stability = search.get("stability", "forward") if full else False
        check_interrupt()
        g = find_fixed_point(P, guess, tol=search["tol"], max_iter=min(8, search["seed_max_iter"]),
                             jacobian0=warm.gait.jacobian, stability=stability, record=False,
                             error_estimate=False, stall_tol=search.get("stall_tol"))
        if not g.converged and failure_code(g.reason) == "no_convergence":
            # Newton ran out of iterations or stopped descending while every step succeeded:
            # the warm Jacobian (a Broyden estimate where the warm gait's multipliers were not
            # computed) can be too poor for that (seen: 1.5e-4 left after 8 iterations, 0.01
            # deg inside a grazing end); once more with a fresh finite-difference Jacobian.
            # (No retry after a step-map failure: near a boundary those are the map's, and a
            # retry doubles their cost, measured: 48 steps.)
            check_interrupt()
            g = find_fixed_point(P, guess, tol=search["tol"], max_iter=search["seed_max_iter"],
                                 stability=stability, record=False, error_estimate=False,
                                 stall_tol=search.get("stall_tol"))
        row = _row(task, slope, g, source, warm.slope, record, computed=full)
        extra_rows.append(row)
        p = point_of(slope, g, full, row)
        p.warm_distance = abs(slope - warm.slope)
        return p
    return evaluate

def _predict(slope, warm, behind=None):
    """The guess at ``slope`` [deg] from the gait of the Point ``warm`` and ``behind`` (None, a
    Point or a sequence of Points: other gaits of warm's branch at this parameter value), by
    :func:`predict_fixed_point`; warm's fixed point turned with the ground where no other gait
    helps."""
    xw = np.asarray(warm.gait.fixed_point, float)
    others = behind if isinstance(behind, (list, tuple)) else [behind]
    nodes = [(p.slope, np.asarray(p.gait.fixed_point, float)) for p in others
             if getattr(getattr(p, "gait", None), "fixed_point", None) is not None
             and getattr(p, "converged", True)]
    x = predict_fixed_point(slope, (warm.slope, xw), nodes)
    return _shift(xw, slope - warm.slope) if x is None else x

def _estimator(map_at, spec):
    """estimate(point) -> error_estimate dict of a stable gait found by the evaluator."""
    from ..analysis.error_estimates import estimate_errors

    def estimate(pt):
        check_interrupt()
        P, x, J = map_at(pt.slope), pt.gait.fixed_point, pt.gait.jacobian
        if J is None or getattr(P, "finer", None) is None:
            return None
        freeze = capability(P, "frozen_at")
        if freeze is None:                  # a map without step schedules (the arc tree)
            r = P(x, record=False)
            return estimate_errors(P, x, r, J) if r.ok else None
        with freeze(x) as r:
            if not r.ok:
                return None
            return estimate_errors(P, x, r, J)
    return estimate

def _period_two(map_at, spec):
    """period_two(point) -> stability of the period-two gait found past a period doubling."""
    from ..analysis.shooting import find_period_two

    def period_two(pt):
        check_interrupt()
        J = pt.gait.jacobian
        # DP^2 ~ J J near the period-one gait: the Newton start of the period-two solve
        g = find_period_two(map_at(pt.slope), pt.gait.fixed_point, jacobian_=J,
                            tol=spec["search"]["tol"], max_iter=spec["search"]["seed_max_iter"],
                            stability="forward", record=False, error_estimate=False,
                            jacobian0=None if J is None else J @ J)
        return g.stability if g.converged else "none"
    return period_two

def _wants_period_two(spec) -> bool:
    """Whether this task checks for period-two gaits past its period doublings."""
    mode = spec["boundaries"]["period_two"]
    if mode == "nominal":
        return all(abs(v - ax["nominal"]) <= 1e-9 * max(1.0, abs(ax["nominal"]))
                   for v, ax in zip(spec["task"]["changes"].values(), spec["task"]["axes"]))
    return mode == "all"

def _boundaries(spec, scan) -> dict:
    from ..analysis.boundaries import point_of
    coarse = []
    for j, (g, _, from_slope) in scan.tried.items():
        pt = point_of(spec["slopes"][j], g, True, scan.rows[j])
        pt.warm_distance = abs(spec["slopes"][j] - from_slope)      # from its coarse neighbour or the anchor
        coarse.append(pt)
    extra_rows: list = []
    tr = _trace_value(coarse, _evaluator(spec, scan.map_at, extra_rows), spec, scan.map_at,
                      spec["boundaries"]["dip_margin"])
    return dict(extra_rows=extra_rows, windows=[w.to_dict() for w in tr.windows], notes=tr.notes)

def _from_neighbour(spec, h, slope, map_at, known=None):
    """The gait at this task's parameters and ``slope`` [deg] from a neighbour's fixed point
    (hint ``h``: x at x_slope, found at the parameters ``from_changes``): turned with the ground
    to the slope and solved there at the neighbour's parameters, then continued in the
    parameters in three substeps (geometric on log axes; Newton without multipliers), then
    solved with multipliers. A seed across a whole parameter step (up to 19% on the Fig. 7
    axes) without the continuation missed a 0.43 deg window (I_a = 0.0199). ``known``: a gait
    this value already has at the slope (its fixed point); a seed that converges to it
    (within ``SAME_GAIT``) is returned without multipliers (they are that gait's)."""
    search = spec["search"]
    x = _shift(h["x"], slope - h["x_slope"])
    # the first substep starts from the hint's Jacobian (the neighbour's, at its gait; a
    # fresh one costs 8 walking steps, a third of a coexistence seed's), each later one
    # from the last one's
    J = _matrix(h.get("jacobian"))
    src = h.get("from_changes")
    done_at = []                    # (f, fixed point) of the substeps so far (guesses' secant)
    if src:
        changes, axes = spec["task"]["changes"], spec["task"]["axes"]
        for f in ((0.0,) if slope != h["x_slope"] else ()) + (1 / 3, 2 / 3):
            ch = {}
            for (name, v), ax in zip(changes.items(), axes):
                a = src.get(name, v)
                ch[name] = float(a * (v / a) ** f) if ax["log"] and a > 0 and v > 0 else float(a + (v - a) * f)
            g = _solve(_map_at(spec, ch)(slope), _substep_guess(f, x, done_at), J, search, stability=False,
                       estimate=False, retry=False, predictor=True)
            if not g.converged:
                break
            x, J = g.fixed_point, g.jacobian
            done_at.append((f, np.asarray(x, float)))
    x = _substep_guess(1.0, x, done_at)
    if known is None:
        return _solve(map_at(slope), x, J, search, max_iter=search["max_iter"], estimate=False)
    g = _solve(map_at(slope), x, J, search, max_iter=search["max_iter"], stability=False, estimate=False)
    if not g.converged or _distance(g.fixed_point, known) <= SAME_GAIT:
        return g
    return _solve(map_at(slope), g.fixed_point, g.jacobian, search, max_iter=search["max_iter"], estimate=False)

def _matrix(rows) -> Optional[np.ndarray]:
    """A Jacobian stored as nested lists (a row's ``jacobian``, an end's ``jacobian_inside``)
    as an array; None stays None (Newton then differences one afresh)."""
    return None if rows is None else np.asarray(rows, float)

#: [rad, rad/s] a seeded gait this close to the value's own gait at that slope is that gait
SAME_GAIT = 1e-3

def _distance(x, y) -> float:
    """max |x - y| of two section states [rad, rad/s]."""
    return float(np.max(np.abs(np.asarray(x, float) - np.asarray(y, float))))

def _seed_pass(spec) -> dict:
    """A task of the seed pass at one parameter value (``seed_hints``: [{"slope", "x",
    "x_slope", "from", "kind"}], boundaries.window_hints of the neighbours' windows):

    * kind ``missing``: a neighbour's window overlaps no window here; a stable gait found
      from it is a missed window, traced through the first pass's non-stable points
      (``neighbours``: the rows of the first pass) and every gait solved from the earlier
      hints (:class:`_Traced`);
    * kind ``coexistence``: a neighbour's window overlaps one here; the gait found from it at
      a slope where the first pass has a gait (its row's fixed point) is compared with that
      gait: farther than 1e-3 (rad, rad/s) is a second, coexisting gait (two ways to walk),
      whose window (if it is stable) is traced by marching along the slope and marked
      ``branch: coexisting``."""
    from ..analysis.boundaries import point_of
    from .boundary_documents import window_contains
    task, record = spec["task"], spec["record"]
    map_at = _map_at(spec)
    extra_rows: list = []
    evaluate = _evaluator(spec, map_at, extra_rows)
    unstable_first = [p for p in (_point_from_row(r) for r in spec["neighbours"] if r.get("attempted"))
                      if not p.stable]
    rows_at = {r["slope_deg"]: r for r in spec["neighbours"] if r.get("converged") and r.get("fixed_point")}
    windows, notes = [], []                     # the coexisting branches' windows
    missing = _Traced(evaluate, spec, map_at, unstable_first)

    def inside(s, kinds):
        return any(window_contains(w, s) for w in windows + missing.windows if w.get("branch", "missing") in kinds)
    for h in spec["seed_hints"]:
        s = float(h["slope"])
        kind = h.get("kind", "missing")
        if inside(s, {kind} if kind == "coexistence" else {"missing"}):
            continue
        other = rows_at.get(s) if kind == "coexistence" else None
        g = _from_neighbour(spec, h, s, map_at, known=None if other is None else other["fixed_point"])
        same = g.converged and g.multipliers is None and other is not None     # the first pass's gait
        row = _row(task, s, g, "seed_neighbour" if kind == "missing" else "seed_coexistence", s, record,
                   computed=not same)
        if same:
            row["reason"] = (f"the first pass's gait at this slope (|dx| = "
                             f"{_distance(g.fixed_point, other['fixed_point']):.1e}); multipliers not computed again")
        extra_rows.append(row)
        pt = point_of(s, g, True, row)
        if kind == "coexistence":
            if other is None or not g.converged:
                continue
            dx = _distance(other["fixed_point"], g.fixed_point)
            if dx <= SAME_GAIT:
                continue
            notes.append(f"a second gait at {s:g} deg (|dx| = {dx:.3g} from the first pass's), {pt.cls}, "
                         f"seeded from value index {h['from']}")
            if pt.stable:
                for w in _march_window(pt, evaluate, spec, map_at):
                    windows.append(dict(w, branch="coexistence"))
            continue
        if not pt.stable:
            continue
        # the first pass has no non-stable gait on a side (it attempted no slope there): march
        # to the window's end on that side, so that no end is taken for the end of the slope
        # range (seen: a seeded window -4.5..-3.5 deg with both ends "range"). Every
        # non-stable first-pass point is traced through, not just the nearest on each side:
        # where the nearest proves a stable gait when solved from within the window (a first-
        # pass Newton from a distant guess failed there), the window goes on to the next one
        # (with only the nearest two it ended there, typed slope_range; seen on the consistent
        # nominal, m_b = 0.094 kg: -4.5..-3.5 deg, both ends such points)
        march = not any(p.slope < s for p in unstable_first) or not any(p.slope > s for p in unstable_first)
        missing.add(pt, march)
        notes.append(f"window seeded from value index {h['from']} at {s:g} deg")
    windows += missing.windows
    notes += missing.notes
    return dict(rows=[], extra_rows=extra_rows, windows=windows, notes=notes, log=[], anchor_converged=True)

def _trace_value(pts, evaluate, spec, map_at, dip_margin, done=None):
    """boundaries.trace_value with this task's settings (tolerance, error estimates, period
    two)."""
    from ..analysis.boundary_trace import trace_value
    opts = spec["boundaries"]
    return trace_value(pts, evaluate, opts["slope_tol_deg"], dip_margin=dip_margin,
                       estimate=_estimator(map_at, spec) if opts["error_estimate"] else None,
                       period_two=_period_two(map_at, spec) if _wants_period_two(spec) else None, done=done)

def _trace(pts, evaluate, spec, map_at, done=None, notes: Optional[list] = None) -> list[dict]:
    """The windows (dicts) traced from points without a dip search (seeds, probes); ``done``:
    boundaries.trace_value's cache of located ends; the trace's notes are appended to
    ``notes`` (those not there yet: a value traced again repeats them)."""
    tr = _trace_value(pts, evaluate, spec, map_at, -1.0, done)
    if notes is not None:
        notes.extend(n for n in tr.notes if n not in notes)
    return [w.to_dict() for w in tr.windows]

class _Traced:
    """The windows at one parameter value traced from every gait solved there so far, for a
    task that solves from several hints (seeds, probes): each stable gait found from a hint
    joins the points (with ``march``, also the gaits of a march from it to the window's ends)
    and the windows are traced again through all of them, the ends located before reused
    (``done``). Traced from its own gait alone, a second hint's window spanned an unstable gap
    that the first hint's trace had found (consistent nominal, c = 0.5 N m s/rad: stable to
    -1.608 deg, period doubled to max|lambda| 1.006 until -1.50, stable again): windows
    overlapped."""

    def __init__(self, evaluate, spec, map_at, points=()):
        self._evaluate, self.spec, self.map_at = evaluate, spec, map_at
        self.points, self.done, self.windows, self.notes = list(points), {}, [], []

    def evaluate(self, *args, **kw):
        p = self._evaluate(*args, **kw)
        if not p.presumed:      # (stable only presumed, no multipliers: not an end to trace from)
            self.points.append(p)
        return p

    def add(self, pt, march: bool) -> None:
        self.points.append(pt)
        if march:
            _march(pt, self.evaluate, self.spec)
        self.windows = _trace(self.points, self.evaluate, self.spec, self.map_at, self.done, self.notes)

def _march_window(pt, evaluate, spec, map_at) -> list[dict]:
    """The window around a stable gait ``pt`` on its own branch (:func:`_march`), its ends
    located."""
    return _trace(_march(pt, evaluate, spec), evaluate, spec, map_at)

def _march(pt, evaluate, spec) -> list:
    """March outward along the slope from a stable gait ``pt`` in coarse steps (each gait
    warm-started from the last stable one) until the gait is not stable or the slope range
    ends: the points solved, ``pt`` among them."""
    slopes = spec["slopes"]
    lo_s, hi_s = min(slopes), max(slopes)
    step = abs(slopes[1] - slopes[0]) if len(slopes) > 1 else 0.5
    pts = [pt]
    for direction in (-1.0, 1.0):
        prev = pt
        for k in range(1, 200):
            s_ = min(hi_s, max(lo_s, pt.slope + direction * k * step))
            q = evaluate(s_, prev, True, "march")
            pts.append(q)
            if not q.stable or s_ in (lo_s, hi_s):
                break
            prev = q
    return pts

def _probe(spec) -> dict:
    """A probe of the closing pass: at an intermediate parameter value (``task.changes``),
    solve from the window of the value next to it (``probe_hints``: boundaries.window_hints);
    from a stable gait, trace its window (:func:`_march_window`)."""
    from ..analysis.boundaries import point_of
    from .boundary_documents import window_contains
    task, record = spec["task"], spec["record"]
    map_at = _map_at(spec)
    extra_rows: list = []
    evaluate = _evaluator(spec, map_at, extra_rows)
    traced = _Traced(evaluate, spec, map_at)
    for h in spec["probe_hints"]:
        s0 = float(h["slope"])
        if any(window_contains(w, s0) for w in traced.windows):
            continue
        g = _from_neighbour(spec, h, s0, map_at)
        row = _row(task, s0, g, "probe", s0, record)
        extra_rows.append(row)
        pt = point_of(s0, g, True, row)
        if pt.stable:
            traced.add(pt, march=True)
    return dict(rows=[], extra_rows=extra_rows, windows=traced.windows, notes=traced.notes, log=[],
                anchor_converged=True)

def _arc(spec) -> dict:
    """A curve piece of the arclength pass (``arc``: boundaries.arc_segments): the boundary of
    type ``type`` traced from its located end at p_a to the next value p_b by pseudo-arclength
    continuation (:func:`.arclength.trace_arc`) in the plane (axis coordinate of p: log10 on
    log axes, slope [deg]); every gait solved becomes a row. Returns rows and ``arc``: points
    [[p, slope], ...], how it ended, the landing slope at p_b against the end located there. One long function
    because the evaluator, the stability check of the curve's points and the landing check
    share the step-map cache of the piece and its warm starts."""
    from ..analysis.arclength import ArcPoint, trace_arc
    from .boundary_documents import ARC_MONITOR
    from ..analysis.boundaries import point_of
    arc, task, search, record = spec["arc"], spec["task"], spec["search"], spec["record"]
    param, kind, log = arc["parameter"], arc["type"], arc["log"]
    ea, eb = arc["ends"]
    to_axis = (lambda v: math.log10(v)) if log else (lambda v: v)
    from_axis = (lambda c: 10.0 ** c) if log else (lambda c: c)
    extra_rows: list = []
    tol = spec["boundaries"]["slope_tol_deg"]
    monitor = ARC_MONITOR.get(kind)
    outward = math.copysign(1.0, ea["bracket"][1] - ea["bracket"][0])     # slope direction out of the window

    pc_a, pc_b = to_axis(arc["p"][0]), to_axis(arc["p"][1])
    x_a, x_b = (np.asarray(e["x_inside"], float) if e.get("x_inside") is not None else None for e in (ea, eb))

    def _guess(pc, slope):
        # the fixed point interpolated between the gaits at the two located ends (second order
        # in the parameter step, where the previous curve point alone is first order: near a
        # constraint a first-order guess's first step already violates it), turned to the slope
        f = (pc - pc_a) / (pc_b - pc_a)
        if x_b is None:
            return _shift(x_a, slope - ea["bracket"][0])
        s_lin = ea["bracket"][0] + f * (eb["bracket"][0] - ea["bracket"][0])
        return _shift(x_a + f * (x_b - x_a), slope - s_lin)

    def solve(pc, slope, guess, J_w, s_w, stability):
        p = from_axis(pc)
        P = step_map(_params(spec["base"], spec["base_dir"], {param: p, "slope_deg": slope}))
        check_interrupt()
        g = find_fixed_point(P, _admissible(P, guess), tol=search["tol"], max_iter=search["seed_max_iter"],
                             jacobian0=J_w, stability=stability, record=False, error_estimate=False,
                             stall_tol=search.get("stall_tol"))
        row = _row(dict(task, changes={param: p}), slope, g, "arclength", s_w, record, computed=bool(stability))
        extra_rows.append(row)
        return point_of(slope, g, bool(stability), row)

    def boundary(pc, slope, warm):
        slope = float(round(slope, 10))
        x_w, s_w, J_w, pc_w = warm
        near = pc_w is not None and abs(pc - pc_w) < 0.05 * abs(pc_b - pc_a)     # the corrector's own last solve
        guess = _shift(x_w, slope - s_w) if near else _guess(pc, slope)
        # a stability boundary's B is max|lambda| - 1; a constraint's is its monitor, solved
        # without multipliers (confirm() checks that the curve point's gait is stable)
        stability = search.get("stability", "forward") if monitor is None else False
        pt = solve(pc, slope, guess, J_w, s_w, stability)
        if not pt.converged and pt.reason.startswith("initial guess:"):
            # the guess's own step fails (seen: the trailing foot scuffing just after toe off,
            # 0.1 m behind the stance foot, where a gait exists): that says nothing about the
            # gait there; once more from the other guess (cheap: such a step fails early)
            pt = solve(pc, slope, _guess(pc, slope) if near else _shift(x_w, slope - s_w), J_w, s_w, stability)
        if not pt.converged or pt.cls == "unknown":
            return None
        w = (pt.gait.fixed_point, slope, pt.gait.jacobian, pc)
        if monitor is None:
            return pt.lam - 1.0, w
        if monitor not in pt.monitors:
            return None
        return pt.monitors[monitor], w

    def confirm(ap):
        """'' if the gait of a constraint curve's point is stable, else why not (the
        constraint no longer bounds stable gaits there). A landing within the location
        tolerance of the end located at p_b is that end, whose stable side is known: not
        solved again."""
        x_w, s_w, J_w, pc_w = ap.warm
        if landing_at_located_end(pc_w, ap.slope, (pc_a, pc_b), eb, kind, tol):
            return ""
        pt = solve(pc_w, s_w, x_w, J_w, s_w, search.get("stability", "forward"))
        if pt.cls == "unknown":
            # within FD_REACH of the constraint the perturbed steps of the multipliers cross
            # it: the gait one location tolerance further inside
            s_in = s_w - outward * tol
            pt = solve(pc_w, s_in, _shift(x_w, s_in - s_w), J_w, s_w, search.get("stability", "forward"))
        if pt.stable:
            return ""
        return (f"the gait at {param} = {from_axis(pc_w):.6g}, {s_w:.4f} deg is {pt.cls}"
                + (f" ({pt.reason})" if pt.cls == "unknown" and pt.reason else "")
                + ": the constraint no longer bounds stable gaits there")

    if monitor is None:
        width = ea["bracket"][1] - ea["bracket"][0]
        dB_ds = (ea["lam_outside"] - ea["lam_inside"]) / width \
            if ea.get("lam_outside") is not None and ea.get("lam_inside") is not None and width else 0.3 * outward
        inside = -1.0
    else:
        m_in = (ea.get("monitors_inside") or {}).get(monitor)
        z = ea.get("monitor_zero") if ea.get("monitor_zero") is not None else ea["slope"]
        dB_ds = -m_in / (z - ea["bracket"][0]) if m_in and z != ea["bracket"][0] else -1e-3 * outward
        inside = 1.0
    start = ArcPoint(to_axis(arc["p"][0]), ea["slope"],
                     warm=(np.asarray(ea["x_inside"], float), ea["bracket"][0], _matrix(ea.get("jacobian_inside")), None))
    tr = trace_arc(boundary, start, (to_axis(arc["p"][1]), eb["slope"]), dB_ds, tol, inside=inside,
                   n_sub=arc.get("n_sub", 2), max_points=arc.get("max_points", 12),
                   confirm=None if monitor is None else confirm)
    res = dict(points=[[from_axis(pt.p), pt.slope] for pt in tr.points], end=tr.end, reason=tr.reason,
               landing=tr.landing, located=eb["slope"], evals=tr.evals,
               landing_error=None if tr.landing is None else tr.landing - eb["slope"])
    return dict(rows=[], extra_rows=extra_rows, arc=res, windows=[], notes=[], log=[], anchor_converged=True)

def landing_at_located_end(pc, slope, chord, end, kind, tol) -> bool:
    """Whether an arclength point at axis coordinate ``pc`` and ``slope`` [deg] is the end
    ``end`` (dict) located at the chord's target value (``chord`` = (pc_a, pc_b)): it lies
    there, within ``tol`` [deg] of that end, which has the curve's type ``kind`` and a stable
    inside gait."""
    pc_a, pc_b = chord
    return (abs(pc - pc_b) <= 1e-9 * abs(pc_b - pc_a) and abs(slope - end["slope"]) <= tol
            and end.get("type") == kind and end.get("lam_inside") is not None and end["lam_inside"] < 1.0)

def _point_from_row(r):
    """A first-pass point restored from its row (classification only: no warm start)."""
    from ..analysis.boundaries import Point, failure_code
    if not r.get("converged"):
        return Point(r["slope_deg"], "no_gait", failure=failure_code(r.get("reason", "")), reason=r.get("reason", ""))
    mult = r.get("multipliers")
    if not mult:
        return Point(r["slope_deg"], "unknown")
    lead = complex(*mult[0])
    return Point(r["slope_deg"], "stable" if abs(lead) < 1 else "unstable", lam=abs(lead), lead=lead)
