"""The boundaries across parameter values, as a study documents them: windows of neighbouring
values matched into regions and typed curves (:func:`assemble`, :func:`arc_segments`), the
windows a seed pass searches again (:func:`missing_windows`, :func:`coexistence_hints`), and the
documents ``boundaries.json`` / ``summary.json`` (:func:`boundaries_document`,
:func:`boundaries_summary`). The per-value analysis is :mod:`exuwalker.analysis.boundaries`."""
from __future__ import annotations

import math
from typing import Optional


from ..analysis.boundaries import BOUNDARY_TYPES, STABILITY_TYPES
from ..analysis.boundary_trace import _hint, window_uncertain


def window_contains(w: dict, s: float) -> bool:
    """Whether slope ``s`` [deg] lies in window ``w`` (a dict of Window.to_dict)."""
    return min(w["lo"]["slope"], w["hi"]["slope"]) <= s <= max(w["lo"]["slope"], w["hi"]["slope"])


def _overlap(w1, w2, slack):
    """Whether two windows overlap within ``slack`` [deg] (windows of a coexisting branch
    overlap only each other)."""
    if w1.get("branch") != w2.get("branch"):
        return False
    return min(w1["hi"]["slope"], w2["hi"]["slope"]) + slack >= max(w1["lo"]["slope"], w2["lo"]["slope"])


def spans_two_windows(w: dict, end: dict, others: list) -> bool:
    """Whether the window ``w`` (found beyond a region's end window ``end``, at a neighbouring
    or intermediate value) spans ``end`` and one of ``others`` (the other windows at the end's
    value), strictly overlapping both: the two regions' merged window (the closing pass)."""
    return _overlap(w, end, 0.0) and any(_overlap(w, o, 0.0) for o in others)


def _overlap_length(w1, w2) -> float:
    """How far two windows overlap [deg] (negative: the gap between them)."""
    return min(w1["hi"]["slope"], w2["hi"]["slope"]) - max(w1["lo"]["slope"], w2["lo"]["slope"])


def match_windows(per_value: list[list[dict]], slack: float) -> list[list[tuple[int, int]]]:
    """Regions: chains [(value index, window index), ...] of windows of neighbouring values
    that overlap (within ``slack`` [deg]); each window belongs to one region, the pairs with
    the longest overlap matched first (taken in slope order, a 0.03 deg window at the steep
    end of the consistent nominal's L_b = 0.335 m took the region of its neighbours' wide
    windows, and its own wide window began a region of its own: the map had notches)."""
    regions: list[list[tuple[int, int]]] = []
    open_: dict[int, int] = {}          # window index at the previous value -> region
    for j, ws in enumerate(per_value):
        prev = per_value[j - 1] if j else []
        pairs = sorted(((_overlap_length(w, wp), k, kp) for k, w in enumerate(ws) for kp, wp in enumerate(prev)
                        if kp in open_ and _overlap(w, wp, slack)), key=lambda t: (-t[0], t[1], t[2]))
        now: dict[int, int] = {}
        used = set()
        for _, k, kp in pairs:
            if k not in now and open_[kp] not in used:
                now[k] = open_[kp]
                used.add(open_[kp])
        for k in range(len(ws)):
            if k not in now:
                regions.append([])
                now[k] = len(regions) - 1
            regions[now[k]].append((j, k))
        open_ = now
    return regions


def _segments(values, ends):
    """Split one side of a region [(value, End dict)] into curves of one type each."""
    curves, cur = [], None
    for v, e in zip(values, ends):
        if cur is None or cur["type"] != e["type"]:
            cur = {"type": e["type"], "points": []}
            curves.append(cur)
        cur["points"].append([v, e["slope"]])
    return curves


