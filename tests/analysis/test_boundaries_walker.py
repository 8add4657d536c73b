"""``method: boundaries`` on a walker, through the study pipeline (YAML -> tasks -> worker ->
boundaries.json / summary.json / points.csv -> render-study).

Garcia's simplest walker (tests/test_classical.py: point feet, locked knees, beta = 1e-5, on
the default error-controlled map, here the kinematic tree formulation) has a published
period doubling of its period-one gait at gamma = 0.0151 rad (Garcia et al. 1998); the
reference value 0.0150884 rad = 0.864503 deg comes from Garcia's beta -> 0 equations
integrated with scipy at rtol 1e-12 (benchmarks/garcia_continuation.py), not from our code.
Past it a stable period-two gait exists (Garcia's cascade). Two sweeps (the foot mass beta
and the hip inertia, which a point-mass hip cannot feel) run both as a 0.05 deg grid and as
traced boundaries; every grid point must be classified as the traced windows say, except
within one grid cell of a boundary."""
import json
import math

import numpy as np
import pytest
import yaml

from exuwalker.study import load_study, run_study

from classical_models import garcia_params, section_state

GAMMA_PD = 0.0150884                     # rad, benchmarks/garcia_continuation.py
PD_DEG = -math.degrees(GAMMA_PD)         # our slopes are negative downhill


def _garcia_model(folder):
    base = garcia_params(1e-5).replace(slope_deg=-0.8)
    d = base.to_dict()
    d["solver"] = {k: v for k, v in d["solver"].items() if k not in ("step_size",)}
    d["solver"]["tolerance"] = 3e-5
    g = math.radians(0.8)
    x = section_state(0.2003109, -0.1998325)
    x[[0, 2]] += 0.009 - g                       # Garcia's gait at 0.009 rad, turned to 0.8 deg
    names = ["theta1", "psi1", "theta2", "psi2", "theta1_dot", "psi1_dot", "theta2_dot", "psi2_dot"]
    d["initial_state"] = {n + ("_deg" if i < 4 else ""): float(math.degrees(v) if i < 4 else v)
                          for i, (n, v) in enumerate(zip(names, x))}
    f = folder / "garcia.yaml"
    f.write_text(yaml.safe_dump(d, sort_keys=False))
    return f


def _study(folder, method, step, sweeps, **extra):
    doc = dict(name=f"garcia_{method}", model=str(_garcia_model(folder)), method=method, sweeps=sweeps,
               slopes=dict(start_deg=-0.70, stop_deg=-1.00, step_deg=step), search=dict(substeps=1),
               output=str(folder / method), **extra)
    f = folder / f"{method}.yaml"
    f.write_text(yaml.safe_dump(doc, sort_keys=False))
    return load_study(f)


SWEEPS = [dict(parameter="shank.mass", values=[1e-5, 0.02]), dict(parameter="hip.inertia", values=[0.0, 0.1])]


@pytest.fixture(scope="module")
def traced(tmp_path_factory):
    folder = tmp_path_factory.mktemp("garcia_boundaries")
    st = _study(folder, "boundaries", 0.1, SWEEPS)
    s = run_study(st, workers=1, progress=False)
    assert not s.failed, s.failed
    return folder, json.loads((folder / "boundaries" / "boundaries.json").read_text())


def test_garcia_period_doubling_is_located_and_typed(traced):
    """The period doubling of Garcia's walker (beta = 1e-5) is found as the steep end of its
    stable window, typed period_doubling, within 0.01 deg (the location tolerance) plus the
    estimated slope error of the map from the published reference; past it the period-two
    gait is stable."""
    _, doc = traced
    beta = doc["sweeps"][0]
    ws = beta["windows"][0]
    assert len(ws) == 1
    lo = ws[0]["lo"]
    assert lo["type"] == "period_doubling"
    assert abs(lo["bracket"][0] - lo["bracket"][1]) <= 0.01 + 1e-12
    err = lo["error_deg"] or 0.0
    assert abs(lo["slope"] - PD_DEG) <= 0.01 + 2 * err, (lo["slope"], PD_DEG, err)
    assert lo["period_two"] == "stable"
    assert ws[0]["hi"]["type"] == "slope_range"          # stable up to the shallow end of the range


