"""The five-body step map (paper Sec. II-B) on the Exudyn model :class:`~exuwalker.exudyn.system.ExudynWalker`.

Phases: double stance (both rolling constraints on) and single stance (stance foot only), each
with the kneecap branches of eq. (2) and, for arc-chain soles, the rolling arc of each foot as
hybrid modes. The guards and failure rules are :mod:`exuwalker.walker.guards`; the phases are
integrated and the events located by :func:`exuwalker.hybrid.phase.run_phase`:

=============  ====================================  =========================================
guard          fires                                 action here
=============  ====================================  =========================================
cap1, cap2     psi_i crosses psi0 (eq. 2 branch)     switch the branch; knee strike (KS) when
                                                     the flexed swing knee reaches its cap
arc1, arc2     contact passes to the next arc        roll on that arc
toe_off        trailing-foot normal force -> 0       release the trailing foot
touchdown      swing-foot gap -> 0 ahead of stance   heel-strike impact, end of step
=============  ====================================  =========================================

After every restart (impact, mode switch, toe off) the stiff cap transient is resolved with
fine steps (``solver.restart_step_size`` for ``solver.restart_window``), then the integration
continues with ``solver.step_size``.

The heel-strike impact is :func:`exuwalker.hybrid.impact.plastic_impact` on Exudyn's mass
matrix and constraint Jacobian: always the joints and the new stance foot; one-sided: the
trailing foot (kept only if its normal impulse pushes) and, with ``knee.cap_in_impact: stop``,
every engaged kneecap as a rigid stop (kept only if its impulse opposes hyperextension).
"""
from __future__ import annotations

import math

import numpy as np

from ..walker.guards import FailureRules, touchdown_action, arc_guard, cap_guard, toe_off_guard, touchdown_guard
from contextlib import contextmanager

from ..hybrid.error_control import RecordingControl, ScheduledControl
from ..hybrid.impact import ImpactError, OneSided, kkt_solve, plastic_impact
from ..hybrid.phase import PhaseBackend, Window, hermite3, run_phase
from ..hybrid.stepmap import StepFailure, finish_step
from ..walker.state import relabel
from ..walker.kinematics import PENETRATION_TOL
from .system import ExudynWalker
from ..hybrid.results import Event, StepResult, Trajectory
from ..walker.disturbance import DisturbanceUnsupported, active, push_direction, push_guard, terrain_gap

__all__ = ["StepMap", "GAP_TOL", "VEL_TOL", "PEN_TOL", "CAP_ENGAGED_TOL"]

GAP_TOL = 1e-6       # [m] a trailing foot this close to the ground starts in double stance
VEL_TOL = 1e-6       # [m/s] ... if it is not moving away from it
PEN_TOL = PENETRATION_TOL   # [m] a section state may have the trailing foot this far in the ground
                     # (finite-difference perturbations leave the heel-strike surface)
CAP_ENGAGED_TOL = 1e-9      # [rad] a kneecap counts as engaged in the impact from psi0 - this
DT_MIN = 2e-7        # [s] shortest trial step Exudyn's index-3 Newton solves reliably


def main_window_end(t_start: float, t_max: float, h: float) -> float:
    """End [s] of a phase's main window from ``t_start``: the first whole number of steps h [s]
    at or after ``t_max``. Its largest step is then h itself, whatever the phase's start time;
    ending at ``t_max`` exactly made it (t_max - t_start) / n, which varies with the start
    (by 1.7e-6 relative for an event moved by 3.4 us, by 1/n when n changes) and broke the
    replay of frozen schedules (:class:`~exuwalker.hybrid.error_control.ScheduledControl`)."""
    n = max(1, math.ceil((t_max - t_start) / h - 1e-9))
    return t_start + n * h


