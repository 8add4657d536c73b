"""Map data of a results folder (no drawing): the stability arrays of the 1-D panels, the
2-D maps, the stable slope windows per value, and the rows of all tasks.

Codes of a panel cell (:data:`STABLE`, :data:`UNCERTAIN`, :data:`UNKNOWN`, :data:`NO_STABLE_GAIT`,
NaN): a stable gait exists; a gait exists whose leading multiplier lies within its estimated
error of the unit circle; a gait converged but its stability is unknown; no stable gait was
found; the task failed or has not been computed."""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from ..io import parse_yaml
from ..walker.params import ModelError, model_from_dict
from .schema import axis_values
from .store import ResultsStore
from ..walker.names import LABELS, SYMBOLS as _SYMBOLS
from .tasks import axis_info, canonical_name, study_from_text

__all__ = ["load_results", "task_rows", "windows", "study_maps", "LABELS", "STABLE", "UNCERTAIN",
           "UNKNOWN", "NO_STABLE_GAIT"]

STABLE, UNCERTAIN, UNKNOWN, NO_STABLE_GAIT = 1.0, 0.75, 0.5, 0.0

def load_results(out) -> dict:
    """Manifest and finished task records of a results folder: dict(manifest, tasks={id: record}).
    Refuses (one line) a folder in use by a running study, an unreadable manifest, and task
    files that are incomplete or do not belong to the manifest's study."""
    store = ResultsStore(out)
    if not store.manifest_path.exists():
        raise ModelError(f"{out}: not a study results folder (no manifest.json)")
    store.check_unlocked()
    manifest = store.read_manifest(hint="")
    digest = manifest.get("study_digest")            # None: a folder from before digests
    n_slopes = len(manifest.get("slopes_deg") or [])
    scan = store.scan(manifest["tasks"], digest, n_slopes)
    bad = {**scan.foreign, **{f"{k}.json": v for k, v in scan.invalid.items()}}
    if bad:
        name, why = sorted(bad.items())[0]
        more = f" (and {len(bad) - 1} more)" if len(bad) > 1 else ""
        raise ModelError(f"{store.tasks_dir / name}: {why}{more}; recompute with exuwalker study --resume "
                         "or use another folder")
    return dict(manifest=manifest, tasks={tid: scan.done[tid] for tid in manifest["tasks"] if tid in scan.done})


def task_rows(res: dict) -> list[dict]:
    """All rows of a results dict (load_results) in study task order."""
    rows = []
    for tid in res["manifest"]["tasks"]:
        t = res["tasks"].get(tid)
        if t is not None:
            rows.extend(t["rows"])
    return rows


def windows(slopes, stable):
    """Stable slope windows [(lo, hi), ...] [deg] of one parameter value (stable: bools)."""
    out, cur = [], None
    for j in np.argsort(slopes):
        if stable[j]:
            cur = [slopes[j], slopes[j]] if cur is None else [cur[0], slopes[j]]
        elif cur is not None:
            out.append(tuple(cur))
            cur = None
    if cur is not None:
        out.append(tuple(cur))
    return out


def _code(row) -> float:
    if row.get("stable") is True:
        return STABLE
    if row.get("stability") == "uncertain":
        return UNCERTAIN
    if row.get("stable") is None and row.get("converged"):
        return UNKNOWN
    return NO_STABLE_GAIT


def stability_codes(record, n_slopes: int) -> np.ndarray:
    """Panel codes of one task record (NaN: task failed or missing)."""
    if record is None or record["status"] != "ok":
        return np.full(n_slopes, np.nan)
    return np.array([_code(r) for r in record["rows"]])


def _z_2d(slopes, codes, color, step):
    """(value, unknown) of a 2-D map cell: the smallest |slope| with a stable gait or the
    width of the stable set; unknown if the task failed or a point of unknown stability could
    change the value."""
    if np.isnan(codes).all():
        return np.nan, True
    st = [s for s, c in zip(slopes, codes) if c == STABLE]
    unk = [s for s, c in zip(slopes, codes) if c == UNKNOWN]
    if color == "min_stable_slope":
        z = min(st, key=abs) if st else np.nan
        return z, any(abs(s) < abs(z) for s in unk) if st else bool(unk)
    return (len(st) * step if st else np.nan), bool(unk)


def _z_located(windows, color) -> float:
    """A 2-D map cell from located windows (method: boundaries): the window end nearest level
    ground, or the total width of the windows [deg]; NaN without a window."""
    if not windows:
        return np.nan
    ends = [(w["lo"]["slope"], w["hi"]["slope"]) for w in windows]
    if color == "min_stable_slope":
        return min((e for pair in ends for e in pair), key=abs)
    return float(sum(abs(b - a) for a, b in ends))


def robustness_arrays(recs, n_slopes: int, measures) -> dict:
    """{measure: (values, slopes) array} of the robustness measures of a sweep's task records
    (NaN where not computed: no stable gait, a failed or missing task, an unknown edge)."""
    from .robustness import ROBUSTNESS_COLUMNS, robustness_values
    out = {m: np.full((len(recs), n_slopes), np.nan) for m in measures}
    for j, rec in enumerate(recs):
        if rec is None or rec["status"] != "ok":
            continue
        for k, row in enumerate(rec["rows"][:n_slopes]):
            if row.get("robustness"):
                vals = dict(zip(ROBUSTNESS_COLUMNS, robustness_values(row)))
                for m in measures:
                    if vals.get(m) is not None:
                        out[m][j, k] = vals[m]
    return out


