"""Robustness maps of a study (issue 33): for each robustness measure, the Fig. 7 panels
coloured by the measure at every stable gait point, with the design that maximizes it along
each sweep (per slope) marked; the data are :func:`exuwalker.study.maps.study_maps`' panels
(``panel["robustness"]``)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..analysis.robustness.card import SMALLER_IS_BETTER

__all__ = ["robustness_maps", "best_designs", "MEASURE_LABELS"]

#: colour-bar labels (units) of the measures; scale factors to the plotted unit
MEASURE_LABELS = {"d_max": ("step down d_max [mm]", 1e3), "u_max": ("step up u_max [mm]", 1e3),
                  "I_max": ("push I_max [N s]", 1.0), "I_min": ("push I_min [N s]", 1.0),
                  "gsn": ("GSN, step time [s/m]", 1.0), "gsn_step_length": ("GSN, step length [m/m]", 1.0)}

#: measures for which smaller is more robust (the GSN: less sensitivity); I_min: more negative


def best_designs(panel: dict, measure: str) -> list:
    """Per slope of a panel: (slope [deg], the value maximizing the measure's robustness or
    None, the measure there) (for the GSN and I_min: the smallest)."""
    R = np.asarray(panel["robustness"][measure], float)
    out = []
    for k, s in enumerate(panel["slopes_deg"]):
        col = R[:, k]
        if np.all(np.isnan(col)):
            out.append((s, None, None))
            continue
        j = int(np.nanargmin(col) if measure in SMALLER_IS_BETTER else np.nanargmax(col))
        out.append((s, panel["values"][j], float(col[j])))
    return out


def robustness_maps(panels, measure: str, out_png, ncols: int = 4, title=None, dpi=110) -> Path:
    """One figure: the panels coloured by ``measure`` (grey: no stable gait or not computed),
    a white star at the most robust value of each slope, the nominal design a blue square."""
    import matplotlib.pyplot as plt
    from .common import NOMINAL_COLOR, _save
    from .panels import _edges, _label_panel, _log_axis, _panel_grid
    label, scale = MEASURE_LABELS[measure]
    panels = [P for P in panels if "robustness" in P]
    fig, axes, ncols, nrows = _panel_grid(len(panels), ncols, 3.2)
    allv = np.concatenate([np.ravel(P["robustness"][measure]) for P in panels]) * scale
    finite = allv[np.isfinite(allv)]
    vmin, vmax = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
    if vmin == vmax:
        vmin, vmax = vmin - 0.5 * abs(vmin or 1.0), vmax + 0.5 * abs(vmax or 1.0)
    cmap = plt.get_cmap("viridis_r" if measure in SMALLER_IS_BETTER else "viridis").with_extremes(bad="0.85")
    mesh = None
    for k, ax in enumerate(axes):
        P = panels[k]
        x, y = np.asarray(P["values"], float), np.asarray(P["slopes_deg"], float)
        R = np.asarray(P["robustness"][measure], float) * scale
        ix, iy = np.argsort(x), np.argsort(y)
        log = bool(P.get("log", False))
        mesh = ax.pcolormesh(_edges(x[ix], log), _edges(y[iy]), np.ma.masked_invalid(R[np.ix_(ix, iy)].T),
                             cmap=cmap, vmin=vmin, vmax=vmax, shading="flat", rasterized=True)
        if log:
            _log_axis(ax.xaxis, x[ix])
        best = [(v, s) for s, v, _ in best_designs(P, measure) if v is not None]
        if best:
            ax.plot([v for v, _ in best], [s for _, s in best], "*", color="white", mec="black", mew=0.6, ms=9,
                    zorder=6)
        nv, ns = P.get("nominal_value"), P.get("nominal_slope_deg")
        if nv is not None and ns is not None:
            ax.plot([nv], [ns], "s", color=NOMINAL_COLOR, ms=6, mec="white", mew=0.8, zorder=5)
        _label_panel(ax, k, ncols, P.get("label", P.get("name", "")), P.get("name", ""))
    fig.suptitle(title or f"{label}\n(star: the most robust design at each slope)", fontsize=9)
    top = 1.0 - 0.45 / fig.get_figheight()         # room for the two-line title
    fig.tight_layout(rect=(0, 0, 0.88, top))
    if mesh is not None:
        fig.colorbar(mesh, cax=fig.add_axes([0.9, 0.2, 0.015, top - 0.3]), label=label)
    return _save(fig, out_png, dpi=dpi)
