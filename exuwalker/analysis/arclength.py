"""Pseudo-arclength continuation of a stability boundary in the (parameter, slope) plane.

A boundary is the zero set of a boundary function B(p, s) of the periodic gait x*(p, s) at
parameter value p and slope s [deg]:

* stability boundaries (``fold``, ``period_doubling``, ``neimark_sacker``): ``B = max|lambda| - 1``
  of the multipliers of ``x*`` (negative on the stable side);
* constraint boundaries (``scuffing``, ``knee_collapse``): B = the constraint monitor of ``x*``
  (swing-foot clearance [m], stance-knee margin [rad]; positive where the gait is admissible,
  and no gait at all beyond the zero: the step map fails there).

The augmented system of the continuation is::

    P(x; p, s) - x = 0,     B(x; p, s) = 0,     t . (u - u_pred) = 0,

with u = (p / sigma_p, s / sigma_s) the scaled point on the curve, t the unit tangent and u_pred
the predictor u_k + Delta t. It is solved by block elimination: the fixed-point block by Newton
shooting at each (p, s) (the caller's ``boundary`` function, warm-started from the previous
curve point), the remaining two equations by a secant iteration along the normal n of t
(u = u_pred + tau n), with the derivative dB/dtau estimated from the previous point. The
tangent of the next step is the secant through the last two curve points. Unlike natural-
parameter continuation (fixed p, free s) this follows a curve through its turning points in p,
where a stable window opens or closes between two parameter values.

Where no gait exists (B is None: the step map fails, e.g. beyond a constraint boundary), the
corrector bisects toward the last admissible point; a constraint boundary's point is then the
zero of the secant through its two nearest admissible points, as in :func:`.boundaries.locate`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Optional

import numpy as np

__all__ = ["ArcPoint", "ArcTrace", "trace_arc"]


@dataclass
class ArcPoint:
    """A point of the traced curve.

    Attributes
    ----------
    p : float
        The parameter (the caller's axis coordinate).
    slope : float
        The slope [deg].
    value : float
        The boundary function B there (NaN at an extrapolated constraint zero).
    warm : object
        What the boundary function returned with it (warm start of the next solve).
    evals : int
        The boundary-function evaluations its corrector took.
    """
    p: float
    slope: float
    value: float = float("nan")
    warm: object = None
    evals: int = 0


@dataclass
class ArcTrace:
    """A traced curve segment.

    Attributes
    ----------
    points : list of ArcPoint
        The curve's points from the start point on.
    end : str
        How it ended: ``reached`` (landed on the target parameter value, ``landing`` its
        slope), ``turned`` (the curve turned back in p before reaching it: a turning point
        near the last point), ``lost`` (no corrector converged, or ``confirm`` refused a point:
        ``reason``), ``max_points`` (``max_points`` points traced without reaching the
        target).
    landing : float or None
        The slope [deg] of the point solved at the target parameter value (``reached`` only).
    reason : str
        Why the trace was ``lost``.
    evals : int
        The boundary-function evaluations in all.
    """
    points: list = field(default_factory=list)
    end: str = ""
    landing: Optional[float] = None
    reason: str = ""
    evals: int = 0


#: boundary(p, slope_deg, warm) -> (B, warm') or None where no gait exists
BoundaryFn = Callable[[float, float, object], Optional[tuple]]


def trace_arc(boundary: BoundaryFn, start: ArcPoint, target: tuple, dB_ds: float, tol: float,
              sigma_s: float = 1.0, inside: float = -1.0, n_sub: int = 2, max_points: int = 12,
              max_evals: int = 6, confirm: Optional[Callable[[ArcPoint], str]] = None) -> ArcTrace:
    """Trace the boundary B = 0 from ``start`` (on it) toward ``target``.

    Pseudo-arclength steps (see the module's description) of about 1/``n_sub`` of the chord,
    adapted to the corrector's work: halved where the tangent turned by more than
    ``MAX_TURN`` [rad] or the corrector took 5 evaluations or more, lengthened 1.5x after an
    easy one (at most 2 evaluations, a turn below 0.3 ``MAX_TURN``); a corrector that fails
    is retried with half the step while the step exceeds 0.15 of the chord (not when
    landing). At the target value the last point is solved at p = p1 (``landing``),
    to be compared with the located end there.

    Parameters
    ----------
    boundary : callable
        ``boundary(p, slope_deg, warm) -> (B, warm')``, or None where no gait exists.
    start : ArcPoint
        The first point, on the boundary.
    target : tuple of float
        ``(p1, s1)`` [axis coordinate, deg], the same boundary located at the next parameter
        value.
    dB_ds : float
        The slope derivative of B at the start [1/deg] (e.g. from the located bracket).
    tol : float
        The accuracy of each point in slope [deg].
    sigma_s : float, optional
        Scale of the slope axis [deg] (the parameter axis is scaled by ``|p1 - p0|``).
    inside : float, optional
        The sign of B on the admissible/stable side (-1 for ``max|lambda| - 1``, +1 for a
        constraint monitor).
    n_sub : int, optional
        The first step is 1/``n_sub`` of the chord.
    max_points : int, optional
        Corrected points at most (then the end is ``max_points``).
    max_evals : int, optional
        Boundary-function evaluations of one corrector at most.
    confirm : callable, optional
        ``confirm(point) -> str``: a check of each corrected point (e.g. that the gait there is
        stable, where B is a constraint monitor evaluated without multipliers); a non-empty
        reason ends the trace (``lost``) before the point.

    Returns
    -------
    ArcTrace
        The traced points and how the trace ended.

    Raises
    ------
    ValueError
        The target has the start's parameter value.
    """
    p0, s0 = start.p, start.slope
    p1, s1 = target
    sigma_p = abs(p1 - p0)
    if sigma_p == 0.0:
        raise ValueError("trace_arc: the target has the start's parameter value")
    scale = np.array([sigma_p, sigma_s])
    u1 = np.array([p1, s1]) / scale
    direction = math.copysign(1.0, p1 - p0)
    out = ArcTrace(points=[start])
    u_k = np.array([p0, s0]) / scale
    chord = float(np.linalg.norm(u1 - u_k))
    t = (u1 - u_k) / chord
    step = chord / n_sub
    dB_du_s = dB_ds * sigma_s
    g_tau = None                                  # dB/dtau along the normal, from the last corrector
    while len(out.points) <= max_points:
        n = np.array([-t[1], t[0]])
        if g_tau is None:
            # grad B is normal to the curve: grad B = G n with G n_s = dB/du_s
            g_tau = dB_du_s / n[1] if abs(n[1]) > 0.1 else dB_du_s
        u_pred = u_k + step * t
        landing = (u_pred[0] - u1[0]) * direction >= -1e-12
        if landing:
            # land on p1: the corrector moves along the slope alone
            u_pred = u_k + t * (u1[0] - u_k[0]) / t[0]
            line, g_line = np.array([0.0, 1.0]), dB_du_s
        else:
            line, g_line = n, g_tau
        pt, g_found, evals, why = _correct(boundary, u_pred, line, g_line, scale, tol, inside,
                                           out.points[-1].warm, max_evals, max_move=step)
        out.evals += evals
        if pt is None:
            if step > 0.15 * chord and not landing:
                step *= 0.5                       # a shorter step, closer to the known point
                continue
            out.end, out.reason = "lost", why
            return out
        why_not = confirm(pt) if confirm is not None else ""
        if why_not:
            out.end, out.reason = "lost", why_not
            return out
        out.points.append(pt)
        if landing:
            out.end, out.landing = "reached", pt.slope
            return out
        u_new = np.array([pt.p, pt.slope]) / scale
        d = u_new - u_k
        t_new = d / np.linalg.norm(d)
        if t_new[0] * direction <= 0.0:
            out.end = "turned"
            return out
        if g_found:
            g_tau = g_found
        # step control: the tangent turned by more than MAX_TURN (rad) or the corrector
        # worked hard: shorter; an easy step: longer
        turn = math.acos(max(-1.0, min(1.0, float(t_new @ t))))
        t = t_new
        step *= 0.5 if (turn > MAX_TURN or evals >= 5) else (1.5 if evals <= 2 and turn < 0.3 * MAX_TURN else 1.0)
        u_k = u_new
    out.end = "max_points"
    return out


def _correct(boundary, u_pred, n, g, scale, tol, inside, warm, max_evals, max_move=1.0):
    """Solve B(u_pred + tau n) = 0 for tau: a secant iteration from tau = 0 with dB/dtau ~ g at
    first, no move longer than ``max_move`` (the predictor's step: a flat secant would throw
    it far off); where no gait exists, bisection toward the admissible side. At most
    ``max_evals`` evaluations that find a gait and ``MAX_NO_GAIT`` that find none (those end
    in the step map's first step: a predictor beyond a constraint boundary, cheap). Returns
    (ArcPoint or None, the secant's dB/dtau or None, evaluations, reason).

    A constraint boundary's point at the edge of the gaits found (no gait within tol beyond
    the last one) is accepted only where the monitor's secant puts its zero there too. Else
    the solve beyond failed from a distant warm start (seen: the first design's scuffing
    curve from l_bx = 0 toward 0.01 m, the predictor 0.3 deg past the curve, the solves from
    the previous curve point failing where a gait exists, and a landing 'reached' at a gait
    with 2.8 mm of clearance, 0.33 deg from the curve): it is solved again from the edge's
    gait, and if it still finds none, the gaits end before the constraint (lost)."""
    tol_tau = 0.5 * tol / (scale[1] * max(abs(n[1]), 1e-3))
    good, bad = [], []                            # (tau, B, warm) with a gait; taus without one
    bad_from = {}                                 # tau without a gait -> the warm start it was solved from
    tau, last_warm = 0.0, warm
    evals = 0
    while len(good) < max_evals and len(bad) < MAX_NO_GAIT:
        evals += 1
        p, s = (u_pred + tau * n) * scale
        res = boundary(float(p), float(s), last_warm)
        if res is None:
            bad.append(tau)
            bad_from[tau] = last_warm
        else:
            good.append((tau, float(res[0]), res[1]))
            last_warm = res[1]
        sec = _secant_slope(good)
        if sec is not None and g and abs(sec) < FLAT * abs(g):
            # B hardly changes along the corrector's line: it runs along the curve (the
            # predictor overshot a bend); the caller shortens the step
            return None, None, evals, "the corrector's line runs along the curve"
        nxt, done = _next_tau(good, bad, g, inside, tol_tau, max(max_move, 4.0 * tol_tau))
        z = _secant_zero(good, g) if done is not None and inside > 0 and good else None
        if z is not None and abs(z - done[0]) > 2.0 * tol_tau:
            # the edge of the failed solves, not the monitor's zero: the nearest failure toward
            # the zero is solved again from the edge's gait, once
            tau_l = good[-1][0]
            side = [b for b in bad if (b - tau_l) * (z - tau_l) > 0]
            b = min(side, key=lambda b_: abs(b_ - tau_l)) if side else None
            if b is not None and bad_from.get(b) is not last_warm:
                bad.remove(b)
                tau = b
                continue
            return None, None, evals, (f"the gaits end before the constraint: the last one's monitor is "
                                       f"{good[-1][1]:.3g}, its secant zero {abs(z - tau_l):.2g} beyond")
        if done is not None:
            tau_z, B_z, w_z = done
            p, s = (u_pred + tau_z * n) * scale
            return ArcPoint(float(p), float(s), B_z, w_z, evals), _secant_slope(good), evals, ""
        if nxt is None:
            return None, None, evals, "no gait at the predicted point"
        tau = nxt
    return None, None, evals, (f"the corrector did not converge in {evals} solves ({len(good)} with a gait, "
                               f"{len(bad)} without)")


def _secant_zero(good, g) -> Optional[float]:
    """The tau where B reaches zero on the secant through the last two solved gaits (or with
    the expected slope ``g``), None with neither."""
    tau_l, B_l, _ = good[-1]
    slope = _secant_slope(good) or g
    return tau_l - B_l / slope if slope else None


def _secant_slope(good):
    """dB/dtau of the secant through the last two solved points (None with fewer)."""
    if len(good) < 2:
        return None
    (ta, Ba, _), (tb, Bb, _) = good[-2], good[-1]
    return (Bb - Ba) / (tb - ta) if tb != ta else None


#: largest turn of the tangent [rad] from one curve point to the next before the step is halved
MAX_TURN = 0.35
#: a corrector gives up after this many evaluations without a gait (beyond a constraint
#: boundary the step map fails in its first step, so these cost little; the inward search
#: doubles its distance each time, 4 tol_tau * 2^7 in all)
MAX_NO_GAIT = 8
#: a corrector whose secant dB/dtau falls below this fraction of the expected one gives up
FLAT = 0.2
#: a constraint boundary's next solve lies this fraction of the tolerance inside the secant's
#: zero (beyond it there is no gait to solve), as in boundaries.locate
INSIDE_ZERO = 0.45


def _next_tau(good, bad, g, inside, tol_tau, max_move=1.0):
    """The corrector's next tau, or its converged point: (next tau or None, (tau, B, warm) or
    None). ``inside``: the sign of B where the gait is admissible/stable (+1: a constraint
    monitor, with no gait beyond its zero)."""
    if not good:
        if not bad:
            return 0.0, None
        # no gait at the predictor (outside a constraint boundary that curves away): step
        # inside along the normal, doubling the distance
        inward = math.copysign(1.0, inside * g) if g else 1.0
        return inward * max(4.0 * tol_tau, 2.0 * max(abs(b) for b in bad)), None
    # a sign change between two solved points: regula falsi inside the closest such pair
    pairs = [(a, b) for a in good for b in good if a[1] * inside > 0 > b[1] * inside]
    if pairs:
        a, b = min(pairs, key=lambda ab: abs(ab[0][0] - ab[1][0]))
        z = a[0] - a[1] * (b[0] - a[0]) / (b[1] - a[1])
        if abs(a[0] - b[0]) < tol_tau:
            return None, (z, 0.0, a[2])          # with the warm start of the inside gait
        lo, hi = sorted((a[0], b[0]))
        return min(max(z, lo + 0.1 * (hi - lo)), hi - 0.1 * (hi - lo)), None
    tau_l, B_l, w_l = good[-1]
    z = _secant_zero(good, g)
    z = tau_l if z is None else z
    z = tau_l + max(-max_move, min(max_move, z - tau_l))
    value = float("nan") if inside > 0 else B_l
    if abs(z - tau_l) < tol_tau:
        return None, (z, value, w_l)             # the zero, within tol of the last solve
    z_eval = z - math.copysign(INSIDE_ZERO * tol_tau, z - tau_l) if inside > 0 else z
    # never step into what is known to have no gait: bisect toward it instead
    beyond = [b for b in bad if (b - tau_l) * (z_eval - tau_l) > 0 and abs(b - tau_l) <= abs(z_eval - tau_l)]
    if beyond:
        b = min(beyond, key=lambda b_: abs(b_ - tau_l))
        if abs(b - tau_l) < tol_tau:
            # the gaits end within tol of the last one: the secant's zero if it lies before
            # that edge, else the edge
            return None, ((z if abs(z - tau_l) < abs(b - tau_l) else tau_l), value, w_l)
        z_eval = 0.5 * (tau_l + b)
    return z_eval, None
