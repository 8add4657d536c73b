"""The per-task algorithm (paper Sec. IV, Fig. 7), run in a worker process or in the driver.

For one parameter value (1-D sweep) or value pair (2-D sweep), :func:`run_task`:

1. parameter continuation at the base model's slope: from the base gait (``initial_state``
   refined by Newton) to the task's value in a few substeps (more for values far from nominal);
2. the anchor gait moved to the grid slope nearest the nominal one (joint angles turned with
   the ground), then continuation along the slope grid in both directions while Newton
   converges, warm-started from the neighbour (secant guess, its Jacobian as ``jacobian0``);
3. seeding: every coarse-grid slope (``slopes.seed_every_deg``) not yet tried is solved from
   the nearest found fixed point, and continued from if it converges, so that disjoint
   windows are not missed. Slopes neither reached nor seeded are recorded as not attempted.

Every (value, slope) point becomes one row: converged, stable (``None`` = stability unknown),
multipliers, max |multiplier|, period, step length, speed, fixed point, or the failure reason.
Rows depend only on the task (deterministic), so 1 worker, N workers and Dask agree.

An exception inside a task becomes ``status: failed`` with its reason and traceback;
``KeyboardInterrupt`` (and any other BaseException) propagates and nothing is returned.
"""
from __future__ import annotations

import math
import os
import threading
import time
import traceback
from collections import OrderedDict
from pathlib import Path
from typing import Optional

import numpy as np
import yaml

from ..analysis.shooting import find_fixed_point
from ..walker.kinematics import swing_foot_gap
from ..walker.params import model_from_dict
from .tasks import canonical_name

__all__ = ["run_task", "step_map", "INTERRUPTED", "check_interrupt"]

_MAPS: "OrderedDict" = OrderedDict()       # per worker process: (WalkerParams, folder) -> StepMap
_ANCHORS: dict = {}                         # base model -> (x*, J) of the base gait
_PARAMS: dict = {}
_MAX_MAPS = 64

#: set by the driver's SIGINT handler: the task stops at its next solve (Exudyn may turn an
#: interrupt inside its solver into a failed solve; this makes sure it still stops the task)
INTERRUPTED = threading.Event()


def check_interrupt() -> None:
    """Raise KeyboardInterrupt if the driver was interrupted."""
    if INTERRUPTED.is_set():
        raise KeyboardInterrupt


def _params(base_dict, base_dir, changes):
    key = (yaml.safe_dump(base_dict, sort_keys=True), base_dir, tuple(sorted(changes.items())))
    p = _PARAMS.get(key)
    if p is None:
        base = model_from_dict(base_dict, base_dir=Path(base_dir))
        p = base.replace(**changes, x0=None) if changes else base.replace(x0=None)
        if len(_PARAMS) > 4096:
            _PARAMS.clear()
        _PARAMS[key] = p
    return p


def _map_key(params):
    """Cache key of a step map: the parameters and the folder relative file names (a points
    foot's CSV) are resolved against; WalkerParams equality alone ignores the folder."""
    return params, str(Path(params.base_dir).resolve())


def step_map(params):
    """The worker's StepMap for ``params`` (built once, reused; LRU of 64)."""
    from ..exudyn import make_step_map
    key = _map_key(params)
    P = _MAPS.get(key)
    if P is None:
        P = make_step_map(params)
        _MAPS[key] = P
        if len(_MAPS) > _MAX_MAPS:
            _MAPS.popitem(last=False)
    else:
        _MAPS.move_to_end(key)
    return P


def _shift(x, d_deg):
    """Turn the configuration with the ground: a slope change of d (deg) adds d to both
    absolute thigh angles (the ground-frame pose, and so the foot contacts, stay the same)."""
    x = np.array(x, float)
    x[[0, 2]] += math.radians(d_deg)
    return x


def _admissible(P, x):
    """Lift a guess whose trailing (swing) foot is below the ground onto it, by turning the
    swing thigh (secant on the foot gap); a guess above the ground is left alone."""
    x = np.array(x, float)
    g = swing_foot_gap(P.p, P.model.foot, x[:4])
    if g >= -1e-7:
        return x
    a, ga = x[2], g
    b = a + 1e-4
    for _ in range(12):
        x[2] = b
        gb = swing_foot_gap(P.p, P.model.foot, x[:4])
        if abs(gb) < 1e-10 or gb == ga:
            break
        a, ga, b = b, gb, b - gb * (b - a) / (gb - ga)
    if swing_foot_gap(P.p, P.model.foot, x[:4]) < 0:
        x[2] += 1e-9
    return x


