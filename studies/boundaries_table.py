"""The Fig. 7 table of a finished ``method: boundaries`` study, as Markdown (docs/studies.md).

    python studies/boundaries_table.py results/fig7_nominal_boundaries

Per sweep: the windows at the lowest value, at the value nearest the nominal and at the
highest value (slopes in deg to 0.01, the type of each end in brackets), and where a window
closes; then the counts of the end types, the slope errors of the stability boundaries and
the period-two checks. Reads only ``boundaries.json`` of the results folder.
"""
from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
from collections import Counter
from pathlib import Path

ABBREV = {"period_doubling": "PD", "fold": "fold", "neimark_sacker": "NS", "scuffing": "sc",
          "knee_collapse": "kc", "slip": "slip", "branch_end": "end", "slope_range": "range", "unknown": "?"}


def _fmt_windows(ws) -> str:
    if not ws:
        return "none"
    parts = []
    for w in ws:
        lo, hi = w["lo"], w["hi"]
        s = f"{lo['slope']:.2f} ({ABBREV.get(lo['type'], lo['type'])})..{hi['slope']:.2f} " \
            f"({ABBREV.get(hi['type'], hi['type'])})"
        parts.append(s + (" uncertain" if w.get("uncertain") else ""))
    return "; ".join(parts)


def _closings(sw, side, between, shown: list) -> str:
    """Where the regions close toward one end of the sweep (``side``: "up" toward higher
    values, "down" toward lower), between the last value with the window and the first
    without, inside the interval ``between`` (the end value and its neighbour); the closings
    listed are appended to ``shown``."""
    out = []
    for c in sw.get("closings") or []:
        a, b = sorted(c["between"])
        if c["side"] == side and min(between) <= a and b <= max(between):
            out.append(f"{c.get('kind', 'closes')} between {a:.4g} and {b:.4g}")
            shown.append(c)
    return ", ".join(out)


def _other_closings(doc, shown: list) -> str:
    """The closings no end cell of the table lists (inside a sweep, or beside an end that has
    windows), one line."""
    parts = []
    for sw in doc["sweeps"]:
        rest = [c for c in sw.get("closings") or [] if not any(c is x for x in shown)]
        if rest:
            parts.append(f"{sw['symbol']}: " + ", ".join(
                f"{c['side']}{' (merges)' if c.get('kind') == 'merges' else ''} between "
                f"{min(c['between']):.4g} and {max(c['between']):.4g}"
                for c in rest))
    return ("Other region closings (inside the sweeps; down/up: the region ends toward lower/higher "
            "values; merges: it joins another region's window there): " + "; ".join(parts) + ".") if parts else ""


def table(doc: dict) -> str:
    rows = ["| parameter (nominal) | low end of the sweep | near the nominal | high end |", "|---|---|---|---|"]
    shown: list = []
    for sw in doc["sweeps"]:
        vals, wins = sw["values"], sw["windows"]
        order = sorted(range(len(vals)), key=lambda j: vals[j])
        j_lo, j_hi = order[0], order[-1]
        j_nom = min(order, key=lambda j: abs(math.log(vals[j] / sw["nominal"])) if sw["log"] else abs(vals[j] - sw["nominal"]))
        cells = []
        nb_lo, nb_hi = (order[1], order[-2]) if len(order) > 1 else (None, None)
        for j, nb, side in ((j_lo, nb_lo, "down"), (j_nom, None, None), (j_hi, nb_hi, "up")):
            c = f"{vals[j]:.4g}: " + _fmt_windows(wins[j]) if j != j_nom else _fmt_windows(wins[j])
            if nb is not None and not wins[j]:
                cl = _closings(sw, side, (vals[j], vals[nb]), shown)
                c += f" ({cl})" if cl else ""
            cells.append(c)
        rows.append(f"| {sw['symbol']} ({sw['nominal']:.4g}) | " + " | ".join(cells) + " |")
    other = _other_closings(doc, shown)
    return "\n".join(rows + (["", other] if other else []))


def statistics_text(doc: dict) -> str:
    types, err, p2 = Counter(), [], Counter()
    n_uncertain = 0
    for sw in doc["sweeps"]:
        for ws in sw["windows"]:
            for w in ws:
                n_uncertain += bool(w.get("uncertain"))
                for e in (w["lo"], w["hi"]):
                    types[e["type"]] += 1
                    if e.get("error_deg") is not None:
                        err.append(e["error_deg"])
                    if e.get("period_two"):
                        p2[e["period_two"]] += 1
    n = sum(types.values())
    lines = [f"{n} window ends: " + ", ".join(f"{k} {v}" for k, v in types.most_common()),
             f"uncertain windows: {n_uncertain}"]
    if err:
        lines.append(f"error_deg of the stability boundaries: median {statistics.median(err):.4f}, "
                     f"max {max(err):.3f} ({len(err)} ends)")
    if p2:
        lines.append("period-two gaits past period doublings: " + ", ".join(f"{k} {v}" for k, v in p2.items()))
    multi = [(sw["symbol"], v) for sw in doc["sweeps"] for v, ws in zip(sw["values"], sw["windows"]) if len(ws) > 1]
    lines.append("values with more than one window: " + (", ".join(f"{s} = {v:.4g}" for s, v in multi) or "none"))
    arcs = [a for sw in doc["sweeps"] for a in sw.get("arcs", [])]
    if arcs:
        ends = Counter(a["end"] for a in arcs)
        land = [abs(a["landing_error"]) for a in arcs if a.get("landing_error") is not None]
        lines.append(f"arclength pieces between values: {len(arcs)} ("
                     + ", ".join(f"{k} {v}" for k, v in ends.most_common())
                     + f"), agreeing with the next value's located end: {sum(a['agrees'] for a in arcs)}")
        if land:
            lines.append(f"landing error [deg]: median {statistics.median(land):.4f}, max {max(land):.3f}; "
                         f"solves per piece: median {statistics.median(a['evals'] or 0 for a in arcs):g}")
        for a in arcs:
            if not a["agrees"]:
                sw = next(sw for sw in doc["sweeps"] if a in sw.get("arcs", []))
                err = "" if a.get("landing_error") is None else f", landing off by {a['landing_error']:+.3f} deg"
                lines.append(f"  {sw['symbol']} {a['between'][0]:.4g}..{a['between'][1]:.4g} {a['side']} {a['type']}: "
                             f"{a['end']}{err}{': ' + a['reason'] if a.get('reason') else ''}")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("results", help="results folder of a finished boundaries study")
    a = ap.parse_args(argv)
    f = Path(a.results) / "boundaries.json"
    if not f.is_file():
        print(f"boundaries_table: {f} not found (run the study to the end first)", file=sys.stderr)
        return 2
    doc = json.loads(f.read_text())
    print(table(doc))
    print()
    print(statistics_text(doc))
    return 0


if __name__ == "__main__":
    sys.exit(main())
