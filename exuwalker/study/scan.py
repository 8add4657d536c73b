"""The grid algorithm of a task (steps 1-3 of :mod:`.worker`): parameter continuation from the
base gait to the task's value, continuation along the slope grid, seeding, one row per slope;
and the guesses it shares with the boundaries tasks (secant/parabola predictors, admissible
starts)."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import yaml

from ..analysis.shooting import find_fixed_point
from ..walker.kinematics import swing_foot_gap
from ..walker.params import model_from_dict
from .tasks import canonical_name
from .process import _ANCHORS, _params, check_interrupt, step_map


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

def scan_task(spec) -> _Scan:
    """The grid algorithm of one task (steps 1-3 of :mod:`.worker`): parameter continuation
    from the base gait to the task's value, the anchor moved to the nearest grid slope,
    continuation along the slope grid both ways, then seeding; one row per slope. One long
    function because the three stages share the rows, the log and the last converged
    (x, J) pairs that warm-start the next solve."""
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

def _substep_guess(f, x, done_at):
    """The guess at the fraction f of a parameter continuation: the polynomial through the
    substeps solved so far (``done_at``: (f, fixed point), the last one ``x``), at most two
    substep widths beyond the last, else x."""
    if len(done_at) < 2:
        return x
    g = predict_fixed_point(f, done_at[-1], done_at[-3:-1][::-1])
    return x if g is None else g
