"""A subset of the consistent nominal's Fig. 7 boundary study (studies/fig7_nominal_boundaries.yaml:
its search and boundary settings, one sweep with few values) run with the default step map
(``auto``: the arc tree) and with ``solver.formulation: bodies`` (the five-body map, the default
before), one after the other, each on one worker process: wall time, gait points, and the
window ends side by side (slope [deg] and type).

    python benchmarks/study_subset.py [--parameter knee.damping --start 0.5 --stop 20 --num 3 --log]
                                      [--out benchmarks/results/study_subset_arc_tree.json]
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from exuwalker.io import write_json

ROOT = Path(__file__).resolve().parent.parent

STUDY = """name: subset_{f}
model: {model}
method: boundaries
sweeps:
  - {{parameter: {parameter}, values: {{start: {start}, stop: {stop}, num: {num}{scale}}}}}
slopes: {{start_deg: -0.5, stop_deg: -5.5, step_deg: 1.0, seed_every_deg: 1.0}}
search: {{substeps: 4, stability: tangent}}
boundaries: {{slope_tol_deg: 0.01, period_two: nominal}}
output: out_{f}
"""


def run(folder: Path, f: str, a) -> dict:
    model = folder / f"nominal_{f}.yaml"
    text = (ROOT / "models" / "nominal.yaml").read_text()
    model.write_text(text + ("\nsolver: {formulation: bodies}\n" if f == "bodies" else ""))
    study = folder / f"subset_{f}.yaml"
    study.write_text(STUDY.format(f=f, model=model.name, parameter=a.parameter, start=a.start, stop=a.stop,
                                  num=a.num, scale=", scale: log" if a.log else ""))
    t0 = time.perf_counter()
    out = subprocess.run([sys.executable, "-m", "exuwalker.cli", "study", str(study), "--workers", "1",
                          "--no-progress"], cwd=folder, capture_output=True, text=True,
                         env={**os.environ, "PYTHONPATH": str(ROOT)})
    wall = time.perf_counter() - t0
    if out.returncode != 0:
        raise SystemExit(f"{f}: exit {out.returncode}\n{out.stdout}\n{out.stderr}")
    b = json.loads((folder / f"out_{f}" / "boundaries.json").read_text())
    summary = [line for line in out.stdout.splitlines() if "gait points" in line]
    return {"wall_s": wall, "summary": summary[-1] if summary else "", "boundaries": b}


def ends(b):
    s = b["sweeps"][0]
    for v, wins in zip(s["values"], s["windows"]):
        for i, w in enumerate(wins):
            for side in ("lo", "hi"):
                yield (v, i, side), (w[side]["slope"], w[side]["type"])


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--parameter", default="knee.damping")
    ap.add_argument("--start", type=float, default=0.5)
    ap.add_argument("--stop", type=float, default=20.0)
    ap.add_argument("--num", type=int, default=3)
    ap.add_argument("--log", action="store_true", default=True)
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "study_subset_arc_tree.json"))
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        res = {f: run(Path(tmp), f, a) for f in ("auto", "bodies")}
    ea, eb = dict(ends(res["auto"]["boundaries"])), dict(ends(res["bodies"]["boundaries"]))
    rows = []
    for key in sorted(set(ea) | set(eb)):
        sa, sb = ea.get(key), eb.get(key)
        rows.append({"value": key[0], "window": key[1], "end": key[2],
                     "arc_tree": sa, "bodies": sb,
                     "diff_deg": abs(sa[0] - sb[0]) if sa and sb else None,
                     "same_type": bool(sa and sb and sa[1] == sb[1])})
        print(f"{a.parameter} {key[0]:.4g} window {key[1]} {key[2]}: arc_tree {sa} | bodies {sb}")
    out = {"date": time.strftime("%Y-%m-%d %H:%M"), "parameter": a.parameter, "values": [a.start, a.stop, a.num],
           "arc_tree_wall_s": res["auto"]["wall_s"], "bodies_wall_s": res["bodies"]["wall_s"],
           "ratio": res["bodies"]["wall_s"] / res["auto"]["wall_s"],
           "arc_tree_summary": res["auto"]["summary"], "bodies_summary": res["bodies"]["summary"],
           "ends": rows, "max_diff_deg": max((r["diff_deg"] for r in rows if r["diff_deg"] is not None), default=None),
           "all_same_types": all(r["same_type"] for r in rows)}
    print(f"wall: arc_tree {out['arc_tree_wall_s']:.1f} s, bodies {out['bodies_wall_s']:.1f} s ({out['ratio']:.2f}x); "
          f"ends within {out['max_diff_deg']} deg, same types: {out['all_same_types']}")
    write_json(a.out, out)


if __name__ == "__main__":
    main()