def test_hip_inertia_does_not_move_the_boundary(traced):
    """A point-mass hip cannot feel its inertia (Fig. 7's 'I has no effect'): both values
    give the same period doubling, and the traced curve joins them."""
    _, doc = traced
    hip = doc["sweeps"][1]
    a, b = (hip["windows"][j][0]["lo"]["slope"] for j in (0, 1))
    assert abs(a - b) <= 0.01
    pd = [c for c in hip["curves"] if c["type"] == "period_doubling"]
    assert len(pd) == 1 and len(pd[0]["points"]) == 2


def test_the_period_doubling_curve_is_traced_between_the_values(traced):
    """Pseudo-arclength continuation (boundaries.arclength_steps) traces the period doubling
    between neighbouring beta values: every piece lands on the end located at the next value
    (independently, at fixed beta) within 2 x 0.01 deg, and an interior point of the traced
    curve lies on the boundary: solved there at fixed beta (outside the study code), the gait
    0.02 deg steeper is unstable and the one 0.02 deg shallower stable. (Measured: landings
    within 0.0033 deg, two solves per piece.)"""
    from exuwalker.exudyn import make_step_map
    from exuwalker.analysis.shooting import find_fixed_point
    from exuwalker.walker.params import load_model
    folder, doc = traced
    beta = doc["sweeps"][0]
    arcs = [a for a in beta["arcs"] if a["type"] == "period_doubling"]
    assert arcs and all(a["end"] == "reached" and a["agrees"] for a in arcs), beta["arcs"]
    assert all(abs(a["landing_error"]) <= 0.02 for a in arcs)
    pd = next(c for c in beta["curves"] if c["type"] == "period_doubling")
    located = {round(v, 12) for v, _ in pd["points"]}
    inner = [q for q in pd["path"] if round(q[0], 12) not in located]
    assert inner, pd
    p_m, s_m = inner[0]
    for ds, stable in ((-0.02, False), (0.02, True)):
        p = load_model(folder / "garcia.yaml", **{"shank.mass": p_m, "slope_deg": s_m + ds})
        g = find_fixed_point(make_step_map(p), p.x0, stability="forward", record=False, error_estimate=False)
        assert g.converged, g.reason
        assert (g.max_multiplier < 1.0) == stable, (p_m, s_m + ds, g.max_multiplier)


def test_grid_points_agree_with_the_traced_windows(traced, tmp_path):
    """A 0.05 deg grid of the same sweeps: every grid point is stable iff it lies inside a
    traced window, except within one grid cell of a traced boundary."""
    folder, doc = traced
    st = _study(tmp_path, "grid", 0.05, SWEEPS)
    s = run_study(st, workers=1, progress=False)
    assert not s.failed
    checked = 0
    for sw in doc["sweeps"]:
        for j, (v, ws) in enumerate(zip(sw["values"], sw["windows"])):
            tid = next(t["id"] for t in st.tasks if t["index"] == sw["index"] and t["pos"] == [j])
            rows = json.loads((tmp_path / "grid" / "tasks" / f"{tid}.json").read_text())["rows"]
            ends = [e["slope"] for w in ws for e in (w["lo"], w["hi"]) if e["type"] != "slope_range"]
            for r in rows:
                s_ = r["slope_deg"]
                if any(abs(s_ - e) <= 0.05 for e in ends):
                    continue
                inside = any(min(w["lo"]["slope"], w["hi"]["slope"]) - 1e-9 <= s_ <= max(w["lo"]["slope"], w["hi"]["slope"]) + 1e-9
                             for w in ws)
                assert (r["stable"] is True) == inside, (sw["parameter"], v, s_, r.get("stability"), ws)
                checked += 1
    assert checked >= 20
    # the same check as studies/compare_grid_boundaries.py makes it (on summary.json, points.csv)
    cmp = _script("compare_grid_boundaries")
    out = cmp.compare(tmp_path / "grid", folder / "boundaries")
    assert out["cell_deg"] == pytest.approx(0.05) and out["counts"]["values"] == 4
    assert out["counts"]["disagree"] == 0 and out["counts"]["agree"] >= 20, out