def assemble(values: list[float], per_value: list[Optional[list[dict]]], slack: float,
             extensions: Optional[dict] = None) -> dict:
    """Regions and labelled boundary curves of one sweep from its windows per value (dicts of
    :meth:`Window.to_dict`; None: task failed), values in increasing order. ``extensions``
    {(value index, window index): [(value, window), ...]} adds windows found between values
    (closing probes) to the region of that window. Curves: {type, side (lo: the steeper end,
    hi: the end nearer level ground), region, points [[value, slope_deg], ...]}."""
    curves, regs = [], []
    for r, chain, members in _region_members(values, per_value, slack, extensions):
        vals = [v for v, _ in members]
        los = [w["lo"] for _, w in members]
        his = [w["hi"] for _, w in members]
        regs.append({"id": r, "values": vals, "lo": [e["slope"] for e in los], "hi": [e["slope"] for e in his],
                     "uncertain": [window_uncertain(w) for _, w in members], "chain": [list(c) for c in chain]})
        for side, ends in (("lo", los), ("hi", his)):
            for c in _segments(vals, ends):
                curves.append({**c, "side": side, "region": r})
    return {"regions": regs, "curves": curves}


def _region_members(values, per_value, slack, extensions=None):
    """(region id, chain of (value index, window index), [(value, window), ...] by value) of
    one sweep, as :func:`assemble` matches them."""
    ws = [w or [] for w in per_value]
    for r, chain in enumerate(match_windows(ws, slack)):
        members = [(values[j], ws[j][k]) for j, k in chain]
        for key in chain:
            members += (extensions or {}).get(key, [])
        members.sort(key=lambda m: m[0])
        yield r, chain, members


#: the boundary types a curve is traced for between values (:mod:`.arclength`), and the
#: constraint monitor of each constraint type
ARC_TYPES = STABILITY_TYPES + ("scuffing", "knee_collapse")
ARC_MONITOR = {"scuffing": "clearance", "knee_collapse": "knee_margin"}


def arc_segments(values: list[float], per_value: list[Optional[list[dict]]], slack: float,
                 extensions: Optional[dict] = None, types=ARC_TYPES) -> list[dict]:
    """The curve pieces to trace by pseudo-arclength continuation between neighbouring values
    of one sweep (values in increasing order): per region and side, each pair of neighbouring
    members whose ends have the same traceable type (``types``, of :data:`ARC_TYPES`) and a stable gait at
    the start ({region, side, type, p: [p_a, p_b], ends: [end_a, end_b]}), both directions'
    start the lower value."""
    out = []
    for r, _, members in _region_members(values, per_value, slack, extensions):
        for side in ("lo", "hi"):
            for (va, wa), (vb, wb) in zip(members, members[1:]):
                ea, eb = wa[side], wb[side]
                if va == vb or ea["type"] != eb["type"] or ea["type"] not in types or ea.get("x_inside") is None:
                    continue
                out.append(dict(region=r, side=side, type=ea["type"], p=[va, vb], ends=[ea, eb]))
    return out


def missing_windows(per_value: list[Optional[list[dict]]], slack: float) -> dict[int, list[dict]]:
    """Seed hints of the driver's second pass: for value j, the windows of its neighbours
    j - 1 and j + 1 that overlap no window at j ({j: [{"from": j_n, "window": w}, ...]})."""
    hints: dict[int, list[dict]] = {}
    for j, ws in enumerate(per_value):
        if ws is None:
            continue
        for jn in (j - 1, j + 1):
            if 0 <= jn < len(per_value) and per_value[jn]:
                for w in per_value[jn]:
                    if not any(_overlap(w, x, slack) for x in ws):
                        hints.setdefault(j, []).append({"from": jn, "window": w})
    return hints


def coexistence_hints(per_value: list, records: list, slack: float) -> dict[int, list[dict]]:
    """Seeds that look for a second gait: for value j, each window of a neighbour that
    overlaps one of j's windows gives one seed at the coarse slope inside both that is nearest
    the neighbour window's centre and where j's first pass has a converged gait
    ({j: [{"slope", "x", "x_slope", "from", "kind": "coexistence"}]}): the neighbour's own
    stable gait at that slope where its first pass has one (then the seed needs no solve at
    the neighbour's parameters: boundary_tasks._from_neighbour), else the gait of the window's end
    nearest to it."""
    out: dict[int, list[dict]] = {}
    for j, ws in enumerate(per_value):
        rec = records[j]
        if not ws or rec is None or rec["status"] != "ok":
            continue
        have = [r["slope_deg"] for r in rec["rows"] if r.get("converged") and r.get("fixed_point")]
        for jn in (j - 1, j + 1):
            if not (0 <= jn < len(per_value)) or not per_value[jn]:
                continue
            for w in per_value[jn]:
                if w.get("branch") or not any(_overlap(w, x, 0.0) for x in ws):
                    continue
                lo, hi = sorted((w["lo"]["slope"], w["hi"]["slope"]))
                cands = [s for s in have if lo <= s <= hi and any(window_contains(x, s) for x in ws)]
                ends = [w[e] for e in ("lo", "hi") if w[e].get("x_inside") is not None]
                if not cands or not ends:
                    continue
                s = min(cands, key=lambda c: abs(c - 0.5 * (lo + hi)))
                own = _stable_row_at(records[jn], s)
                if own is not None:     # the neighbour's own gait at s: no solve at its parameters
                    x, x_slope, J = own["fixed_point"], s, own.get("jacobian")
                else:
                    e = min(ends, key=lambda e_: abs(e_["bracket"][0] - s))
                    x, x_slope, J = e["x_inside"], e["bracket"][0], e.get("jacobian_inside")
                out.setdefault(j, []).append(_hint(s, x, x_slope, J, kind="coexistence", **{"from": jn}))
    return out


