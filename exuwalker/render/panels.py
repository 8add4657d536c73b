"""Panel helpers of the design maps (shared by :mod:`.maps` and :mod:`.robustness`): cell edges
of a parameter axis, log axes, a grid of panels, the panel labels (a), (b), ... and the legend
with the title kept inside the figure."""
from __future__ import annotations

import math

import numpy as np

from .common import plt

# --------------------------------------------------------------------------- Fig. 7
def _edges(v, log=False):
    """Cell edges around sample values v (sorted), midpoints in linear or log space."""
    v = np.asarray(v, float)
    if len(v) == 1:
        return np.array([v[0] / 1.1, v[0] * 1.1]) if log else np.array([v[0] - 0.5, v[0] + 0.5])
    u = np.log(v) if log else v
    e = np.r_[u[0] - 0.5 * (u[1] - u[0]), 0.5 * (u[1:] + u[:-1]), u[-1] + 0.5 * (u[-1] - u[-2])]
    return np.exp(e) if log else e


def _log_axis(axis, v):
    """Log scale with readable plain-number ticks at 1, 2, 5 x 10^k (minor labels off)."""
    from matplotlib import ticker
    axis.axes.set_xscale("log") if axis is axis.axes.xaxis else axis.axes.set_yscale("log")
    v = np.asarray(v, float)
    decades = math.log10(v.max() / v.min()) if v.min() > 0 else 3
    subs = (1.0,) if decades > 3.5 else (1.0, 2.0, 5.0) if decades > 0.7 else (1.0, 1.5, 2.0, 3.0, 5.0, 7.0)
    axis.set_major_locator(ticker.LogLocator(base=10, subs=subs))
    axis.set_major_formatter(ticker.FuncFormatter(lambda t, _: f"{t:g}"))
    axis.set_minor_formatter(ticker.NullFormatter())


_SYMBOL = __import__("re").compile(r"^([A-Za-z]+)_([A-Za-z0-9]+)(?=\s|$)")


def _math(text):
    """Render a leading paper symbol with a subscript (``I_a [kg m²]``) as mathtext."""
    if not text or "$" in text:
        return text
    return _SYMBOL.sub(lambda m: f"${m.group(1)}_{{{m.group(2)}}}$", text)


def _fmt(v):
    return f"{v:.4g}"


def _panel_grid(n, ncols, height):
    """(fig, visible axes, ncols, nrows) of a grid of n panels, the unused axes hidden."""
    ncols = max(1, min(int(ncols), n)) if n else 1
    nrows = max(1, math.ceil(n / ncols))
    fig, axes = plt.subplots(nrows, ncols, figsize=(max(4.8, 3.3 * ncols), height * nrows), squeeze=False)
    for ax in list(axes.flat)[n:]:
        ax.set_visible(False)
    return fig, list(axes.flat)[:n], ncols, nrows


def _legend_and_title(fig, handles, title, fontsize=9):
    """The figure's legend below the panels in as many rows as its width needs and the title
    wrapped to the width, the figure made taller by both (the panels keep their height):
    nothing is clipped at any figure size."""
    import textwrap
    w, h = fig.get_figwidth(), fig.get_figheight()
    ncol = max(1, min(len(handles), int(w / 2.3)))
    rows = math.ceil(len(handles) / ncol)
    legend_h = 0.21 * rows + 0.15
    lines = textwrap.wrap(title, width=max(30, int(w * 10))) if title else []
    title_h = 0.24 * len(lines) + 0.1 if lines else 0.0
    fig.set_figheight(h + legend_h + title_h)
    H = fig.get_figheight()
    fig.legend(handles=handles, loc="lower center", ncol=ncol, fontsize=fontsize, frameon=False)
    if lines:
        fig.suptitle("\n".join(lines), fontsize=11)
    fig.tight_layout(rect=(0, legend_h / H, 1, 1.0 - title_h / H))


def _label_panel(ax, k, ncols, xlabel, name):
    """Axis labels and the lettered title of panel k of a Fig. 7 grid."""
    ax.set_xlabel(_math(xlabel), fontsize=9)
    if k % ncols == 0:
        ax.set_ylabel(r"slope $\alpha$ [deg]", fontsize=9)
    ax.set_title(f"({chr(ord('a') + k)}) {_math(name)}", fontsize=10)
    ax.tick_params(labelsize=8)