class StepMap:
    """Step map P of the Exudyn walker: section state x (eq. 6) just after a heel strike of
    leg 1 -> :class:`~exuwalker.hybrid.results.StepResult` just after the next heel strike (legs
    relabelled). The Exudyn system is built once and reused for every call."""

    def __init__(self, params, kneecap: str | None = None, step_size: float | None = None,
                 tolerance: float | None = None):
        """``tolerance`` [rad/s]: local error per unit step (default ``solver.tolerance``);
        ``step_size`` [s]: the largest step (default ``solver.step_size``). Passing a
        ``step_size`` without a ``tolerance``, or ``solver.tolerance: null``, integrates with
        fixed steps of that size (an expert override without error control)."""
        self.p = params
        self.model = ExudynWalker(params, kneecap=kneecap)
        self.h = step_size or params.solver.step_size
        if tolerance is None and step_size is None:
            tolerance = params.solver.tolerance
        self.tolerance = tolerance
        self.rules = FailureRules(params, PEN_TOL)
        self._frozen = None                  # step schedule per phase, replayed while frozen
        self.off_schedule_steps = 0          # replayed steps of the last call off the schedule
        self.tail_controlled_steps = 0       # ... past the schedule's end, under error control
        self._interp_ends = None             # (a, b, end accelerations) of the step last interpolated
        self._has_margins = bool(self.model.feet.arc_legs())    # witness values of the feet's own guards
        self.last_schedule = {}              # the schedule the last error-controlled call took
        self._dist = None                    # the Disturbance of the running call (None: none)
        self._push_pending = False           # a push waits for the hip to pass the stance contact

    # ------------------------------------------------------------ pieces of the hybrid system
    def initial_coordinates(self, x, floor: float = 0.0):
        """Body coordinates for x and whether the step starts in double stance (trailing foot on
        the ground and not moving away: then velocities are projected onto both contacts).
        ``floor`` [m]: the height of the floor under the trailing foot above the slope plane
        through the stance contact (a disturbed step, :mod:`exuwalker.walker.disturbance`);
        a double-stance start on a floor of another height is not modelled
        (DisturbanceUnsupported)."""
        m = self.model
        q, v = m.coordinates_from_state(np.asarray(x, float))
        gx, gy = m.foot_point(1, q)
        if floor != 0.0:
            gy -= floor
        if gy < -PEN_TOL:
            raise StepFailure("invalid_state", f"swing foot {-gy * 1e3:.3f} mm below the ground", 0.0)
        vn = m.foot_normal_velocity(1, q, v)
        double = gy < GAP_TOL and vn <= VEL_TOL
        if double and floor != 0.0:
            raise DisturbanceUnsupported(f"a double-stance start with the trailing foot on a floor "
                                         f"{floor * 1e3:.3f} mm above the slope plane is not modelled")
        return q, v, double

    def witness(self, q, v, lam, double):
        """Values of the guard functions at a state (see :mod:`exuwalker.walker.guards`)."""
        m, psi0 = self.model, self.p.psi0
        q = q.tolist()                       # plain floats: this runs after every time step
        lam = lam.tolist()
        fx1, _ = m.foot_point(0, q)
        fx2, gap2 = m.foot_point(1, q)
        w = dict(psi1=m.knee_angle(0, q) - psi0, psi2=m.knee_angle(1, q) - psi0, gap=gap2,
                 ahead=fx2 - fx1, hip_y=q[1], hip_vx=float(v[0]),
                 F1=m.foot_force(0, lam), F2=m.foot_force(1, lam), double=double)
        if self._has_margins:
            w.update(m.feet.margins(m, q, double))  # arc chains: contact passing to the next arc
        if not self.rules.scuff_fails:           # the swing foot's x rate at its contact (a
            rx, ry, _ = m.feet.contact_r(m, 1, q)  # touch-down behind the stance foot moving
            i = m.shank_idx[1]                     # backward is a fall, see _classify)
            w["swing_vx"] = float(v[i[0]]) - ry * float(v[i[2]])
        d = self._dist
        if d is not None:                        # a disturbed step: the floor under the swing foot
            w["gap"] = terrain_gap(gap2, w["ahead"], d)
            w["hip_ahead"] = q[0] - fx1
        return w

    def guards(self, double):
        """The guards of a phase, in priority order (modes are fixed within a phase)."""
        m = self.model
        g = [] if self.p.knee_locked else [cap_guard(leg, m.cap_engaged[leg]) for leg in (0, 1)]
        g += [arc_guard(leg) for leg in m.feet.arc_legs()]
        if double:
            g.append(toe_off_guard(lambda w, s_: m.foot_force(1, m.consistent_multipliers(s_[1], s_[2]))[1]))
        else:
            g.append(touchdown_guard())
        if self._push_pending:
            g.append(push_guard())
        return g

    def impact(self, q, v):
        """Heel strike of leg 2 at body coordinates q with pre-impact velocities v: returns
        (v_plus, info) with info: trailing_foot_stays, caps_in_impulse, impulse_new_foot,
        energy_loss [J]. Raises StepFailure if no impulse is consistent."""
        m, p = self.model, self.p
        m.set_foot_active(1, True, q)
        m.set_current(q, v)
        M = m.mass_matrix()
        Jall = m.constraint_jacobian()
        base = np.vstack([Jall[m.ae_joints], Jall[m.ae_feet[1]]])
        one_sided = [OneSided("trailing_foot", Jall[m.ae_feet[0]],
                              admissible=lambda lam: -lam[1] >= 0.0,            # normal impulse pushes up
                              separating=lambda jv: float(jv[1]) >= -1e-9)]    # released foot does not sink
        if p.cap_in_impact == "stop" and not p.knee_locked:
            for leg in (0, 1):
                if m.knee_angle(leg, q) - p.psi0 >= -CAP_ENGAGED_TOL:
                    one_sided.append(OneSided(f"cap{leg + 1}", m.knee_row(leg)[None, :],
                                              admissible=lambda lam: lam[0] >= 0.0,   # opposes hyperextension
                                              separating=lambda jv: float(jv[0]) <= 1e-9))
        try:
            res = plastic_impact(M, v, base, one_sided)
        except ImpactError as e:
            raise StepFailure("solver_failure", f"heel strike: {e}", 0.0) from None
        nb = len(m.ae_joints)
        new_imp = res.Lambda[nb:nb + 2]
        info = dict(trailing_foot_stays="trailing_foot" in res.kept,
                    caps_in_impulse=[n for n in res.kept if n.startswith("cap")],
                    impulse_new_foot=tuple(float(f) for f in m.ground_force(new_imp[0], new_imp[1])),
                    energy_loss=m.energy(q, v) - m.energy(q, res.v_plus))
        if "trailing_foot" not in res.kept:
            m.set_foot_active(0, False)
        return res.v_plus, info

    # ------------------------------------------------------------ the step map
    def __call__(self, x, record: bool = True, disturbance=None) -> StepResult:
        """The step from x (eq. 6); ``disturbance``: a
        :class:`~exuwalker.walker.disturbance.Disturbance` of this step (None or a zero one:
        the undisturbed step, bit for bit)."""
        d = active(disturbance)
        if d is None:
            return self._step(x, record)
        if d.push_impulse != 0.0 and self.model.tangent is not None:
            from .tangent import TangentUnsupported
            raise TangentUnsupported("a push (the tangent has no external hip force)")
        frozen = self._frozen
        if d.push_impulse != 0.0:
            self._frozen = None                  # a push adds phases: no schedule to replay
        self._dist = d
        self._push_pending = d.push_impulse != 0.0
        try:
            return self._step(x, record)
        finally:
            self._dist, self._push_pending, self._frozen = None, False, frozen
            self.model.set_push(0.0)

    def _step(self, x, record: bool) -> StepResult:
        """The step from x under the running disturbance (``self._dist``, None: undisturbed).
        One loop over the step's phases with each located event's action in place (~95 lines):
        the actions change the loop's own state (modes, double stance, the knee strike, the
        push), which split-out functions would have to pass back and forth."""
        x = np.asarray(x, float).copy()
        m, p = self.model, self.p
        dist = self._dist
        push_on = push_off = None                # [s] the push's start and end
        events: list[Event] = []
        samples = []                                     # (t, q, v, lam, double, cap modes)
        t = 0.0
        self.rules.start_step()
        self.off_schedule_steps = 0
        self.tail_controlled_steps = 0
        try:
            q, v, double = self.initial_coordinates(x, dist.trailing_floor if dist is not None else 0.0)
            m.set_foot_active(0, True, q)
            m.set_foot_active(1, double, q)
            if double:
                v = self._project(q, v)
            for leg in (0, 1):
                m.set_cap_engaged(leg, m.knee_angle(leg, q) >= p.psi0)
            lam = np.zeros(m.n_ae)
            samples.append((t, q, v, lam, double, tuple(m.cap_engaged)))
            tan = m.tangent
            if tan is not None:
                self._tangent_start(tan, x, q, v, double)
            flexed = m.knee_angle(1, q) < p.psi0           # swing knee off its cap
            knee_struck = False
            fine = True
            self.last_schedule = {}
            pushing = False
            if self._push_pending and q[0] >= m.foot_point(0, q)[0]:
                push_on, push_off = self._start_push(0.0)   # the hip is already over the contact
                pushing = True
            for k_phase in range(10_000):
                end = self._phase(samples, double, fine, k_phase, t_stop=push_off if pushing else None)
                t, q, v = end.t, end.sample[1], end.sample[2]
                if end.guard is None:                  # the push's time is up
                    m.set_push(0.0)
                    pushing, fine = False, True
                    continue
                if tan is not None and end.guard is not None and end.action != "spurious":
                    self._tangent_event(tan, end, double)
                # no fine restart steps after an arc switch of a chain foot: the velocities are
                # continuous there (only the curvature jumps); the fine steps changed the step
                # by < 1e-6 at 1.9x the cost (16 arcs, measured 2026-12-14)
                # (with error control the fine window stays: it keeps the index-3 start-up
                # transient away from the error estimate)
                fine = end.action != "switch_arc" or self.tolerance is not None
                if end.action == "switch_cap":
                    leg = int(end.guard.name[-1]) - 1
                    m.set_cap_engaged(leg, not m.cap_engaged[leg])   # the located branch switch
                    swing_on_cap = m.cap_engaged[1]
                    if swing_on_cap and flexed and not knee_struck:
                        events.append(Event("knee_strike", t, 2))   # KS: swing knee reaches its cap
                        knee_struck = True
                    flexed = flexed or not swing_on_cap
                elif end.action == "switch_arc":
                    # the contact passed to the neighbouring arc of the chain: roll on that one
                    # (the restart state is the switched one, so that a re-located step is too)
                    leg = int(end.guard.name[-1]) - 1
                    q, v = m.feet.roll_on_contact_arc(m, leg, q, v)
                    samples[-1] = (t, q, v) + samples[-1][3:]
                elif end.action == "release_foot":
                    m.set_foot_active(1, False)
                    double = False
                    events.append(Event("toe_off", t, 2))
                elif end.action == "push_on":
                    push_on, push_off = self._start_push(t)
                    pushing = True
                elif end.action == "heel_strike":
                    q, v = m.feet.roll_on_contact_arc(m, 1, q, v)   # arc chains: the contact arc
                    if tan is not None:
                        self._tangent_impact(tan, q, v)
                    try:
                        vp, info = self.impact(q, v)
                    except StepFailure as f:
                        raise StepFailure(f.code, f.reason, t) from None
                    events.append(Event("heel_strike", t, 2, info))
                    break
                # "graze": a touch-down beside the stance foot with scuffing ignored, or
                # "spurious": a noisy witness that the located value did not confirm: go on
            else:
                raise StepFailure("solver_failure", "more than 10000 events in one step (chattering)", t)
            x_end = relabel(m.state_from_coordinates(q, vp))
            step_length = m.foot_point(1, q)[0]
            hip_adv = q[0] - samples[0][1][0]
            res = StepResult(x_start=x, ok=True, x_end=x_end, period=t, step_length=step_length,
                             speed=hip_adv / t, info=dict(double_stance_start=bool(samples[0][4])))
        except StepFailure as f:
            res = f.result(x)
        if push_on is not None:                  # [s] the push acted from, to (heel strike at the latest)
            res.info["push"] = (push_on, min(push_off, res.period) if res.ok else push_off)
        if self._frozen is not None:
            res.info["off_schedule_steps"] = self.off_schedule_steps
            res.info["tail_controlled_steps"] = self.tail_controlled_steps
        return finish_step(res, events, record, lambda: self._trajectory(samples), self.rules.monitors)

    def _start_push(self, t):
        """Switch the push of the running disturbance on at time t [s]: (start, end) [s]."""
        d = self._dist
        self._push_pending = False
        self.model.set_push(push_direction(self.p.slope) * d.push_force)
        return t, t + d.push_duration

    def _phase(self, samples, double, fine, k_phase=0, t_stop=None):
        """Integrate phase number k_phase from samples[-1] to its located event (PhaseEnd);
        ``t_stop`` [s]: a time event (a push's end), where the phase ends with guard None."""
        m, s = self.model, self.p.solver
        t = samples[-1][0]
        # double stance keeps fixed steps: its toe-off witness is the integrator's multiplier
        # of the trailing foot, whose index-3 noise grows as 1/h^2 on the short steps error
        # control takes (measured: toe off 7.5 ms late), so the guard needs the steps it was
        # tuned on; double stance is short (ms) in every gait seen
        control = None if double else self._control(k_phase)
        t_fine = min(t + s.restart_window, s.max_step_time)
        windows = []
        t_main = t
        if fine and s.restart_window > 0 and s.restart_step_size < self.h:
            # the index-3 start-up transient after a restart (velocities and multipliers settle
            # within ~1 ms) is resolved by the fixed fine steps; a local error estimate would
            # read it as error and drive the step to its minimum (measured: 1e-6 s for 0.1 ms)
            windows.append(Window(t_fine, s.restart_step_size, controlled=False))
            t_main = t_fine
        windows.append(Window(main_window_end(t_main, s.max_step_time, self.h), self.h))
        if t_stop is not None:                   # a time event: the windows end there
            windows = [Window(min(w_.t_end, t_stop), w_.h, w_.controlled) for w_ in windows]

        def integrate(s_, t_end, h, post_step, controlled=True):
            return m.integrate(s_[1], s_[2], s_[0], t_end, h, post_step, control=control if controlled else None)

        def current(tt):
            qq, vv, ll = m.current()
            return (tt, qq, vv, ll, double, tuple(m.cap_engaged))

        def trial(s_, dt):
            self._trial(s_[1], s_[2], s_[0], dt)
            return current(s_[0] + dt)

        backend = PhaseBackend(integrate=integrate, current=current, trial=trial,
                               witness=lambda s_: self.witness(s_[1], s_[2], s_[3], double),
                               error=m.last_error,
                               interpolate=self._interpolate if self.tolerance is not None else None)
        try:
            return run_phase(samples, backend, self.guards(double), self.rules, windows,
                             s.event_tolerance, DT_MIN, classify=self._classify,
                             bracket_from_previous=True, settled_after=t_fine, end_ok=t_stop is not None)
        finally:
            self.off_schedule_steps += getattr(control, "n_off_schedule", 0)
            self.tail_controlled_steps += getattr(control, "n_tail_controlled", 0)

    def _classify(self, guard, w, t, located=False):
        """A fired guard's action; a touch-down is a heel strike, a scuffing failure or a graze."""
        if guard.name != "touchdown":
            return guard.action
        return touchdown_action(w, self.p.solver.hs_min_distance, self.rules.scuff_fails, t)

    def _project(self, q, v):
        """Project velocities onto the active constraints (M-orthogonally); a singular
        projection is a failure, never unprojected velocities."""
        m = self.model
        m.set_current(q, v)
        M = m.mass_matrix()
        J = m.constraint_jacobian()
        rows = np.concatenate([m.ae_joints, m.ae_feet[0], m.ae_feet[1]])
        sol = kkt_solve(M, J[rows], M @ v)
        if sol is None:
            raise StepFailure("invalid_state", "singular double-stance projection", 0.0)
        return sol[0]

    # ------------------------------------------------------------ tangent (exudyn_tangent)
    def tangent_jacobian(self, x):
        """(StepResult P(x), DP(x) by tangent propagation or None, why None): the step map's
        Jacobian from one walking step with its linearization (:mod:`exuwalker.exudyn.tangent`)
        instead of 8 perturbed steps; call it on a frozen schedule (:meth:`frozen_at`) for the
        Jacobian of the smooth frozen map. None where the step takes a path the tangent does
        not cover (trial-step event location, arc-chain switches, a grazing guard)."""
        from .tangent import StepTangent, TangentUnsupported
        m = self.model
        x = np.asarray(x, float)
        if self.tolerance is None:
            return None, None, "fixed-step map: events are located by trial steps"
        try:
            tan = StepTangent(m, len(x))
        except TangentUnsupported as e:
            return None, None, str(e)
        m.tangent = tan
        try:
            r = self(x, record=False)
        except TangentUnsupported as e:
            return None, None, str(e)
        finally:
            m.tangent = None
        if not r.ok:
            return r, None, f"the step failed: {r.failure}: {r.reason}"
        return r, tan.result, ""

    def _tangent_start(self, tan, x, q, v, double):
        """The tangent of the start state (q, v) along the unit directions of x."""
        m = self.model

        def start(z):
            qq, vv, dbl = self.initial_coordinates(z)
            if double:
                vv = self._project(qq, vv)
            return np.r_[qq, vv]
        from .tangent import _directional
        T = _directional(start, x, np.eye(len(x)))
        n = m.n_ode2
        tan.start(0.0, q, v, T[:n], T[n:])

    def _tangent_event(self, tan, end, double):
        """The saltation of a located event (the phase's crossing step: the interpolant's ends)."""
        from .tangent import TangentUnsupported
        if end.action == "switch_arc":
            raise TangentUnsupported("arc-chain switch")
        ends = self._interp_ends
        if self.tolerance is None or ends is None:
            raise TangentUnsupported("event located without the interpolant")
        a, b = ends[0], ends[1]
        guard = end.guard
        loc = guard.locate_value or (lambda w_, s_: guard.value(w_))

        def g(s_):
            return float(loc(self.witness(s_[1], s_[2], s_[3], double), s_))
        tan.event(a, b, end.t, lambda a_, b_, t_: self._interpolate(a_, b_, t_, onto_constraints=False), g)

    def _tangent_impact(self, tan, q, v):
        """DP: the tangent of x_end = relabel(state(q, v+ of the heel-strike impact))."""
        from .tangent import _directional
        m = self.model
        n = m.n_ode2

        def after(z):
            m.set_foot_active(0, True)          # the impact may release the trailing foot
            vp, _ = self.impact(z[:n], z[n:])
            return relabel(m.state_from_coordinates(z[:n], vp))
        tan.result = _directional(after, np.r_[q, v], np.vstack(tan.tangent_at(tan.last_event_time)))
        m.set_foot_active(0, True)              # as before the differences: the impact follows

    def finer(self):
        """(a step map of the same model integrated 8x more tightly, factor) such that the
        error of this map at x is about factor * |finer(x) - self(x)|: error control with
        tolerance/8 (the error is close to proportional to the tolerance, so factor = 8/7), or,
        with fixed steps, half the step (second order: factor 4/3). Built once."""
        if getattr(self, "_finer", None) is None:
            if self.tolerance is not None:
                self._finer = (StepMap(self.p, kneecap=self.model.kneecap_function, step_size=self.h,
                                       tolerance=self.tolerance / 8.0), 8.0 / 7.0)
            else:
                self._finer = (StepMap(self.p, kneecap=self.model.kneecap_function, step_size=self.h / 2.0), 4.0 / 3.0)
        return self._finer

    def _control(self, k_phase):
        """The step control of phase number k_phase: None (fixed steps), the
        frozen schedule's replay (error control past its end), or error control recording this
        call's schedule."""
        if self.tolerance is None:
            return None
        if self._frozen is not None and k_phase in self._frozen:
            return ScheduledControl(self._frozen[k_phase], tol=self.tolerance)
        return RecordingControl(self.tolerance, self.last_schedule.setdefault(k_phase, []))

    @contextmanager
    def frozen_at(self, x, tangent: bool = False):
        """Within the block, every call replays the step schedule that error control chose for
        the step from x (a smooth map for Newton shooting and finite differences); yields the
        error-controlled StepResult at x. Phases the schedule does not have are controlled.
        With ``tangent``, the controlled step carries the tangent along: its
        ``info["tangent_jacobian"]`` is DP at x on that schedule (None where the tangent does
        not cover the step), for one walking step fewer than a tangent taken after."""
        saved = self._frozen
        self._frozen = None
        r = None
        if tangent:
            r, DP, _ = self.tangent_jacobian(x)
            if r is not None:
                r.info["tangent_jacobian"] = DP
        if r is None:
            r = self(x, record=False)
        self._frozen = dict(self.last_schedule) if self.tolerance is not None else None
        try:
            yield r
        finally:
            self._frozen = saved

    def _interpolate(self, a, b, t, onto_constraints: bool = True):
        """The sample at time t [s] inside the time step from sample a to sample b, for locating
        events under error control: positions on the cubic Hermite interpolant of the
        integrator's q and v, velocities on that of v and the accelerations consistent with the
        end states (:func:`~exuwalker.hybrid.phase.hermite3`; the integrator's own index-3
        accelerations oscillate from step to step), then moved onto the active constraints
        (:meth:`~exuwalker.exudyn.system.ExudynWalker.onto_constraints`: the interpolant leaves them by
        its O(h^4) error, ~4e-9 rad in Garcia's walker at h = 0.01), multipliers linear.
        Measured against tolerance/512 solutions (2026-12-20), the step map's error is that of
        trial steps (free caps 5.2e-5 against 5.1e-5, nominal 5.7e-5 against 5.0e-5, first
        design 2.0e-5 against 7.0e-6, non-circular sole 2.9e-5 against 3.0e-5), a walking step
        costs 62 ms instead of 72 (no trial solves), and the located state is continuous where
        the crossing moves to the next step. Called only after the phase's integration has
        stopped (the consistent solves reset the integrator). Without ``onto_constraints``
        (the tangent's event saltation, :mod:`exuwalker.exudyn.tangent`) the state stays on
        the interpolant: perturbed steps carry their own no-slip references, which the move
        would replace by the unperturbed ones (the leading multiplier 0.18 off), and the move
        changes the located state by ~1e-9."""
        m = self.model
        ends = self._interp_ends
        if ends is None or ends[0] is not a or ends[1] is not b:     # the samples themselves: times recur
            acc = [m.consistent_accelerations(s_[1], s_[2], s_[0]) for s_ in (a, b)]
            self._interp_ends = (a, b, acc)
        acc = self._interp_ends[2]
        q = hermite3(a[0], a[1], a[2], b[0], b[1], b[2], t)[0]
        v = hermite3(a[0], a[2], acc[0], b[0], b[2], acc[1], t)[0]
        if onto_constraints:
            q, v = m.onto_constraints(q, v)
        w = (t - a[0]) / (b[0] - a[0])
        lam = (1.0 - w) * np.asarray(a[3]) + w * np.asarray(b[3])
        return (t, q, v, lam, a[4], a[5])

    def _trial(self, q, v, t, dt):
        """One trial step of length dt from (q, v) at t; if Newton fails on the switching force law, the same interval is retried in 4
        and then 16 substeps."""
        # no error control: a trial is one step inside the crossing step, which the control
        # accepted (a controlled trial would make the located state jump with dt)
        for n in (1, 4, 16):
            if self.model.integrate(q, v, t, t + dt, dt / n):
                return
        raise StepFailure("solver_failure", "integrator failed while locating an event: "
                          + (self.model.last_error() or "no message"), t + dt)

    def _trajectory(self, samples) -> Trajectory:
        m = self.model
        n = len(samples)
        t = np.array([s_[0] for s_ in samples])
        Q = np.empty((n, 6))
        QD = np.empty((n, 6))
        F = np.zeros((n, 4))
        CX = np.empty((n, 2))
        G = np.empty((n, 2))
        E = np.empty(n)
        m.set_foot_active(0, True)              # the stance foot (the impact may have released it)
        for k, (tt, q, v, lam, double, caps) in enumerate(samples):
            Q[k], QD[k] = m.paper_q(q, v)
            # consistent multipliers of the state (Exudyn's initial-acceleration solve), free of
            # the index-3 start-up oscillation of the integrator's multipliers
            m.set_foot_active(1, double)
            for leg in (0, 1):
                m.set_cap_engaged(leg, caps[leg])
            lam = m.consistent_multipliers(q, v, tt)
            F[k, :2] = m.foot_force(0, lam)
            if double:
                F[k, 2:] = m.foot_force(1, lam)
            (CX[k, 0], G[k, 0]), (CX[k, 1], G[k, 1]) = m.foot_point(0, q), m.foot_point(1, q)
            E[k] = m.energy(q, v)
        return Trajectory(t, Q, QD, F, CX, E, G)
