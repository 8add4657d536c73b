"""The hybrid system's pieces on their own (exuwalker.hybrid), each against a hand-computed or
first-principles answer: guard signs and directions, the failure rules, the plastic impact
with one-sided rows, energy balance of the Exudyn right-hand side, and loud failures."""
import math

import numpy as np
import pytest

from exuwalker.exudyn.bodies import StepMap
from exuwalker.walker.guards import DOWN, UP
from exuwalker.walker.guards import FailureRules, cap_guard, classify_touchdown, toe_off_guard, touchdown_guard
from exuwalker.hybrid.impact import ImpactError, OneSided, plastic_impact
from exuwalker.hybrid.phase import PhaseBackend, Window, hermite3, locate_crossing, run_phase
from exuwalker.exudyn.bodies import main_window_end
from exuwalker.walker.params import load_model

from conftest import NOMINAL


def _w(**kw):
    base = dict(psi1=0.0, psi2=0.0, gap=0.01, ahead=0.1, hip_y=0.5, hip_vx=0.5, F1=(0.0, 50.0),
                F2=(0.0, 0.0), double=False)
    base.update(kw)
    return base


# --------------------------------------------------------------------------- guards
@pytest.mark.parametrize("engaged, psi, fires", [
    (True, 1e-3, False), (True, 0.0, False), (True, -1e-12, True), (True, -0.2, True),
    (False, -1e-3, False), (False, 0.0, False), (False, 1e-12, True), (False, 0.3, True)])
def test_cap_guard_fires_when_the_knee_leaves_its_branch(engaged, psi, fires):
    """Engaged branch of eq. (2) ends below psi0, the free branch above it; exactly at psi0
    neither fires (a restart on the switching surface must not fire again)."""
    for leg in (0, 1):
        g = cap_guard(leg, engaged)
        assert g.direction == (DOWN if engaged else UP)
        w = _w(**{f"psi{leg + 1}": psi})
        assert g.crossed(_w(), w) is fires
        assert not g.terminal and g.action == "switch_cap"


@pytest.mark.parametrize("gap_prev, gap, fires", [
    (0.01, 1e-3, False), (0.01, 0.0, True), (0.01, -1e-5, True),
    (5e-8, -1e-5, False),            # never up (a foot released at toe off grazing the ground)
    (2e-7, -1e-9, True)])
def test_touchdown_guard_needs_the_foot_up_before(gap_prev, gap, fires):
    g = touchdown_guard()
    assert g.crossed(_w(gap=gap_prev), _w(gap=gap)) is fires
    assert g.terminal and g.direction == DOWN


def test_touchdown_found_when_the_last_sample_lies_within_lift_tol_of_the_ground():
    """The swing foot falls at 1 m/s; the integrator's last sample before the ground is 5e-8 m
    up (below LIFT_TOL = 1e-7 m, as happens on the short steps error control takes near heel
    strike). The foot was up earlier in the phase, so the touch-down is located at t = 0.01 s
    (a guard armed only by the previous sample missed it: the foot went through the ground)."""
    gap = lambda t: 0.01 - t
    times = [0.002, 0.005, 0.009, 0.01 - 5e-8, 0.01 + 1e-6, 0.02]

    def integrate(s_, t_end, h, post_step, controlled=True):
        for t in times:
            if t > s_[0] and not post_step(t):
                return True
        return True

    backend = PhaseBackend(integrate=integrate, current=lambda t: (t,), trial=lambda s_, dt: (s_[0] + dt,),
                           witness=lambda s_: _w(gap=gap(s_[0]), ahead=0.1), error=lambda: "")
    rules = FailureRules(load_model(NOMINAL), 1e-4)
    end = run_phase([(0.0,)], backend, [touchdown_guard()], rules, [Window(0.02, 1e-3)], 1e-10, 1e-12,
                    classify=lambda g, w, t, located=False: "heel_strike")
    assert end.guard.name == "touchdown" and end.action == "heel_strike"
    assert abs(end.t - 0.01) < 1e-9


