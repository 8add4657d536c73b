"""Boundary location and typing (exuwalker.analysis.boundaries) on synthetic slope laws whose
boundaries are known exactly, then on the walker (tests/test_boundaries_walker.py).

A synthetic law maps a slope [deg] to what a gait solve would report there: a leading
multiplier (its modulus and kind) or no gait with a failure code. The algorithm sees only
what the worker's evaluator would give it, so these tests check the location (to the asked
tolerance), the type of every boundary kind and the narrow-window search, independently of
the walker's numerics."""
import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from exuwalker.analysis.boundaries import Point, crossing_type, failure_code, locate, point_of
from exuwalker.study.boundary_documents import assemble, missing_windows
from exuwalker.analysis.boundary_trace import trace_value

TOL = 0.01


def _gait(lead=None, converged=True, reason="", monitors=None):
    mult = None if lead is None else np.array([lead, 0.1 + 0j])
    step = None if monitors is None else SimpleNamespace(ok=True, info={"monitors": monitors})
    return SimpleNamespace(converged=converged, multipliers=mult, reason=reason, fixed_point=np.zeros(8),
                           jacobian=None, step=step)


class Law:
    """A synthetic slope law: ``regions`` [(lo, hi, kind)] cover the slope axis; kind
    "stable:<z>" (leading multiplier function), "fail:<code>" (the step map fails: no gait),
    "noconv" (no fixed point found, every step succeeds)."""

    def __init__(self, lead, failures, monitors=None):
        self.lead, self.failures, self.calls, self.monitors = lead, failures, 0, monitors

    def gait(self, s):
        for lo, hi, code in self.failures:
            if lo <= s <= hi:
                if code == "noconv":
                    return _gait(None, False, f"no convergence to 1e-07 after 8 iterations")
                if code.startswith("perturbed:"):
                    c = code.split(":")[1]
                    return _gait(None, True, f"stability unknown: a perturbed step failed ({c}: because)",
                                 monitors=None if self.monitors is None else self.monitors(s))
                return _gait(None, False, f"Newton step failed ({code}: swing foot touched the ground)")
        return _gait(self.lead(s), monitors=None if self.monitors is None else self.monitors(s))

    def evaluate(self, s, warm, full=True, source="locate", behind=None):
        self.calls += 1
        return point_of(s, self.gait(s), full)

    def coarse(self, slopes):
        return [point_of(s, self.gait(s)) for s in slopes]


def period_doubling_at(s_pd, rate=0.3):
    """Real negative leading multiplier whose modulus crosses 1 at s_pd (unstable below)."""
    return lambda s: complex(-(1.0 + rate * (s_pd - s)), 0.0)


SLOPES = [round(-0.5 - 0.5 * k, 10) for k in range(12)]      # -0.5 .. -6 deg


def test_failure_codes_are_read_from_shooting_reasons():
    assert failure_code("initial guess: scuffing: swing foot touched") == "scuffing"
    assert failure_code("Newton step failed (knee_collapse: stance knee flexed to 11 deg)") == "knee_collapse"
    assert failure_code("the step from the converged x failed: slip: foot 1 needs") == "slip"
    assert failure_code("stability unknown: a perturbed step failed (scuffing: x)") == "scuffing"
    assert failure_code("no convergence to 1e-07 after 8 iterations (|P(x)-x| = 1e-3)") == "no_convergence"
    assert failure_code("singular Newton matrix (fold?)") == "no_convergence"


@pytest.mark.parametrize("lead, kind", [(complex(-1.05, 0), "period_doubling"), (complex(1.05, 0), "fold"),
                                        (complex(0.6, 0.9), "neimark_sacker")])
def test_crossing_type_of_an_unstable_neighbour(lead, kind):
    inside = point_of(-2.0, _gait(complex(0.9, 0)))
    assert crossing_type(inside, point_of(-2.1, _gait(lead))) == kind


def test_crossing_type_without_a_gait_beyond():
    out_fail = point_of(-1.0, _gait(None, False, "initial guess: knee_collapse: flexed"))
    assert crossing_type(point_of(-1.1, _gait(complex(0.5, 0))), out_fail) == "knee_collapse"
    noconv = point_of(-1.0, _gait(None, False, "no convergence to 1e-07 after 8 iterations"))
    assert crossing_type(point_of(-1.1, _gait(complex(0.97, 0))), noconv) == "fold"         # lambda -> +1
    assert crossing_type(point_of(-1.1, _gait(complex(-0.5, 0))), noconv) == "branch_end"


def test_a_period_doubling_and_a_scuffing_boundary_are_located_to_tolerance():
    law = Law(period_doubling_at(-3.237), [(-1.3712, 0.0, "scuffing")])
    tr = trace_value(law.coarse(SLOPES), law.evaluate, TOL)
    assert len(tr.windows) == 1
    w = tr.windows[0]
    assert w.lo.type == "period_doubling" and w.hi.type == "scuffing"
    assert abs(w.lo.slope - -3.237) <= TOL / 2 + 1e-12 and abs(w.hi.slope - -1.3712) <= TOL / 2 + 1e-12
    assert abs(w.lo.bracket[0] - w.lo.bracket[1]) <= TOL and abs(w.hi.bracket[0] - w.hi.bracket[1]) <= TOL
    # the true boundary lies inside each final bracket
    assert min(w.lo.bracket) <= -3.237 <= max(w.lo.bracket)
    assert min(w.hi.bracket) <= -1.3712 <= max(w.hi.bracket)


def test_regula_falsi_on_the_multiplier_needs_few_solves():
    """A linear |lambda|(slope) is located by regula falsi in a couple of solves, where
    bisection from a 0.5 deg bracket to 0.01 deg needs 6."""
    law = Law(period_doubling_at(-3.237), [])
    pts = law.coarse([-3.0, -3.5])
    law.calls = 0
    a, b, solved = locate(law.evaluate, pts[0], pts[1], TOL)
    assert abs(a.slope - b.slope) <= TOL and min(a.slope, b.slope) <= -3.237 <= max(a.slope, b.slope)
    assert law.calls <= 3


def _curved_period_doubling(s_pd):
    """|lambda| climbing through 1 at s_pd along a curve (as the walker's does over 1 deg)."""
    def lead(s):
        d = s_pd - s
        return complex(-(1.0 + 0.3 * d + 0.15 * d * d + 0.02 * d ** 3), 0.0)
    return lead


def test_a_curved_multiplier_closes_on_the_parabola_through_three_gaits():
    """From a 1 deg coarse bracket with a stable gait behind it, the parabola through the
    three multipliers puts the first solve within ~0.01 deg of the period doubling: the
    bracket closes in 2 solves, where regula falsi on the two ends needs 4."""
    s_pd = -3.6371
    law = Law(_curved_period_doubling(s_pd), [])
    inner, a, b = law.coarse([-2.5, -3.5, -4.5])
    law.calls = 0
    a2, b2, _ = locate(law.evaluate, a, b, TOL, inner=inner)
    assert abs(a2.slope - b2.slope) <= TOL and min(a2.slope, b2.slope) <= s_pd <= max(a2.slope, b2.slope)
    with_parabola = law.calls
    law.calls = 0
    a3, b3, _ = locate(law.evaluate, a, b, TOL)
    assert min(a3.slope, b3.slope) <= s_pd <= max(a3.slope, b3.slope)
    assert with_parabola <= 2 < law.calls, (with_parabola, law.calls)


def test_gaits_whose_multipliers_fail_beside_the_ground_close_the_bracket_beside_them():
    """Within 0.0075 deg of the clearance zero the perturbed steps of the gaits scuff (their
    multipliers fail), and 0.003 deg before it Newton finds none: once such a gait is the
    bracket's outer end, the next solve is placed beside it and closes the bracket (bisection
    toward the stable end took 3 more solves; seen at M = 1.17 kg, first design)."""
    s_g = -1.5077
    clear = lambda s: {"clearance": 0.0047 * (s_g - s), "knee_margin": 0.17}
    law = Law(lambda s: complex(0.59, 0.0), [(s_g - 0.003, 0.0, "scuffing"),
                                             (s_g - 0.0075, s_g - 0.003, "perturbed:scuffing")], monitors=clear)
    a = point_of(-1.5677, law.gait(-1.5677))
    inner = point_of(-2.5, law.gait(-2.5))
    b = point_of(-1.5133, law.gait(-1.5133))            # a gait, its multipliers failed
    assert b.cls == "unknown" and b.monitors["clearance"] > 0
    law.calls = 0
    a2, b2, _ = locate(law.evaluate, a, b, TOL, inner=inner)
    assert a2.stable and abs(a2.slope - b2.slope) <= TOL and a2.slope <= s_g - 0.0075
    assert law.calls <= 2, law.calls


@pytest.mark.parametrize("code", ["knee_collapse", "slip", "fall"])
def test_constraint_boundaries_take_the_step_maps_failure_code(code):
    law = Law(lambda s: complex(0.5, 0), [(-6.0, -4.123, code)])
    tr = trace_value(law.coarse(SLOPES), law.evaluate, TOL)
    w = tr.windows[0]
    assert w.lo.type == code and abs(w.lo.slope - -4.123) <= TOL
    assert w.hi.type == "slope_range"


def test_a_gait_whose_perturbed_steps_fail_marks_that_constraint():
    law = Law(lambda s: complex(0.5, 0), [(-1.6, -1.42, "perturbed:scuffing"), (-1.42, 0.0, "scuffing")])
    tr = trace_value(law.coarse(SLOPES), law.evaluate, TOL)
    assert tr.windows[0].hi.type == "scuffing" and abs(tr.windows[0].hi.slope - -1.6) <= TOL


def _grazing(s_g):
    """Swing-foot clearance [m] falling (curved) to zero at s_g; the knee far from collapse."""
    return lambda s: {"clearance": 0.006 * (s_g - s) + 0.004 * (s_g - s) ** 2, "knee_margin": 0.17}


