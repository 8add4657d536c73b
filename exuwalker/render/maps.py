"""Design maps (Fig. 7): the grid study's panels, 2-D maps, the traced boundaries, and
``render_study`` for a results folder (see :mod:`exuwalker.render`)."""
from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
from matplotlib.colors import BoundaryNorm, ListedColormap

from .common import (NOMINAL_COLOR, NOT_COMPUTED_COLOR, STABLE_COLOR, UNCERTAIN_COLOR, UNKNOWN_2D_COLOR,
                     UNKNOWN_COLOR, UNSTABLE_COLOR, _save, plt)
from .panels import _edges, _fmt, _label_panel, _legend_and_title, _log_axis, _panel_grid




def _map_handles(any_uncertain, uncertain_label):
    """Legend patches every Fig. 7 map starts with."""
    from matplotlib.patches import Patch
    handles = [Patch(color=STABLE_COLOR, label="stable gait"), Patch(color=UNSTABLE_COLOR, label="no stable gait")]
    if any_uncertain:
        handles.append(Patch(color=UNCERTAIN_COLOR, label=uncertain_label))
    return handles


def design_maps(panels, out_png, ncols: int = 4, title=None, dpi=150) -> Path:
    """Fig. 7: grid of stability maps, one panel per swept parameter.

    Each panel is a dict: ``name`` (panel title, e.g. "m_a"), ``label`` (x-axis label with
    units), ``values`` (m,) parameter values, ``slopes_deg`` (n,) slopes [deg], ``stable``
    (m, n): 1 (or True) = a stable gait exists for values[i] on slopes_deg[j], 0 = no stable
    gait, 0.5 = a gait whose stability is unknown, 0.75 = uncertain (its leading multiplier within
    its estimated error of 1), NaN = not computed (task failed);
    ``nominal_value``, ``nominal_slope_deg`` and ``log`` (log x axis). Yellow = stable, purple
    = no stable gait, teal = stability unknown, orange = uncertain, grey = not computed (named in the
    legend when present); the nominal design is a blue square with a tag of its value (x-axis
    units). Panels are lettered (a), (b), ..."""
    panels = list(panels)
    for k, P in enumerate(panels):
        shape = np.shape(P["stable"])
        if shape != (len(P["values"]), len(P["slopes_deg"])):
            raise ValueError(f"panel {P.get('name', k)}: stable has shape {shape}, expected "
                             f"({len(P['values'])}, {len(P['slopes_deg'])}) = (values, slopes_deg)")
    n = len(panels)
    fig, axes, ncols, nrows = _panel_grid(n, ncols, 2.8)
    # codes 0 (no stable gait), 0.5 (unknown), 0.75 (uncertain), 1 (stable)
    cmap = ListedColormap([UNSTABLE_COLOR, UNKNOWN_COLOR, UNCERTAIN_COLOR, STABLE_COLOR]).with_extremes(
        bad=NOT_COMPUTED_COLOR)
    norm = BoundaryNorm([-0.5, 0.25, 0.625, 0.875, 1.5], cmap.N)
    codes = [np.asarray(P["stable"], float) for P in panels]
    any_unknown = any(bool(np.any(c == 0.5)) for c in codes)
    any_uncertain = any(bool(np.any(c == 0.75)) for c in codes)
    any_missing = any(bool(np.isnan(c).any()) for c in codes)
    for k, ax in enumerate(axes):
        P = panels[k]
        x = np.asarray(P["values"], float)
        y = np.asarray(P["slopes_deg"], float)
        S = np.asarray(P["stable"], float)
        log = bool(P.get("log", False))
        ix, iy = np.argsort(x), np.argsort(y)
        x, y, S = x[ix], y[iy], S[np.ix_(ix, iy)]
        if len(y) > 1:
            ax.pcolormesh(_edges(x, log), _edges(y), np.ma.masked_invalid(S.T), cmap=cmap, norm=norm,
                          shading="flat", rasterized=True)
        else:                  # one slope per value: points, not a band of made-up width in slope
            col = [NOT_COMPUTED_COLOR if not np.isfinite(c) else cmap(norm(c)) for c in S[:, 0]]
            ax.scatter(x, np.full(len(x), y[0]), c=col, marker="o", s=60, edgecolors="#333333", linewidths=0.5,
                       zorder=3)
            ax.set_ylim(y[0] - 0.5, y[0] + 0.5)
            if len(x) == 1:
                ax.set_xlim(*(_edges(x, log)))
            else:
                ax.margins(x=0.08)
        if log:
            _log_axis(ax.xaxis, x)
        nv, ns = P.get("nominal_value"), P.get("nominal_slope_deg")
        if nv is not None and ns is not None:
            ax.plot([nv], [ns], "s", color=NOMINAL_COLOR, ms=7, mec="white", mew=0.8, zorder=5)
            ax.annotate(_fmt(nv), (nv, ns), xytext=(6, 6), textcoords="offset points", fontsize=8,
                        color="black", zorder=6,
                        bbox=dict(boxstyle="round,pad=0.2", fc="white", ec=NOMINAL_COLOR, lw=0.8))
        _label_panel(ax, k, ncols, P.get("label", P.get("name", "")), P.get("name", ""))
    from matplotlib.patches import Patch
    handles = _map_handles(any_uncertain, "uncertain (|multiplier| within its error of 1)")
    if any_unknown:
        handles.append(Patch(color=UNKNOWN_COLOR, label="stability unknown"))
    if any_missing:
        handles.append(Patch(color=NOT_COMPUTED_COLOR, label="not computed (task failed or missing)"))
    handles.append(plt.Line2D([], [], marker="s", ls="none", color=NOMINAL_COLOR, label="nominal"))
    _legend_and_title(fig, handles, title)
    return _save(fig, out_png, dpi=dpi)