def _solve(P, guess, J, search, max_iter=None, stability=None, estimate=True, retry=True, predictor=False):
    """The gait from ``guess`` (warm Jacobian ``J``); once more with a fresh Jacobian where a
    warm one failed (``retry``). ``predictor``: a continuation substep's guess for the next
    solve (gait.find_fixed_point), never a row."""
    mi = max_iter or search["max_iter"]
    if stability is None:
        stability = search.get("stability", "forward")
    check_interrupt()
    guess = _admissible(P, guess)
    g = find_fixed_point(P, guess, tol=search["tol"], max_iter=mi, jacobian0=J, stability=stability,
                         record=False, error_estimate=estimate, stall_tol=search.get("stall_tol"),
                         predictor=predictor)
    if retry and not g.converged and J is not None and g.reason.startswith(("Newton step failed", "singular")):
        # a stale warm-start Jacobian: retry with a fresh finite-difference one
        check_interrupt()
        g2 = find_fixed_point(P, guess, tol=search["tol"], max_iter=mi, stability=stability, record=False,
                              error_estimate=estimate, stall_tol=search.get("stall_tol"))
        if g2.converged or not g.converged:
            g = g2
    return g


def _n_substeps(v, ax, n_max):
    """Substeps of the parameter continuation from the nominal value to v: n_max for the
    sweep value farthest from the nominal, fewer for nearer ones, 0 at the nominal."""
    v0 = ax["nominal"]
    if v == v0:
        return 0
    lo, hi = ax["span"]
    if ax["log"]:
        f = abs(math.log(v / v0)) / max(abs(math.log(lo / v0)), abs(math.log(hi / v0)), 1e-12)
    else:
        f = abs(v - v0) / max(abs(lo - v0), abs(hi - v0), 1e-300)
    return max(1, math.ceil(f * n_max - 1e-9))


def _between(v, ax, f):
    """The value a fraction f of the way from the nominal to v (geometric on log axes)."""
    v0 = ax["nominal"]
    if f >= 1.0:
        return v
    return float(v0 * (v / v0) ** f) if ax["log"] else float(v0 + (v - v0) * f)


def _base_gait(spec):
    """The gait of the base model at its own slope (cached per worker)."""
    key = (yaml.safe_dump(spec["base"], sort_keys=True), spec["base_dir"], tuple(sorted(spec["search"].items())))
    hit = _ANCHORS.get(key)
    if hit is None:
        base = model_from_dict(spec["base"], base_dir=Path(spec["base_dir"]))
        P = step_map(base.replace(x0=None))
        g = _solve(P, np.array(base.x0), None, spec["search"])
        hit = (g.fixed_point if g.converged else np.array(base.x0), g.jacobian, g.converged, g.reason)
        _ANCHORS[key] = hit
    return hit


def _row(task, slope, g, source, from_slope, record, computed=True):
    """A points row of GaitResult g at ``slope`` [deg]; ``computed``: whether its multipliers
    were asked for (a converged gait solved without them is ``not_computed``)."""
    d = dict(task=task["id"], **{f"p{i}": k for i, k in enumerate(task["changes"])},
             **{f"v{i}": v for i, v in enumerate(task["changes"].values())}, slope_deg=slope,
             attempted=g is not None, source=source, from_slope_deg=from_slope)
    if g is None:
        d.update(converged=False, stable=False, multipliers=None, max_abs_multiplier=None, period=None,
                 step_length=None, speed=None, reason="not attempted (not reached by continuation, not on the seed grid)")
        return d
    gd = g.to_dict(slope_deg=slope)
    for k in ("converged", "stable", "stability", "error_estimate", "multipliers", "max_abs_multiplier", "period",
              "step_length", "speed", "reason", "residual", "iterations"):
        d[k] = gd[k]
    if g.converged and g.multipliers is None:
        d["stable"] = None                  # stability unknown (e.g. a perturbed step failed)
        if not computed:
            d["stability"] = "not_computed"
    if record.get("fixed_point"):
        d["fixed_point"] = gd["fixed_point"]
        if g.converged and g.jacobian is not None:
            # the step map's Jacobian at the gait (task records only, not points.csv): the
            # warm start of Newton where a seed or probe starts from this gait
            d["jacobian"] = np.asarray(g.jacobian, float).tolist()
    if record.get("metrics"):
        d["metrics"] = gd["metrics"]
    if record.get("events"):
        d["events"] = gd["events"]
    return d