def test_a_grazing_swing_foot_is_located_on_its_clearance_monitor():
    """Beyond a grazing swing foot Newton finds no fixed point (the step map jumps to an early
    heel strike there) and no failure code says why: the clearance monitor of the stable gaits
    types the end (scuffing) and its secant locates it in fewer solves than bisection."""
    s_g = -0.9037
    lead = lambda s: complex(0.6, 0.0)
    law = Law(lead, [(s_g + 1e-12, 0.0, "noconv")], monitors=_grazing(s_g))
    tr = trace_value(law.coarse(SLOPES), law.evaluate, TOL)
    hi = tr.windows[0].hi
    assert hi.type == "scuffing" and min(hi.bracket) <= s_g <= max(hi.bracket)
    assert abs(hi.bracket[0] - hi.bracket[1]) <= TOL and hi.monitors_inside["clearance"] > 0
    assert hi.slope == hi.monitor_zero and abs(hi.slope - s_g) <= TOL / 4      # the secant's zero
    with_monitor = law.calls
    blind = Law(lead, [(s_g + 1e-12, 0.0, "noconv")])          # the same law without monitors
    tr_b = trace_value(blind.coarse(SLOPES), blind.evaluate, TOL)
    assert tr_b.windows[0].hi.type == "branch_end" and min(tr_b.windows[0].hi.bracket) <= s_g
    assert with_monitor <= 4 < blind.calls, (with_monitor, blind.calls)


def test_gaits_pinned_on_the_grazing_surface_do_not_extend_the_window():
    """Past the clearance zero (-0.6912 deg) Newton finds gaits for 0.02 deg more whose dip
    sits on the ground (clearance ~1e-12 m), then none: the window of gaits clear of the
    ground ends at the clearance zero (scuffing), not at the end of the pinned gaits."""
    s_g = -0.6912
    clear = lambda s: {"clearance": max(1e-12, 0.006 * (s_g - s) + 0.004 * (s_g - s) ** 2), "knee_margin": 0.17}
    law = Law(lambda s: complex(0.7, 0.0), [(s_g + 0.02, 0.0, "noconv")], monitors=clear)
    hi = trace_value(law.coarse(SLOPES), law.evaluate, TOL).windows[0].hi
    assert hi.type == "scuffing" and abs(hi.slope - s_g) <= TOL, hi
    assert hi.monitors_inside["clearance"] <= 1e-9 and min(hi.bracket) <= s_g + 0.02 <= max(hi.bracket)


def test_multipliers_across_a_grazing_swing_foot_do_not_make_a_fold():
    """Within the difference step of the ground the perturbed steps graze it and the
    multipliers jump (|lambda| 3096 at 0.17 um): that 'unstable' gait is a scuffing end at the
    clearance zero, not a fold."""
    s_g = -1.0524
    clear = lambda s: {"clearance": 0.0072 * (s_g - s) + 1e-12, "knee_margin": 0.17}

    def lead(s):
        return complex(3096.0, 0.0) if clear(s)["clearance"] < 1e-5 else complex(0.58, 0.0)
    law = Law(lead, [(s_g + 1e-9, 0.0, "noconv")], monitors=clear)
    hi = trace_value(law.coarse(SLOPES), law.evaluate, TOL).windows[0].hi
    assert hi.type == "scuffing" and abs(hi.slope - s_g) <= TOL, hi


def test_pinned_gaits_then_multipliers_across_the_ground_end_at_the_clearance_zero():
    """Gaits pinned on the ground past the clearance zero (-0.9012), then 'unstable' ones
    whose perturbed steps cross it: the window of gaits clear of the ground ends at the zero."""
    s_g = -0.9012
    clear = lambda s: {"clearance": max(1e-12, 0.006 * (s_g - s)), "knee_margin": 0.17}
    lead = lambda s: complex(2.5, 0.0) if s > s_g + 0.013 else complex(0.6, 0.0)
    law = Law(lead, [(s_g + 0.03, 0.0, "noconv")], monitors=clear)
    hi = trace_value(law.coarse(SLOPES), law.evaluate, TOL).windows[0].hi
    assert hi.type == "scuffing" and abs(hi.slope - s_g) <= TOL, hi


def test_a_monitor_whose_zero_lies_far_beyond_the_end_neither_types_nor_misleads():
    """The branch ends (no fixed point, lambda far from +1) at -2.1 deg while the clearance
    would reach zero only at -0.5 deg: branch_end, located by bisection to tolerance."""
    law = Law(lambda s: complex(-0.5, 0.0), [(-2.1, 0.0, "noconv")], monitors=_grazing(-0.5))
    tr = trace_value(law.coarse(SLOPES), law.evaluate, TOL)
    hi = tr.windows[0].hi
    assert hi.type == "branch_end" and min(hi.bracket) <= -2.1 <= max(hi.bracket) + 1e-12
    assert abs(hi.bracket[0] - hi.bracket[1]) <= TOL


@pytest.mark.parametrize("lead, kind", [(0.94, "fold"), (-0.5, "branch_end")])
def test_a_constraint_failure_beyond_a_clear_falling_monitor_is_a_newton_iterates(lead, kind):
    """No gait beyond -0.869 deg, the failed solves' iterates scuffing, while the gaits' clearance
    is 4.4 mm at the end and falls by only 0.5 mm per 0.01 deg (its zero ~0.09 deg beyond, nine
    brackets): the gait family did not reach the ground, its Newton iterates did. With a real
    leading multiplier near +1 the branch turns back (fold; as the first design at l_bx =
    0.02 m: 0.94, 0.96, 0.99 at -0.875, -0.872, -0.869 deg), else it ends (branch_end)."""
    law = Law(lambda s: complex(lead, 0), [(-0.869, 0.0, "scuffing")],
              monitors=lambda s: {"clearance": 4.4e-3 + 0.05 * (-0.869 - s), "knee_margin": 0.17})
    w = trace_value(law.coarse(SLOPES), law.evaluate, TOL).windows[0]
    assert w.hi.type == kind and min(w.hi.bracket) <= -0.869 <= max(w.hi.bracket)


def test_a_constant_monitor_leaves_the_failure_code_and_bisection():
    law = Law(lambda s: complex(0.5, 0), [(-6.0, -4.123, "knee_collapse")],
              monitors=lambda s: {"clearance": 0.02, "knee_margin": 0.17})
    w = trace_value(law.coarse(SLOPES), law.evaluate, TOL).windows[0]
    assert w.lo.type == "knee_collapse" and abs(w.lo.slope - -4.123) <= TOL


class FragileLaw(Law):
    """A law whose Newton fails (no convergence) when warm-started farther than ``reach`` deg
    away, wherever that is (the walker's Newton from a distant guess near an end)."""

    def __init__(self, lead, failures, reach, **kw):
        super().__init__(lead, failures, **kw)
        self.reach = reach

    def evaluate(self, s, warm, full=True, source="locate", behind=None):
        if abs(s - warm.slope) > self.reach:
            self.calls += 1
            return point_of(s, _gait(None, False, "no convergence to 1e-07 after 8 iterations"), full)
        return super().evaluate(s, warm, full, source, behind)


def test_a_gait_newton_missed_from_afar_is_found_from_near():
    """Newton from 0.25 deg away fails inside the window (no convergence): the bisection then
    closes on that false end, and the check from within the final bracket finds a stable gait
    there, so the search goes on to the real end (scuffing at -0.612 deg)."""
    law = FragileLaw(lambda s: complex(0.5, 0), [(-0.612, 0.0, "scuffing")], reach=0.2)
    tr = trace_value(law.coarse(SLOPES), law.evaluate, TOL)
    hi = tr.windows[0].hi
    assert hi.type == "scuffing" and min(hi.bracket) <= -0.612 <= max(hi.bracket), hi


def test_a_coarse_point_newton_missed_extends_the_window():
    """The coarse scan reports no gait at -1.0 deg (its solve failed), but a stable gait is
    there: found from within the final bracket, the window goes on to the real end."""
    law = FragileLaw(lambda s: complex(0.5, 0), [(-0.612, 0.0, "scuffing")], reach=0.3)
    coarse = law.coarse(SLOPES)
    k = next(i for i, p in enumerate(coarse) if p.slope == -1.0)
    coarse[k] = point_of(-1.0, _gait(None, False, "Newton step failed (no decrease of |P(x) - x|)"))
    tr = trace_value(coarse, law.evaluate, TOL)
    assert len(tr.windows) == 1, [(w.lo.slope, w.hi.slope) for w in tr.windows]
    hi = tr.windows[0].hi
    assert hi.type == "scuffing" and min(hi.bracket) <= -0.612 <= max(hi.bracket), hi
    assert any("window goes on" in n for n in tr.notes)


class BoundedLaw(FragileLaw):
    """A FragileLaw that stops a trace that does not end (more than ``limit`` solves)."""

    def __init__(self, *a, limit=200, **kw):
        super().__init__(*a, **kw)
        self.limit = limit

    def evaluate(self, s, warm, full=True, source="locate", behind=None):
        if self.calls >= self.limit:
            raise RuntimeError(f"trace did not end after {self.limit} solves")
        return super().evaluate(s, warm, full, source, behind)


def test_a_stable_seed_at_a_slope_the_first_pass_failed_at_is_one_point():
    """A seed's stable gait at -1.5 deg, where the first pass (from afar) found none: both
    points at -1.5 go in. The window is traced once, ends located where the law puts them
    (period doubling -2.07, scuffing -1.4), in a bounded number of solves (before, the zero-
    width bracket's outside end proved stable and replaced the stable point: no end)."""
    law = BoundedLaw(period_doubling_at(-2.07), [(-1.4, 0.0, "scuffing")], reach=0.3)
    seed = point_of(-1.5, law.gait(-1.5))
    first = [point_of(s, _gait(None, False, "Newton step failed (knee_collapse: stance knee)")) for s in SLOPES]
    tr = trace_value([seed] + first, law.evaluate, TOL)
    assert len(tr.windows) == 1, [(w.lo.slope, w.hi.slope) for w in tr.windows]
    w = tr.windows[0]
    assert w.lo.type == "period_doubling" and abs(w.lo.slope - -2.07) <= TOL, w.lo
    assert w.hi.type == "scuffing" and min(w.hi.bracket) - 1e-12 <= -1.4 <= max(w.hi.bracket) + 1e-12, w.hi
    assert law.calls < 60, law.calls


