"""Study throughput: gait points per minute with 1 and 2 worker processes and through a local
Dask cluster (2 workers), on a small study around the nominal gait; plus the projected wall
time of the full Fig. 7 study (studies/fig7_design_maps.yaml) at the 2-worker rate.

    python benchmarks/study_throughput.py [--values 4] [--slopes 4] [--out benchmarks/results/study_throughput.json]

A gait point = one Newton solve (warm-started along the slope) + the 16 central-difference
steps of the stability Jacobian. The projection assumes the Fig. 7 points cost like these
(near-nominal, converging) ones; failures far from the nominal are cheaper or dearer.
"""
import argparse
import os
import platform
import shutil
import tempfile
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parent.parent

from exuwalker.io import write_json                         # noqa: E402
from exuwalker.study import load_study, run_study, task_rows, load_results   # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--values", type=int, default=4, help="parameter values (tasks)")
    ap.add_argument("--slopes", type=int, default=4, help="slopes per task")
    ap.add_argument("--step-size", type=float, default=None, help="override solver.step_size")
    ap.add_argument("--modes", default="1,2,dask")
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "study_throughput.json"))
    a = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="exuwalker-bench-"))
    d = dict(name="throughput", model=str(ROOT / "models" / "nominal_stop.yaml"),
             sweeps=[dict(parameter="thigh.inertia",
                          values=dict(start=0.0106, stop=0.0130, num=a.values, scale="log"))],
             slopes=dict(start_deg=-2.0, stop_deg=-2.0 - 0.25 * (a.slopes - 1), step_deg=0.25),
             search=dict(substeps=1), output=str(tmp / "out"))
    if a.step_size:
        d["model_overrides"] = {"solver.step_size": a.step_size}
    f = tmp / "study.yaml"
    f.write_text(yaml.safe_dump(d))
    st = load_study(f)
    res = dict(machine=platform.processor() or platform.machine(), cpus=os.cpu_count(),
               python=platform.python_version(), tasks=len(st.tasks), slopes=len(st.slopes),
               step_size=st.base.solver.step_size, modes={})
    ref = None
    for mode in a.modes.split(","):
        kw = dict(workers=2, scheduler="local") if mode == "dask" else dict(workers=int(mode))
        out = tmp / f"out-{mode}"
        t0 = time.perf_counter()
        s = run_study(st, out=out, progress=False, **kw)
        wall = time.perf_counter() - t0                    # includes pool / cluster start-up
        rows = task_rows(load_results(out))
        same = None
        if ref is None:
            ref = rows
        else:
            same = rows == ref
        rate = 60 * s.points / wall
        res["modes"][mode] = dict(wall_s=wall, points=s.points, stable=s.stable_points,
                                  points_per_min=rate, identical_to_first=same,
                                  task_wall_s=[load_results(out)["tasks"][t]["meta"]["wall_s"] for t in s.computed])
        print(f"{mode:>5}: {s.points} points in {wall:6.1f} s = {rate:6.1f} points/min"
              + ("" if same is None else f" (identical rows: {same})"))
    fig7 = load_study(ROOT / "studies" / "fig7_design_maps.yaml")
    n = len(fig7.tasks) * len(fig7.slopes)
    best = max(m["points_per_min"] for m in res["modes"].values())
    res["fig7_points"] = n
    res["fig7_projected_min"] = n / best
    print(f"Fig. 7 study: {len(fig7.tasks)} tasks x {len(fig7.slopes)} slopes = {n} points -> "
          f"~{n / best:.0f} min at {best:.0f} points/min (if every point is attempted)")
    write_json(a.out, res)
    print(f"wrote {a.out}")
    shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
