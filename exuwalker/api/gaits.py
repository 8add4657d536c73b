"""Walks and gaits of the public API: :func:`simulate`, :func:`find_gait`,
:func:`continue_gait` and :func:`validate`.

Every function takes a model as :func:`~exuwalker.api.models.load_model` does (a loaded
model, a file or a shipped model's name) and builds the model's step map (paper eq. 6: the
section state just after a heel strike mapped to the one after the next) once per call.
"""
from __future__ import annotations

import math
from typing import Optional, Sequence

import numpy as np

from ..walker.params import ModelError
from .models import load_model

__all__ = ["simulate", "find_gait", "continue_gait", "validate", "step_map"]


def _model(model, slope_deg=None):
    p = load_model(model)
    return p.replace(slope_deg=float(slope_deg)) if slope_deg is not None else p


def _start(p, x0):
    if x0 is not None:
        x = np.asarray(x0, float)
        if x.shape != (8,):
            raise ModelError(f"x0 must be the 8 section-state values of eq. (6) (theta1, psi1, theta2, psi2 "
                             f"[rad] and their rates [rad/s]), got shape {x.shape}")
        return x
    if p.x0 is None:
        raise ModelError(f"{p.source or p.name}: initial_state is required (or give x0)")
    return np.array(p.x0, float)


FORMULATIONS = ("model", "reference")


class _ReferenceMap:
    """The reference formulation as a step map ``P(x, record=False)``."""

    def __init__(self, p):
        from ..reference import ReferenceWalker
        self.p = p
        self._walker = ReferenceWalker(p)

    def __call__(self, x, record: bool = False):
        return self._walker.step(x, record=record)


def _make_map(p, formulation):
    if formulation == "model":
        from ..exudyn import make_step_map
        return make_step_map(p)
    if formulation == "reference":
        return _ReferenceMap(p)
    raise ModelError(f"formulation must be one of {', '.join(FORMULATIONS)}, got {formulation!r}")


def step_map(model, formulation: str = "model"):
    """The step map of a model: ``P(x, record=True)`` returns a
    :class:`~exuwalker.hybrid.results.StepResult` (the state just after the next heel strike).

    Parameters
    ----------
    model : WalkerParams, str or pathlib.Path
        As for :func:`~exuwalker.api.models.load_model`.
    formulation : {"model", "reference"}, default "model"
        ``model``: the Exudyn formulation the model asks for (``solver.formulation``; its
        Exudyn system is built once and reused for every call); ``reference``: the
        independent reference formulation (Lagrangian equations, scipy's DOP853; slower).
    """
    return _make_map(load_model(model), formulation)


def simulate(model, steps: int = 10, x0=None, record: bool = True, on_step=None, formulation: str = "model"):
    """Walk ``steps`` steps from the model's initial state (or ``x0``).

    Parameters
    ----------
    model : WalkerParams, str or pathlib.Path
        As for :func:`~exuwalker.api.models.load_model`.
    steps : int, default 10
        Number of walking steps (heel strike to heel strike); the walk stops at a failure
        (a fall, scuffing, a solver failure: its reason is in ``outcome``).
    x0 : array_like of 8 floats, optional
        Section state (eq. 6: theta1, psi1, theta2, psi2 [rad], their rates [rad/s]) just
        after a heel strike; default the model's ``initial_state``.
    record : bool, default True
        Record the trajectory (``walk.trajectory``); False keeps only the step results.
    on_step : callable, optional
        ``on_step(k, step_result)`` after each step (progress).
    formulation : {"model", "reference"}, default "model"
        As for :func:`step_map`.

    Returns
    -------
    Walk
        ``steps`` (:class:`~exuwalker.hybrid.results.StepResult` per step, the last one
        possibly failed), ``trajectory`` (legs by physical identity, time and position
        continued across steps), ``events`` ((time [s], label) such as ``"HS2"``: heel
        strike of leg 2; ``KS`` knee strike, ``TO`` toe-off), ``outcome`` (dict with ``ok``,
        ``failure``, ``reason``) and ``model``.
    """
    from ..hybrid.stepmap import walk
    p = load_model(model)
    if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps < 1:
        raise ModelError(f"steps must be an integer >= 1, got {steps!r}")
    w = walk(_make_map(p, formulation), _start(p, x0), int(steps), record=record, on_step=on_step)
    w.model = p
    return w