def _stable_row_at(rec, s: float) -> Optional[dict]:
    """The first-pass row of a task record at slope ``s`` [deg] if it is a stable gait."""
    if rec is None or rec.get("status") != "ok":
        return None
    return next((r for r in rec["rows"] if r.get("stable") is True and r.get("fixed_point") is not None
                 and abs(r["slope_deg"] - s) < 1e-9), None)


def window_list(windows: list[dict], digits: int = 3) -> list[list]:
    """[[lo, hi, lo_type, hi_type, uncertain, branch], ...] of a value's windows (branch:
    "" or "coexistence"), slopes rounded to ``digits``."""
    return [[round(w["lo"]["slope"], digits), round(w["hi"]["slope"], digits), w["lo"]["type"], w["hi"]["type"],
             window_uncertain(w), w.get("branch", "")] for w in windows]



# ------------------------------------------------------------------ the results documents
def merged_windows(rec, seed_recs):
    """The windows of one value: its task's, and those its seed passes found that the task
    did not have (None: the task failed or is missing), by the steep end."""
    if rec is None or rec["status"] != "ok":
        return None
    out = [dict(w, uncertain=window_uncertain(w)) for w in rec.get("windows") or []]
    for r in seed_recs:
        for w in (r.get("windows") or []) if r["status"] == "ok" else []:
            if not any(_overlap(w, x, 0.0) for x in out):
                out.append(dict(w, uncertain=window_uncertain(w)))   # missed, or of a second branch
    return sorted(out, key=lambda w: w["lo"]["slope"])


def sweep_windows(study, records: dict, seeds: dict):
    """Per 1-D sweep: (index, axis, task ids, values, axis info, windows per value)."""
    from .schema import axis_values
    from .tasks import axis_info
    for i, (a, tids) in enumerate(zip(study.spec.sweeps, study.sweep_task_ids())):
        vals = axis_values(a)
        yield i, a, tids, vals, axis_info(a, vals, study.base), [merged_windows(records.get(t), seeds.get(t, []))
                                                                 for t in tids]


def _unlocated_range_ends(w: dict, slopes) -> None:
    """An end typed slope_range that is not at the studied slopes' ends is an end a seed or
    probe trace did not locate (its march stopped there): typed ``unknown``, never drawn as
    the slope range."""
    lo, hi = min(slopes), max(slopes)
    for e in (w["lo"], w["hi"]):
        if e["type"] == "slope_range" and min(abs(e["slope"] - lo), abs(e["slope"] - hi)) > 1e-6:
            e["type"] = "unknown"


def arc_agrees(a: dict, tol: float) -> bool:
    """Whether an arclength piece reached the next value within 2 ``tol`` [deg] of the end
    located there (the located end is within tol / 2 of its boundary, the landing within tol)."""
    return a.get("end") == "reached" and a.get("landing_error") is not None and abs(a["landing_error"]) <= 2 * tol


def _with_arcs(values, slopes, pieces: dict, tol: float):
    """The path [[p, slope], ...] through the located points (values, slopes) with the interior
    points of every agreeing arclength piece {(p_a, p_b): arc} inserted between them."""
    path = []
    for j, (v, s_) in enumerate(zip(values, slopes)):
        path.append([v, s_])
        if j + 1 < len(values):
            a = pieces.get((v, values[j + 1]))
            if a is not None and arc_agrees(a, tol):
                path.extend([list(q) for q in a["points"][1:-1]])
    return path