def test_a_fold_where_the_branch_turns_back():
    """A stable branch whose leading real multiplier tends to +1 as sqrt(distance) to the end
    of the branch at -4.31 deg, beyond which Newton finds no fixed point."""
    s_f = -4.31
    law = Law(lambda s: complex(1.0 - 0.4 * math.sqrt(max(s - s_f, 0.0)), 0.0), [(-6.0, s_f - 1e-12, "noconv")])
    tr = trace_value(law.coarse(SLOPES), law.evaluate, TOL)
    assert tr.windows[0].lo.type == "fold" and abs(tr.windows[0].lo.slope - s_f) <= TOL


def test_a_neimark_sacker_boundary():
    s_ns = -2.712
    law = Law(lambda s: (1.0 + 0.4 * (s_ns - s)) * complex(math.cos(2.0), math.sin(2.0)), [])
    tr = trace_value(law.coarse(SLOPES), law.evaluate, TOL)
    assert tr.windows[0].lo.type == "neimark_sacker" and abs(tr.windows[0].lo.slope - s_ns) <= TOL


def test_a_narrow_window_between_coarse_points_is_found():
    """|lambda| dips to 0.99 at -5.125 deg: stable only on (-5.183, -5.067), a window 0.115 deg
    wide that no coarse point (0.5 deg apart) hits and a 0.25 deg grid misses as well. It is
    found from the dip of |lambda| between the coarse points and located on both sides."""
    half = math.sqrt(0.01 / 3.0)
    lead = lambda s: complex(-(0.99 + 3.0 * (s + 5.125) ** 2), 0.0)
    law = Law(lambda s: lead(s) if s < -4.0 else complex(0.5, 0), [])
    coarse = law.coarse(SLOPES)
    grid_025 = law.coarse([-0.5 - 0.25 * k for k in range(23)])
    assert not any(p.stable for p in coarse + grid_025 if p.slope < -4.0)
    tr = trace_value(coarse, law.evaluate, TOL)
    narrow = [w for w in tr.windows if w.hi.slope < -4.5]
    assert len(narrow) == 1
    assert abs(narrow[0].lo.slope - (-5.125 - half)) <= TOL and abs(narrow[0].hi.slope - (-5.125 + half)) <= TOL
    assert narrow[0].lo.type == narrow[0].hi.type == "period_doubling"


def _win(lo, hi, lo_t="period_doubling", hi_t="scuffing"):
    return {"lo": {"slope": lo, "type": lo_t, "bracket": [lo + 0.005, lo - 0.005], "x_inside": [0.0] * 8},
            "hi": {"slope": hi, "type": hi_t, "bracket": [hi - 0.005, hi + 0.005], "x_inside": [0.0] * 8}}


def test_windows_of_neighbouring_values_form_regions_and_typed_curves():
    vals = [1.0, 2.0, 3.0, 4.0]
    per_value = [[_win(-3.0, -1.5)], [_win(-3.2, -1.4), _win(-5.2, -4.9)], [_win(-3.4, -1.2, hi_t="slip")], []]
    doc = assemble(vals, per_value, slack=0.5)
    assert len(doc["regions"]) == 2
    main = doc["regions"][0]
    assert main["values"] == [1.0, 2.0, 3.0] and main["lo"] == [-3.0, -3.2, -3.4]
    types = sorted((c["side"], c["type"], len(c["points"])) for c in doc["curves"] if c["region"] == 0)
    assert types == [("hi", "scuffing", 2), ("hi", "slip", 1), ("lo", "period_doubling", 3)]


def test_missing_windows_are_hinted_from_both_neighbours():
    per_value = [[_win(-3.0, -1.5)], [_win(-3.2, -1.4), _win(-5.2, -4.9)], [_win(-3.4, -1.2)]]
    hints = missing_windows(per_value, slack=0.1)
    assert sorted(hints) == [0, 2]
    assert all(h["window"]["lo"]["slope"] == -5.2 and h["from"] == 1 for j in (0, 2) for h in hints[j])


def test_a_period_doubling_just_before_a_constraint_is_located():
    """|lambda| climbs from 0.75 at -1.5 deg through 1 at -1.45 deg (period doubling) before the
    scuffing limit at -1.40: the window ends at the period doubling, not at the constraint
    (every point toward the constraint is solved with multipliers)."""
    law = Law(lambda s: complex(-(0.5 + 5.0 * max(0.0, s + 1.55)), 0.0), [(-1.40, 0.0, "scuffing")])
    tr = trace_value(law.coarse(SLOPES), law.evaluate, TOL)
    hi = tr.windows[0].hi
    assert hi.type == "period_doubling" and abs(hi.slope - -1.45) <= TOL


def test_a_2d_cell_from_located_windows():
    from exuwalker.study.maps import _z_located
    ws = [_win(-3.3, -1.44), _win(-5.2, -4.9)]
    assert _z_located(ws, "min_stable_slope") == -1.44
    assert _z_located(ws, "window_width") == pytest.approx(1.86 + 0.3)
    assert math.isnan(_z_located([], "min_stable_slope"))


def test_coexistence_hints_seed_overlapping_windows_where_the_first_pass_has_a_gait():
    from exuwalker.study.boundary_documents import coexistence_hints
    per_value = [[_win(-3.0, -1.5)], [_win(-3.2, -1.4)], [_win(-5.2, -4.9)]]
    rows = lambda slopes: {"status": "ok", "rows": [{"slope_deg": s, "converged": True, "fixed_point": [0.0] * 8}
                                                     for s in slopes]}
    recs = [rows([-1.5, -2.5, -3.5]), rows([-2.0, -3.0]), rows([-5.0])]
    hints = coexistence_hints(per_value, recs, slack=0.5)
    # value 0 <- value 1's window (centre -2.3): the nearest slope with a gait inside both, -2.5
    assert [(h["slope"], h["from"], h["kind"]) for h in hints[0]] == [(-2.5, 1, "coexistence")]
    assert [(h["slope"], h["from"]) for h in hints[1]] == [(-2.0, 0)]      # centre -2.25: -2.0 nearer than -3.0
    assert 2 not in hints                                                  # no overlapping window


def test_a_seeded_window_goes_on_past_first_pass_points_newton_missed(monkeypatch):
    """The seed pass (boundary_tasks._seed_pass) traces a window a neighbour's gait found at this
    value. Its first pass had no gait at -3.5 and -4.5 deg (Newton from a distant guess
    failed) although stable gaits exist there (the law: stable from -5.2 to -2.8 deg, a
    period doubling below, scuffing above); solved from within the window they are stable, so
    the window goes on to its real ends (before, with only the nearest first-pass points on
    each side, it stopped at -4.5 and -3.5, typed slope_range)."""
    from exuwalker.study import boundary_tasks
    law = Law(period_doubling_at(-5.2), [(-2.8, 0.0, "scuffing")])
    monkeypatch.setattr(boundary_tasks, "_evaluator", lambda spec, map_at, rows: law.evaluate)
    monkeypatch.setattr(boundary_tasks, "_from_neighbour", lambda spec, h, s, map_at, known=None: law.gait(s))
    monkeypatch.setattr(boundary_tasks, "_map_at", lambda spec, changes=None: None)
    monkeypatch.setattr(boundary_tasks, "_row", lambda task, slope, g, source, from_slope, record, **kw: dict(slope_deg=slope))
    first = []
    for s in (-0.5, -1.5, -2.5, -3.5, -4.5, -5.5):
        g = law.gait(s)
        if s in (-3.5, -4.5):
            g = _gait(None, False, "Newton step failed (no decrease of |P(x) - x|)")
        d = dict(slope_deg=s, attempted=True, converged=g.converged, reason=g.reason)
        if g.converged and g.multipliers is not None:
            d["multipliers"] = [[z.real, z.imag] for z in g.multipliers]
        first.append(d)
    spec = dict(task=dict(id="t", changes={"knee.damping": 4.5}, axes=[dict(nominal=4.5)]), record={},
                neighbours=first, seed_hints=[dict(slope=-4.0, x=[0.0] * 8, x_slope=-4.0, **{"from": 1})],
                boundaries=dict(slope_tol_deg=TOL, error_estimate=False, period_two="none"), search={})
    out = boundary_tasks._seed_pass(spec)
    assert len(out["windows"]) == 1, out["windows"]
    w = out["windows"][0]
    assert w["lo"]["type"] == "period_doubling" and abs(w["lo"]["slope"] + 5.2) <= TOL
    assert w["hi"]["type"] == "scuffing" and abs(w["hi"]["slope"] + 2.8) <= TOL