def map_2d(x, y, z, xlabel, ylabel, zlabel, out_png, title=None, xlog=False, ylog=False,
           mark=None, cmap="viridis", dpi=150, unknown=None) -> Path:
    """Colour map of a 2-D sweep: ``z`` (len(x), len(y)) with z[i, j] the value at (x[i],
    y[j]) (same layout as ``stable`` of :func:`design_maps`); NaN = no stable gait, drawn
    light grey and named in the legend. ``unknown`` (same shape, bool): cells whose value is
    not known (task failed, or a gait of unknown stability could change it), drawn hatched
    dark grey and named in the legend. ``mark`` = (x, y) draws the nominal point (blue
    square). Labels should carry units."""
    x = np.asarray(x, float)
    y = np.asarray(y, float)
    Z = np.asarray(z, float)
    if Z.shape != (len(x), len(y)):
        raise ValueError(f"z has shape {Z.shape}, expected (len(x), len(y)) = ({len(x)}, {len(y)})")
    U = np.zeros(Z.shape, bool) if unknown is None else np.asarray(unknown, bool)
    if U.shape != Z.shape:
        raise ValueError(f"unknown has shape {U.shape}, expected {Z.shape}")
    ix, iy = np.argsort(x), np.argsort(y)
    x, y, Z, U = x[ix], y[iy], Z[np.ix_(ix, iy)], U[np.ix_(ix, iy)]
    Z = np.where(U, np.nan, Z)
    fig, ax = plt.subplots(figsize=(6.2, 4.6))
    cm = plt.get_cmap(cmap).with_extremes(bad="#d0d0d0")
    Zm = np.ma.masked_invalid(Z.T)
    if Zm.count():
        im = ax.pcolormesh(_edges(x, xlog), _edges(y, ylog), Zm, cmap=cm, shading="flat",
                           rasterized=True)
        cb = fig.colorbar(im, ax=ax)
        cb.set_label(zlabel)
    else:
        ax.pcolormesh(_edges(x, xlog), _edges(y, ylog), Zm, cmap=cm, shading="flat", vmin=0, vmax=1)
    if xlog:
        _log_axis(ax.xaxis, x)
    if ylog:
        _log_axis(ax.yaxis, y)
    if U.any():
        ax.pcolormesh(_edges(x, xlog), _edges(y, ylog), np.ma.masked_where(~U.T, np.ones(U.T.shape)),
                      cmap=ListedColormap([UNKNOWN_2D_COLOR]), vmin=0, vmax=1, shading="flat", hatch="//",
                      rasterized=True)
    if mark is not None:
        ax.plot([mark[0]], [mark[1]], "s", color=NOMINAL_COLOR, ms=8, mec="white", mew=0.8, label="nominal")
    if np.isnan(Z).any():
        from matplotlib.patches import Patch
        handles = ([Patch(color="#d0d0d0", label="no stable gait")] if (np.isnan(Z) & ~U).any() else [])
        if U.any():
            handles.append(Patch(facecolor=UNKNOWN_2D_COLOR, hatch="//", label="unknown (task failed or "
                                 "stability unknown)"))
        ax.legend(handles=handles
                  + ([plt.Line2D([], [], marker="s", ls="none", color=NOMINAL_COLOR, label="nominal")]
                     if mark is not None else []), fontsize=8, loc="best", framealpha=0.9)
    elif mark is not None:
        ax.legend(fontsize=8, loc="best")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title or zlabel, fontsize=10)
    fig.tight_layout()
    return _save(fig, out_png, dpi=dpi)