def _compute(spec) -> dict:
    """One task: the slope scan, and for ``method: boundaries`` the located window ends."""
    if spec.get("arc") is not None:
        return _arc(spec)
    if spec.get("probe_hints") is not None:
        return _probe(spec)
    if spec.get("seed_hints") is not None:
        return _seed_pass(spec)
    scan = _scan(spec)
    out = dict(rows=scan.rows, log=scan.log, anchor_converged=scan.anchor_ok)
    if spec.get("method") == "boundaries":
        out.update(_boundaries(spec, scan))
    return out


class _Scan:
    """The slope scan of one task: ``rows`` (one per grid slope), ``log``, ``anchor_ok``,
    ``tried`` {slope index: (GaitResult, source, from slope)}, ``map_at(slope_deg)``."""

    def __init__(self, **kw):
        self.__dict__.update(kw)


def _map_at(spec, changes=None):
    """map_at(slope_deg) -> the worker's step map of this task's parameters (or ``changes``)
    at that slope."""
    changes = spec["task"]["changes"] if changes is None else changes

    def map_at(slope_deg):
        return step_map(_params(spec["base"], spec["base_dir"], {**changes, "slope_deg": slope_deg}))
    return map_at


def _scan(spec) -> _Scan:
    task, slopes, search = spec["task"], spec["slopes"], spec["search"]
    estimate = spec.get("method") != "boundaries"     # boundaries estimate at the located ends
    base = model_from_dict(spec["base"], base_dir=Path(spec["base_dir"]))
    s0 = math.degrees(base.slope)
    log = []
    # 1. parameter continuation at the base slope, from the base gait to the task's values
    x, J, ok, why = _base_gait(spec)
    if not ok:
        log.append(f"base gait not found ({why}); continuing from initial_state")
    changes = task["changes"]
    n = max(_n_substeps(v, ax, search["substeps"]) for v, ax in zip(changes.values(), task["axes"]))
    anchor_ok = True
    f_done, halvings = 0.0, 0
    psi0_key = next((k for k in changes if canonical_name(k) == "knee.psi0_deg"), None)
    psi0_now = base.get("knee.psi0_deg")
    done_at = [(0.0, np.asarray(x, float))]     # (f, fixed point) of the substeps so far
    while n and f_done < 1.0 - 1e-12:
        f = min(1.0, f_done + 1.0 / (n * 2 ** halvings))
        ch = {name: _between(v, ax, f) for (name, v), ax in zip(changes.items(), task["axes"])}
        p = _params(spec["base"], spec["base_dir"], {**ch, "slope_deg": s0})
        guess = x
        if psi0_key is not None:            # knees sit on their caps: move psi with psi0
            guess = np.array(x, float)
            guess[[1, 3]] += math.radians(ch[psi0_key] - psi0_now)
        else:                               # the secant (parabola) through the substeps before
            guess = _substep_guess(f, x, done_at)
        g = _solve(step_map(p), guess, J, search, stability=False, retry=False, predictor=True)
        if g.converged:
            x, f_done = g.fixed_point, f
            done_at.append((f, np.asarray(x, float)))
            if g.jacobian is not None:
                J = g.jacobian      # the next substep starts from this one's (Broyden) Jacobian
            if psi0_key is not None:
                psi0_now = ch[psi0_key]
            halvings = max(0, halvings - 1)
        elif halvings < 3:
            halvings += 1                   # shorter parameter step
        else:
            anchor_ok = False
            log.append(f"parameter continuation stopped at {ch}: {g.reason}")
            break
    if psi0_key is not None and psi0_now != changes[psi0_key]:
        x = np.array(x, float)
        x[[1, 3]] += math.radians(changes[psi0_key] - psi0_now)
    # 2. continuation along the slope grid from the grid slope nearest the nominal one
    ns = len(slopes)
    found: dict[int, object] = {}
    tried: dict[int, tuple] = {}
    j0 = int(np.argmin([abs(s - s0) for s in slopes]))
    maps = {}

    def P_at(j):
        if j not in maps:
            maps[j] = step_map(_params(spec["base"], spec["base_dir"], {**changes, "slope_deg": slopes[j]}))
        return maps[j]

    # method: boundaries locates every end between a found gait and a failed coarse solve
    # and solves again from within 0.01 deg before it takes "no gait" (boundaries.locate),
    # and its seed pass starts every value's windows from its neighbours' (_seed_pass): one
    # attempt per coarse slope is enough there (a failed one cost up to 4 solves, measured: a
    # quarter of a value's steps)
    thrifty = spec.get("method") == "boundaries"

    def attempt(j, guess, J_, source, from_j, max_iter=None, retry=True):
        g = _solve(P_at(j), guess, J_, search, max_iter=max_iter, estimate=estimate, retry=retry)
        tried[j] = (g, source, slopes[from_j] if from_j is not None else s0)
        if g.converged:
            found[j] = g
        return g

    def sweep(j_start, direction):
        j = j_start + direction
        while 0 <= j < ns and j not in tried:
            a = found.get(j - direction)
            b = found.get(j - 2 * direction)
            Jw = a.jacobian
            if b is not None:
                # secant (equal spacing), or the parabola through the gait before b too
                c = found.get(j - 3 * direction)
                guess = predict_fixed_point(slopes[j], (slopes[j - direction], a.fixed_point),
                                            [(slopes[j - k * direction], g_.fixed_point)
                                             for k, g_ in ((2, b), (3, c)) if g_ is not None])
                g = attempt(j, guess, Jw, "continuation", j - direction, retry=not thrifty)
                if not g.converged and not thrifty:
                    g = attempt(j, _shift(a.fixed_point, slopes[j] - slopes[j - direction]), Jw,
                                "continuation", j - direction)
            else:
                g = attempt(j, _shift(a.fixed_point, slopes[j] - slopes[j - direction]), Jw,
                            "continuation", j - direction, retry=not thrifty)
            if not g.converged:
                break
            j += direction

    g = attempt(j0, _shift(x, slopes[j0] - s0), J, "anchor" if anchor_ok else "anchor_guess", None)
    if g.converged:
        sweep(j0, +1)
        sweep(j0, -1)
    # 3. seeds on the coarse grid from the nearest found fixed point
    step = spec["seed_every"]
    coarse = sorted(set(list(range(0, ns, step)) + [ns - 1]))
    while True:
        todo = [j for j in coarse if j not in tried]
        if not todo:
            break
        if found:
            # the untried coarse slope closest to a found gait (ties: lower index)
            j, src = min(((j, min(found, key=lambda i: (abs(i - j), i))) for j in todo),
                         key=lambda t: (abs(t[0] - t[1]), t[0]))
            a = found[src]
            xg, Jg = _shift(a.fixed_point, slopes[j] - slopes[src]), a.jacobian
        else:
            j = min(todo, key=lambda i: (abs(i - j0), i))
            src, xg, Jg = None, _shift(x, slopes[j] - s0), J
        g = attempt(j, xg, Jg, "seed", src, max_iter=search["seed_max_iter"], retry=not thrifty)
        if g.converged:
            sweep(j, +1)
            sweep(j, -1)
    rows = [_row(task, slopes[j], tried[j][0] if j in tried else None,
                 tried[j][1] if j in tried else None, tried[j][2] if j in tried else None, spec["record"])
            for j in range(ns)]
    return _Scan(rows=rows, log=log, anchor_ok=anchor_ok, tried=tried, map_at=_map_at(spec))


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