def test_window_hints_seed_a_constraint_end_from_the_coarse_gait_inside_it():
    """A seed from a window's end that a constraint bounds starts on the constraint (zero
    clearance), and continued in the parameter its first step scuffs; with the value's rows
    the hint for that end is the stable coarse gait inside the window nearest to it. A
    stability end (period doubling) keeps its own gait, and without rows nothing changes."""
    from exuwalker.study.boundary_documents import window_hints
    w = dict(lo=dict(slope=-2.26, type="period_doubling", bracket=[-2.255, -2.265], x_inside=[1.0] * 8),
             hi=dict(slope=-1.063, type="scuffing", bracket=[-1.068, -1.058], x_inside=[2.0] * 8))
    rows = [dict(slope_deg=s, stable=st, fixed_point=[s] * 8) for s, st in ((-0.5, False), (-1.5, True),
                                                                            (-2.0, True), (-2.5, False))]
    plain = window_hints(w)
    assert [h["slope"] for h in plain] == [pytest.approx(-1.6615), -2.255, -1.068]
    hints = window_hints(w, rows)
    # the centre twice (the end's gait turned to the middle; the gait nearest the middle, -1.5),
    # the period doubling's own gait; the scuffing end's seed is the coarse gait at -1.5 deg
    # too, already there
    assert hints == [plain[0], dict(slope=-1.5, x=[-1.5] * 8, x_slope=-1.5), plain[1]]
    w["hi"]["type"] = "period_doubling"
    assert window_hints(w, rows)[2:] == plain[1:]                        # stability ends: their own
    # an end at the end of the studied slopes is no constraint: its own gait seeds it
    w["lo"] = dict(slope=-2.5, type="slope_range", bracket=[-2.5, -2.5], x_inside=[3.0] * 8)
    w["hi"]["type"] = "scuffing"
    rows[-1]["stable"] = True
    hints = window_hints(w, rows)
    assert dict(slope=-2.5, x=[3.0] * 8, x_slope=-2.5) in hints, hints


def test_two_seeds_either_side_of_an_unstable_gap_give_two_windows():
    """Stable -1.94..-1.61 deg, period doubled (max|lambda| <= 1.006) -1.61..-1.51, stable
    again to a scuffing end at -1.10 (the consistent nominal at c = 0.5 N m s/rad); the first
    pass found no gait anywhere. Seeds at -1.66 and -1.5 (boundary_tasks._Traced, as the seed pass
    uses it): two windows with ends at the law's crossings, not one across the gap or two
    that overlap (each seed traced alone, the second spanned the gap)."""
    from exuwalker.study.boundary_tasks import _Traced

    def lead(s):
        if s < -1.94:
            return complex(1.2, 0.3)                               # Neimark-Sacker below
        bump = 1.006 - 0.006 * ((s + 1.56) / 0.05) ** 2              # 1 at -1.61 and -1.51
        return complex(-max(bump, 0.95 - 0.05 * abs(s + 1.56)), 0.0)
    law = BoundedLaw(lead, [(-1.10, 0.0, "scuffing"), (-6.0, -2.3, "knee_collapse")], reach=0.6, limit=150)
    first = [point_of(s, _gait(None, False, "Newton step failed (knee_collapse: stance knee)")) for s in SLOPES]
    spec = {"boundaries": {"slope_tol_deg": TOL, "error_estimate": False, "period_two": "none"}, "slopes": SLOPES}
    traced = _Traced(law.evaluate, spec, None, first)
    for s in (-1.66, -1.5):
        if not any(min(w["lo"]["slope"], w["hi"]["slope"]) <= s <= max(w["lo"]["slope"], w["hi"]["slope"])
                   for w in traced.windows):
            traced.add(point_of(s, law.gait(s)), march=False)
    ws = sorted(traced.windows, key=lambda w: w["lo"]["slope"])
    assert len(ws) == 2, [(w["lo"]["slope"], w["hi"]["slope"]) for w in ws]
    (a, b) = ws
    assert a["lo"]["type"] == "neimark_sacker" and abs(a["lo"]["slope"] - -1.94) <= TOL, a["lo"]
    assert a["hi"]["type"] == "period_doubling" and abs(a["hi"]["slope"] - -1.61) <= TOL, a["hi"]
    assert b["lo"]["type"] == "period_doubling" and abs(b["lo"]["slope"] - -1.51) <= TOL, b["lo"]
    assert b["hi"]["type"] == "scuffing" and min(b["hi"]["bracket"]) - 1e-12 <= -1.10 <= max(b["hi"]["bracket"]) + 1e-12


def test_a_narrow_unstable_gap_is_found_from_a_peak_of_max_lambda():
    """Inside a stable window (-4.0..-0.6 deg, scuffing and knee collapse at its ends) max
    |lambda| rises to 0.997 at the coarse point -1.5 deg and, between coarse points, to 1.006:
    period doubled -1.61..-1.51 deg (the consistent nominal at c = 0.5 N m s/rad). The peak
    search finds it: two windows, the gap's ends located to tolerance as period doublings."""
    def lead(s):
        bump = 1.006 - 0.006 * ((s + 1.56) / 0.05) ** 2
        return complex(-max(bump, 0.95 - 0.05 * abs(s + 1.56)), 0.0)
    law = BoundedLaw(lead, [(-0.6, 0.0, "scuffing"), (-6.0, -4.0, "knee_collapse")], reach=2.0, limit=150)
    tr = trace_value(law.coarse(SLOPES), law.evaluate, TOL)
    ws = sorted(tr.windows, key=lambda w: w.lo.slope)
    assert len(ws) == 2, [(w.lo.slope, w.hi.slope) for w in ws]
    assert ws[0].hi.type == "period_doubling" and abs(ws[0].hi.slope - -1.61) <= TOL, ws[0].hi
    assert ws[1].lo.type == "period_doubling" and abs(ws[1].lo.slope - -1.51) <= TOL, ws[1].lo
    assert ws[0].lo.type == "knee_collapse" and ws[1].hi.type == "scuffing"
    assert any("peak of max|lambda|" in n for n in tr.notes)


def test_a_peak_of_max_lambda_well_below_one_costs_nothing():
    """A stable window whose max |lambda| peaks at 0.9 inside: no peak search (the same
    solves as without it)."""
    law = Law(lambda s: complex(0.9 - 0.05 * abs(s + 2.0), 0.0), [(-0.6, 0.0, "scuffing"), (-6.0, -4.0, "knee_collapse")])
    tr = trace_value(law.coarse(SLOPES), law.evaluate, TOL)
    assert len(tr.windows) == 1 and not any("peak" in n for n in tr.notes)
    n_with = law.calls
    law.calls = 0
    trace_value(law.coarse(SLOPES), law.evaluate, TOL, peak_margin=-1.0)
    assert law.calls == n_with


def test_a_gap_seen_only_among_the_located_gaits_is_found():
    """One seed at -1.5 deg where the first pass found no gait anywhere (the consistent
    nominal's c = 0.5 N m s/rad, whose other seed failed): only the gaits solved while the
    window's ends are located show the peak of max |lambda| (0.997 at -1.5 between lower ones);
    the window is split at the period-doubled gap -1.61..-1.51 deg."""
    def lead(s):
        bump = 1.006 - 0.006 * ((s + 1.56) / 0.05) ** 2
        real = complex(-max(bump, 0.95 - 0.05 * abs(s + 1.56)), 0.0)
        pair = (1.0 - 0.5 * (s + 1.94)) * complex(0.96, 0.28)      # |pair| = 1 at -1.94 (NS)
        return pair if abs(pair) >= abs(real) else real
    law = BoundedLaw(lead, [(-1.10, 0.0, "scuffing"), (-6.0, -2.3, "knee_collapse")], reach=0.6, limit=150)
    first = [point_of(s, _gait(None, False, "Newton step failed (knee_collapse: stance knee)")) for s in SLOPES]
    tr = trace_value([point_of(-1.5, law.gait(-1.5))] + first, law.evaluate, TOL, dip_margin=-1.0)
    ws = sorted(tr.windows, key=lambda w: w.lo.slope)
    assert [(w.lo.type, w.hi.type) for w in ws] == [("neimark_sacker", "period_doubling"),
                                                    ("period_doubling", "scuffing")], ws
    assert abs(ws[0].hi.slope - -1.61) <= TOL and abs(ws[1].lo.slope - -1.51) <= TOL, ws


def test_noisy_multipliers_near_an_end_split_no_sliver_off():
    """max |lambda| creeping to a period doubling at -3.0 deg (0.05 per deg), the gaits at
    -2.92 and -2.96 deg off the line by a Jacobian's noise (+1e-3, -1.5e-3): -2.92 is a
    maximum 5e-4 above its neighbours, 0.003 below 1. Not above the noise, it is not searched (a search
    there spends solves and could split a sliver off on one noisy multiplier); one window,
    its end at the crossing."""
    noise = {-2.92: 1e-3, -2.96: -1.5e-3}

    def lead(s):
        return complex(-(max(0.95, 0.95 + 0.05 * (s + 2.0) / -1.0) + noise.get(round(s, 6), 0.0)), 0.0)
    law = Law(lead, [(-0.5, 0.0, "scuffing")])
    tr = trace_value(law.coarse(SLOPES + [-2.88, -2.92, -2.96]), law.evaluate, TOL)
    assert len(tr.windows) == 1 and not any("peak" in n for n in tr.notes), tr.notes
    assert tr.windows[0].lo.type == "period_doubling" and abs(tr.windows[0].lo.slope - -3.0) <= TOL