def _best_over_slopes(a, measure):
    """Per row of a (cells, slopes) array of a robustness measure: its most robust value over
    the slopes (the smallest for the GSN and I_min, else the largest; NaN where none)."""
    from ..analysis.robustness.card import SMALLER_IS_BETTER
    a = np.asarray(a, float)
    out = np.full(a.shape[0], np.nan)
    have = ~np.all(np.isnan(a), axis=1)
    if np.any(have):
        out[have] = (np.nanmin if measure in SMALLER_IS_BETTER else np.nanmax)(a[have], axis=1)
    return out


def study_maps(out) -> dict:
    """Panels (for render.design_maps), 2-D maps (for render.map_2d) and a summary (stable
    windows per value: ``failed`` the task failed, ``missing`` it has not been computed) of a
    results folder; ``missing`` lists the task ids not computed (an interrupted run)."""
    out = Path(out)
    res = load_results(out)
    spec = study_from_text((out / "study.yaml").read_text(), str(out / "study.yaml"))
    base = model_from_dict(parse_yaml((out / "model.yaml").read_text(), out / "model.yaml", ModelError))
    slopes = res["manifest"]["slopes_deg"]
    s0 = math.degrees(base.slope)
    step = spec.slopes.step_deg
    by_pos = {(t["task"]["kind"], t["task"]["index"], tuple(t["task"]["pos"])): t for t in res["tasks"].values()}
    panels, summary = [], []
    for i, a in enumerate(spec.sweeps):
        vals = axis_values(a)
        recs = [by_pos.get(("sweep", i, (j,))) for j in range(len(vals))]
        S = np.array([stability_codes(r, len(slopes)) for r in recs])
        name = canonical_name(a.parameter)
        info = axis_info(a, vals, base)
        panels.append(dict(name=_SYMBOLS.get(name, a.parameter), label=a.label or LABELS.get(name, a.parameter),
                           values=vals, slopes_deg=slopes, stable=S, nominal_value=info["nominal"],
                           nominal_slope_deg=s0, log=info["log"]))
        if spec.robustness is not None:         # the measures over (value, slope), NaN where none
            panels[-1]["robustness"] = robustness_arrays(recs, len(slopes), spec.robustness.measures)
        summary.append(dict(parameter=a.parameter, nominal=info["nominal"],
                            values=[dict(value=v, windows=windows(slopes, S[j] == STABLE),
                                         unknown_slopes=[s for s, c in zip(slopes, S[j]) if c == UNKNOWN],
                                         failed=recs[j] is not None and recs[j]["status"] != "ok",
                                         missing=recs[j] is None) for j, v in enumerate(vals)]))
    maps = []
    for i, g in enumerate(spec.grid2d):
        xs, ys = axis_values(g.x), axis_values(g.y)
        Z = np.full((len(xs), len(ys)), np.nan)
        U = np.zeros((len(xs), len(ys)), bool)
        for j in range(len(xs)):
            for k in range(len(ys)):
                rec = by_pos.get(("grid2d", i, (j, k)))
                codes = stability_codes(rec, len(slopes))
                Z[j, k], U[j, k] = _z_2d(slopes, codes, g.color, step)
                if rec is not None and rec["status"] == "ok" and "windows" in rec:
                    Z[j, k] = _z_located(rec["windows"], g.color)      # method: boundaries
        xi, yi = axis_info(g.x, xs, base), axis_info(g.y, ys, base)
        maps.append(dict(x=xs, y=ys, z=Z, unknown=U,
                         xlabel=g.x.label or LABELS.get(canonical_name(g.x.parameter), g.x.parameter),
                         ylabel=g.y.label or LABELS.get(canonical_name(g.y.parameter), g.y.parameter),
                         zlabel=("smallest |slope| with a stable gait: slope [deg]" if g.color == "min_stable_slope"
                                 else "stable slope window width [deg]"),
                         xlog=xi["log"], ylog=yi["log"], mark=(xi["nominal"], yi["nominal"]),
                         name=f"map2d_{i:02d}_{g.x.parameter.replace('.', '_')}_{g.y.parameter.replace('.', '_')}"))
        if spec.robustness is not None:         # the most robust slope's measure per cell
            recs = [by_pos.get(("grid2d", i, (j, k))) for j in range(len(xs)) for k in range(len(ys))]
            R = robustness_arrays(recs, len(slopes), spec.robustness.measures)
            maps[-1]["robustness"] = {m: _best_over_slopes(a, m).reshape(len(xs), len(ys)) for m, a in R.items()}
    bnd = None
    if spec.method == "boundaries":
        f = out / "boundaries.json"
        if not f.exists():
            raise ModelError(f"{out}: a boundaries study without boundaries.json (the run did not finish); "
                             "continue it with exuwalker study --resume")
        try:
            bnd = json.loads(f.read_text())
        except ValueError as err:
            raise ModelError(f"{f}: unreadable ({err}); recompute with exuwalker study --resume") from None
    missing = [tid for tid in res["manifest"]["tasks"] if tid not in res["tasks"]]
    return dict(panels=panels, maps=maps, summary=summary, manifest=res["manifest"], spec=spec, boundaries=bnd,
                missing=missing)

