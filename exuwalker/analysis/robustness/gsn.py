"""The gait sensitivity norm (Hobbelen & Wisse 2007 [1]_) for a step-down disturbance (issue 33).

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

References
----------
.. [1] D. G. E. Hobbelen, M. Wisse (2007), *A disturbance rejection measure for limit cycle
   walkers: the gait sensitivity norm*, IEEE Trans. Robotics 23(6).
"""
from __future__ import annotations

import dataclasses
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
    """Options of the gait sensitivity norm.

    A frozen dataclass; its values are checked on construction.

    Attributes
    ----------
    step : float
        The difference step e [m] (the check uses e and e / 2).
    term_tol : float
        The squared term below which the sum stops (at two successive terms).
    max_steps : int
        The longest sum (at least 2).
    agree_rtol : float
        The relative agreement required between the two difference steps and between the
        routes.
    jacobian_eps : float
        The relative step of the linearization's Jacobian (times ``max(1, |x_j|)``).
    e_step_linear : float
        The step of dx_1/de there [m].

    Raises
    ------
    ValueError
        ``step`` or ``e_step_linear`` not > 0, ``max_steps`` < 2.
    """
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
    """The gait sensitivity norm by both routes.

    Attributes
    ----------
    gsn : float or None
        The norm with the step times as indicator [s/m], by central differences at ``step``.
    gsn_step_length : float or None
        The norm with the step lengths as indicator [m/m], likewise.
    step : float
        The difference step e [m].
    gsn_half, gsn_step_length_half : float or None
        The same at step / 2 [s/m, m/m].
    linear : bool or None
        The two steps agree within ``agree_rtol``.
    gsn_linearized, gsn_step_length_linearized : float or None
        The same from DP (the linearization) [s/m, m/m].
    routes_agree : bool or None
        The two routes agree within ``agree_rtol``.
    n_terms : int
        Terms summed.
    terms_time, terms_length : list of float
        dT_k/de [s/m] and dL_k/de [m/m] at ``step``.
    reason : str
        Why something is unknown (empty if nothing is).
    """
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
        """The record as plain values.

        Returns
        -------
        dict
            Its attributes by name, floats as Python floats.
        """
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
    """A walk of n steps with a step down e, for the central differences.

    Parameters
    ----------
    step_map : callable
        The step map (``P(x, record=False, disturbance=None)``).
    x_star : array_like
        The fixed point (eq. 6 [rad, rad/s]).
    e : float
        The step down [m] (< 0: a step up).
    n : int
        Steps walked (no early stop at convergence).

    Returns
    -------
    step_times : list of float
        The step times T_k [s].
    step_lengths : list of float
        The step lengths L_k [m].
    failure : str or None
        ``"failure: reason"`` where fewer than n steps were walked, else None.
    """
    w = disturbed_walk(step_map, x_star, Disturbance(step_down=e), n_steps=n - 1, converge_early=False)
    bad = None if w.steps == n else f"{w.failure}: {w.reason}"
    return w.step_times, w.step_lengths, bad


def gsn_differences(step_map, x_star, o: GSNOptions = GSNOptions(), map_: Callable = map,
                    walk_task: Optional[Callable] = None, n: Optional[int] = None):
    """Central differences at steps e and e / 2 over walks of ``n`` steps.

    Four walks, with step downs +e, -e, +e/2 and -e/2 (e = ``o.step``).

    Parameters
    ----------
    step_map : callable
        The step map (``P(x, record=False, disturbance=None)``, with ``frozen_at``).
    x_star : array_like
        The fixed point (eq. 6 [rad, rad/s]).
    o : GSNOptions, optional
        The options.
    map_ : callable, optional
        ``map_(fn, *iterables)`` for ``walk_task``.
    walk_task : callable, optional
        ``walk_task(e, n) -> gsn_walk_task(...)`` picklable for a parallel ``map_`` (it must
        walk on the schedule frozen at x_star); default: in this process.
    n : int, optional
        Steps per walk (default ``o.max_steps``).

    Returns
    -------
    full : tuple of numpy.ndarray or None
        (terms_T [s/m], terms_L [m/m]) at e.
    half : tuple of numpy.ndarray or None
        The same at e/2.
    reason : str
        Which walk failed (then ``full``, ``half`` are None); empty otherwise.
    """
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
    """The terms from the step map's linearization at the fixed point (module description).

    Parameters
    ----------
    step_map : callable
        The step map (``P(x, record=False, disturbance=None)``, with ``frozen_at``).
    x_star : array_like
        The fixed point (eq. 6 [rad, rad/s]).
    o : GSNOptions, optional
        The options (``jacobian_eps``, ``e_step_linear``, ``max_steps``).

    Returns
    -------
    terms_T : numpy.ndarray or None
        The terms dT_k/de [s/m], k = 0 .. ``max_steps`` - 1.
    terms_L : numpy.ndarray or None
        The terms dL_k/de [m/m].
    reason : str
        Which step of the linearization failed (then the terms are None); empty otherwise.
    """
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
    """The gait sensitivity norm of the gait at ``x_star`` by both routes.

    The linearization first; its sum's length plus 4 steps (at most ``max_steps``) sets the
    walks' length for the central differences (module description).

    Parameters
    ----------
    step_map : callable
        The step map (``P(x, record=False, disturbance=None)``, with ``frozen_at``).
    x_star : array_like
        The fixed point (eq. 6 [rad, rad/s]).
    options : GSNOptions, optional
        The options.
    map_, walk_task : callable, optional
        See :func:`gsn_differences`.

    Returns
    -------
    GSN
        Both routes' norms; a failed walk or linearization step, or terms that do not fall
        below ``term_tol`` within ``max_steps``, leave the values None with the ``reason``.
    """
    o = options
    g = GSN(step=o.step)
    lT, lL, why_lin = gsn_linearized(step_map, x_star, o)
    n = o.max_steps
    if not why_lin:         # the walks need a few steps more than the linearization's sum
        n_lin = max(_norm(lT, o.term_tol)[1], _norm(lL, o.term_tol)[1])
        n = min(o.max_steps, n_lin + 4)
    full, half, why = gsn_differences(step_map, x_star, o, map_, walk_task, n)
    if why and not why_lin:
        # a gait that does not survive a step of e (d_max < e): once more at e / 10
        o = dataclasses.replace(o, step=0.1 * o.step)
        g.step = o.step
        full, half, why2 = gsn_differences(step_map, x_star, o, map_, walk_task, n)
        why = f"{why2} (and at {10 * o.step:g} m: {why})" if why2 else ""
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