def find_gait(model, slope_deg: Optional[float] = None, x0=None, *, tol: float = 1e-9,
              stability: str = "central", error_estimate: bool = True, formulation: str = "model", **options):
    """Find the periodic gait (the fixed point of the step map, eq. 6) and its stability.

    Newton shooting on P(x) - x from the model's initial state (or ``x0``); the
    multipliers are the eigenvalues of the step map's Jacobian at the fixed point, and the
    verdict accounts for their estimated error.

    Parameters
    ----------
    model : WalkerParams, str or pathlib.Path
        As for :func:`~exuwalker.api.models.load_model`.
    slope_deg : float, optional
        Slope [deg] (negative downhill); default the model's. The initial state's thigh
        angles turn with the ground.
    x0 : array_like of 8 floats, optional
        First guess (eq. 6, rad and rad/s); default the model's ``initial_state``.
    tol : float, default 1e-9
        Newton tolerance on ``|P(x) - x|`` (rad, rad/s).
    stability : {"central", "forward", "tangent", False}, default "central"
        How the multipliers' Jacobian is computed: central or forward differences, the step
        map's tangent (five-body maps with error control), or not at all.
    error_estimate : bool, default True
        Estimate the errors of the fixed point and the leading multiplier (the same map at a
        finer tolerance; maps without error control have none).
    formulation : {"model", "reference"}, default "model"
        As for :func:`step_map`.
    **options
        Further options of :func:`exuwalker.analysis.shooting.find_fixed_point`
        (``max_iter``, ``k`` for a period-k gait, ...).

    Returns
    -------
    GaitResult
        ``converged``, ``stable`` (True, False, or None when unknown or uncertain),
        ``stability`` (``"stable"``, ``"unstable"``, ``"uncertain"``, ``"unknown"``,
        ``"no_gait"``), ``fixed_point``, ``multipliers`` (sorted by modulus), ``period``
        [s], ``step_length`` [m], ``speed`` [m/s], ``cot`` (sin|slope| per step: the
        cost of transport of a passive walker), ``metrics`` (all gait metrics),
        ``error_estimate``, ``reason`` (why no gait) and ``to_dict()``.
    """
    from ..analysis.shooting import find_fixed_point
    p = _model(model, slope_deg)
    x = _start(p, x0)
    P = _make_map(p, formulation)
    g = find_fixed_point(P, x, tol=tol, stability=stability, error_estimate=error_estimate, **options)
    g.model = p
    return g


#: the thigh angles' entries of the section state (eq. 6), which turn with the ground
_THIGHS = np.array([1.0, 0, 1, 0, 0, 0, 0, 0])


def _slope_rad(parameter, v) -> float:
    return math.radians(v) if parameter == "slope_deg" else float(v)


def _branch_maps(p, parameter, formulation="model"):
    """(value -> step map, whether the maps run in slope-normal coordinates) of a
    continuation over ``parameter``."""
    from ..analysis.continuation import SlopeFrameMap
    if parameter in ("slope_deg", "slope"):
        base = p.replace(x0=None)
        deg = (lambda v: float(v)) if parameter == "slope_deg" else (lambda v: math.degrees(v))

        def make(v):
            return SlopeFrameMap(_make_map(base.replace(slope_deg=deg(v)), formulation))
        return make, True
    p.get(parameter)                                 # unknown names: one line, before any work

    def make(v):
        return _make_map(p.replace(**{parameter: float(v)}, x0=None), formulation)
    return make, False


