"""One convergence rule everywhere (issue 37, class 3): the CLI's gait, the API and the
studies accept a Newton solve that stalls below ACCEPT_TOL on the map's noise floor, so that a
model whose floor lies at 2.3e-9 on one machine and at 4e-12 on another gets the same verdict;
the CLI reports the residual and the measured noise floor, and never prints a failed solve's
last iterate as a fixed point."""
import json

import numpy as np
import pytest

from exuwalker.analysis.shooting import ACCEPT_TOL, ShootingOptions, find_fixed_point, noise_floor
from exuwalker.hybrid.results import StepResult
from exuwalker.study.schema import Search


def _noisy_contraction(amplitude, centre=0.3):
    """P(x) = centre + 0.5 (x - centre) + a deterministic pseudo-random 'noise' of up to
    ``amplitude`` per component (a function of x: the frozen map's floor)."""
    def P(x, record=False):
        x = np.asarray(x, float)
        rng = np.random.default_rng(int.from_bytes(x.tobytes()[:8], "little") % 2 ** 32)
        return StepResult(x_start=x, ok=True, x_end=centre + 0.5 * (x - centre)
                          + amplitude * rng.uniform(-1.0, 1.0, len(x)), period=1.0, step_length=0.1, speed=0.1)
    return P


def test_the_study_and_the_cli_share_one_rule():
    assert Search().stall_tol == ShootingOptions().stall_tol == ACCEPT_TOL


@pytest.mark.parametrize("floor", [0.0, 1e-12, 2.3e-9, 1e-7])
def test_the_verdict_does_not_depend_on_the_noise_floor(floor):
    """With the CLI's defaults (tol 1e-9) a gait converges whether the map's floor is 0, 1e-12,
    2.3e-9 (the issue's machine) or 1e-7; below tol it says nothing, above it names the stall."""
    P = _noisy_contraction(floor)
    g = find_fixed_point(P, np.full(8, 0.31), stability=False, record=False, jacobian0=0.5 * np.eye(8))
    assert g.converged, g.reason
    assert np.max(np.abs(g.fixed_point - 0.3)) < 10 * floor + 1e-9
    if g.residual >= ShootingOptions().tol:
        assert "Newton stalled" in g.reason


def test_a_floor_above_the_rule_is_no_gait():
    g = find_fixed_point(_noisy_contraction(1e-5), np.full(8, 0.31), stability=False, record=False,
                         jacobian0=0.5 * np.eye(8))
    assert not g.converged and g.residual > ACCEPT_TOL


def test_noise_floor_measures_the_jitter_of_a_map():
    """Against the known amplitude: a smooth linear map reads ~0, a jitter of a reads ~a."""
    x = np.full(8, 0.3)
    J = 0.5 * np.eye(8)
    assert noise_floor(_noisy_contraction(0.0), x, J) < 1e-15
    a = 1e-8
    f = noise_floor(_noisy_contraction(a), x, J)
    assert 0.5 * a < f < 2 * 2 * a * np.sqrt(8)       # two maps' jitters, 8 components of up to a


def test_cli_gait_reports_residual_and_floor_and_hides_a_failed_iterate(monkeypatch, capsys):
    """The CLI's gait on a map with a 2.3e-9 floor: converged, with the residual and the floor
    on the line; on a map with no fixed point (a pure shift): no fixed point printed, JSON
    fixed_point null and the last iterate under its own name."""
    import exuwalker.exudyn as ex
    from exuwalker.cli import main
    monkeypatch.setattr(ex, "make_step_map", lambda p: _noisy_contraction(2.3e-9))
    assert main(["gait", "nominal", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["converged"] and 1e-9 <= d["residual"] < ACCEPT_TOL and "Newton stalled" in d["reason"]
    assert 1e-9 < d["noise_floor"] < 1e-7
    from exuwalker.cli.commands import _residual_line
    g = find_fixed_point(_noisy_contraction(2.3e-9), np.full(8, 0.31), stability=False, record=False,
                         jacobian0=0.5 * np.eye(8))
    g.noise_floor = 3e-9
    assert "residual |P(x)-x| = " in _residual_line(g) and "noise floor there 3.0e-09" in _residual_line(g)

    def shift(x, record=False):
        x = np.asarray(x, float)
        return StepResult(x_start=x, ok=True, x_end=x + 0.01, period=1.0, step_length=0.1, speed=0.1)
    monkeypatch.setattr(ex, "make_step_map", lambda p: shift)
    assert main(["gait", "nominal"]) == 1
    out = capsys.readouterr().out
    assert "converged: False" in out and "fixed point x*" not in out
    assert main(["gait", "nominal", "--json"]) == 1
    d = json.loads(capsys.readouterr().out)
    assert d["fixed_point"] is None and d["converged"] is False and len(d["last_iterate"]) == 8


@pytest.mark.parametrize("search, message", [
    ({"stall_tol": 1e-13}, "search.stall_tol must be >= 1e-06"),
    ({"stall_tol": 1.0}, "search.stall_tol must be <= 0.0001"),
    ({"tol": 1e-5}, "search must have tol <= stall_tol (1e-06), got tol 1e-05"),
])
def test_a_study_cannot_ask_for_a_rule_below_the_noise_floor(tmp_path, search, message):
    """A study's stall_tol below ACCEPT_TOL made the first design at -2.25 deg 'no gait' where
    the default finds a stable gait (measured): refused with the valid range, as is a tol
    above the stall rule (it would accept looser gaits than the CLI)."""
    from pathlib import Path
    from exuwalker.study import load_study
    from exuwalker.walker.params import ModelError
    model = Path(__file__).resolve().parents[2] / "models" / "nominal_stop.yaml"
    f = tmp_path / "s.yaml"
    body = (f"name: s\nmodel: {model}\nsweeps:\n  - {{parameter: thigh.inertia, values: [0.0118]}}\n"
            "slopes: {start_deg: -2.5, stop_deg: -2.5, step_deg: 0.25}\nsearch: ")
    f.write_text(body + "{" + ", ".join(f"{k}: {v}" for k, v in search.items()) + "}\n")
    with pytest.raises(ModelError) as e:
        load_study(f)
    assert f"{f}: {message}" in str(e.value)
    f.write_text(body + "{tol: 1.0e-12}\n")         # a finer aim is fine: the rule decides
    load_study(f)