#: line style and colour of each boundary type (docs/studies.md, "Boundaries")
BOUNDARY_STYLES = {
    "fold": dict(ls="-", color="#d62728", label="fold (multiplier +1)"),
    "period_doubling": dict(ls="--", color="#e377c2", label="period doubling (multiplier -1)"),
    "neimark_sacker": dict(ls="-.", color="#17becf", label="Neimark-Sacker (complex pair on |z| = 1)"),
    "scuffing": dict(ls=":", color="#ff7f0e", label="scuffing (swing-foot clearance 0)"),
    "knee_collapse": dict(ls=(0, (5, 1, 1, 1, 1, 1)), color="#8c564b", label="knee collapse"),
    "slip": dict(ls=(0, (3, 1)), color="#2ca02c", label="slip (friction need = mu)"),
    "fall": dict(ls=(0, (1, 2)), color="#7f7f7f", label="fall"),
    "branch_end": dict(ls=(0, (2, 2)), color="#9467bd", label="branch ends (no fixed point)"),
    "unknown": dict(ls=(0, (1, 1)), color="#000000", label="unknown"),
}
_OTHER_STYLE = dict(ls=(0, (6, 2)), color="#555555")


def boundary_maps(doc, out_png, ncols: int = 4, title=None, dpi=150) -> Path:
    """Fig. 7 from traced boundaries (a ``method: boundaries`` study's boundaries.json): per
    swept parameter the stable regions (yellow, between the lower and upper boundary curves of
    matched windows; a window seen at one value only is a bar), each boundary curve in the
    line style of its type (:data:`BOUNDARY_STYLES`, legend of the types present; window ends
    at the studied slope range are not boundaries and are drawn as plain region edges), the
    nominal design as a blue square."""
    sweeps = list(doc["sweeps"])
    n = len(sweeps)
    fig, axes, ncols, nrows = _panel_grid(n, ncols, 2.9)
    s_lo, s_hi = sorted(doc["slopes_deg"])
    seen = {}
    any_uncertain = False
    for k, ax in enumerate(axes):
        S = sweeps[k]
        vals = np.asarray(S["values"], float)
        log = bool(S.get("log"))
        ax.set_facecolor(UNSTABLE_COLOR)
        span = (vals.min(), vals.max()) if len(vals) > 1 else (vals[0] * 0.9, vals[0] * 1.1)
        bar = 0.012 * ((math.log(span[1] / span[0])) if log and span[0] > 0 else (span[1] - span[0]) or 1.0)
        def bar_at(v0, lo0, hi0, color, z):
            x0 = v0 * math.exp(-bar) if log else v0 - bar
            x1 = v0 * math.exp(bar) if log else v0 + bar
            ax.fill_between([x0, x1], [lo0] * 2, [hi0] * 2, color=color, lw=0, zorder=z)
        for reg in S["regions"]:
            v = np.asarray(reg["values"], float)
            lo, hi = np.minimum(reg["lo"], reg["hi"]), np.maximum(reg["lo"], reg["hi"])
            unc = reg.get("uncertain") or [False] * len(v)
            if all(unc):
                for v0, a0, b0 in zip(v, lo, hi):
                    bar_at(v0, a0, b0, UNCERTAIN_COLOR, 2)
                any_uncertain = True
                continue
            if len(v) > 1 and reg.get("lo_path") and reg.get("hi_path"):
                # the region between its traced sides (arclength points between the values)
                poly = np.asarray(reg["lo_path"] + reg["hi_path"][::-1], float)
                ax.fill(poly[:, 0], poly[:, 1], color=STABLE_COLOR, lw=0, zorder=1)
            elif len(v) > 1:
                ax.fill_between(v, lo, hi, color=STABLE_COLOR, lw=0, zorder=1)
            else:
                bar_at(v[0], lo[0], hi[0], STABLE_COLOR, 1)
            for v0, a0, b0, u in zip(v, lo, hi, unc):
                if u:
                    bar_at(v0, a0, b0, UNCERTAIN_COLOR, 2)
                    any_uncertain = True
        for c in S["curves"]:
            if c["type"] == "slope_range":
                continue
            st = BOUNDARY_STYLES.get(c["type"], dict(_OTHER_STYLE, label=c["type"].replace("_", " ")))
            seen[c["type"]] = st
            pts = np.asarray(c["points"], float)           # located at the values: markers
            path = np.asarray(c.get("path") or c["points"], float)
            ax.plot(path[:, 0], path[:, 1], ls=st["ls"], color=st["color"], lw=1.6, zorder=3)
            ax.plot(pts[:, 0], pts[:, 1], ls="none", color=st["color"], marker="o", ms=2.5, zorder=3)
        if log:
            ax.set_xscale("log")
            _log_axis(ax.xaxis, vals)
        ax.set_xlim(span)
        ax.set_ylim(s_lo, s_hi)
        nv, ns = S.get("nominal"), doc.get("nominal_slope_deg")
        if nv is not None and ns is not None:
            ax.plot([nv], [ns], "s", color=NOMINAL_COLOR, ms=7, mec="white", mew=0.8, zorder=5)
        _label_panel(ax, k, ncols, S.get("label", S["parameter"]), S.get("symbol", S["parameter"]))
    handles = _map_handles(any_uncertain, "uncertain window (|multiplier| within its error of 1)")
    handles += [plt.Line2D([], [], ls=st["ls"], color=st["color"], lw=1.6, label=st["label"]) for st in seen.values()]
    handles.append(plt.Line2D([], [], marker="s", ls="none", color=NOMINAL_COLOR, label="nominal"))
    _legend_and_title(fig, handles, title, fontsize=8)
    return _save(fig, out_png, dpi=dpi)


