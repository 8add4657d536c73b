"""Re-check the multipliers at the stable end of every located window of a finished
``method: boundaries`` study with today's checked Jacobian (gait.checked_jacobian: the
leading eigenpair verified along its eigenvector, differenced again at 1e-6 if it fails).

    python studies/audit_multipliers.py studies/fig7_nominal_boundaries.yaml results/fig7_nominal_boundaries \
        [--types period_doubling,neimark_sacker,fold] [--sweeps hip.mass,...] [--json out.json]

For each end of the chosen types (default: the stability boundaries), the gait stored as the
end's stable side (``x_inside`` at the inside slope of its bracket) is differenced again on
its own step schedule (error-controlled maps); the stored max|lambda| (``lam_inside``) is compared with the new one.
An end whose inside gait is not stable by the new multipliers (or whose stability is now
unknown) was placed on a spoilt Jacobian: its window end is wrong. Prints the counts and
every such end; exit status 1 if there is one. Costs ~10 walking steps per end.
"""
from __future__ import annotations

import argparse
import contextlib
import json
import sys
from pathlib import Path

import numpy as np


def audit(study_file: Path, folder: Path, types: set, sweeps=None) -> dict:
    from exuwalker.gait import checked_jacobian, multipliers
    from exuwalker.study import load_study, worker
    study = load_study(study_file)
    doc = json.loads((folder / "boundaries.json").read_text())
    specs = {}
    for t in study.tasks:
        if len(t["pos"]) == 1:
            specs[(t["index"], t["pos"][0])] = study.task_spec(t)
    rows, bad = [], []
    for sw in doc["sweeps"]:
        if sweeps and sw["parameter"] not in sweeps:
            continue
        for j, ws in enumerate(sw["windows"]):
            spec = specs.get((sw["index"], j))
            if spec is None:
                continue
            map_at = worker._map_at(spec)
            for w in ws:
                for side in ("lo", "hi"):
                    e = w[side]
                    if e["type"] not in types or e.get("x_inside") is None or e.get("lam_inside") is None:
                        continue
                    s_in, x = float(e["bracket"][0]), np.asarray(e["x_inside"], float)
                    worker.check_interrupt()
                    P = map_at(s_in)
                    # on the step schedule chosen at x (an error-controlled map), else as it is
                    freeze = getattr(P, "frozen_at", None)
                    with (freeze(x) if freeze is not None else contextlib.nullcontext(P(x, record=False))) as r:
                        J, note, unknown = checked_jacobian(P, x, 1, r.x_end, 1e-5) if r.ok else (None, "", r.reason)
                    lam = None if J is None else float(abs(multipliers(J)[0]))
                    row = dict(parameter=sw["parameter"], value=sw["values"][j], side=side, type=e["type"],
                               slope=e["slope"], inside_slope=s_in, lam_stored=e["lam_inside"], lam_checked=lam,
                               note=note or unknown)
                    rows.append(row)
                    if lam is None or lam >= 1.0:
                        bad.append(row)
    diffs = [abs(r["lam_checked"] - r["lam_stored"]) for r in rows if r["lam_checked"] is not None]
    return dict(ends=len(rows), not_stable_now=len(bad), max_abs_difference=max(diffs) if diffs else None,
                differences_above_0_02=sum(d > 0.02 for d in diffs), bad=bad, rows=rows)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("study", type=Path, help="the study file the results were computed from")
    ap.add_argument("results", type=Path, help="its results folder (boundaries.json)")
    ap.add_argument("--types", default="period_doubling,neimark_sacker,fold")
    ap.add_argument("--sweeps", default="", help="comma-separated parameters (default: every sweep)")
    ap.add_argument("--json", type=Path)
    a = ap.parse_args(argv)
    if not (a.results / "boundaries.json").is_file():
        ap.error(f"results: {a.results / 'boundaries.json'} not found")
    out = audit(a.study, a.results, set(a.types.split(",")), set(filter(None, a.sweeps.split(","))))
    print(f"{out['ends']} ends re-checked: {out['not_stable_now']} whose stable side is not stable (or unknown) "
          f"by the checked multipliers; |max|lambda| stored - checked| max {out['max_abs_difference']}, "
          f"{out['differences_above_0_02']} above 0.02")
    for r in out["bad"]:
        print(f"  {r['parameter']} = {r['value']:.6g}, {r['side']} end {r['type']} at {r['slope']:.3f} deg: "
              f"stored {r['lam_stored']:.4f}, checked {r['lam_checked']} {r['note']}")
    if a.json:
        a.json.write_text(json.dumps(out, indent=1))
    return 1 if out["bad"] else 0


if __name__ == "__main__":
    sys.exit(main())