def continue_gait(model, parameter: str, values: Sequence[float], x0=None, *, tol: float = 1e-9,
                  on_point=None, formulation: str = "model", **options) -> list:
    """Follow a gait branch over the values of one parameter.

    Each value's gait is solved by Newton from the extrapolation of the last two fixed
    points, with the last Jacobian; the branch ends at the first value without a gait.
    Continuation over the slope runs in slope-normal coordinates (a gait is then the same at
    every slope to first order); the fixed points returned are in the usual coordinates of
    eq. (6).

    Parameters
    ----------
    model : WalkerParams, str or pathlib.Path
        As for :func:`~exuwalker.api.models.load_model`.
    parameter : str
        ``"slope_deg"`` (deg) or ``"slope"`` (rad), or a dotted model-file name
        (``"knee.stiffness"``, model-file units) or a paper symbol (``"k"``, ``"l_bx"``).
    values : sequence of float
        The values in the order to follow them; the first should be near the model's own
        (``x0``, default its initial state, is the first guess).
    x0 : array_like of 8 floats, optional
        First guess: a section state of the model as given (default its initial state); in a
        slope continuation it is carried to ``values[0]`` with the ground (both thigh angles
        turned), as every fixed point is carried to the next value.
    tol : float, default 1e-9
        Newton tolerance.
    on_point : callable, optional
        ``on_point(branch_point)`` as the points arrive (already in eq. 6's coordinates).
    formulation : {"model", "reference"}, default "model"
        As for :func:`step_map`.
    **options
        Further options of :func:`exuwalker.analysis.shooting.find_fixed_point`.

    Returns
    -------
    list of BranchPoint
        ``value``, ``gait`` (a :class:`~exuwalker.analysis.shooting.GaitResult`) and
        ``bifurcation`` (``""``, ``"period_doubling"``, ``"fold"``, ``"neimark_sacker"``,
        ``"stability_unknown"``, ``"end"``: no gait at this value).
    """
    import dataclasses

    from ..analysis.continuation import continue_branch
    p = load_model(model)
    vals = [float(v) for v in values]
    if not vals:
        raise ModelError(f"values must name at least one value of {parameter}, got none")
    make, in_slope_frame = _branch_maps(p, parameter, formulation)
    x = _start(p, x0)
    if in_slope_frame:                     # thigh angles from the slope normal (SlopeFrameMap)
        x = x - p.slope * _THIGHS

    def plain(bp):
        """The point in eq. 6's coordinates, with the model at its value (a copy: the
        continuation goes on from the slope-frame point)."""
        v = bp.value
        if in_slope_frame:
            at = p.replace(slope_deg=math.degrees(_slope_rad(parameter, v)), x0=None)
            fp = bp.gait.fixed_point
            g = dataclasses.replace(bp.gait, fixed_point=None if fp is None else fp + at.slope * _THIGHS)
        else:
            at = p.replace(**{parameter: v}, x0=None)
            g = dataclasses.replace(bp.gait)
        g.model = at
        return dataclasses.replace(bp, gait=g)

    points = continue_branch(make, x, vals, tol=tol, on_point=(lambda bp: on_point(plain(bp))) if on_point else None,
                             **options)
    return [plain(bp) for bp in points]


def validate(model, against: str = "reference", steps: int = 10, *, perturb: float = 0.05, x0=None,
             out=None, **engine_options) -> dict:
    """Compare the Exudyn model with an independent formulation (paper Sec. III, Fig. 6).

    Parameters
    ----------
    model : WalkerParams, str or pathlib.Path
        As for :func:`~exuwalker.api.models.load_model`.
    against : {"reference", "mujoco"}, default "reference"
        ``reference``: the Exudyn step map against the independent reference formulation
        (Lagrangian equations, its own impact rows); ``mujoco``: the reference formulation
        against an independent MuJoCo model with compliant contact (extra ``validation``).
    steps : int, default 10
        Walking steps compared.
    perturb : float, default 0.05
        Relative change of theta1_dot from the initial state (an off-orbit start, as in the
        paper); 0 starts on the given state.
    x0 : array_like of 8 floats, optional
        The start state instead (``perturb`` is then not applied).
    out : str or pathlib.Path, optional
        Folder for the Fig. 6 overlay and the JSON report.
    **engine_options
        With ``against="mujoco"``: ``stiffness`` [N/m], ``friction``, ``damping_ratio``,
        ``timestep`` [s].

    Returns
    -------
    dict
        The report: ``max_abs_diff`` per coordinate (angles in deg, hip in mm), per-step
        event-time differences [s], both outcomes and wall times, the figure path.
    """
    from ..validation import validate_against_engine, validate_model
    p = load_model(model)
    if against == "reference":
        if engine_options:
            raise ModelError(f"{', '.join(engine_options)}: applies only with against='mujoco'")
        return validate_model(p, n_steps=steps, out_dir=out, perturb=perturb, x0=x0)
    if against != "mujoco":
        raise ModelError(f"against must be 'reference' or 'mujoco', got {against!r}")
    from ..engines.mujoco_walker import mujoco_available
    if not mujoco_available():
        raise ModelError("against='mujoco' needs the optional extra: pip install 'exuwalker[validation]'")
    return validate_against_engine(p, "mujoco", n_steps=steps, out_dir=out, perturb=perturb, x0=x0,
                                   **engine_options)
