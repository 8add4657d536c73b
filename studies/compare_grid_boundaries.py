"""Check a ``method: boundaries`` study against a slope grid of the same sweeps (Fig. 7).

    python studies/compare_grid_boundaries.py results/fig7 results/fig7_boundaries [--json out.json]

Every grid point (``points.csv`` of the grid study: a parameter value, a slope, and whether
the gait found there is stable) is classified by the traced windows of the same value
(``summary.json`` of the boundaries study: inside a window = stable). Points within one grid
cell of a traced window end are left out (an end where the studied slopes end is no boundary) (the grid cannot place an end closer than that);
the rest must agree. Prints the counts and every disagreement; exit status 1 if there is any
(or if the two studies share no value). Grid points whose stability is unknown are counted
apart. Reads only the two results folders.
"""
from __future__ import annotations

import argparse
import csv
import json
import math
import sys
from pathlib import Path


def _grid_points(folder: Path):
    """{(parameter, value): [(slope, stable or None), ...]} of the grid's attempted points."""
    out: dict = {}
    with open(folder / "points.csv", newline="") as f:
        for r in csv.DictReader(f):
            if r["attempted"] != "True":
                continue
            st = r["stable"]
            stable = None if st == "" else st == "True"
            if r["converged"] != "True":
                stable = False                       # no gait: not stable
            out.setdefault((r["parameter1"], float(r["value1"])), []).append((float(r["slope_deg"]), stable))
    return out


def _traced_windows(folder: Path):
    """{(parameter, value): [(lo, hi, ends), ...]} from the boundaries study's summary.json;
    ``ends``: the window's ends that are boundaries (not where the studied slopes end)."""
    doc = json.loads((folder / "summary.json").read_text())
    out = {}
    for sw in doc["summary"]:
        for v in sw["values"]:
            if v.get("failed"):
                continue
            out[(sw["parameter"], float(v["value"]))] = [
                (min(w[0], w[1]), max(w[0], w[1]), [e for e, t in ((w[0], w[2]), (w[1], w[3])) if t != "slope_range"])
                for w in v["windows"]]
    return out


def _find(traced, key):
    for (p, v), ws in traced.items():
        if p == key[0] and math.isclose(v, key[1], rel_tol=1e-9, abs_tol=1e-12):
            return ws
    return None


def compare(grid_folder: Path, traced_folder: Path, cell: float | None = None) -> dict:
    """Counts of agreeing, disagreeing, near-an-end and unknown grid points; ``cell`` [deg]
    defaults to the grid's slope step (the smallest spacing of its slopes)."""
    grid, traced = _grid_points(grid_folder), _traced_windows(traced_folder)
    if cell is None:
        slopes = sorted({s for pts in grid.values() for s, _ in pts})
        cell = min(b - a for a, b in zip(slopes, slopes[1:]))
    n = dict(values=0, agree=0, near_end=0, unknown=0, disagree=0)
    bad = []
    for key, pts in sorted(grid.items()):
        ws = _find(traced, key)
        if ws is None:
            continue
        n["values"] += 1
        ends = [e for w in ws for e in w[2]]
        for s, stable in pts:
            if stable is None:
                n["unknown"] += 1
                continue
            if any(abs(s - e) <= cell + 1e-9 for e in ends):
                n["near_end"] += 1
                continue
            inside = any(lo - 1e-9 <= s <= hi + 1e-9 for lo, hi, _ in ws)
            if inside == stable:
                n["agree"] += 1
            else:
                n["disagree"] += 1
                bad.append(dict(parameter=key[0], value=key[1], slope=s, grid_stable=stable,
                                windows=[[lo, hi] for lo, hi, _ in ws]))
    return dict(cell_deg=cell, counts=n, disagreements=bad)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("grid", type=Path, help="results folder of the grid study")
    ap.add_argument("boundaries", type=Path, help="results folder of the boundaries study")
    ap.add_argument("--json", type=Path, help="also write the comparison here")
    a = ap.parse_args(argv)
    for f, name in ((a.grid / "points.csv", "grid"), (a.boundaries / "summary.json", "boundaries")):
        if not f.is_file():
            ap.error(f"{name}: {f} not found (is it a finished results folder?)")
    out = compare(a.grid, a.boundaries)
    c = out["counts"]
    print(f"{c['values']} values compared, grid cell {out['cell_deg']:g} deg: {c['agree']} points agree, "
          f"{c['disagree']} disagree, {c['near_end']} within one cell of a traced end, "
          f"{c['unknown']} of unknown stability on the grid")
    for d in out["disagreements"]:
        print(f"  {d['parameter']} = {d['value']:.6g}, {d['slope']:g} deg: grid "
              f"{'stable' if d['grid_stable'] else 'not stable'}, traced windows {d['windows']}")
    if a.json:
        a.json.write_text(json.dumps(out, indent=1))
    return 0 if c["values"] and not c["disagree"] else 1


if __name__ == "__main__":
    sys.exit(main())
