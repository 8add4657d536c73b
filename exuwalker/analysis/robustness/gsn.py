"""The gait sensitivity norm (Hobbelen & Wisse 2007) for a step-down disturbance (issue 33).

Disturbance: a step down of e [m] at one heel strike (the one ending the first step from the
fixed point). Indicators: the step times T_k [s] (k = 0: the step that ends at that heel strike)
and step lengths L_k [m] of that and every later step. GSN = sqrt(sum_k (dT_k/de)^2) [s/m],
summed until the terms (dT_k/de)^2 fall below ``term_tol`` (1e-8) at two successive k; the
same with L_k [m/m].

Two routes, compared:

- *central differences*: walks with step downs +e and -e; dT_k/de = (T_k(+e) - T_k(-e)) / 2e;
  at two difference steps e and e/2, whose agreement shows e in the linear range;
- *linearization*: dT_0/de, dL_0/de and dx_1/de by a central difference of the single
  disturbed step, then dT_k/de = (dT/dx) DP^(k-1) dx_1/de with DP, dT/dx, dL/dx the central-
  difference Jacobian of the step map at the fixed point (18 steps instead of walks).

Both run on the step schedule frozen at the fixed point (``frozen_at``: a smooth map; error
control choosing other steps at nearby states would make T_k jump by more than e moves it).
"""
from __future__ import annotations

import math
from contextlib import nullcontext
from dataclasses import dataclass, field
from typing import Callable, Optional

import numpy as np

from ...walker.disturbance import Disturbance
from .walks import disturbed_walk

__all__ = ["GSNOptions", "GSN", "gait_sensitivity_norm", "gsn_linearized", "gsn_differences"]


@dataclass(frozen=True)
class GSNOptions:
    """``step`` [m] the difference step e (the check uses e and e / 2); ``term_tol`` the
    squared term below which the sum stops (at two successive terms); ``max_steps`` the
    longest sum; ``agree_rtol`` the relative agreement required between the two difference
    steps and between the routes; ``jacobian_eps`` the relative step of the linearization's
    Jacobian (times max(1, |x_j|)); ``e_step_linear`` [m] the step of dx_1/de there."""
    step: float = 2e-4
    term_tol: float = 1e-8
    max_steps: int = 60
    agree_rtol: float = 0.02
    jacobian_eps: float = 1e-5
    e_step_linear: float = 2e-5

    def __post_init__(self):
        if not self.step > 0 or not self.e_step_linear > 0:
            raise ValueError("GSNOptions: step and e_step_linear must be > 0")
        if self.max_steps < 2:
            raise ValueError(f"GSNOptions.max_steps must be >= 2, got {self.max_steps}")


@dataclass
class GSN:
    """The gait sensitivity norm: ``gsn`` [s/m] (step times), ``gsn_step_length`` [m/m], by
    central differences at ``step`` (``terms_time``/``terms_length``: dT_k/de, dL_k/de);
    ``gsn_half``/``gsn_step_length_half`` at step / 2; ``linear``: the two steps agree within
    ``agree_rtol``; ``gsn_linearized``/``gsn_step_length_linearized`` from DP and
    ``routes_agree``; ``n_terms`` summed; ``reason`` if something is unknown."""
    gsn: Optional[float] = None
    gsn_step_length: Optional[float] = None
    step: float = float("nan")
    gsn_half: Optional[float] = None
    gsn_step_length_half: Optional[float] = None
    linear: Optional[bool] = None
    gsn_linearized: Optional[float] = None
    gsn_step_length_linearized: Optional[float] = None
    routes_agree: Optional[bool] = None
    n_terms: int = 0
    terms_time: list = field(default_factory=list)
    terms_length: list = field(default_factory=list)
    reason: str = ""

    def to_dict(self) -> dict:
        return {k: (float(v) if isinstance(v, (float, np.floating)) else v) for k, v in self.__dict__.items()}


def _norm(terms, tol):
    """sqrt(sum c_k^2) until two successive c_k^2 < tol; (value, terms used) or (None, n)."""
    s = 0.0
    small = 0
    for k, c in enumerate(terms):
        s += c * c
        small = small + 1 if c * c < tol else 0
        if small >= 2:
            return math.sqrt(s), k + 1
    return None, len(terms)


def _frozen(step_map, x_star):
    f = getattr(step_map, "frozen_at", None)
    return f(x_star) if f is not None else nullcontext()


def gsn_walk_task(step_map, x_star, e, n):
    """(step times, step lengths, failure) of a walk of n steps with a step down e."""
    w = disturbed_walk(step_map, x_star, Disturbance(step_down=e), n_steps=n - 1, converge_early=False)
    bad = None if w.steps == n else f"{w.failure}: {w.reason}"
    return w.step_times, w.step_lengths, bad


