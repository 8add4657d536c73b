"""Re-check the multipliers at the stable end of every located window of a finished
``method: boundaries`` study with the checked forward-difference Jacobian (``ew.find_gait(...,
stability="forward")``: the leading eigenpair verified along its eigenvector, differenced again
at 1e-6 if it fails). Uses only the public API and runs from any folder.

    python studies/audit_multipliers.py fig7_nominal_boundaries results/fig7_nominal_boundaries \
        [--types period_doubling,neimark_sacker,fold] [--sweeps hip.mass,...] [--json out.json]

For each end of the chosen types (default: the stability boundaries), the gait stored as the
end's stable side (``x_inside`` at the inside slope of its bracket) is differenced again on
its own step schedule (error-controlled maps); the stored max|lambda| (``lam_inside``) is compared with the new one.
An end whose inside gait is not stable by the new multipliers (or whose stability is now
unknown), or whose stored and new max|lambda| differ by more than 0.02, is checked by the
trend of max|lambda| around it: gaits at the end +-0.02 and +-0.04 deg, each kept only where
its multipliers are reproducible (differenced at 1e-5 and 3e-6, agreeing to 2e-3; near some
ends single gaits are not: a perturbed step there changes which cap or ground events happen),
a line fitted through them, and its crossing of 1 compared with the end. The end stands if the
crossing lies within the study's slope tolerance of it; otherwise (or with fewer than two
reproducible gaits, one on each side) it is listed as wrong (or unverified). Exit status 1 if
an end is. Costs ~10 walking steps per end, ~60 more per trend.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

import exuwalker as ew


def _model_at(study, changes, slope_deg):
    """The study's base model with a task's changes, at ``slope_deg``."""
    return ew.load_model(study.base, {**changes, "slope_deg": float(slope_deg)})


def _lam(model, x, tol, eps=1e-5):
    """(max|lambda| by checked forward differences at step ``eps`` or None, the note) of the
    gait at x: re-solved from x on its own step schedule (a converged gait: no iteration)."""
    g = ew.find_gait(model, x0=x, tol=tol, stability="forward", stability_eps=eps, record=False,
                     error_estimate=False)
    if not g.converged or g.multipliers is None:
        return None, g.reason or g.stability
    return float(abs(g.multipliers[0])), g.reason


def audit(study_ref, folder: Path, types: set, sweeps=None) -> dict:
    study = ew.load_study(study_ref)
    tol = study.spec.search.tol
    slope_tol = study.spec.boundaries.slope_tol_deg
    doc = json.loads((folder / "boundaries.json").read_text())
    changes_of = {(t["index"], t["pos"][0]): t["changes"] for t in study.tasks if len(t["pos"]) == 1}
    rows, bad = [], []
    for sw in doc["sweeps"]:
        if sweeps and sw["parameter"] not in sweeps:
            continue
        for j, ws in enumerate(sw["windows"]):
            changes = changes_of.get((sw["index"], j))
            if changes is None:
                continue
            for w in ws:
                for side in ("lo", "hi"):
                    e = w[side]
                    if e["type"] not in types or e.get("x_inside") is None or e.get("lam_inside") is None:
                        continue
                    s_in, x = float(e["bracket"][0]), np.asarray(e["x_inside"], float)
                    lam, note = _lam(_model_at(study, changes, s_in), x, tol)
                    row = dict(parameter=sw["parameter"], value=sw["values"][j], side=side, type=e["type"],
                               slope=e["slope"], inside_slope=s_in, lam_stored=e["lam_inside"], lam_checked=lam,
                               note=note)
                    rows.append(row)
                    if lam is None or lam >= 1.0 or abs(lam - e["lam_inside"]) > TREND_IF:
                        row.update(trend_crossing(lambda s: _model_at(study, changes, s), tol, x, s_in, e))
                        off = row["trend_offset_deg"]
                        if off is None or off > slope_tol:
                            bad.append(row)
    diffs = [abs(r["lam_checked"] - r["lam_stored"]) for r in rows if r["lam_checked"] is not None]
    trends = [r for r in rows if "trend_offset_deg" in r]
    return dict(ends=len(rows), not_stable_now=sum(r["lam_checked"] is None or r["lam_checked"] >= 1.0 for r in rows),
                max_abs_difference=max(diffs) if diffs else None,
                differences_above_0_02=sum(d > TREND_IF for d in diffs), checked_by_trend=len(trends),
                trend_within_tol=sum(r["trend_offset_deg"] is not None and r["trend_offset_deg"] <= slope_tol
                                     for r in trends),
                bad=bad, rows=rows)


#: a stored and a re-checked max|lambda| this far apart send the end to the trend check
TREND_IF = 0.02
#: [deg] the trend's gaits, from the located end
TREND_OFFSETS = (-0.04, -0.02, 0.02, 0.04)
#: difference steps whose multipliers must agree (to REPRODUCIBLE) for a gait to count
TREND_EPS = (1e-5, 3e-6)
REPRODUCIBLE = 2e-3


def _turned(x, d_deg):
    """The state with both thigh angles turned with the ground by ``d_deg`` (the pose relative
    to the slope, and so the foot contacts, stay the same)."""
    x = np.array(x, float)
    x[[0, 2]] += math.radians(d_deg)
    return x


def trend_crossing(model_at, tol, x_in, s_in, end) -> dict:
    """Where max|lambda| crosses 1 near a window end, by the line through the gaits at the
    end + TREND_OFFSETS [deg] whose multipliers are reproducible (module doc). Returns
    trend_crossing [deg] (None if fewer than two such gaits, or none on a side),
    trend_offset_deg |end - crossing|, trend_samples [[slope, max|lambda|], ...] and
    trend_rejected [slope, ...]."""
    s_end, samples, rejected = float(end["slope"]), [], []
    for d in TREND_OFFSETS:
        s = s_end + d
        m = model_at(s)
        g = ew.find_gait(m, x0=_turned(x_in, s - s_in), tol=tol, max_iter=12, stability=False, record=False,
                         error_estimate=False)
        if not g.converged:
            rejected.append(s)
            continue
        lams = [_lam(m, g.fixed_point, tol, eps)[0] for eps in TREND_EPS]
        if None in lams or abs(lams[0] - lams[1]) > REPRODUCIBLE:
            rejected.append(s)
        else:
            samples.append([s, lams[0]])
    out = dict(trend_crossing=None, trend_offset_deg=None, trend_samples=samples, trend_rejected=rejected)
    sides = {np.sign(s - s_end) for s, _ in samples}
    if len(samples) >= 2 and len(sides) == 2:
        a, b = np.polyfit([s for s, _ in samples], [v for _, v in samples], 1)
        if a != 0.0:
            c = (1.0 - b) / a
            out.update(trend_crossing=float(c), trend_offset_deg=float(abs(c - s_end)))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("study", help="the study file (or shipped study) the results were computed from")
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
          f"{out['differences_above_0_02']} above {TREND_IF}")
    print(f"{out['checked_by_trend']} checked by the trend of max|lambda| around the end: "
          f"{out['trend_within_tol']} with the crossing within the slope tolerance (BAD: wrong or unverified)")
    for r in [r for r in out["rows"] if "trend_offset_deg" in r]:
        off = r["trend_offset_deg"]
        print(f"  {'BAD ' if r in out['bad'] else 'ok  '}{r['parameter']} = {r['value']:.6g}, {r['side']} end "
              f"{r['type']} at {r['slope']:.4f} deg: stored {r['lam_stored']:.4f}, checked {r['lam_checked']} "
              f"{r['note']}; trend crossing {r['trend_crossing']} (off {'?' if off is None else f'{off:.4f}'} deg; "
              f"gaits {[[round(s, 3), round(v, 4)] for s, v in r['trend_samples']]}, "
              f"not reproducible at {[round(s, 3) for s in r['trend_rejected']]})")
    if a.json:
        a.json.write_text(json.dumps(out, indent=1))
    return 1 if out["bad"] else 0


if __name__ == "__main__":
    sys.exit(main())