def _one_step_phase(gap, psi2, t_step=0.02, cap_first=True):
    """run_phase over a single time step 0 -> t_step [s] with a touch-down guard on ``gap(t)``
    and the swing kneecap's guard (engaged, fires when psi2 < 0) on ``psi2(t)``, located by
    trial steps to 1e-12 s."""
    def integrate(s_, t_end, h, post_step, controlled=True):
        post_step(t_step)
        return True

    backend = PhaseBackend(integrate=integrate, current=lambda t: (t,), trial=lambda s_, dt: (s_[0] + dt,),
                           witness=lambda s_: _w(gap=gap(s_[0]), psi2=psi2(s_[0]), ahead=0.1),
                           error=lambda: "")
    rules = FailureRules(load_model(NOMINAL), 1e-4)
    guards = [cap_guard(1, True), touchdown_guard()]
    return run_phase([(0.0,)], backend, guards if cap_first else guards[::-1], rules,
                     [Window(t_step, t_step)], 1e-12, 1e-14)


@pytest.mark.parametrize("cap_first", [True, False])
@pytest.mark.parametrize("t_touch, t_cap", [(0.0028, 0.0148), (0.0148, 0.0028)])
def test_the_earliest_of_two_guards_firing_in_one_step_is_the_event(t_touch, t_cap, cap_first):
    """The heel strike and the swing knee leaving its cap inside one time step (seen in a
    design study: 0.14 and 0.74 of the way through it). The event is the earlier crossing,
    whichever guard is listed first; locating the kneecap first restarted the phase with the
    foot below the ground, where the touch-down guard is not armed, and the heel strike was
    missed (the step ended as 'scuffing' 0.17 s later)."""
    end = _one_step_phase(lambda t: t_touch - t, lambda t: t_cap - t, cap_first=cap_first)
    assert end.guard.name == ("touchdown" if t_touch < t_cap else "cap2")
    assert end.t == pytest.approx(min(t_touch, t_cap), abs=1e-10)


@pytest.mark.parametrize("cap_first", [True, False])
def test_an_earlier_crossing_than_its_secant_says_is_found_by_the_check_at_the_located_event(cap_first):
    """The foot's gap falls as 2.25e-4 - t^2: its secant over the step 0 -> 0.02 s crosses at
    0.01125 s, before the kneecap's guard at 0.012 s, but the foot reaches the ground at
    0.015 s. The touch-down located first is checked against the kneecap's guard, which is
    past there: the event is the kneecap's, at 0.012 s."""
    end = _one_step_phase(lambda t: 2.25e-4 - t * t, lambda t: 0.012 - t, cap_first=cap_first)
    assert end.guard.name == "cap2"
    assert end.t == pytest.approx(0.012, abs=1e-10)


def test_a_phase_starting_with_the_swing_foot_below_the_ground_fails_loudly():
    """A restart with the swing foot 0.2 mm below the ground ahead of the stance foot (a heel
    strike not located before it, as the kneecap switch located first once made): the
    touch-down guard is not armed there, so the foot would sink through the ground until it
    was called 'scuffing' far behind. The failure rules report the solver's failure at once."""
    from exuwalker.hybrid.stepmap import StepFailure

    def integrate(s_, t_end, h, post_step, controlled=True):
        for t in (0.001, 0.002):
            if not post_step(t):
                return True
        return True

    backend = PhaseBackend(integrate=integrate, current=lambda t: (t,), trial=lambda s_, dt: (s_[0] + dt,),
                           witness=lambda s_: _w(gap=-2e-4 - 0.1 * s_[0], ahead=0.1), error=lambda: "")
    rules = FailureRules(load_model(NOMINAL), 1e-4)
    with pytest.raises(StepFailure) as e:
        run_phase([(0.0,)], backend, [touchdown_guard()], rules, [Window(0.002, 1e-3)], 1e-12, 1e-14)
    assert e.value.code == "solver_failure" and "heel strike not located" in e.value.reason


@pytest.mark.parametrize("ahead, scuff, kind", [
    (0.10, True, "heel_strike"), (0.021, False, "heel_strike"),
    (0.01, True, "scuffing"), (-0.05, True, "scuffing"), (0.01, False, None)])