def gsn_differences(step_map, x_star, o: GSNOptions = GSNOptions(), map_: Callable = map,
                    walk_task: Optional[Callable] = None, n: Optional[int] = None):
    """Central differences at steps e and e / 2 over walks of ``n`` steps (default
    ``o.max_steps``): ((terms_T, terms_L) at e, at e/2, reason). ``walk_task(e, n) ->
    gsn_walk_task(...)`` picklable for a parallel ``map_`` (it must walk on the schedule frozen
    at x_star); default: in this process."""
    n = o.max_steps if n is None else n
    steps = [o.step, -o.step, 0.5 * o.step, -0.5 * o.step]
    if walk_task is None:
        def walk_task(e, n_):
            with _frozen(step_map, x_star):
                return gsn_walk_task(step_map, x_star, e, n_)
        res = [walk_task(e, n) for e in steps]
    else:
        res = list(map_(walk_task, steps, [n] * len(steps)))
    for (_, _, bad), e in zip(res, steps):
        if bad is not None:
            return None, None, f"the walk with a step down of {e:g} m failed: {bad}"
    out = []
    for i, e in ((0, o.step), (2, 0.5 * o.step)):
        (tp, lp, _), (tm, lm, _) = res[i], res[i + 1]
        out.append(((np.array(tp) - np.array(tm)) / (2 * e), (np.array(lp) - np.array(lm)) / (2 * e)))
    return out[0], out[1], ""


def gsn_linearized(step_map, x_star, o: GSNOptions = GSNOptions()):
    """(terms_T, terms_L, reason) from the step map's linearization at the fixed point (see
    the module docstring)."""
    x_star = np.asarray(x_star, float)
    n = len(x_star)
    with _frozen(step_map, x_star):
        def step(x, e=0.0):
            r = step_map(x, record=False, disturbance=Disturbance(step_down=e) if e else None)
            if not r.ok:
                raise _Failed(f"{r.failure}: {r.reason}")
            return np.r_[r.x_end, r.period, r.step_length]
        try:
            cols = []
            for j in range(n):
                h = o.jacobian_eps * max(1.0, abs(x_star[j]))
                xp, xm = x_star.copy(), x_star.copy()
                xp[j] += h
                xm[j] -= h
                cols.append((step(xp) - step(xm)) / (2 * h))
            de = o.e_step_linear
            b = (step(x_star, de) - step(x_star, -de)) / (2 * de)
        except _Failed as f:
            return None, None, f"a step of the linearization failed: {f}"
    J = np.array(cols).T                 # (n + 2) x n: rows x_end, T, L
    A, cT, cL = J[:n], J[n], J[n + 1]
    tT, tL = [b[n]], [b[n + 1]]
    dx = b[:n]
    for _ in range(o.max_steps - 1):
        tT.append(float(cT @ dx))
        tL.append(float(cL @ dx))
        dx = A @ dx
    return np.array(tT), np.array(tL), ""


class _Failed(Exception):
    pass


def gait_sensitivity_norm(step_map, x_star, options: GSNOptions = GSNOptions(), map_: Callable = map,
                          walk_task: Optional[Callable] = None) -> GSN:
    """The gait sensitivity norm of the gait at ``x_star`` by both routes (see the module
    docstring). ``map_``/``walk_task``: see :func:`gsn_differences`."""
    o = options
    g = GSN(step=o.step)
    lT, lL, why_lin = gsn_linearized(step_map, x_star, o)
    n = o.max_steps
    if not why_lin:         # the walks need a few steps more than the linearization's sum
        n_lin = max(_norm(lT, o.term_tol)[1], _norm(lL, o.term_tol)[1])
        n = min(o.max_steps, n_lin + 4)
    full, half, why = gsn_differences(step_map, x_star, o, map_, walk_task, n)
    if why:
        g.reason = why
    else:
        g.gsn, nT = _norm(full[0], o.term_tol)
        g.gsn_step_length, nL = _norm(full[1], o.term_tol)
        g.gsn_half, _ = _norm(half[0], o.term_tol)
        g.gsn_step_length_half, _ = _norm(half[1], o.term_tol)
        g.n_terms = max(nT, nL)
        g.terms_time = [float(c) for c in full[0][:g.n_terms]]
        g.terms_length = [float(c) for c in full[1][:g.n_terms]]
        if None in (g.gsn, g.gsn_step_length, g.gsn_half, g.gsn_step_length_half):
            g.reason = f"the terms did not fall below {o.term_tol:g} within {o.max_steps} steps"
            g.gsn = g.gsn_step_length = None
        else:
            g.linear = bool(abs(g.gsn - g.gsn_half) <= o.agree_rtol * g.gsn
                            and abs(g.gsn_step_length - g.gsn_step_length_half) <= o.agree_rtol * g.gsn_step_length)
    if why_lin:
        g.reason = (g.reason + "; " if g.reason else "") + why_lin
    else:
        g.gsn_linearized, _ = _norm(lT, o.term_tol)
        g.gsn_step_length_linearized, _ = _norm(lL, o.term_tol)
        if g.gsn is not None and g.gsn_linearized is not None and g.gsn_step_length_linearized is not None:
            g.routes_agree = bool(abs(g.gsn - g.gsn_linearized) <= o.agree_rtol * g.gsn
                                  and abs(g.gsn_step_length - g.gsn_step_length_linearized)
                                  <= o.agree_rtol * g.gsn_step_length)
    return g