def _script(name):
    import importlib.util
    from conftest import ROOT
    spec = importlib.util.spec_from_file_location(name, ROOT / "studies" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_the_multiplier_audit_passes_the_traced_period_doubling(traced):
    """studies/audit_multipliers.py re-differences the stable side of every stability
    boundary with the checked Jacobian: on Garcia's walker the stored multiplier stands."""
    folder, _ = traced
    out = _script("audit_multipliers").audit(folder / "boundaries.yaml", folder / "boundaries",
                                             {"period_doubling", "neimark_sacker", "fold"})
    assert out["ends"] >= 2 and out["not_stable_now"] == 0
    assert out["max_abs_difference"] < 0.02, out["rows"]


def test_the_audit_trend_of_max_lambda_crosses_one_at_garcias_period_doubling(traced):
    """The audit's trend check (gaits 0.02 and 0.04 deg either side of an end, a line through
    their reproducible multipliers) puts Garcia's period doubling within 0.0033 deg of the
    published gamma = 0.0150884 rad, and within the slope tolerance of the traced end."""
    import exuwalker as ew
    folder, doc = traced
    study = ew.load_study(folder / "boundaries.yaml")
    end = doc["sweeps"][0]["windows"][0][0]["lo"]
    assert end["type"] == "period_doubling"
    task = next(t for t in study.tasks if t["index"] == doc["sweeps"][0]["index"] and t["pos"] == [0])
    model_at = lambda s: ew.load_model(study.base, {**task["changes"], "slope_deg": s})  # noqa: E731
    out = _script("audit_multipliers").trend_crossing(model_at, study.spec.search.tol,
                                                      np.asarray(end["x_inside"], float), end["bracket"][0], end)
    assert len(out["trend_samples"]) >= 3, out
    assert abs(out["trend_crossing"] - PD_DEG) <= 0.0033, out
    assert out["trend_offset_deg"] <= 0.01, out


def test_boundaries_results_render_and_summarise(traced):
    from exuwalker.render import render_study
    folder, doc = traced
    files = render_study(folder / "boundaries")
    assert any(str(f).endswith("design_maps.png") for f in files)
    summary = json.loads((folder / "boundaries" / "summary.json").read_text())
    assert summary["method"] == "boundaries"
    w = summary["summary"][0]["values"][0]["windows"][0]
    assert w[2] == "period_doubling" and w[0] == pytest.approx(doc["sweeps"][0]["windows"][0][0]["lo"]["slope"], abs=1e-3)
    csv = (folder / "boundaries" / "points.csv").read_text().splitlines()
    assert any(",locate," in line for line in csv)


def test_the_fig7_table_script_reads_the_results(traced, capsys):
    """studies/boundaries_table.py prints the window of each sweep with its end types and the
    counts of the end types, from boundaries.json."""
    import importlib.util
    from conftest import ROOT
    spec = importlib.util.spec_from_file_location("boundaries_table", ROOT / "studies" / "boundaries_table.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    folder, doc = traced
    assert mod.main([str(folder / "boundaries")]) == 0
    out = capsys.readouterr().out
    lo = doc["sweeps"][0]["windows"][0][0]["lo"]["slope"]
    assert f"{lo:.2f} (PD)" in out and "period_doubling" in out
    assert mod.main([str(folder / "missing")]) == 2


def test_where_a_window_closes_between_two_values_is_bisected(traced):
    """Garcia's window (stable on the shallow side of its period doubling) exists for
    beta = 1e-5 and not for beta = 0.02 (checked point by point in the grid test): two closing
    probes halve that interval twice, and the region runs on to the last probe that has it."""
    _, doc = traced
    beta = doc["sweeps"][0]
    assert beta["windows"][1] == []
    (c,) = beta["closings"]
    assert c["side"] == "up" and c["between"][1] - c["between"][0] <= (0.02 - 1e-5) / 4 + 1e-12
    region = beta["regions"][c["region"]]
    assert region["values"][-1] == c["between"][0] and len(region["values"]) >= 2


def test_resume_reuses_tasks_seeds_and_probes(traced, monkeypatch):
    """--resume of a finished boundaries study computes nothing (tasks, seed and closing
    probes are read back) and writes the same boundaries.json."""
    from exuwalker.study import worker
    folder, doc = traced
    st = load_study(folder / "boundaries.yaml")
    calls = []
    monkeypatch.setattr(worker, "run_task", lambda spec: calls.append(spec["task"]["id"]))
    s = run_study(st, workers=1, progress=False, resume=True)
    assert calls == [] and s.computed == [] and len(s.skipped) == len(st.tasks)
    assert json.loads((folder / "boundaries" / "boundaries.json").read_text()) == doc


# ---------------------------------------------------------------- a grazing swing foot
def test_the_nominals_shallow_end_is_its_swing_foot_grazing_the_ground(tmp_path):
    """The consistent nominal (models/nominal.yaml) walks down to about -0.90 deg; there its
    swing foot's clearance (lift-off to knee strike) reaches zero and, beyond, Newton finds
    no fixed point (every step succeeds: the touch-down jumps to an early heel strike at the
    dip). The clearance monitor types the end ``scuffing``. Independent check: the reference
    formulation (scipy DOP853, its own events and trajectory) computes the clearance of its
    own fixed points at three slopes inside the end; the secant zero of its clearance through
    the last two must lie within 0.01 deg (the slope tolerance) of the located end."""
    from conftest import ROOT
    from exuwalker.analysis.shooting import find_fixed_point
    from exuwalker.walker.params import load_model
    from exuwalker.reference import ReferenceWalker

    doc = dict(name="grazing", model=str(ROOT / "models" / "nominal.yaml"), method="boundaries",
               sweeps=[dict(parameter="knee.damping", values=[4.5])],
               slopes=dict(start_deg=-2.5, stop_deg=-0.5, step_deg=1.0), search=dict(substeps=1),
               boundaries=dict(period_two="none", error_estimate=False, seed_rounds=0, closing_bisections=0),
               output=str(tmp_path / "out"))
    f = tmp_path / "grazing.yaml"
    f.write_text(yaml.safe_dump(doc, sort_keys=False))
    run_study(load_study(f), workers=1, progress=False)
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    bdoc = json.loads((tmp_path / "out" / "boundaries.json").read_text())
    ends = [c for sw in bdoc["sweeps"] for c in sw["curves"] if c["type"] == "scuffing"]
    assert ends, bdoc
    s_end = ends[0]["points"][0][1]
    assert -0.95 < s_end < -0.85, s_end

    class RefMap:
        def __init__(self, p):
            self.p, self.w = p, ReferenceWalker(p)

        def __call__(self, x, record=False):
            return self.w.step(x, record=record)

    base = load_model(ROOT / "models" / "nominal.yaml")
    x = np.array(base.x0)
    clear = {}
    for s in (-0.95, -0.925, -0.91):
        p = base.replace(slope_deg=s)
        x[[0, 2]] += math.radians(s - (math.degrees(base.slope) if not clear else prev))
        g = find_fixed_point(RefMap(p), x, tol=1e-7, stability=False, error_estimate=False, record=True)
        assert g.converged, g.reason
        clear[s], x, prev = g.metrics["min_clearance"], g.fixed_point, s
    assert clear[-0.95] > clear[-0.925] > clear[-0.91] > 0
    s_zero = -0.91 + clear[-0.91] * 0.015 / (clear[-0.925] - clear[-0.91])
    assert abs(s_zero - s_end) < 0.01, (s_zero, s_end, clear, summary)


def test_a_coexistence_seed_that_finds_the_values_own_gait_skips_its_multipliers(tmp_path):
    """The seed pass's coexistence check (boundary_tasks._from_neighbour with ``known``): a seed that
    converges to the gait the value already has is that gait, and its multipliers are not
    computed a second time; one that converges elsewhere (here: "known" is moved by 0.01, as
    a second branch would be) gets its own multipliers, which agree with the gait's own."""
    from exuwalker.study import worker
    from exuwalker.study import boundary_tasks
    from exuwalker.study import scan
    from exuwalker.analysis.shooting import find_fixed_point
    st = _study(tmp_path, "boundaries", 0.1, [dict(parameter="shank.mass", values=[1e-5])])
    spec = st.task_spec(st.tasks[0])
    slope = -0.8
    P = scan._map_at(spec)(slope)
    own = find_fixed_point(P, st.base.x0, stability="forward", record=False, error_estimate=False)
    assert own.converged, own.reason
    hint = dict(x=own.fixed_point + 1e-4, x_slope=slope, from_changes=dict(spec["task"]["changes"]))
    same = boundary_tasks._from_neighbour(spec, hint, slope, scan._map_at(spec), known=own.fixed_point)
    assert same.converged and same.multipliers is None
    assert boundary_tasks._distance(same.fixed_point, own.fixed_point) <= boundary_tasks.SAME_GAIT
    other = boundary_tasks._from_neighbour(spec, hint, slope, scan._map_at(spec), known=own.fixed_point + 0.01)
    assert other.converged and other.multipliers is not None
    assert abs(other.max_multiplier - own.max_multiplier) < 1e-3


def test_a_seed_starts_newton_from_its_hints_jacobian(tmp_path, monkeypatch):
    """A hint that carries the step map's Jacobian at its gait (task rows and window ends keep
    it) starts the seed's Newton from it: no finite-difference Jacobian is computed (8
    walking steps each on the knee walker), and the seed converges to the same gait as one
    started afresh."""
    from exuwalker.analysis import shooting as gait
    from exuwalker.study import worker
    from exuwalker.study import boundary_tasks
    from exuwalker.study import scan
    st = _study(tmp_path, "boundaries", 0.1, [dict(parameter="shank.mass", values=[1e-5])])
    spec = st.task_spec(st.tasks[0])
    slope = -0.8
    own = gait.find_fixed_point(scan._map_at(spec)(slope), st.base.x0, stability="forward", record=False,
                                error_estimate=False)
    assert own.converged and own.jacobian is not None
    calls = []
    orig = gait.jacobian
    monkeypatch.setattr(gait, "jacobian", lambda *a, **k: calls.append(1) or orig(*a, **k))
    src = dict(spec["task"]["changes"])
    hint = dict(x=list(own.fixed_point + 1e-4), x_slope=slope, from_changes=src)
    fresh = boundary_tasks._from_neighbour(spec, hint, slope, scan._map_at(spec), known=own.fixed_point)
    n_fresh, calls[:] = len(calls), []
    warm = boundary_tasks._from_neighbour(spec, dict(hint, jacobian=own.jacobian.tolist()), slope, scan._map_at(spec),
                                  known=own.fixed_point)
    assert fresh.converged and warm.converged
    assert n_fresh >= 1 and len(calls) == 0
    assert boundary_tasks._distance(warm.fixed_point, fresh.fixed_point) < 1e-6


def test_warm_start_jacobians_stay_in_the_task_records(traced):
    """The rows and window ends of the task records keep the step map's Jacobian (8 x 8) at
    their gaits for the seeds; boundaries.json and points.csv do not carry them."""
    folder, doc = traced
    out = folder / "boundaries"
    assert "jacobian" not in (out / "boundaries.json").read_text()
    assert "jacobian" not in (out / "points.csv").read_text().splitlines()[0]
    rec = json.loads(next((out / "tasks").glob("*.json")).read_text())
    rows = [r for r in rec["rows"] if r.get("converged")]
    assert rows and all(np.shape(r["jacobian"]) == (8, 8) for r in rows)
    ends = [w[e] for w in rec["windows"] for e in ("lo", "hi") if w[e]["type"] != "slope_range"]
    assert ends and all(np.shape(e["jacobian_inside"]) == (8, 8) for e in ends)