def _apply_arcs(traced: dict, arcs: list, tol: float) -> list:
    """Densify the regions' sides (``lo_path``, ``hi_path``) and the curves (``path``) of one
    sweep with its arclength pieces; returns the pieces' checks [{region, side, type, between,
    end, landing_error, reason, agrees, points}]."""
    by = {}
    for a in arcs:
        by.setdefault((a["region"], a["side"]), {})[tuple(a["p"])] = a
    for reg in traced["regions"]:
        for side in ("lo", "hi"):
            reg[f"{side}_path"] = _with_arcs(reg["values"], reg[side], by.get((reg["id"], side), {}), tol)
    for c in traced["curves"]:
        pts = c["points"]
        c["path"] = _with_arcs([q[0] for q in pts], [q[1] for q in pts], by.get((c["region"], c["side"]), {}), tol)
    return [dict(region=a["region"], side=a["side"], type=a["type"], between=a["p"], end=a["end"],
                 landing_error=a.get("landing_error"), reason=a.get("reason", ""), agrees=arc_agrees(a, tol),
                 points=len(a["points"]), evals=a.get("evals")) for a in arcs]


def boundaries_document(study, records: dict, seeds: dict, closings: Optional[list] = None,
                        arcs: Optional[list] = None) -> dict:
    """boundaries.json of a study: per sweep the parameter, its values, the windows per value
    (each end with its type, bracket and error; ``uncertain`` windows), the regions and the
    labelled curves (over the values and the closing probes that found the region's window),
    where each region closes (``closings``: side, and the parameter interval between the last
    value with the window and the first without), the arclength pieces (``arcs``: each curve
    piece between neighbouring values traced by pseudo-arclength continuation, whether its
    landing agrees with the end located at the next value; the agreeing pieces' points are in
    the curves' ``path`` and the regions' ``lo_path`` / ``hi_path``), and the notes of the
    tasks (dips searched, windows seeded)."""
    from ..walker.names import LABELS, SYMBOLS as _SYMBOLS
    from .tasks import canonical_name
    slack = study.spec.slopes.step_deg
    out = []
    for i, a, tids, vals, info, per_value in sweep_windows(study, records, seeds):
        for ws in per_value:
            for w in ws or []:
                _unlocated_range_ends(w, study.slopes)
        name = canonical_name(a.parameter)
        notes = []
        for v, t in zip(vals, tids):
            for r in [records.get(t)] + seeds.get(t, []):
                for n in (r or {}).get("notes", []):
                    notes.append(f"{name} = {v:g}: {n}")
        order = sorted(range(len(vals)), key=lambda j: vals[j])
        mine = [c for c in (closings or []) if c["sweep"] == i]
        ext = {}
        for c in mine:
            ext.setdefault((c["j_in"], c["k_in"]), []).extend((v, w) for v, w in c["found"])
        traced = assemble([vals[j] for j in order], [per_value[j] for j in order], slack, ext)
        checks = _apply_arcs(traced, [r["arc"] for r in (arcs or []) if r["status"] == "ok" and r["arc"]["sweep"] == i],
                             study.spec.boundaries.slope_tol_deg)
        failed_arcs = [f"{r['id']}: {r.get('reason', '')}" for r in (arcs or [])
                       if r["status"] != "ok" and r.get("arc_spec", {}).get("sweep") == i]
        by_key = {tuple(k): reg["id"] for reg in traced["regions"] for k in reg["chain"]}
        out.append(dict(index=i, parameter=a.parameter, symbol=_SYMBOLS.get(name, a.parameter),
                        label=a.label or LABELS.get(name, a.parameter), nominal=info["nominal"], log=info["log"],
                        values=vals, failed=[w is None for w in per_value], windows=[w or [] for w in per_value],
                        **traced, closings=[dict(region=by_key.get((c["j_in"], c["k_in"])), side=c["side"],
                                                 between=c["between"], kind=c.get("kind", "closes"))
                                            for c in mine],
                        arcs=checks, notes=notes + [f"arclength piece failed: {f}" for f in failed_arcs]))
    return dict(method="boundaries", study=study.spec.name, slope_tol_deg=study.spec.boundaries.slope_tol_deg,
                slopes_deg=[study.slopes[0], study.slopes[-1]], coarse_step_deg=study.spec.slopes.step_deg,
                nominal_slope_deg=math.degrees(study.base.slope), types=list(BOUNDARY_TYPES),
                sweeps=_without(out, "jacobian_inside"))