def test_a_value_is_not_seeded_twice_from_the_same_hint(tmp_path):
    """The driver's seed passes (runner._seed_passes), with an executor that records what it
    is given: values 0 and 3 have a window, 1 and 2 none. Pass 1 seeds 1 from 0 and 2 from 3;
    1 finds the window. Pass 2 seeds 2 from 1's new window, and not again from 3's (the same
    hints give the same result: seen, c = 1.26 N m s/rad seeded twice for 83 s each)."""
    from exuwalker.study import runner
    from exuwalker.study.store import ResultsStore
    from exuwalker.study.tasks import load_study

    model = Path(__file__).resolve().parents[2] / "models" / "nominal_stop.yaml"
    f = tmp_path / "s.yaml"
    f.write_text(f"name: s\nmodel: {model}\nmethod: boundaries\n"
                 "sweeps:\n  - {parameter: thigh.inertia, values: [0.010, 0.011, 0.012, 0.013]}\n"
                 "slopes: {start_deg: -1.5, stop_deg: -3.5, step_deg: 1.0}\n")
    study = load_study(f)
    tids = study.sweep_task_ids()[0]

    def end(s, kind):
        return dict(slope=s, bracket=[s, s + (0.01 if kind == "lo" else -0.01)], type="period_doubling",
                    x_inside=[0.1 * s] * 8)
    window = dict(lo=end(-3.2, "lo"), hi=end(-1.6, "hi"))
    records = {t: dict(id=t, status="ok", rows=[], windows=[window] if k in (0, 3) else []) for k, t in enumerate(tids)}
    given = []

    class Recording:
        def run(self, fn, specs, finish):
            for sp in specs:
                given.append((sp["task"]["id"], [(h["from"], h["slope"]) for h in sp["seed_hints"]]))
                finds = sp["task"]["id"].startswith(tids[1])
                finish(dict(id=sp["task"]["id"], status="ok", rows=[], extra_rows=[],
                            windows=[window] if finds else []))

    store = ResultsStore(tmp_path / "out")
    store.prepare()
    runner._seed_passes(Recording(), study, store, records, SimpleNamespace(points=0))
    by_pass = {}
    for sid, hints in given:
        by_pass.setdefault(sid.split("~")[1], {})[sid.split("~")[0]] = hints
    assert set(by_pass["seed0"]) == {tids[1], tids[2]}
    assert {h[0] for h in by_pass["seed0"][tids[2]]} == {3}
    assert set(by_pass["seed1"]) == {tids[2]}                   # 1 has its window now
    assert {h[0] for h in by_pass["seed1"][tids[2]]} == {1}     # only the new window's hints


def test_a_coexistence_hint_starts_from_the_neighbours_own_gait_at_its_slope():
    """Where the neighbour's first pass has a stable gait at the seed's slope, the hint is that
    gait (x_slope = slope: boundary_tasks._from_neighbour then solves nothing at the neighbour's
    parameters); else the gait of the neighbour window's nearest end."""
    from exuwalker.study.boundary_documents import coexistence_hints
    per_value = [[_win(-3.0, -1.5)], [_win(-3.2, -1.4)]]

    def rec(slopes, x0):
        return {"status": "ok", "rows": [{"slope_deg": s, "converged": True, "stable": True,
                                          "fixed_point": [x0 + s] * 8} for s in slopes]}
    hints = coexistence_hints(per_value, [rec([-1.5, -2.5, -3.5], 10.0), rec([-2.5], 20.0)], slack=0.5)
    (h0,), (h1,) = hints[0], hints[1]
    assert h0["slope"] == -2.5 and h0["x_slope"] == -2.5 and h0["x"] == [20.0 - 2.5] * 8
    assert h1["slope"] == -2.5 and h1["x_slope"] == -2.5 and h1["x"] == [10.0 - 2.5] * 8
    unstable = rec([-2.5], 20.0)
    unstable["rows"][0]["stable"] = False
    (h0,) = coexistence_hints(per_value, [rec([-2.5], 10.0), unstable], slack=0.5)[0]
    assert h0["x_slope"] != -2.5                    # not the window's gait: the end's


def test_a_stable_sliver_at_the_grazing_end_beyond_a_neimark_sacker_band_is_found():
    """The consistent nominal's l_bx = 0.04 m and I_b = 0.00199 in a synthetic law: a window
    ends at -2.43 deg (Neimark-Sacker: a complex pair leaves the unit circle), the gaits are
    unstable up to -2.30, stable again up to the grazing end at -2.25 (clearance zero), and
    there is no gait beyond. No coarse point (1 deg apart) lies in the sliver: the branch
    beyond the window's end is followed to its end, and the sliver is traced as a second
    window, -2.30 (NS) .. -2.25 (scuffing)."""
    def modulus(s):                     # 0.90 at the coarse -2.5, 1.03 at -2.365, 0.94 at -2.25
        return max(0.3, 1.0 + 7.0 * (s + 2.43) * (-2.30 - s))
    law = Law(lambda s: modulus(s) * complex(math.cos(1.0), math.sin(1.0)), [(-2.25, 0.0, "scuffing")],
              monitors=lambda s: {"clearance": 0.01 * (-2.25 - s), "knee_margin": 0.2})
    coarse = law.coarse([-5.5, -4.5, -3.5, -2.5, -1.5, -0.5])
    tr = trace_value(coarse, law.evaluate, TOL)
    got = [(round(w.lo.slope, 2), w.lo.type, round(w.hi.slope, 2), w.hi.type) for w in tr.windows]
    assert got == [(-5.5, "slope_range", -2.43, "neimark_sacker"), (-2.30, "neimark_sacker", -2.25, "scuffing")]
    assert all(abs(w.hi.bracket[1] - w.hi.bracket[0]) <= TOL and abs(w.lo.bracket[1] - w.lo.bracket[0]) <= TOL
               for w in tr.windows[1:])
    assert any("ends near -2.25" in n and n.endswith(" stable") for n in tr.notes)


def test_an_unstable_branch_end_adds_no_window():
    """The same law without the sliver (unstable from -2.43 to the grazing end): one search of
    the branch's end, one window, and the search is not repeated when the value is traced
    again with the same cache of located ends."""
    law = Law(lambda s: max(0.3, 1.0 + 3.0 * (s + 2.43)) * complex(math.cos(1.0), math.sin(1.0)),
              [(-2.25, 0.0, "scuffing")], monitors=lambda s: {"clearance": 0.01 * (-2.25 - s), "knee_margin": 0.2})
    coarse = law.coarse([-5.5, -4.5, -3.5, -2.5, -1.5, -0.5])
    done = {}
    tr = trace_value(coarse, law.evaluate, TOL, done=done)
    assert [(round(w.lo.slope, 2), round(w.hi.slope, 2), w.hi.type) for w in tr.windows] == \
        [(-5.5, -2.43, "neimark_sacker")]
    assert sum("ends near" in n for n in tr.notes) == 1 and tr.notes[-1].endswith(" unstable")
    calls = law.calls
    trace_value(coarse, law.evaluate, TOL, done=done)
    assert law.calls == calls


def test_a_constraint_end_with_gaits_of_unknown_stability_beyond_is_not_searched_as_a_branch():
    """A window ending where the swing foot grazes the ground: just beyond it the gaits' perturbed
    steps reach the ground (stability unknown), then there is no gait. No unstable branch lies
    beyond, so no branch-end search (step 6) is made."""
    law = Law(lambda s: complex(-0.6, 0.0), [(-1.43, -1.42, "perturbed:scuffing"), (-1.42, 0.0, "scuffing")],
              monitors=lambda s: {"clearance": 0.01 * (-1.42 - s), "knee_margin": 0.2})
    tr = trace_value(law.coarse([-3.5, -2.5, -1.5, -0.5]), law.evaluate, TOL)
    assert len(tr.windows) == 1 and tr.windows[0].hi.type == "scuffing"
    assert not any("ends near" in n for n in tr.notes)


def test_a_branch_end_without_a_constraint_in_sight_is_not_searched():
    """Past a period doubling at -3.77 deg the gaits are unstable down to the end of the
    studied slopes, but the coarse solve at -5.5 deg failed (Newton from a distant warm start;
    seen on the first design, where bisection took 8 solves per value to get there). No
    constraint monitor falls toward zero: the failure is not where the branch meets a
    constraint, and no branch-end search is made."""
    law = Law(period_doubling_at(-3.77), [(-5.5, -5.4995, "knee_collapse")],
              monitors=lambda s: {"clearance": 0.02, "knee_margin": 0.2})
    sources = []

    def evaluate(s, warm, full=True, source="locate", behind=None):
        sources.append(source)
        return law.evaluate(s, warm, full, source, behind)
    tr = trace_value(law.coarse([-5.5, -4.5, -3.5, -2.5, -1.5, -0.5]), evaluate, TOL)
    assert len(tr.windows) == 1 and tr.windows[0].lo.type == "period_doubling"
    assert sources.count("branch_end") == 0 and not any("ends near" in n for n in tr.notes)


def test_an_unstable_band_before_a_constraint_end_is_not_presumed_stable():
    """The first design's l_bx = 0.04 m (default Fig. 7 study of 2026-12-20): max|lambda|
    0.60 at the coarse -2.5 deg, an unstable band (a real multiplier above +1, up to 1.41
    near -1.8 deg), stable gaits again from ~-1.65 deg to the scuffing end at -1.515, and no
    coarse point in the band. locate used to solve the points toward the scuffing end without
    multipliers (max|lambda| 0.60 < 0.85 at the stable end) and to check only the last one,
    so the window ran across the band to the scuffing end. Every point now gets multipliers:
    the window ends where the band begins (a fold: a real multiplier through +1), located to
    the tolerance. (The stable stretch beyond the band is not claimed here: the branch-end
    search runs only where the clearance of the branch's last gaits extrapolates to zero
    before the failure, which this law's does not.)"""
    def lead(s):                        # 0.60 at -2.5, 1.41 at -1.85, back below 1 at -1.63
        return complex(0.6 + 0.81 * max(0.0, 1.0 - ((s + 1.85) / 0.32) ** 2), 0.0)

    def clearance(s):                   # curved (as the walker's): its secant from -3.5, -2.5 overshoots
        return 0.01 * (1.0 - ((s + 3.515) / 2.0) ** 2)
    law = Law(lead, [(-1.515, 0.0, "scuffing")], monitors=lambda s: {"clearance": clearance(s), "knee_margin": 0.2})
    tr = trace_value(law.coarse([-5.5, -4.5, -3.5, -2.5, -1.5, -0.5]), law.evaluate, TOL)
    band = (-1.85 - 0.32 * math.sqrt(0.4 / 0.81), -1.85 + 0.32 * math.sqrt(0.4 / 0.81))
    w = tr.windows[0]
    assert (w.lo.type, w.hi.type) == ("slope_range", "fold") and abs(w.hi.slope - band[0]) <= TOL
    assert min(w.hi.bracket) <= band[0] <= max(w.hi.bracket)
    for w in tr.windows:
        assert not (w.lo.slope < band[0] + TOL and w.hi.slope > band[1] - TOL), tr.windows    # none across the band


