"""The tangent Jacobian (exuwalker.exudyn.tangent) against finite differences, on gaits of a
results folder: for a sample of its converged gaits, the leading multiplier from the tangent
DP, from forward differences (8 steps, the studies' stability Jacobian) and from central
differences (16 steps, the reference), all on the same frozen map, and the time of each,
measured side by side.

    python benchmarks/tangent_jacobian.py RESULTS [--n 20] [--json out.json]
"""
from __future__ import annotations

import argparse
import glob
import json
import time
from pathlib import Path

import numpy as np

from exuwalker.analysis import shooting as gait
from exuwalker.io import write_json
from exuwalker.study import load_study
import exuwalker as ew


def _gaits(folder: Path, study):
    tasks = {t["id"]: t for t in study.tasks}
    out = []
    for f in sorted(glob.glob(str(folder / "tasks" / "*.json"))):
        d = json.load(open(f))
        if d.get("id") not in tasks:
            continue
        for r in d.get("rows", []) + d.get("extra_rows", []):
            if r.get("converged") and r.get("multipliers") is not None:
                out.append((d["id"], r["slope_deg"], np.array(r["fixed_point"])))
    return tasks, out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("results", type=Path)
    ap.add_argument("--n", type=int, default=20)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--json", type=Path)
    a = ap.parse_args(argv)
    study = load_study(a.results / "study.yaml")
    tasks, pts = _gaits(a.results, study)
    rng = np.random.default_rng(a.seed)
    rows = []
    for i in rng.choice(len(pts), size=min(a.n, len(pts)), replace=False):
        tid, slope, x = pts[i]
        P = ew.step_map(ew.load_model(study.base, {**tasks[tid]["changes"], "slope_deg": slope}))
        with P.frozen_at(x) as r0:
            t0 = time.perf_counter()
            r, DP, why = P.tangent_jacobian(x)
            t1 = time.perf_counter()
            Jf = gait.jacobian(P, x, 1, eps=1e-5, fx=r0.x_end)
            t2 = time.perf_counter()
            Jc = gait.jacobian(P, x, 1, eps=1e-5, central=True)
            t3 = time.perf_counter()
            P(x, record=False)
            t4 = time.perf_counter()
        if DP is None or Jf is None or Jc is None:
            rows.append(dict(task=tid, slope_deg=slope, skipped=why or "a perturbed step of the differences failed"))
            print(tid, slope, "skipped:", rows[-1]["skipped"], flush=True)
            continue
        lc, lt, lf = (float(abs(gait.multipliers(J)[0])) for J in (Jc, DP, Jf))
        row = dict(task=tid, slope_deg=slope, lam_central=lc, lam_tangent=lt, lam_forward=lf,
                   err_tangent=abs(lt - lc), err_forward=abs(lf - lc),
                   steps_tangent=(t1 - t0) / (t4 - t3), steps_forward=(t2 - t1) / (t4 - t3))
        rows.append(row)
        print(f"{tid} {slope:8.4f} |lam| {lc:.5f}  tangent {row['err_tangent']:.1e} ({row['steps_tangent']:.1f} steps)"
              f"  forward {row['err_forward']:.1e} ({row['steps_forward']:.1f} steps)", flush=True)
    ok = [r for r in rows if "err_tangent" in r]
    et, ef = np.array([r["err_tangent"] for r in ok]), np.array([r["err_forward"] for r in ok])
    st, sf = np.array([r["steps_tangent"] for r in ok]), np.array([r["steps_forward"] for r in ok])
    def across(key):            # on the other side of |lambda| = 1 from the central value
        return int(sum((r["lam_central"] < 1.0) != (r[key] < 1.0) for r in ok))
    summary = dict(gaits=len(ok), skipped=len(rows) - len(ok),
                   tangent_err=dict(median=float(np.median(et)), p90=float(np.quantile(et, 0.9)), max=float(et.max())),
                   forward_err=dict(median=float(np.median(ef)), p90=float(np.quantile(ef, 0.9)), max=float(ef.max())),
                   tangent_walking_steps=float(np.median(st)), forward_walking_steps=float(np.median(sf)),
                   tangent_across_unit_circle=across("lam_tangent"),
                   forward_across_unit_circle=across("lam_forward"))
    print(json.dumps(summary, indent=1))
    if a.json:
        write_json(a.json, dict(summary=summary, rows=rows))


if __name__ == "__main__":
    main()
