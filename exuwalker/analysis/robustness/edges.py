"""Edges of the surviving interval of a one-parameter disturbance (issue 33): the step-down and
step-up tolerances d_max, u_max [m] and the push tolerances I_max, I_min [N s].

The surviving interval starts at 0 (the undisturbed gait survives by definition; checked). Its
edge in one direction is bracketed by growing a trial magnitude geometrically from ``first``
until a walk fails, then located by bisection until the bracket [lo, hi] is shorter than
``rel_tol`` * lo (0.5 %). The bracket is then re-checked on the step map's finer map (a tighter
integration tolerance, ``step_map.finer()``): lo must survive and hi fail there too, else the
edge is flagged. A coarse scan beyond hi reports whether survival islands lie beyond the edge.
An unknown walk (the step map cannot model the disturbance) makes the edge unknown.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Optional

import numpy as np

from ...walker.disturbance import Disturbance
from .walks import CONVERGED_TOL, disturbed_walk

__all__ = ["NotAStableGait", "EdgeOptions", "Edge", "locate_edge", "step_down_tolerance", "step_up_tolerance",
           "push_tolerance", "disturbance_of"]

class NotAStableGait(ValueError):
    """The undisturbed walk from the given fixed point does not survive.

    Not a stable gait of this step map (bad input to the robustness measures); a
    ``ValueError``.
    """


#: the kinds of one-parameter disturbance and their units
KINDS = {"step_down": "m", "push": "N s"}


@dataclass(frozen=True)
class EdgeOptions:
    """How an edge is located.

    A frozen dataclass; its values are checked on construction.

    Attributes
    ----------
    first : float or None
        The first trial magnitude [m or N s] (None: a scale of the model, see
        :func:`default_first`).
    grow : float
        Factor between bracketing trials (> 1).
    max_value : float or None
        The largest magnitude tried [m or N s] (None: 0.5 leg lengths for steps, 20 x the
        first for pushes).
    rel_tol : float
        Bracket length relative to its lower end (0.5 %; in (0, 1)).
    recheck : bool
        Re-check the bracket on the finer map.
    scan_points : int
        The coarse scan beyond the edge: ``scan_points`` magnitudes from hi to
        ``scan_factor`` x hi (0: no scan).
    scan_factor : float
        See ``scan_points``.
    n_steps : int
        The walks' survival rule (:func:`~exuwalker.analysis.robustness.walks.disturbed_walk`):
        steps after the disturbed one.
    tol : float
        The walks' survival rule: convergence [rad, rad/s].
    push_duration : float
        Duration of a push [s].

    Raises
    ------
    ValueError
        ``grow`` not > 1, ``rel_tol`` not in (0, 1), ``scan_points`` < 0 or ``first`` not
        > 0, naming the field and value.
    """
    first: Optional[float] = None
    grow: float = 2.0
    max_value: Optional[float] = None
    rel_tol: float = 0.005
    recheck: bool = True
    scan_points: int = 6
    scan_factor: float = 3.0
    n_steps: int = 50
    tol: float = CONVERGED_TOL
    push_duration: float = 0.1

    def __post_init__(self):
        if not self.grow > 1.0:
            raise ValueError(f"EdgeOptions.grow must be > 1, got {self.grow!r}")
        if not 0.0 < self.rel_tol < 1.0:
            raise ValueError(f"EdgeOptions.rel_tol must be in (0, 1), got {self.rel_tol!r}")
        if self.scan_points < 0:
            raise ValueError(f"EdgeOptions.scan_points must be >= 0, got {self.scan_points!r}")
        if self.first is not None and not self.first > 0.0:
            raise ValueError(f"EdgeOptions.first must be > 0, got {self.first!r}")


@dataclass
class Edge:
    """An edge of the surviving interval.

    Magnitudes are in the kind's unit: [m] for ``step_down``, [N s] for ``push``.

    Attributes
    ----------
    kind : str
        "step_down" or "push".
    sign : int
        +1 (step down, push downhill) or -1 (step up, push uphill).
    value : float or None
        The bracket's surviving end, signed; None if unknown.
    bracket : list or None
        ``[lo, hi]``, signed: lo survives, hi fails (hi None where every magnitude tried
        survived).
    islands_beyond : bool or None
        A walk of the scan beyond hi survived; None: not scanned (or some scan walks unknown).
    recheck : bool or None
        True: the finer map agrees at both ends; False: it does not, see ``reason``; None: not
        re-checked.
    failure : str or None
        The failure of the walk at hi.
    walks : int
        Walks run.
    reason : str
        Why unknown or flagged.
    scan : list of tuple
        ``(value, survived)`` of the scan beyond hi, signed.
    """
    kind: str
    sign: int
    value: Optional[float] = None
    bracket: Optional[list] = None
    islands_beyond: Optional[bool] = None
    recheck: Optional[bool] = None
    failure: Optional[str] = None
    walks: int = 0
    reason: str = ""
    scan: list = field(default_factory=list)

    def to_dict(self) -> dict:
        """The edge as plain values.

        Returns
        -------
        dict
            Keys value, bracket, islands_beyond, recheck, failure, walks, reason, unit ("m" or
            "N s") and scan (``[value, survived]`` pairs).
        """
        return dict(value=self.value, bracket=self.bracket, islands_beyond=self.islands_beyond,
                    recheck=self.recheck, failure=self.failure, walks=self.walks, reason=self.reason,
                    unit=KINDS[self.kind], scan=[[float(v), s] for v, s in self.scan])


def disturbance_of(kind: str, value: float, push_duration: float = 0.1) -> Disturbance:
    """The Disturbance of a signed magnitude.

    Parameters
    ----------
    kind : str
        "step_down" or "push".
    value : float
        A step down [m] (value > 0; < 0 a step up) or a push impulse [N s].
    push_duration : float, optional
        Duration of a push [s].

    Returns
    -------
    Disturbance
        The disturbance of the first step.

    Raises
    ------
    ValueError
        An unknown ``kind``.
    """
    if kind == "step_down":
        return Disturbance(step_down=float(value))
    if kind == "push":
        return Disturbance(push_impulse=float(value), push_duration=push_duration)
    raise ValueError(f"unknown disturbance kind {kind!r} (expected one of {sorted(KINDS)})")


def default_first(params, kind: str) -> float:
    """The first trial magnitude of an edge's bracketing.

    Parameters
    ----------
    params : WalkerParams
        The model (``leg_length`` L [m], masses [kg], ``g`` [m/s^2]).
    kind : str
        "step_down" or "push".

    Returns
    -------
    float
        1 % of the leg length [m] for steps; for pushes 2 % of the walker's mass times
        ``sqrt(g L)`` [N s] (a velocity change of ~2 % of the pendulum speed).
    """
    L = params.leg_length
    if kind == "step_down":
        return 0.01 * L
    m = params.M + 2.0 * (params.m_a + params.m_b)
    return 0.02 * m * math.sqrt(params.g * L)


def _survives(step_map, x_star, kind, value, o: EdgeOptions):
    d = disturbance_of(kind, value, o.push_duration)
    return disturbed_walk(step_map, x_star, d, n_steps=o.n_steps, tol=o.tol)


def locate_edge(step_map, x_star, kind: str, sign: int, options: EdgeOptions = EdgeOptions(),
                map_: Callable = map, scan_task: Optional[Callable] = None) -> Edge:
    """The edge of the surviving interval of ``kind`` in direction ``sign`` (+1, -1).

    The walk at 0 is checked first; a trial magnitude grows geometrically from ``first``
    until a walk fails, bisection then shrinks the bracket to ``rel_tol``, the bracket is
    re-checked on the tighter map and the scan beyond hi run (module description).

    Parameters
    ----------
    step_map : callable
        The model's step map (``P(x, record=False, disturbance=...)``), with ``p`` and, for the
        re-check, ``finer()``.
    x_star : array_like
        The gait's fixed point (eq. 6 [rad, rad/s]).
    kind : str
        "step_down" or "push".
    sign : int
        +1: step down / push downhill; -1: step up / push uphill.
    options : EdgeOptions, optional
        How the edge is located.
    map_ : callable, optional
        ``map_(fn, items)`` (builtin map, or an executor's) for the scan.
    scan_task : callable, optional
        ``scan_task(value) -> survived`` picklable, for a parallel ``map_`` (default: walks on
        ``step_map`` in this process).

    Returns
    -------
    Edge
        The edge; unknown (``value`` None, ``reason``) where a walk was unknown or every
        magnitude up to ``max_value`` survived.

    Raises
    ------
    ValueError
        ``sign`` is not +1 or -1.
    NotAStableGait
        The undisturbed walk from ``x_star`` does not survive.
    """
    if sign not in (1, -1):
        raise ValueError(f"sign must be +1 or -1, got {sign!r}")
    o = options
    e = Edge(kind=kind, sign=sign)
    w0 = _survives(step_map, x_star, kind, 0.0, o)
    e.walks += 1
    if w0.survived is not True:
        raise NotAStableGait(f"the undisturbed walk from the fixed point does not survive ({w0.failure}: {w0.reason}): "
                         "not a stable gait")
    first = o.first if o.first is not None else default_first(step_map.p, kind)
    top = o.max_value if o.max_value is not None else (0.5 * step_map.p.leg_length if kind == "step_down"
                                                       else 20.0 * first)
    lo, hi, a = 0.0, None, first
    while a <= top * (1 + 1e-12):
        w = _survives(step_map, x_star, kind, sign * a, o)
        e.walks += 1
        if w.survived is None:
            e.reason = f"unknown at {sign * a:g}: {w.reason}"
            return e
        if not w.survived:
            hi, e.failure = a, w.failure
            break
        lo = a
        a *= o.grow
    if hi is None:
        e.reason = f"survives up to the largest magnitude tried, {sign * lo:g} {KINDS[kind]}"
        e.bracket = [sign * lo, None]
        return e
    while hi - lo > o.rel_tol * max(lo, 1e-300) and hi - lo > 1e-12:
        mid = 0.5 * (lo + hi) if lo > 0 else 0.5 * hi
        w = _survives(step_map, x_star, kind, sign * mid, o)
        e.walks += 1
        if w.survived is None:
            e.reason = f"unknown at {sign * mid:g}: {w.reason}"
            return e
        if w.survived:
            lo = mid
        else:
            hi, e.failure = mid, w.failure
    e.value, e.bracket = sign * lo, [sign * lo, sign * hi]
    if o.recheck:
        _recheck(e, step_map, x_star, kind, lo, hi, o)
    if o.scan_points > 0:
        vals = list(np.linspace(hi, o.scan_factor * hi, o.scan_points + 1)[1:])
        task = scan_task or (lambda v: _survives(step_map, x_star, kind, sign * v, o).survived)
        res = list(map_(task, vals))
        e.walks += len(vals)
        e.scan = list(zip([sign * v for v in vals], res))
        e.islands_beyond = True if any(r is True for r in res) else False if all(r is False for r in res) else None
    return e


def tighter_map(step_map):
    """The step map at a tighter integration tolerance.

    Parameters
    ----------
    step_map : callable
        A step map, possibly with ``finer()`` or ``tighter()``.

    Returns
    -------
    callable or None
        ``step_map.finer()[0]`` (the error estimates' map, 8x tighter) or
        ``step_map.tighter()``; None if it has neither.
    """
    finer = getattr(step_map, "finer", None)
    if finer is not None:
        return finer()[0]
    tighter = getattr(step_map, "tighter", None)
    return tighter() if tighter is not None else None


def _recheck(e: Edge, step_map, x_star, kind, lo, hi, o):
    """The bracket's ends on the finer map: lo survives, hi fails."""
    Pf = tighter_map(step_map)
    if Pf is None:
        e.reason = "no tighter map to re-check the bracket"
        return
    wl = _survives(Pf, x_star, kind, e.sign * lo, o)
    wh = _survives(Pf, x_star, kind, e.sign * hi, o)
    e.walks += 2
    e.recheck = wl.survived is True and wh.survived is False
    if not e.recheck:
        e.reason = (f"the finer map disagrees: at {e.sign * lo:g} survived={wl.survived}, "
                    f"at {e.sign * hi:g} survived={wh.survived}")


def step_down_tolerance(step_map, x_star, options: EdgeOptions = EdgeOptions(), map_=map, scan_task=None) -> Edge:
    """The step-down tolerance d_max [m]: the edge of the surviving step-down interval from 0.

    :func:`locate_edge` with kind "step_down" and sign +1; the parameters are its.

    Returns
    -------
    Edge
        ``value`` = d_max [m].
    """
    return locate_edge(step_map, x_star, "step_down", +1, options, map_, scan_task)


def step_up_tolerance(step_map, x_star, options: EdgeOptions = EdgeOptions(), map_=map, scan_task=None) -> Edge:
    """The step-up tolerance u_max [m]: the edge of the surviving step-up interval from 0.

    :func:`locate_edge` with kind "step_down" and sign -1; the parameters are its.

    Returns
    -------
    Edge
        ``value`` = -u_max [m] (u_max is reported as a positive height).
    """
    return locate_edge(step_map, x_star, "step_down", -1, options, map_, scan_task)


def push_tolerance(step_map, x_star, options: EdgeOptions = EdgeOptions(), map_=map, scan_task=None):
    """The push tolerances (I_max, I_min) [N s]: the edges of the surviving push interval.

    :func:`locate_edge` with kind "push", signs +1 and -1; the parameters are its.

    Returns
    -------
    tuple of Edge
        The edges toward I_max (downhill, +1) and I_min (uphill, -1) [N s] of the surviving
        push interval containing 0.
    """
    return (locate_edge(step_map, x_star, "push", +1, options, map_, scan_task),
            locate_edge(step_map, x_star, "push", -1, options, map_, scan_task))