def test_touchdown_classification(ahead, scuff, kind):
    assert classify_touchdown(_w(ahead=ahead), 0.02, scuff) == kind


def test_toe_off_guard_watches_only_settled_forces():
    g = toe_off_guard()
    a, b = _w(F2=(0.0, 3.0)), _w(F2=(0.0, 0.0))
    assert g.crossed(a, b, settled=True)
    assert not g.crossed(a, b, settled=False)            # inside the restart window
    assert not g.crossed(_w(F2=(0.0, -1.0)), b)          # was not pushing before
    assert not g.crossed(a, _w(F2=(0.0, 1.0)))


def test_failure_rules_need_two_successive_force_violations():
    p = load_model(NOMINAL, **{"contact.friction": 0.5})
    r = FailureRules(p, 1e-4)
    r.start_phase()
    assert r.check(_w()) is None
    assert r.check(_w(F1=(0.0, -5.0))) is None            # one spike after a restart
    assert r.check(_w(F1=(0.0, -5.0)))[0] == "stance_liftoff"
    r.start_phase()
    assert r.check(_w(F1=(30.0, 50.0))) is None
    code, reason = r.check(_w(F1=(30.0, 50.0)))
    assert code == "slip" and "0.600 > 0.5" in reason
    assert r.check(_w(hip_y=0.1))[0] == "fall"
    assert r.check(_w(hip_vx=-0.01))[0] == "fall"
    assert r.check(_w(psi1=-math.radians(10.5)))[0] == "knee_collapse"
    assert r.check(_w(gap=-2e-4, ahead=0.0))[0] == "scuffing"
    assert r.check(_w(gap=-2e-4, ahead=0.0, double=True)) is None


def test_locate_crossing_finds_a_root_to_tolerance():
    """Regula falsi on a smooth guard g(dt) = cos(dt) - 0.5 from [0, 2]: root pi/3."""
    def trial(dt):
        g = -(math.cos(dt) - 0.5)
        return g, g >= 0, dt
    hi, payload = locate_crossing(trial, 0.0, 2.0, -0.5, -(math.cos(2.0) - 0.5), 1e-12)
    assert abs(hi - math.pi / 3) < 1e-11
    assert payload == hi


# --------------------------------------------------------------------------- impact
def _bar(m=2.0, L=0.8):
    """A uniform bar (mass m, length L) in the plane, coordinates (x, y, theta), lying flat:
    end A at +L/2 and end B at -L/2, ground-normal rows d(y_end)/dq."""
    I = m * L * L / 12.0
    return np.diag([m, m, I]), np.array([[0.0, 1.0, L / 2]]), np.array([[0.0, 1.0, -L / 2]])


def test_hermite3_is_exact_for_cubics_and_fourth_order():
    """The dense output that locates events: exact on a cubic, error falling 16x per halved step
    (O(h^4)) on exp."""
    c = [0.7, -1.3, 0.4, 2.0]
    f, df = (lambda t: np.polyval(c, t)), (lambda t: np.polyval(np.polyder(c), t))
    q, v = hermite3(0.2, f(0.2), df(0.2), 0.9, f(0.9), df(0.9), 0.47)
    assert abs(q - f(0.47)) < 1e-14 and abs(v - df(0.47)) < 1e-13
    e = math.exp
    err = [abs(hermite3(0.3, e(0.3), e(0.3), 0.3 + h, e(0.3 + h), e(0.3 + h), 0.3 + h / 3)[0] - e(0.3 + h / 3))
           for h in (0.2, 0.1)]
    assert 12 < err[0] / err[1] < 20, err


@pytest.mark.parametrize("t_start", [0.0, 0.1234567, 0.35305254, 3.9991])
def test_main_window_steps_are_the_step_size_whatever_the_start(t_start):
    """The main window of a phase holds a whole number of steps h, so its largest step is h
    itself (ending at max_step_time exactly made it vary with the phase's start time, which
    broke the replay of frozen schedules)."""
    h = 1e-3
    end = main_window_end(t_start, 4.0, h)
    n = round((end - t_start) / h)
    assert end >= 4.0 - 1e-12 and end - 4.0 < h
    assert abs((end - t_start) / n - h) < 1e-15