def _without(obj, key: str):
    """A copy of nested dicts and lists without the entries ``key`` (the seeds' warm-start
    Jacobians stay in the task records)."""
    if isinstance(obj, dict):
        return {k: _without(v, key) for k, v in obj.items() if k != key}
    if isinstance(obj, list):
        return [_without(v, key) for v in obj]
    return obj


def window_hints(w: dict, rows: Optional[list] = None, solved: Optional[list] = None) -> list[dict]:
    """Seeds from a window ({slope, x, x_slope}: the fixed point x found at x_slope, to be
    turned with the ground to slope): its centre, from the end nearest the middle turned to
    it; the stable gait with multipliers nearest the middle among ``rows`` (the window's
    value's first-pass rows) and ``solved`` (every other row solved there: located ends,
    seeds), at its own slope; and its two ends. The two centre seeds find different windows:
    on the consistent nominal, m_b = 0.094 kg has a window only from the located gait at
    -3.49 deg of m_b = 0.111 (the end's gait turned 1.26 deg to the middle met the ground at
    its first step), and l_bx = 0.0025 m only from the end's gait turned to the middle (the
    coarse gait at -2.5 deg of l_bx = 0.005 scuffs there). With ``rows``, an end where a
    constraint bounds the window is replaced by the stable coarse gait inside the window
    nearest to it: the end's gait sits on the constraint (zero clearance), and continued to
    the next parameter value its first step violates it (seen: the consistent nominal's
    window at c = 0.79 ends in scuffing at -1.063 deg; seeded from there the value c = 0.5
    found no gait, seeded from the coarse gait at -1.5 deg it has a window). A stability end
    and an end at the end of the studied slopes (``slope_range``: no constraint there) keep
    their own gait (replaced, the steep end -5.5 deg of the consistent nominal's window at
    l_bx = 0.04 m became the coarse gait at -2.5 deg, and l_bx = 0.05 m lost its window
    -5.5..-4.02 deg)."""
    ends = [w[e] for e in ("lo", "hi") if w[e].get("x_inside") is not None]
    if not ends:
        return []
    mid = 0.5 * (w["lo"]["bracket"][0] + w["hi"]["bracket"][0])
    lo, hi = sorted((w["lo"]["slope"], w["hi"]["slope"]))

    def inside(rs):
        return [r for r in rs or () if r.get("stable") and r.get("fixed_point") is not None
                and lo < r["slope_deg"] < hi]

    def from_row(r):
        return _hint(r["slope_deg"], r["fixed_point"], r["slope_deg"], r.get("jacobian"))

    near = min(ends, key=lambda e: abs(e["bracket"][0] - mid))
    hints = [_hint(mid, near["x_inside"], near["bracket"][0], near.get("jacobian_inside"))]
    centre = inside(list(rows or ()) + list(solved or ()))
    if centre:
        hints.append(from_row(min(centre, key=lambda r_: abs(r_["slope_deg"] - mid))))
    inner = inside(rows)
    for e in ends:
        h = _hint(e["bracket"][0], e["x_inside"], e["bracket"][0], e.get("jacobian_inside"))
        if inner and e.get("type") not in STABILITY_TYPES + ("slope_range",):
            h = from_row(min(inner, key=lambda r_: abs(r_["slope_deg"] - e["bracket"][0])))
        if h not in hints:
            hints.append(h)
    return hints


def boundaries_summary(doc: dict) -> dict:
    """summary.json of a boundaries study: the stable windows per value [[lo, hi, lo_type,
    hi_type], ...] with slopes to 0.001 deg (located to slope_tol_deg)."""
    return dict(study=doc["study"], method="boundaries", slope_tol_deg=doc["slope_tol_deg"],
                summary=[dict(parameter=s["parameter"], nominal=s["nominal"],
                              values=[dict(value=v, failed=f, windows=window_list(w))
                                      for v, f, w in zip(s["values"], s["failed"], s["windows"])],
                              closings=s.get("closings", []))
                         for s in doc["sweeps"]])