#: the largest correction of a guess's parabola against its line, as a share of the line's
#: own move from the warm gait (measured on the first design's Fig. 7 coarse gaits, 530
#: triples 1 deg apart, 0.45 deg beyond: median 0.057, max 0.139)
PARABOLA_SHARE = 0.25


def predict_fixed_point(s, warm, others):
    """The fixed point at s (a slope [deg], or the fraction of a parameter continuation) on
    the polynomial through the gait ``warm`` = (s_w, x) and at most two of ``others`` (gaits
    of the same branch), or None where they neither bracket s nor lie behind warm.
    Interpolation where one of them lies beyond s (with the nearest one behind warm, a
    parabola); else extrapolation beyond warm by at most twice its distance to the nearest
    gait behind it: the secant through that gait, or the parabola through the next one too.
    A parabola that moves the guess off the line through its two nearest points by more than
    PARABOLA_SHARE of what the line moves it off warm's fixed point (gaits of different
    branches, a fold between them) is not used: the line is. (On the first design the
    secant's first guesses in a location left |P(x) - x| ~ 0.1: 2-3 Newton steps.)"""
    s_w, x_w = warm
    pts = [(sl, x) for sl, x in others if sl != s_w and sl != s]
    if not pts or s == s_w:
        return None
    d = s - s_w
    ahead = sorted((p for p in pts if (p[0] - s_w) * d > 0 and abs(p[0] - s_w) > abs(d)), key=lambda p: abs(p[0] - s))
    back = sorted((p for p in pts if (p[0] - s_w) * d < 0), key=lambda p: abs(p[0] - s_w))
    if ahead:
        line = [(s_w, x_w), ahead[0]]
        curve = line + back[:1]
    elif back and abs(d) <= 2.0 * abs(s_w - back[0][0]):
        line = [(s_w, x_w), back[0]]
        curve = line + back[1:2]
    else:
        return None
    x_line = _lagrange(line, s)
    if len(curve) < 3:
        return x_line
    x_curve = _lagrange(curve, s)
    if np.max(np.abs(x_curve - x_line)) > PARABOLA_SHARE * np.max(np.abs(x_line - x_w)):
        return x_line
    return x_curve