#: a state near the first design's gait with M = 3.15 kg at -3.5 deg (from a Newton solve,
#: 2026-12-20); the frozen map along psi2 from here moves a kneecap switch at 0.22 ms across a
#: point of the 2e-5 s restart grid
X_M315 = [0.2069329254827449, 2.7349352168079e-05, -0.47454544833615425, 0.0009055126579864167,
          -1.6268248435876622, 0.0, 0.2924734714694526, -3.5467423182582234]


def test_frozen_step_map_is_smooth_where_an_event_crosses_a_grid_point():
    """On a frozen step schedule the step map must be a smooth function of x (the multipliers'
    finite differences and Newton rely on it): along psi2 (41 points over +-3e-5 rad), no
    second difference of P above 3x their median, and every replayed step on its schedule.
    Before events were located on the step's interpolant, a trial step restarted from a sample
    made P jump where the kneecap switch moved across a grid point (measured: max 3.3e-5 against
    a median of 1.2e-7); before the main window's step was made independent of the phase's
    start, the replay drifted off the schedule by Exudyn's 0.75 h rule."""
    p = load_model(NOMINAL.parent / "nominal_stop.yaml", M=3.15, slope_deg=-3.5)
    P = StepMap(p)
    x = np.array(X_M315)
    out, off = [], []
    with P.frozen_at(x):
        for s in np.linspace(-3e-5, 3e-5, 41):
            xx = x.copy()
            xx[3] += s
            r = P(xx, record=False)
            assert r.ok, r.reason
            out.append(r.x_end)
            off.append(r.info["off_schedule_steps"])
    d2 = np.abs(np.diff(np.array(out), 2, axis=0)).max(axis=1)
    assert d2.max() < 3 * np.median(d2), (d2.max(), np.median(d2))
    assert max(off) == 0