# --------------------------------------------------------------------------- study results
def render_study(out, png=None, ncols: int = 4, dpi: int = 110) -> list[Path]:
    """Fig. 7-style grid (design_maps.png) and one PNG per 2-D sweep of a study results folder,
    plus summary.json (stable windows per value); the data come from
    :func:`exuwalker.study.maps.study_maps` (which refuses a folder in use or inconsistent)."""
    from ..io import check_writable_folder, write_json
    from ..walker.params import ModelError
    from ..study.maps import study_maps
    out = Path(out)
    m = study_maps(out)
    if m["missing"]:
        n, n_all = len(m["missing"]), len(m["manifest"]["tasks"])
        print(f"{out}: {n} of {n_all} tasks not computed yet (an interrupted run?), drawn as not computed; "
              f"continue it with exuwalker study {m['manifest'].get('study_file') or 'STUDY'} --out {out} --resume",
              file=sys.stderr, flush=True)
    if m["boundaries"] is not None:
        for folder in {out, Path(png).parent if png else out}:
            check_writable_folder(folder, error=ModelError, what="the figures")
        from ..study.boundary_documents import boundaries_summary
        files = [boundary_maps(m["boundaries"], png or out / "design_maps.png", ncols=ncols,
                               title=f"{m['spec'].name}: slopes with a stable passive gait (traced boundaries, "
                                     f"located to {m['boundaries']['slope_tol_deg']:g} deg)", dpi=dpi)]
        files.append(write_json(out / "summary.json", boundaries_summary(m["boundaries"])))
        return files
    for folder in {out, Path(png).parent if png else out}:
        check_writable_folder(folder, error=ModelError, what="the figures")
    files = []
    if m["panels"]:
        files.append(design_maps(m["panels"], png or out / "design_maps.png", ncols=ncols,
                                 title=f"{m['spec'].name}: slopes with a stable passive gait", dpi=dpi))
    for mp in m["maps"]:
        files.append(map_2d(mp["x"], mp["y"], mp["z"], mp["xlabel"], mp["ylabel"], mp["zlabel"],
                            out / f"{mp['name']}.png", xlog=mp["xlog"], ylog=mp["ylog"], mark=mp["mark"],
                            dpi=dpi, unknown=mp["unknown"]))
    summary = dict(study=m["spec"].name, n_panels=len(m["panels"]), sweeps=m["summary"])
    if m["spec"].robustness is not None and m["panels"]:      # robustness maps (render/robustness.py)
        from .robustness import best_designs, robustness_maps
        measures = [x for x in m["spec"].robustness.measures]
        for meas in measures:
            files.append(robustness_maps(m["panels"], meas, out / f"robustness_{meas}.png", ncols=ncols, dpi=dpi,
                                         title=f"{m['spec'].name}: {meas} at every stable gait\n"
                                               "(star: the most robust design at each slope)"))
        summary["robustness_best"] = {P["name"]: {meas: [dict(slope_deg=sl, value=v, measure=r)
                                                         for sl, v, r in best_designs(P, meas)]
                                                  for meas in measures} for P in m["panels"]}
    for mp in m["maps"] if m["spec"].robustness is not None else []:     # 2-D sweeps
        from .robustness import MEASURE_LABELS
        for meas, Z in mp["robustness"].items():
            label, scale = MEASURE_LABELS[meas]
            files.append(map_2d(mp["x"], mp["y"], Z * scale, mp["xlabel"], mp["ylabel"],
                                f"{label}, most robust slope", out / f"{mp['name']}_{meas}.png",
                                xlog=mp["xlog"], ylog=mp["ylog"], mark=mp["mark"], dpi=dpi))
    files.append(write_json(out / "summary.json", summary))
    return files