def test_a_failed_solve_with_unstable_gaits_beyond_is_not_the_branch_end():
    """The first design's l_bx = 0.04 m: beyond the window's end at -2.065 deg a solve at
    -2.042 failed (from a warm start 0.04 deg away) while unstable gaits lie at -1.98 and
    -1.78 deg, and the coarse -1.5 and -0.5 have none. The branch ends past -1.78, where its
    search then finds the stable gaits before the scuffing end; the failure at -2.042 is no
    end. (A failure followed by a stable run ends the branch before it, as before.)"""
    from exuwalker.analysis.boundary_trace import _branch_failure
    cls = [(-2.5, "stable"), (-2.069, "stable"), (-2.060, "unknown"), (-2.042, "no_gait"), (-1.978, "unstable"),
           (-1.780, "unstable"), (-1.5, "no_gait"), (-0.5, "no_gait")]
    lead = {"stable": complex(0.6, 0), "unstable": complex(1.3, 0)}
    pts = [point_of(s, _gait(None, False, "Newton step failed (scuffing: x)") if c == "no_gait"
                    else _gait(None, True, "stability unknown: the leading eigenpair is inconsistent") if c == "unknown"
                    else _gait(lead[c])) for s, c in cls]
    assert [p.cls for p in pts] == [c for _, c in cls]
    assert _branch_failure(pts, 1, 1) == 6                       # the coarse -1.5, not -2.042
    pts2 = pts[:6] + [point_of(-1.6, _gait(lead["stable"]))]     # a stable run beyond: no branch end
    assert pts2[_branch_failure(pts2, 1, 1)].cls == "stable"
    assert _branch_failure(pts, 0, -1) == -1                     # nothing on the steep side


class _DistantStartLaw(Law):
    """A law whose Newton fails from a warm start farther than ``reach`` [deg] inside
    ``[lo, hi]`` (knee collapse at the first iterate), as the walker's does from a coarse or
    a seed's warm start; ``sources`` records the source of every solve."""

    def __init__(self, lead, failures, lo, hi, reach=0.3, monitors=None):
        super().__init__(lead, failures, monitors)
        self.lo, self.hi, self.reach, self.sources = lo, hi, reach, []

    def evaluate(self, s, warm, full=True, source="locate", behind=None):
        self.sources.append((source, s))
        if self.lo <= s <= self.hi and abs(s - warm.slope) > self.reach:
            self.calls += 1
            return point_of(s, _gait(None, False, "Newton step failed (knee_collapse: stance knee flexed)"), full)
        return super().evaluate(s, warm, full, source, behind)


def _weak_band(s):
    """The consistent nominal at c = 0.5 N m s/rad: stable from a Neimark-Sacker end at -1.94
    to a period doubling at -1.608 deg, period doubled with max|lambda| <= 1.006 to -1.505,
    stable again (0.9992 at -1.5) to a scuffing end at -1.103 deg."""
    if s < -1.608:
        pair = complex(0.0, 1.0 - 0.5 * (s + 1.94))                          # NS: |z| = 1 at -1.94
        real = complex(-(0.75 + 0.25 * (max(s, -1.94) + 1.94) / 0.332), 0.0)  # -> -1 at -1.608
        return pair if abs(pair) >= abs(real) else real
    if s < -1.505:
        u = (s + 1.608) / 0.103
        return complex(-(1.0 + 0.024 * u * (1.0 - u)), 0.0)                  # <= 1.006
    return complex(-(1.0 - 0.08 * (s + 1.505) / 0.4), 0.0)


def _weak_band_coarse(law):
    """Coarse points as a seed's trace sees them: -1.5 deg solved from far away, no gait."""
    pts = law.coarse([-2.5, -1.75, -1.0, -0.5])
    far = point_of(-1.5, _gait(None, False, "Newton step failed (knee_collapse: stance knee flexed)"))
    return sorted(pts + [far], key=lambda p: p.slope)


def test_a_failure_beyond_a_weakly_unstable_branch_is_solved_again_from_the_branch():
    """Without the re-solve, the trace stops at the failure that Newton met at -1.5 deg from a
    distant warm start, and the second window -1.505..-1.103 is lost (as on the consistent
    nominal's c = 0.5 N m s/rad with the code of ee4f3c2)."""
    law = _DistantStartLaw(_weak_band, [(-1.103, 0.0, "scuffing")], -1.6, -1.4)
    tr = trace_value(_weak_band_coarse(law), law.evaluate, TOL)
    ends = [((w.lo.slope, w.lo.type), (w.hi.slope, w.hi.type)) for w in tr.windows]
    assert len(ends) == 2, ends
    (lo1, hi1), (lo2, hi2) = ends
    assert lo1[1] == "neimark_sacker" and abs(lo1[0] + 1.94) <= TOL
    assert hi1[1] == "period_doubling" and abs(hi1[0] + 1.608) <= TOL
    assert lo2[1] == "period_doubling" and abs(lo2[0] + 1.505) <= TOL
    assert hi2[1] == "scuffing" and abs(hi2[0] + 1.103) <= TOL
    assert [s for src, s in law.sources if src == "resolve"] == [-1.5]
    assert any("solved again" in n for n in tr.notes)


def test_a_failure_beyond_a_strongly_unstable_branch_is_solved_again_too():
    """The first design at l_bx = 0.04 m: past its period doubling the branch is strongly
    unstable (max|lambda| up to 1.41) and turns stable again, -1.65..-1.54 deg; a failure that
    Newton met there from a distant warm start is not the branch's end either. (Re-solved only
    below max|lambda| 1.05, as before, the second window is lost.)"""
    def strong(s):                                  # the band 0.3 above 1: the same two windows
        z = _weak_band(s)
        return z * (1.0 + 50.0 * (abs(z) - 1.0)) if -1.608 < s < -1.505 else z
    law = _DistantStartLaw(strong, [(-1.103, 0.0, "scuffing")], -1.6, -1.4)
    tr = trace_value(_weak_band_coarse(law), law.evaluate, TOL)
    assert max(p.lam for p in tr.points if p.cls == "unstable" and -1.608 < p.slope < -1.5) > 1.05
    ends = [((w.lo.slope, w.lo.type), (w.hi.slope, w.hi.type)) for w in tr.windows]
    assert len(ends) == 2, ends
    assert ends[1][0][1] == "period_doubling" and abs(ends[1][0][0] + 1.505) <= TOL
    assert ends[1][1][1] == "scuffing" and abs(ends[1][1][0] + 1.103) <= TOL
    assert [s for src, s in law.sources if src == "resolve"] == [-1.5]


def test_a_failure_solved_from_near_the_branch_is_not_solved_again():
    """The re-solve costs one solve per branch end; a failure already solved from near the
    branch (0.05 deg, less than twice the gap) is taken as its end."""
    law = _DistantStartLaw(_weak_band, [(-1.103, 0.0, "scuffing")], -1.6, -1.4)
    pts = _weak_band_coarse(law)
    pts[2].warm_distance = 0.05
    tr = trace_value(pts, law.evaluate, TOL)
    assert len(tr.windows) == 1 and not [s for src, s in law.sources if src == "resolve"]


def test_a_window_is_also_seeded_from_its_stable_gait_nearest_the_middle():
    """The consistent nominal's window at m_b = 0.111 kg, -4.94 (PD)..-2.41 (PD): its coarse
    solves inside met knee collapse, its located gaits are stable. Seeded from the end gait at
    -2.41 turned to the middle -3.67, m_b = 0.094 met the ground; the located gait nearest the
    middle, at its own slope, is a second centre seed (without solved gaits inside there is
    only the first)."""
    from exuwalker.study.boundary_documents import window_hints
    w = dict(lo=dict(slope=-4.942, type="period_doubling", bracket=[-4.9376, -4.9471], x_inside=[1.0] * 8),
             hi=dict(slope=-2.405, type="period_doubling", bracket=[-2.4098, -2.4003], x_inside=[2.0] * 8))
    rows = [dict(slope_deg=s, stable=None, fixed_point=[s] * 8) for s in (-2.5, -3.5, -4.5)]
    solved = [dict(slope_deg=s, stable=st, fixed_point=[s] * 8, jacobian=[[s]]) for s, st in
              ((-4.0, True), (-2.75, True), (-3.4922, True), (-5.0, False), (-3.6, None))]
    mid = 0.5 * (-4.9376 - 2.4098)
    plain = window_hints(w, rows)
    assert plain[0]["slope"] == mid and plain[0]["x_slope"] in (-4.9376, -2.4098)
    assert len(plain) == 3                          # the centre and the two ends' own gaits
    hints = window_hints(w, rows, solved)
    assert hints == [plain[0], dict(slope=-3.4922, x=[-3.4922] * 8, x_slope=-3.4922, jacobian=[[-3.4922]])] \
        + plain[1:]


def test_centre_seeds_come_from_the_value_and_its_missing_window_seeds_not_a_coexisting_branch():
    """The rows a window's centre seed is chosen from (runner._solved_rows): the value's own
    located rows and every row of its seeds from missing windows; a seed toward a coexisting
    gait (its gaits may lie on the other branch) and a failed record give none."""
    from exuwalker.study.runner import _solved_rows
    rec = dict(status="ok", rows=[{"id": "coarse"}], extra_rows=[{"id": "located"}])
    missing = dict(status="ok", seed_hints=[{"kind": "missing"}], rows=[{"id": "m-hint"}], extra_rows=[{"id": "m-loc"}])
    coexist = dict(status="ok", seed_hints=[{"kind": "missing"}, {"kind": "coexistence"}],
                   rows=[{"id": "c-hint"}], extra_rows=[{"id": "c-loc"}])
    failed = dict(status="failed", seed_hints=[{"kind": "missing"}], rows=[], extra_rows=[{"id": "f"}])
    ids = [r["id"] for r in _solved_rows(rec, [missing, coexist, failed])]
    assert sorted(ids) == ["located", "m-hint", "m-loc"]
    assert _solved_rows(None, []) == [] and _solved_rows(dict(status="failed", rows=[]), []) == []