def test_impact_of_a_falling_bar_end_by_hand():
    """Flat bar falling at v, end A strikes: Lambda = m v / 4, v_com+ = -3v/4, omega+ = 1.5 v/L
    (J M^-1 J^T = 1/m + (L/2)^2 / I = 4/m)."""
    m, L, v = 2.0, 0.8, 1.3
    M, JA, _ = _bar(m, L)
    res = plastic_impact(M, [0.0, -v, 0.0], JA)
    assert res.kept == ()
    np.testing.assert_allclose(res.v_plus, [0.0, -0.75 * v, 1.5 * v / L], rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(-res.Lambda, [m * v / 4], rtol=1e-13)      # impulse -J^T Lambda


def _end_b(JB):
    # the ground pushes end B up: impulse -J^T Lambda with -Lambda >= 0
    return OneSided("B", JB, admissible=lambda lam: -lam[0] >= 0.0, separating=lambda jv: float(jv[0]) >= -1e-12)


def test_impact_keeps_a_one_sided_end_that_pushes():
    """Flat bar, omega- = -4 v/L: with both ends on the ground v+ = 0 and the impulses from
    momentum (Lambda_A + Lambda_B = m v) and angular momentum (Lambda_A - Lambda_B = 2/3 m v):
    5/6 m v and 1/6 m v, both pushing, so B stays."""
    m, L, v = 2.0, 0.8, 1.0
    M, JA, JB = _bar(m, L)
    res = plastic_impact(M, [0.0, -v, -4 * v / L], JA, [_end_b(JB)])
    assert res.kept == ("B",)
    np.testing.assert_allclose(res.v_plus, 0.0, atol=1e-14)
    np.testing.assert_allclose(-res.Lambda, [5 * m * v / 6, m * v / 6], rtol=1e-12)


def test_impact_releases_a_one_sided_end_that_would_pull():
    """omega- = -12 v/L: keeping B would need Lambda_B = -m v / 2 (pulling); released, A alone
    gives Lambda = 7 m v / 4, v+ = (0, 3v/4, -1.5 v/L), and B moves up at 1.5 v."""
    m, L, v = 2.0, 0.8, 1.0
    M, JA, JB = _bar(m, L)
    res = plastic_impact(M, [0.0, -v, -12 * v / L], JA, [_end_b(JB)])
    assert res.kept == ()
    np.testing.assert_allclose(res.v_plus, [0.0, 0.75 * v, -1.5 * v / L], rtol=1e-12, atol=1e-15)
    assert float((JB @ res.v_plus)[0]) == pytest.approx(1.5 * v, rel=1e-12)


def test_impact_without_a_consistent_subset_raises():
    M, JA, JB = _bar()
    never = OneSided("B", JB, admissible=lambda lam: False, separating=lambda jv: False)
    with pytest.raises(ImpactError, match="no consistent"):
        plastic_impact(M, [0.0, -1.0, 0.0], JA, [never])
    with pytest.raises(ImpactError, match="singular"):
        plastic_impact(M, [0.0, -1.0, 0.0], np.vstack([JA, JA]))


# --------------------------------------------------------------------------- energy rate
def test_energy_rate_of_exudyn_rhs_is_zero_without_damping():
    """dE/dt = v^T f(q, v) + 1/2 v^T (dM/dt) v + grad(V) v = 0 for the undamped walker at
    random states (no integrator): f is Exudyn's right-hand side (gravity, kneecap springs,
    velocity terms of the offset-COM shank nodes), V gravity + eq. (2) spring potential from
    ExudynWalker.energy; joint reactions do no work only on admissible velocities, so they are
    left out (f has none). Central differences in q along v: error ~ 1e-8 of |v^T f|."""
    p = load_model(NOMINAL, **{"knee.damping": 0.0})
    m = StepMap(p).model
    rng = np.random.default_rng(7)
    for _ in range(5):
        x = np.r_[rng.uniform(-0.3, 0.3), rng.uniform(0.01, 0.1), rng.uniform(-0.3, 0.3), rng.uniform(0.01, 0.1),
                  rng.uniform(-2, 2, 4)]
        for leg in (0, 1):
            m.set_cap_engaged(leg, True)                   # psi > psi0: springs loaded
        q, v = m.coordinates_from_state(x)
        v = v + rng.normal(0.0, 0.3, v.shape)              # any velocity: f has no reactions
        m.set_current(q, v)
        f = m.generalized_forces()
        eps = 1e-6
        M_dot = np.zeros((len(q), len(q)))
        for s in (1, -1):
            m.set_current(q + s * eps * v, v)
            M_dot += s * m.mass_matrix() / (2 * eps)
        zero = np.zeros_like(v)
        dV = (m.energy(q + eps * v, zero) - m.energy(q - eps * v, zero)) / (2 * eps)
        rate = v @ f + 0.5 * v @ M_dot @ v + dV
        assert abs(rate) < 1e-6 * max(1.0, abs(v @ f)), (rate, v @ f)


# --------------------------------------------------------------------------- failing loudly
def test_error_in_a_foot_user_function_propagates(monkeypatch):
    """A programming error inside a Python foot constraint user function (general curve),
    called by Exudyn's Newton loop, must surface as that error, not as a solver failure."""
    from exuwalker.exudyn import feet_items as exudyn_feet
    original = exudyn_feet.CurveFeet._user_functions

    def patched(self, w, leg):
        g, jac = original(self, w, leg)
        calls = [0]

        def g_broken(*args):
            calls[0] += 1
            if calls[0] > 200:
                raise TypeError("injected programming error")
            return g(*args)
        return w.callbacks.wrap(g_broken), jac

    monkeypatch.setattr(exudyn_feet.CurveFeet, "_user_functions", patched)
    p = load_model(NOMINAL, **{"solver.foot_constraint": "general"})
    P = StepMap(p)
    assert P.model.feet.kind == "general"
    with pytest.raises(TypeError, match="injected"):
        P(p.x0, record=False)


def test_interrupt_in_a_post_step_function_propagates():
    p = load_model(NOMINAL)
    P = StepMap(p)
    m = P.model
    q, v, _ = P.initial_coordinates(p.x0)
    m.set_foot_active(0, True, q)
    n = [0]

    def post_step(t):
        n[0] += 1
        if n[0] == 3:
            raise KeyboardInterrupt
        return True

    with pytest.raises(KeyboardInterrupt):
        m.integrate(q, v, 0.0, 0.05, 1e-3, post_step)
    assert m.integrate(q, v, 0.0, 0.01, 1e-3)            # the walker is usable afterwards


def test_solver_failure_reports_exudyns_own_message():
    """A genuine solver failure (a start 0.3 m off the rolling constraint: Newton cannot
    converge down to the minimum step) is ok = False with Exudyn's current message, not an
    exception; a later success clears it (no stale string)."""
    p = load_model(NOMINAL)
    P = StepMap(p)
    m = P.model
    q, v, _ = P.initial_coordinates(p.x0)
    m.set_foot_active(0, True, q)
    q_off = q.copy()
    q_off[1] += 0.3
    assert not m.integrate(q_off, v, 0.0, 0.01, 1e-3)
    assert "minimum step size" in m.last_error()
    assert m.integrate(q, v, 0.0, 0.01, 1e-3) and m.last_error() == ""


def test_constraint_monitors_match_the_recorded_trajectory():
    """The failure rules' monitors, kept from the witnesses during the step, against the
    same margins computed afterwards from the recorded trajectory (consistent-multiplier
    resampling of every sample): swing-foot clearance in single stance, from where the foot
    comes down again (DIP below its highest gap so far) to the knee strike, and the stance
    knee's margin to the collapse limit."""
    from exuwalker.walker.guards import DIP
    p = load_model(NOMINAL)
    r = StepMap(p)(np.array(p.x0), record=True)
    assert r.ok
    tr, mon = r.trajectory, r.info["monitors"]
    single = tr.force[:, 3] == 0.0
    gap = tr.gap[:, 1]
    highest = np.r_[0.0, np.maximum.accumulate(np.where(single, gap, 0.0))[:-1]]
    watched = single & (gap < highest - DIP) & (tr.t < r.event_time("knee_strike"))
    assert mon["clearance"] == pytest.approx(np.min(gap[watched]), abs=1e-12)
    assert 0.0 < mon["clearance"] < 0.1
    # the lift-off is not a clearance: the gap rises from the ground at the step's start
    assert gap[single][0] < 1e-6 < mon["clearance"]
    collapse = p.psi0 - math.radians(p.solver.knee_collapse_deg)
    assert mon["knee_margin"] == pytest.approx(np.min(tr.q[:, 3]) - collapse, abs=1e-9)


def test_schedule_replay_hands_over_to_error_control_past_its_end():
    """ScheduledControl replays its steps, then the last one for TAIL_STEPS more steps (the
    map stays a function of the schedule for finite-difference perturbations), then error
    control: a longer proposal with a small local error is accepted, one with a large error is
    cut (before, the last step, ~1e-5 s after a kneecap transient, was replayed to the
    phase's end: 31,000 steps in one call). States are passed as the integrator does: only
    while ``needs_state``."""
    from exuwalker.hybrid.error_control import ScheduledControl
    sched = [1e-3, 1e-3, 1e-5]
    n_replayed = len(sched) + ScheduledControl.TAIL_STEPS
    c = ScheduledControl(sched, tol=1e-4)
    v0, a0 = np.ones(2), np.zeros(2)

    def state(t):                                   # a uniform motion: no local error
        return (t * v0, v0, a0) if c.needs_state else (None, None, None)
    c.accept(0.0, *state(0.0))                      # the integrator reports its start
    t = 0.0
    for i in range(n_replayed):
        assert c.needs_state == (i == n_replayed - 1)   # the last replayed step reads the state
        h_s = sched[min(i, len(sched) - 1)]
        assert c.check(t + 2 * h_s, None, None) == h_s  # a longer proposal: the replayed step
        t += h_s
        c.accept(t, *state(t))
    assert c.needs_state and c.n_tail_controlled == 0
    h = 1e-3                                        # 100x the last step: exact for the motion
    assert c.check(t + h, (t + h) * v0, a0) is None
    h_new = c.check(t + h, (t + h) * v0 + 1e-3, a0)     # 1e-3 off: far above tol * h = 1e-7
    assert h_new is not None and h_new < h
    c.accept(t + h, *state(t + h))
    assert c.n_tail_controlled == 1
    plain = ScheduledControl(sched)                 # without a tolerance: replayed to the end
    plain.accept(0.0, None, None, None)
    for k in range(2 * n_replayed):
        assert not plain.needs_state
        plain.accept(1e-3 * (k + 1), None, None, None)


def test_frozen_map_far_from_its_schedule_keeps_the_tolerance():
    """Called far from the state it was frozen at (1e-3 rad in psi1: the knee-strike phase runs
    longer than the recorded one), the frozen map finishes the phase under error control and
    keeps the error-control contract: error against a tolerance/512 solution below tol * T
    (3e-5 per unit step over a ~0.6 s step; measured 2026-12-20: 3.9e-6, the unfrozen map
    2.0e-6), with the tail actually used."""
    p = load_model(NOMINAL.parent / "nominal_stop.yaml", slope_deg=-2.5, **{"knee.damping": 1.78})
    x = np.array([0.15686852741343948, 2.6726756560724125e-05, -0.38951704050518254, 0.0007793063941567085,
                  -1.451942909029916, 0.0, -0.03871688115977336, -2.7081909300121456])   # its gait (Newton, 1e-9)
    x1 = x.copy()
    x1[1] += 1e-3
    P = StepMap(p)
    with P.frozen_at(x):
        r = P(x1, record=False)
    truth = StepMap(p, tolerance=p.solver.tolerance / 512)(x1, record=False)
    assert r.ok and truth.ok
    assert r.info["tail_controlled_steps"] > 0
    assert np.max(np.abs(r.x_end - truth.x_end)) < p.solver.tolerance * r.period


def test_schedule_replay_proposes_the_recorded_steps():
    """A frozen replay takes the recorded steps without repeating any: the control proposes
    the schedule's next step after every accepted one (before, Exudyn doubled the step after
    10 steps and the control repeated it with the schedule's: 56 of 1010 step solves of a
    walking step of the first design). Counted on the walker itself: Newton solves (one
    Jacobian each, rejected steps included) = accepted steps, and the controlled phases'
    accepted steps = the recorded schedule's length."""
    import exuwalker.exudyn.system as model_module
    p = load_model(NOMINAL.parent / "nominal_stop.yaml")
    P = StepMap(p)
    n = dict(solves=0, reports=0, runs=0)
    old = model_module.solve_steps

    def counted(mbs, solver, settings, callbacks, post_step=None):
        n0 = solver.it.newtonJacobiCount
        n["runs"] += 1

        def reported(t):
            n["reports"] += 1                       # every accepted step and the run's start
            return post_step(t)
        try:
            return old(mbs, solver, settings, callbacks, reported)
        finally:
            n["solves"] += solver.it.newtonJacobiCount - n0
    with P.frozen_at(p.x0) as r0:
        schedule = dict(P.last_schedule)
        model_module.solve_steps = counted
        try:
            r = P(p.x0 + 1e-6, record=False)
        finally:
            model_module.solve_steps = old
    assert r0.ok and r.ok and r.info["off_schedule_steps"] == 0 and r.info["tail_controlled_steps"] == 0
    assert len(schedule) >= 2 and n["runs"] > len(schedule)     # fixed-step windows too
    assert n["solves"] == n["reports"] - n["runs"]              # no step repeated


def test_step_growth_follows_the_error_of_a_run():
    """LocalErrorControl's proposals on synthetic errors: the step is held for a run of
    GROWTH_RUN steps, then grown by SAFETY / sqrt(the run's largest error / limit) (at most 2x,
    at most h_max); a run whose growth would be below 5 % keeps the step, and after STALL_RUNS
    such runs the step is doubled (the estimate's floor); a shorter accepted step (repeated
    after a rejection) starts a new run."""
    from exuwalker.hybrid.error_control import LocalErrorControl, growth_factor
    assert growth_factor(0.0, 0.9) == 2.0 and growth_factor(0.01, 0.9) == 2.0
    assert growth_factor(0.5, 0.9) == pytest.approx(0.9 * 2 ** 0.5)
    c = LocalErrorControl(tol=1.0)
    c.h_max = 1.0
    n = c.GROWTH_RUN

    def run(h, ratio, steps, t0):
        """accept `steps` steps of h whose checked error is ratio * limit; returns the proposals."""
        out, t = [], t0
        for _ in range(steps):
            c._prev = (t, None, None, None)
            c._ratio = ratio
            t += h
            c.n_accepted += 1
            out.append(c._propose(h))
        return out, t
    prop, t = run(0.01, 0.25, n, 0.0)
    assert prop[:-1] == [0.01] * (n - 1)                         # held for the run
    assert prop[-1] == pytest.approx(0.01 * 0.9 * 2.0)           # grown by 0.9 / sqrt(0.25)
    h = prop[-1]
    prop, t = run(h, 0.9, c.STALL_RUNS * n, t)                   # 0.9 / sqrt(0.9) < 1.05: kept
    assert prop == [h] * (c.STALL_RUNS * n)
    prop, t = run(h, 0.9, n, t)
    assert prop[-1] == pytest.approx(2 * h)                      # then a probe: doubled
    prop, t = run(0.5, 0.0, n, t)                                # shorter than proposed: new run
    assert prop[-1] == 1.0                                       # and capped at h_max


def test_schedule_replay_runs_unchecked_and_checks_its_tail():
    """While a frozen schedule is replayed, Exudyn takes the proposed steps and calls no
    post-Newton check (~5 us of a time step): the replay is bit-identical to one checked at
    every step. Past the schedule's end (a start far from the frozen one, as in
    test_frozen_map_far_from_its_schedule_keeps_the_tolerance) the tail's error control checks
    every tentative step."""
    import exuwalker.exudyn.bodies as bodies_module
    from exuwalker.hybrid import error_control
    p = load_model(NOMINAL.parent / "nominal_stop.yaml", slope_deg=-2.5, **{"knee.damping": 1.78})
    x = np.array([0.15686852741343948, 2.6726756560724125e-05, -0.38951704050518254, 0.0007793063941567085,
                  -1.451942909029916, 0.0, -0.03871688115977336, -2.7081909300121456])
    x_far = x.copy()
    x_far[1] += 1e-3                         # the knee-strike phase runs past its schedule
    P = StepMap(p)
    calls = dict(replay=0, tail=0)
    old_check = error_control.ScheduledControl.check

    def counted(self, t, q, a):
        calls["tail" if self._tail is not None else "replay"] += 1
        return old_check(self, t, q, a)

    class Checked(error_control.ScheduledControl):
        def __init__(self, *a, **k):
            super().__init__(*a, **k)
            self.needs_check = True          # checked at every step, as before

        def check(self, t, q, a):
            calls["checked"] = calls.get("checked", 0) + 1
            return super().check(t, q, a)

    with P.frozen_at(x):
        error_control.ScheduledControl.check = counted
        try:
            near = P(x + 1e-7, record=False)
            calls_near = dict(calls)
            far = P(x_far, record=False)
        finally:
            error_control.ScheduledControl.check = old_check
        bodies_module.ScheduledControl = Checked
        try:
            near_checked = P(x + 1e-7, record=False)
        finally:
            bodies_module.ScheduledControl = error_control.ScheduledControl
    assert near.ok and far.ok and near_checked.ok and near.info["tail_controlled_steps"] == 0
    assert calls_near == dict(replay=0, tail=0)
    assert far.info["tail_controlled_steps"] > 0 and calls["tail"] >= far.info["tail_controlled_steps"]
    assert calls["replay"] == 0
    assert calls.get("checked", 0) > 100     # the checked replay was checked
    assert np.array_equal(near.x_end, near_checked.x_end)
