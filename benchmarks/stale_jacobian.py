"""Could a located gait reuse its warm start's Jacobian for its multipliers? Measured on the
Jacobians a boundaries study stored.

Every located gait (``source`` locate, verify, branch_end, resolve) is warm-started from a
gait of the same value whose forward-difference Jacobian J_w is stored, and has its own, J.
A cheap multiplier would be the two-sided Rayleigh quotient of J_w's leading eigenpair (right
u, left w: w^T J_w = lambda w^T) with the true map: lambda ~ w^T (J u) / w^T u, where J u costs 1-2 walking steps
(a directional difference, as the eigenpair check already does) instead of 8. Here J u is
taken from the stored J (so the finite-difference noise of J is in both), and the quotient
is compared with J's own leading multiplier; also the stale multiplier itself (J_w's) and
how many gaits would change side of |lambda| = 1. Nothing is simulated.

    python benchmarks/stale_jacobian.py RESULTS_FOLDER [--json out.json]

Measured on the default Fig. 7 study (first design, 2026-12-21, 646 pairs, warm starts a
median 0.063 deg away): the quotient's error is 1.1e-3 at the median, 0.042 at the 90th
percentile and 0.38 at the 99th (the stale multiplier's: 0.021, 0.23, 0.50), with 55 gaits
on the wrong side of 1 (half of them within 0.003 of 1). Within 0.02 deg of the warm start
(179 gaits) it is 1.2e-4 at the 90th percentile and 3.3e-3 at most, none on the wrong side:
as good as the forward differences there. The step map's Jacobian is far from normal
(entries up to ~100 against multipliers below 0.5), so its leading multiplier moves fast
with the slope; only the last solves of a location are that close to their warm start, and
the shortcut would save ~8 walking steps on ~28 % of the located gaits, ~5 % of the study.
"""
from __future__ import annotations

import argparse
import glob
import json
from pathlib import Path

import numpy as np

from exuwalker.io import write_json

LOCATED = ("locate", "verify", "branch_end", "resolve")


def _pairs(folder: Path):
    """(located row, its warm start's row) for every located gait with multipliers whose warm
    start's Jacobian is stored."""
    files = sorted(glob.glob(str(folder / "tasks" / "*.json"))) + sorted(glob.glob(str(folder / "tasks" / "seeds" / "*.json")))
    for f in files:
        rec = json.loads(Path(f).read_text())
        rows = (rec.get("rows") or []) + (rec.get("extra_rows") or [])
        with_j = {}
        for r in rows:
            if r.get("jacobian") is not None and r.get("stability") in ("stable", "unstable"):
                with_j.setdefault(round(r["slope_deg"], 9), r)
        for r in rows:
            if r.get("source") in LOCATED and r.get("jacobian") is not None and r.get("from_slope_deg") is not None \
                    and r.get("stability") in ("stable", "unstable"):
                w = with_j.get(round(r["from_slope_deg"], 9))
                if w is not None and w is not r:
                    yield r, w


def rayleigh_lead(J_warm: np.ndarray, J: np.ndarray) -> tuple[complex, complex]:
    """(J_warm's leading multiplier, the two-sided Rayleigh quotient of its eigenpair with J)."""
    lam, V = np.linalg.eig(J_warm)
    i = int(np.argmax(np.abs(lam)))
    u = V[:, i] / np.linalg.norm(V[:, i])
    lam_l, W = np.linalg.eig(J_warm.T)              # w^T J_warm = lambda w^T
    w = W[:, int(np.argmin(np.abs(lam_l - lam[i])))]
    return complex(lam[i]), complex((w @ (J @ u)) / (w @ u))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("folder", type=Path)
    ap.add_argument("--json", type=Path)
    ap.add_argument("--near", type=float, default=0.02, help="also report the gaits this close [deg] to their warm start")
    a = ap.parse_args(argv)
    d, err_rq, err_stale, flip = [], [], [], []
    for r, w in _pairs(a.folder):
        J, Jw = np.array(r["jacobian"], float), np.array(w["jacobian"], float)
        stale, rq = rayleigh_lead(Jw, J)
        true = float(np.max(np.abs(np.linalg.eigvals(J))))
        d.append(abs(r["slope_deg"] - r["from_slope_deg"]))
        err_rq.append(abs(abs(rq) - true))
        err_stale.append(abs(abs(stale) - true))
        flip.append((abs(rq) < 1.0) != (true < 1.0))
    if not d:
        raise SystemExit(f"{a.folder}: no located gait with a stored warm-start Jacobian")
    d, err_rq, err_stale, flip = map(np.asarray, (d, err_rq, err_stale, flip))
    pct = (50, 90, 99)

    def summary(m):
        return dict(pairs=int(m.sum()), wrong_side_of_one=int(flip[m].sum()),
                    warm_distance_deg={f"p{q}": float(np.percentile(d[m], q)) for q in pct},
                    rayleigh_error={f"p{q}": float(np.percentile(err_rq[m], q)) for q in pct} | {"max": float(err_rq[m].max())},
                    stale_error={f"p{q}": float(np.percentile(err_stale[m], q)) for q in pct})
    near = d <= a.near
    out = dict(folder=str(a.folder), near_deg=a.near, all=summary(d >= 0), **({"near": summary(near)} if near.any() else {}))
    for name, label in (("all", "located gaits"), ("near", f"of them within {a.near:g} deg of their warm start")):
        if name not in out:
            continue
        o = out[name]
        print(f"{o['pairs']} {label}; warm start {o['warm_distance_deg']['p50']:.3f} deg away (median)")
        for q in pct:
            print(f"  p{q}: |Rayleigh - own| {o['rayleigh_error'][f'p{q}']:.2e}   "
                  f"|stale - own| {o['stale_error'][f'p{q}']:.2e}")
        print(f"  max |Rayleigh - own| {o['rayleigh_error']['max']:.2e}; on the wrong side of |lambda| = 1: "
              f"{o['wrong_side_of_one']}")
    if a.json:
        write_json(a.json, out)

if __name__ == "__main__":
    main()