def test_the_fig7_table_lists_a_closing_at_its_end_cell_and_others_below():
    """studies/boundaries_table.py: a region closing between the sweep's end value and its
    neighbour is named in that end's cell; one inside the sweep (or beside an end that has
    windows) in a line below the table, not in an end's cell (it used to be listed under the
    low end whatever its place: the first design's l_bx closings at 0.03..0.0325 m under
    l_bx = -0.02)."""
    import importlib.util
    spec = importlib.util.spec_from_file_location("boundaries_table",
                                                  Path(__file__).resolve().parents[2] / "studies" / "boundaries_table.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    w = dict(lo=dict(slope=-3.0, type="period_doubling"), hi=dict(slope=-1.5, type="scuffing"))
    doc = dict(sweeps=[dict(symbol="l_bx", nominal=0.0, log=False, values=[-0.02, -0.01, 0.0, 0.01],
                            windows=[[], [], [w], [w]],
                            closings=[dict(side="down", between=[-0.0075, -0.01]),
                                      dict(side="down", between=[0.0025, 0.0]),
                                      dict(side="up", between=[0.01, 0.0075])])])
    out = mod.table(doc)
    row = next(line for line in out.splitlines() if line.startswith("| l_bx"))
    assert "-0.02: none |" in row and "closes" not in row
    other = out.splitlines()[-1]
    assert "down between -0.01 and -0.0075" in other and "down between 0 and 0.0025" in other
    assert "up between 0.0075 and 0.01" in other
    doc["sweeps"][0]["closings"][0]["between"] = [-0.015, -0.02]
    assert "-0.02: none (closes between -0.02 and -0.015)" in mod.table(doc)


def test_a_narrow_window_beside_a_wide_one_does_not_take_the_wide_ones_region():
    """The consistent nominal's L_b = 0.335 m: a 0.03 deg window at -5.5..-5.47 deg beside
    -5.21..-0.96, between values with one window -5.24..-0.94 and -5.41..-0.98. Within the
    slack of one coarse step the narrow one overlaps the neighbours too; matched in slope
    order it took their region, and the map had notches. The longest overlap is matched first."""
    from exuwalker.study.boundary_documents import match_windows

    def win(lo, hi):
        return dict(lo=dict(slope=lo), hi=dict(slope=hi))
    per_value = [[win(-5.24, -0.94)], [win(-5.5, -5.473), win(-5.21, -0.96)], [win(-5.41, -0.98)]]
    regions = match_windows(per_value, 1.0)
    assert sorted(regions) == sorted([[(0, 0), (1, 1), (2, 0)], [(1, 0)]])


def test_a_period_doubling_behind_a_band_where_newton_fails_is_found_past_it():
    """The period-one branch goes through a period doubling at -2.046 deg, but Newton finds no
    fixed point within 0.006 deg of it (every step succeeding: no convergence), as on the first
    design at l_bx = 0.04 m. The stable end's multiplier is real, near -1: the gaits are solved
    again farther past it, the first one found is unstable, and the end is the period doubling,
    interpolated across the band (not a branch end at the band's edge)."""
    s_pd = -2.046
    law = Law(lambda s: complex(-(1.0 + 0.3 * math.tanh(4.0 * (s - s_pd))), 0.0), [(-2.052, -2.040, "noconv")])
    coarse = [p for p in law.coarse(SLOPES) if p.slope <= -2.5 or p.slope >= -1.0]
    tr = trace_value(coarse, law.evaluate, TOL)
    hi = tr.windows[0].hi
    assert hi.type == "period_doubling" and abs(hi.slope - s_pd) <= TOL, (hi.type, hi.slope, hi.bracket)
    assert any("past the stable end" in n for n in tr.notes)


def test_a_multiplier_that_jumps_across_the_bracket_is_not_a_smooth_period_doubling():
    """max|lambda| 0.54 on the stable side and 1.29 0.0095 deg away (a rate of 79 per deg, as
    on the consistent nominal at I_b = 0.00167; the crossings that checked forward differences
    confirm rise at 37 per deg at most): the step map is not smooth there, and the end is
    typed unknown, with a note; a smooth crossing at 4 per deg is not."""
    s_j = -2.006
    jump = Law(lambda s: complex(-0.54, 0.0) if s < s_j else complex(-1.29, 0.0), [])
    tr = trace_value(jump.coarse(SLOPES), jump.evaluate, TOL)
    hi = tr.windows[0].hi
    assert hi.type == "unknown" and min(hi.bracket) <= s_j <= max(hi.bracket)
    assert any("jumps" in n for n in tr.notes)
    smooth = Law(lambda s: complex(-(1.0 + 0.3 * math.tanh(4.0 * (s - s_j))), 0.0), [])
    assert trace_value(smooth.coarse(SLOPES), smooth.evaluate, TOL).windows[0].hi.type == "period_doubling"


def _second_window_lead(s):
    """The first design at l_bx = 0.04 m: stable to a period doubling at -2.045 deg, strongly
    unstable (max|lambda| up to 1.41) to a reverse period doubling at -1.65, stable again to
    the scuffing end at -1.515 deg."""
    if s < -2.045:
        return complex(-(0.6 + 0.4 * max(s + 2.5, 0.0) / 0.455), 0.0)  # 0.6 to -2.5 -> 1 at -2.045
    if s < -1.65:
        u = (s + 2.045) / 0.395
        return complex(-(1.0 + 0.82 * math.sqrt(u * (1.0 - u))), 0.0)  # up to 1.41, 1.1 within 0.01
    return complex(-(1.0 - 0.2 * (s + 1.65) / 0.135), 0.0)             # 0.8 at the end


def test_a_second_window_past_a_strongly_unstable_band_before_a_branch_end_is_found():
    """l_bx = 0.04 m on the first design: Newton from a distant warm start fails on the
    unstable branch (locate solves from the window's end at -2.5 deg, the coarse solve at
    -1.5); the clearance falls toward zero at -1.515. Re-solved from the branch's last gait,
    the branch goes on; its end is searched along the falling clearance, and the stable gaits
    before it are traced as a second window -1.65 (period doubling) .. -1.515 (scuffing): its
    shallow end typed by the clearance's secant through gaits solved by its other end's
    location (a window found from one gait has no inner neighbour)."""
    law = _DistantStartLaw(_second_window_lead, [(-1.515, 0.0, "scuffing")], -2.04, -1.4, reach=0.4,
                           monitors=lambda s: {"clearance": 0.0125 * (-1.515 - s), "knee_margin": 0.2})
    tr = trace_value(law.coarse([-5.5, -4.5, -3.5, -2.5, -1.5, -0.5]), law.evaluate, TOL)
    got = [(w.lo.type, w.lo.slope, w.hi.type, w.hi.slope) for w in tr.windows]
    assert len(got) == 2, got
    assert got[0][2] == "period_doubling" and abs(got[0][3] + 2.045) <= TOL
    assert got[1][0] == "period_doubling" and abs(got[1][1] + 1.65) <= TOL
    assert got[1][2] == "scuffing" and abs(got[1][3] + 1.515) <= TOL, got


def test_a_window_of_one_gait_is_typed_by_the_gaits_its_other_end_solved():
    """A window known from one stable gait (a sliver found at a branch's end: its gaits without
    multipliers are not among the points) whose shallow bracket is within the tolerance from
    the start: its location solves nothing, and the coarse neighbour inside is unstable. The
    clearance's secant through the gaits that the steep end's location solved puts its zero in
    the bracket: scuffing, not branch_end (seen at l_bx = 0.04 m: -1.516 'branch_end', the
    clearance 0.04 mm at -1.5207 and zero at -1.5146)."""
    law = Law(_second_window_lead, [(-1.5146, 0.0, "invalid_state")],    # (Newton's iterates below ground)
              monitors=lambda s: {"clearance": 0.0125 * (-1.5146 - s), "knee_margin": 0.2})
    pts = law.coarse([-2.5, -1.8, -1.5207])
    pts.append(point_of(-1.5117, _gait(None, False, "Newton step failed (invalid_state: swing foot 0.2 mm "
                                                   "below the ground at t = 0.0000 s)")))
    tr = trace_value(pts, law.evaluate, TOL)
    (w1, w2) = tr.windows
    assert w2.lo.type == "period_doubling" and abs(w2.lo.slope + 1.65) <= TOL
    assert w2.hi.type == "scuffing" and abs(w2.hi.slope + 1.5146) <= TOL, (w2.hi.type, w2.hi.slope)


def test_a_region_that_splits_off_a_wider_one_merges_there_and_does_not_close(tmp_path):
    """The closing pass (runner._closing_and_arc_passes) on the first design's l_bx = 0.03..0.04 m: at
    0.04 two windows, the main one and -1.65..-1.51 deg; at 0.03 one window spanning both. The
    second window's region ends toward 0.03 by merging: a probe that finds the merged window
    (at 0.035) moves the bracket's outer end, one that finds the narrow window (at 0.0375)
    its inner end; the closing is "merges between 0.0375 and 0.035". (Before, the merged
    window was taken as the region's: it was drawn to 0.0325 and said to close at 0.03.)"""
    from exuwalker.study import runner
    from exuwalker.study.store import ResultsStore
    from exuwalker.study.tasks import load_study

    model = Path(__file__).resolve().parents[2] / "models" / "nominal_stop.yaml"
    f = tmp_path / "s.yaml"
    f.write_text(f"name: s\nmodel: {model}\nmethod: boundaries\n"
                 "sweeps:\n  - {parameter: shank.com_offset, values: [0.03, 0.04]}\n"
                 "slopes: {start_deg: -0.5, stop_deg: -5.5, step_deg: 1.0}\n"
                 "boundaries: {closing_bisections: 2, arclength_steps: 0}\n")
    study = load_study(f)
    t03, t04 = study.sweep_task_ids()[0]
    main, narrow, merged = _win(-4.97, -2.05, hi_t="period_doubling"), _win(-1.65, -1.51), _win(-4.8, -0.8)
    records = {t03: dict(id=t03, status="ok", rows=[], windows=[merged]),
               t04: dict(id=t04, status="ok", rows=[], windows=[main, narrow])}
    probed = []

    class Probes:
        def run(self, fn, specs, finish):
            todo = list(specs)
            while todo:
                sp = todo.pop(0)
                v = next(iter(sp["task"]["changes"].values()))
                probed.append(round(v, 5))
                todo += finish(dict(id=sp["task"]["id"], status="ok", rows=[], extra_rows=[], value=v,
                                    windows=[_win(-4.9, -1.3) if v < 0.0365 else _win(-1.64, -1.52)])) or []

    store = ResultsStore(tmp_path / "out")
    store.prepare()
    closings, _, _ = runner._closing_and_arc_passes(Probes(), study, store, records, {}, SimpleNamespace(points=0))
    (c,) = [c for c in closings if c["side"] == "down"]
    assert c["k_in"] == 1 and c["kind"] == "merges"
    assert probed == [0.035, 0.0375]
    assert sorted(round(v, 9) for v in c["between"]) == [0.035, 0.0375]
    assert [round(v, 9) for v, _ in c["found"]] == [0.0375]


def test_closing_probes_and_curve_pieces_run_as_one_pipeline(tmp_path):
    """runner._closing_and_arc_passes: a sweep without region ends to close has its curve
    pieces in the first batch, beside the first probes of the other sweep; a closing's next
    probe is handed to the executor when its last one finishes (not when a round has), and
    that sweep's pieces when its last closing is done. The records come back in the order
    of passes run one after the other."""
    from exuwalker.study import runner
    from exuwalker.study.store import ResultsStore
    from exuwalker.study.tasks import load_study

    model = Path(__file__).resolve().parents[2] / "models" / "nominal_stop.yaml"
    f = tmp_path / "s.yaml"
    f.write_text(f"name: s\nmodel: {model}\nmethod: boundaries\n"
                 "sweeps:\n  - {parameter: shank.com_offset, values: [0.02, 0.03, 0.04]}\n"
                 "  - {parameter: knee.damping, values: [4.0, 5.0]}\n"
                 "slopes: {start_deg: -0.5, stop_deg: -5.5, step_deg: 1.0}\n"
                 "boundaries: {closing_bisections: 2}\n")
    study = load_study(f)
    (a02, a03, a04), (c4, c5) = study.sweep_task_ids()
    win = _win(-3.0, -1.5)
    records = {a02: dict(id=a02, status="ok", rows=[], windows=[]),
               a03: dict(id=a03, status="ok", rows=[], windows=[win]),
               a04: dict(id=a04, status="ok", rows=[], windows=[win]),
               c4: dict(id=c4, status="ok", rows=[], windows=[win]),
               c5: dict(id=c5, status="ok", rows=[], windows=[win])}
    batches = []

    class Pipeline:
        def run(self, fn, specs, finish):
            batches.append(sorted(sp["task"]["id"] for sp in specs))
            todo = list(specs)
            while todo:
                sp = todo.pop()                     # the latest first: out of round order
                tid = sp["task"]["id"]
                res = dict(id=tid, status="ok", rows=[], extra_rows=[], arc={}) if tid.endswith("~arc") else \
                    dict(id=tid, status="ok", rows=[], extra_rows=[], windows=[])
                more = finish(res) or []
                batches.append(sorted(s_["task"]["id"] for s_ in more))
                todo += more

    store = ResultsStore(tmp_path / "out")
    store.prepare()
    closings, probes, arcs = runner._closing_and_arc_passes(Pipeline(), study, store, records, {},
                                                             SimpleNamespace(points=0))
    first = batches[0]
    assert f"{a03}-down0~close0" in first and "sweep1-r0-lo0~arc" in first
    assert not any(i.startswith("sweep0") for i in first)                 # sweep 0 waits for its closing
    assert [f"{a03}-down0~close1"] in batches                             # the next probe, at once
    i1 = batches.index([f"{a03}-down0~close1"])
    assert any(i.startswith("sweep0") for i in batches[i1 + 1])           # then sweep 0's pieces
    assert [r["id"] for r in probes] == [f"{a03}-down0~close0", f"{a03}-down0~close1"]
    assert [r["id"].split("-")[0] for r in arcs] == ["sweep0", "sweep1"]     # (scuffing sides: not traced)
    (c,) = closings
    assert c["side"] == "down" and c["between"][1] < c["between"][0]


# ------------------------------------------------------------------ the guesses of a location
def _branch(s):
    """A smooth fixed-point branch x(s) (cubic in the slope, so a parabola is not exact)."""
    return np.array([0.1 + 0.02 * s, -0.4 - 0.05 * s + 0.003 * s * s, 1.0 - 0.9 * s + 0.04 * s * s - 0.002 * s ** 3])


def test_the_guess_is_exact_on_a_parabola_and_better_than_the_secant_on_a_smooth_branch():
    from exuwalker.study.scan import predict_fixed_point
    quad = lambda s: np.array([1.0 + 0.5 * s - 0.02 * s * s, -0.9 * s + 0.03 * s * s])
    x = predict_fixed_point(-2.9, (-2.5, quad(-2.5)), [(-1.5, quad(-1.5)), (-0.5, quad(-0.5))])
    assert np.max(np.abs(x - quad(-2.9))) < 1e-12
    # interpolation toward a gait beyond the target (the unstable end of a bracket)
    x = predict_fixed_point(-2.9, (-2.5, quad(-2.5)), [(-1.5, quad(-1.5)), (-3.5, quad(-3.5))])
    assert np.max(np.abs(x - quad(-2.9))) < 1e-12
    # on a cubic branch: the parabola's error is far below the secant's
    secant = predict_fixed_point(-2.9, (-2.5, _branch(-2.5)), [(-1.5, _branch(-1.5))])
    parab = predict_fixed_point(-2.9, (-2.5, _branch(-2.5)), [(-1.5, _branch(-1.5)), (-0.5, _branch(-0.5))])
    e_sec, e_par = (np.max(np.abs(v - _branch(-2.9))) for v in (secant, parab))
    assert e_par < 0.2 * e_sec
    # the secant alone is the old rule: x_w + f (x_w - x_b), f = 0.4
    assert np.allclose(secant, _branch(-2.5) + 0.4 * (_branch(-2.5) - _branch(-1.5)), rtol=0, atol=1e-14)


def test_no_guess_from_gaits_that_do_not_reach_the_target_and_no_parabola_across_branches():
    from exuwalker.study.scan import predict_fixed_point
    xw = _branch(-2.5)
    assert predict_fixed_point(-2.9, (-2.5, xw), []) is None
    assert predict_fixed_point(-4.6, (-2.5, xw), [(-1.5, _branch(-1.5))]) is None      # > 2 spacings beyond
    assert predict_fixed_point(-2.9, (-2.5, xw), [(-2.7, _branch(-2.7))]) is None      # between, not beyond
    # the gait before the secant's partner lies on another branch (a jump of 1 in x): the
    # parabola would move the guess by more than the secant does, so the secant is used
    other = _branch(-0.5) + 1.0
    x = predict_fixed_point(-2.9, (-2.5, xw), [(-1.5, _branch(-1.5)), (-0.5, other)])
    assert np.allclose(x, predict_fixed_point(-2.9, (-2.5, xw), [(-1.5, _branch(-1.5))]), rtol=0, atol=1e-14)


class _BandLaw(_DistantStartLaw):
    """As :class:`_DistantStartLaw`, and a solve past the Newton band succeeds only from a
    secant guess through a gait farther inside than ``secant_from`` [deg] (as on the walker:
    the band's re-solves warm-started from a gait beside the band alone fail)."""
    secant_from = 0.05

    def evaluate(self, s, warm, full=True, source="locate", behind=None):
        near = behind is None or abs(getattr(behind, "slope", warm.slope) - warm.slope) < self.secant_from
        if source == "past_band" and near:
            self.sources.append((source, s))
            self.calls += 1
            return point_of(s, _gait(None, False, "no convergence to 1e-07 after 8 iterations"), full)
        return super().evaluate(s, warm, full, source, behind)


def test_a_period_doubling_found_past_a_newton_band_stays_one_when_the_windows_are_traced_again():
    """l_bx = 0.04 m on the first design: the period doubling at -2.045 deg behind a band where
    Newton fails (found past it from the coarse gait's secant), then a second window past the
    unstable branch, found by the branch-end search, after which the windows are traced again
    through every gait solved. The located end is reused there: traced again from the gait
    beside the band, the search past it fails (as it did on the walker, 2026-12-21, typing the
    end branch_end at -2.051 deg)."""
    lead = _second_window_lead
    law = _BandLaw(lead, [(-2.051, -2.041, "noconv"), (-1.515, 0.0, "scuffing")], -2.04, -1.4, reach=0.4,
                   monitors=lambda s: {"clearance": 0.0125 * (-1.515 - s), "knee_margin": 0.2})
    tr = trace_value(law.coarse([-5.5, -4.5, -3.5, -2.5, -1.5, -0.5]), law.evaluate, TOL)
    got = [(w.lo.type, round(w.lo.slope, 4), w.hi.type, round(w.hi.slope, 4)) for w in tr.windows]
    assert len(got) == 2, got
    # (the secant across the band to the first unstable gait, on this law's square-root rise)
    assert got[0][2] == "period_doubling" and -2.06 < got[0][3] < -2.04, got
    from exuwalker.analysis.boundary_trace import PAST_BAND_STEPS
    assert sum(1 for src, _ in law.sources if src == "past_band") <= len(PAST_BAND_STEPS), law.sources
