"""The step control of the error-controlled step map (hybrid.error_control), side by side
with Exudyn's own growth rule that it replaced (double the step after 10 accepted steps):
one walking step from each of N stable gaits drawn at random from a boundaries study's
results, under each rule, counting

  - step solves (Exudyn's Newton solves, rejected steps included) and accepted steps (what a
    replay of the recorded schedule costs),
  - the error of the step, max |P(x) - P_ref(x)| [rad, rad/s], P_ref at tolerance / 64.

The error criterion (error per unit step below the tolerance) is the same for both rules;
only the step sequence differs. Counts, not times: they do not drift with the machine.

    python benchmarks/step_control.py RESULTS [--n 24] [--seed 1] [--rows stable|converged]
                                              [--out benchmarks/results/step_control.json]

RESULTS: the folder of ``exuwalker study studies/fig7_boundaries.yaml`` (its tasks/*.json).
"""
import argparse
import json
import random
from contextlib import contextmanager
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent

import exuwalker.exudyn.system as model_module                  # noqa: E402
from exuwalker.exudyn import bodies               # noqa: E402
from exuwalker.hybrid.error_control import RecordingControl   # noqa: E402
from exuwalker.io import write_json                     # noqa: E402
from exuwalker.walker.params import load_model                 # noqa: E402


class DoublingControl(RecordingControl):
    """The rule before 2026-12-21: Exudyn's own, the step doubled (at most h_max) after every
    10 accepted steps since the last change, whatever the error."""

    def _propose(self, h):
        if self._h_run is None or h < self._h_run * (1.0 - 1e-9):
            self._since = 0
        self._since += 1
        h_next = h
        if self._since >= self.GROWTH_RUN:
            h_next, self._since = 2.0 * h, 0
        self._h_run = h_next = min(self.h_max, h_next)
        return h_next


@contextmanager
def rule(control_class):
    old = bodies.RecordingControl
    bodies.RecordingControl = control_class
    try:
        yield
    finally:
        bodies.RecordingControl = old


@contextmanager
def counting_solves(counter):
    old = model_module.solve_steps

    def counted(mbs, solver, settings, callbacks, post_step=None):
        n0 = solver.it.newtonJacobiCount          # one Jacobian per step solve (modified Newton)
        try:
            return old(mbs, solver, settings, callbacks, post_step)
        finally:
            counter[0] += solver.it.newtonJacobiCount - n0
    model_module.solve_steps = counted
    try:
        yield
    finally:
        model_module.solve_steps = old


def sample_gaits(results: Path, n: int, seed: int, rows: str = "stable"):
    """(parameter changes, slope [deg], fixed point) of n stable (or converged) gaits, one per
    task at most."""
    rng = random.Random(seed)
    out = []
    for f in sorted((results / "tasks").glob("*.json")):
        rec = json.loads(f.read_text())
        found = [r for r in rec.get("rows", []) if r.get(rows) and r.get("fixed_point")]
        if found:
            r = rng.choice(found)
            out.append((rec["task"]["changes"], r["slope_deg"], r["fixed_point"]))
    rng.shuffle(out)
    return out[:n]


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("results", type=Path)
    ap.add_argument("--n", type=int, default=24)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--rows", choices=("stable", "converged"), default="stable")
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "step_control.json")
    args = ap.parse_args()
    study = json.loads((args.results / "manifest.json").read_text())
    base = load_model(study["model"])
    rows = []
    for changes, slope, x in sample_gaits(args.results, args.n, args.seed, args.rows):
        p = base.replace(**changes, slope_deg=slope)
        x = np.asarray(x, float)
        ref = bodies.StepMap(p, tolerance=p.solver.tolerance / 64)(x, record=False)
        row = dict(changes=changes, slope_deg=slope)
        for name, cls in (("doubling", DoublingControl), ("error_growth", RecordingControl)):
            solves = [0]
            with rule(cls), counting_solves(solves):
                P = bodies.StepMap(p)
                r = P(x, record=False)
            row[name] = dict(solves=solves[0], accepted=sum(len(s) for s in P.last_schedule.values()),
                             error=float(np.max(np.abs(r.x_end - ref.x_end))) if r.ok and ref.ok else None)
        rows.append(row)
        print(f"{changes} {slope:+.2f} deg: solves {row['doubling']['solves']} -> {row['error_growth']['solves']}, "
              f"accepted {row['doubling']['accepted']} -> {row['error_growth']['accepted']}, error "
              f"{row['doubling']['error']:.2e} -> {row['error_growth']['error']:.2e}", flush=True)
    summary = {}
    for name in ("doubling", "error_growth"):
        errs = [r[name]["error"] for r in rows if r[name]["error"] is not None]
        summary[name] = dict(solves=sum(r[name]["solves"] for r in rows),
                             accepted=sum(r[name]["accepted"] for r in rows),
                             median_error=float(np.median(errs)), max_error=float(np.max(errs)))
    d, e = summary["doubling"], summary["error_growth"]
    print(f"{len(rows)} gaits: solves {d['solves']} -> {e['solves']} ({e['solves'] / d['solves']:.3f}), accepted "
          f"{d['accepted']} -> {e['accepted']} ({e['accepted'] / d['accepted']:.3f}), median error "
          f"{d['median_error']:.3g} -> {e['median_error']:.3g}, max {d['max_error']:.3g} -> {e['max_error']:.3g}")
    write_json(args.out, dict(results=str(args.results), n=args.n, seed=args.seed, sample=args.rows, summary=summary, rows=rows))


if __name__ == "__main__":
    main()