def _lagrange(nodes, s):
    """The polynomial through the (s, x) ``nodes`` at s."""
    out = np.zeros_like(nodes[0][1])
    for i, (si, xi) in enumerate(nodes):
        w = 1.0
        for j, (sj, _) in enumerate(nodes):
            if j != i:
                w *= (s - sj) / (si - sj)
        out = out + w * xi
    return out


def _estimator(map_at, spec):
    """estimate(point) -> error_estimate dict of a stable gait found by the evaluator."""
    from ..analysis.shooting import estimate_errors

    def estimate(pt):
        check_interrupt()
        P, x, J = map_at(pt.slope), pt.gait.fixed_point, pt.gait.jacobian
        if J is None or getattr(P, "finer", None) is None:
            return None
        with P.frozen_at(x) as r:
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


def _substep_guess(f, x, done_at):
    """The guess at the fraction f of a parameter continuation: the polynomial through the
    substeps solved so far (``done_at``: (f, fixed point), the last one ``x``), at most two
    substep widths beyond the last, else x."""
    if len(done_at) < 2:
        return x
    g = predict_fixed_point(f, done_at[-1], done_at[-3:-1][::-1])
    return x if g is None else g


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
    [[p, slope], ...], how it ended, the landing slope at p_b against the end located there."""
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


def run_task(spec) -> dict:
    """Run one task in this process. An Exception becomes ``status: failed`` with its reason
    (type, message, file:line) and the traceback; BaseExceptions (KeyboardInterrupt,
    SystemExit) propagate. ``meta`` (wall time, pid) is the only part that varies between runs."""
    t0 = time.perf_counter()
    task = spec["task"]
    try:
        out = _compute(spec)
        res = dict(id=task["id"], task=task, status="ok", reason="", **out)
    except Exception as err:                        # noqa: BLE001 - recorded with its traceback
        tb = traceback.extract_tb(err.__traceback__)
        where = f" ({Path(tb[-1].filename).name}:{tb[-1].lineno})" if tb else ""
        res = dict(id=task["id"], task=task, status="failed",
                   reason=f"{type(err).__name__}: {err}{where}".replace("\n", " "), rows=[], log=[],
                   traceback="".join(traceback.format_exception(type(err), err, err.__traceback__)))
    check_interrupt()
    res["meta"] = dict(wall_s=time.perf_counter() - t0, pid=os.getpid(),
                       points=sum(1 for r in res["rows"] if r.get("attempted")))
    return res
