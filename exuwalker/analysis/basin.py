"""Basin-of-attraction slice of a gait (Schwab & Wisse 2001 [1]_).

A grid over two section coordinates (names of :data:`~exuwalker.walker.params.STATE_NAMES`)
through the fixed point ``x*``, the other coordinates held at the values of ``x*``. From each
cell's state the walker walks undisturbed until a step fails (outcome ``"fail"`` with the
failure code of the step map, e.g. ``fall``), until the section state is within ``tol``
(infinity norm) of ``x*`` (``"converged"``), or for ``max_steps`` steps (``"undecided"``:
neither, reported as such); the steps taken are kept per cell. Cells run through a
``map``-like callable (e.g. a process pool's ``map``), in chunks of one grid row each; the step
map must then be picklable (the reference walkers are) or be a :class:`FactoryStepMap` that
builds it in the worker.

References
----------
.. [1] A. L. Schwab, M. Wisse (2001), *Basin of attraction of the simplest walking model*.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Optional, Tuple

import numpy as np

from ..walker.params import ModelError, STATE_NAMES

__all__ = ["BasinOptions", "BasinResult", "basin_slice", "basin_figure", "FactoryStepMap", "OUTCOMES", "save_basin_figure"]

#: per-cell outcomes
OUTCOMES = ("converged", "fail", "undecided")


class FactoryStepMap:
    """A picklable step map from a picklable recipe ``make_map``.

    Calls are forwarded to the step map ``make_map()`` returns.

    Parameters
    ----------
    make_map : callable
        ``make_map()`` returns the step map, e.g.
        :class:`~exuwalker.analysis.robustness.MapFactory`, which builds it once per process.
    """

    def __init__(self, make_map: Callable):
        self.make_map = make_map

    def __call__(self, x, record: bool = False, **kw):
        return self.make_map()(x, record=record, **kw)


@dataclass(frozen=True)
class BasinOptions:
    """Options of a basin slice.

    A frozen dataclass; its values are checked on construction.

    Attributes
    ----------
    coords : tuple of str
        Two different section coordinates (names of
        :data:`~exuwalker.walker.params.STATE_NAMES`).
    ranges : tuple of tuple of float
        ``(lo, hi)`` for each, offsets from the fixed point's value [rad, rad/s] (finite,
        lo <= hi).
    resolution : tuple of int
        Cells per coordinate (integers >= 1; a single cell sits at the range's middle).
    tol : float
        A cell converges when its section state comes within ``tol`` of ``x*`` (infinity
        norm [rad, rad/s]; > 0) ...
    max_steps : int
        ... in at most ``max_steps`` steps (an integer >= 1); else it is undecided.

    Raises
    ------
    ModelError
        A bad field, in one line naming the field and the value.
    """
    coords: Tuple[str, str] = ("theta1_dot", "theta2_dot")
    ranges: Tuple[Tuple[float, float], Tuple[float, float]] = ((-0.3, 0.3), (-0.3, 0.3))
    resolution: Tuple[int, int] = (41, 41)
    tol: float = 1e-4
    max_steps: int = 50

    def __post_init__(self):
        if len(self.coords) != 2:
            raise ModelError(f"basin: exactly two coordinates are needed, got {len(self.coords)}")
        for c in self.coords:
            if c not in STATE_NAMES:
                raise ModelError(f"basin: unknown section coordinate {c!r} (one of {', '.join(STATE_NAMES)})")
        if self.coords[0] == self.coords[1]:
            raise ModelError(f"basin: the two coordinates must differ, got {self.coords[0]} twice")
        if len(self.ranges) != 2 or any(len(r) != 2 for r in self.ranges):
            raise ModelError(f"basin: ranges must be two (lo, hi) pairs, got {self.ranges!r}")
        for c, (lo, hi) in zip(self.coords, self.ranges):
            if not (math.isfinite(lo) and math.isfinite(hi)) or lo > hi:
                raise ModelError(f"basin: range of {c} must be finite with lo <= hi, got ({lo}, {hi})")
        if len(self.resolution) != 2:
            raise ModelError(f"basin: resolution must be two cell counts, got {self.resolution!r}")
        for c, n in zip(self.coords, self.resolution):
            if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
                raise ModelError(f"basin: resolution of {c} must be an integer >= 1 (a grid of 0 cells "
                                 f"walks nothing), got {n!r}")
        if not (self.tol > 0 and math.isfinite(self.tol)):
            raise ModelError(f"basin: tol must be > 0, got {self.tol!r}")
        if isinstance(self.max_steps, bool) or not isinstance(self.max_steps, (int, np.integer)) or self.max_steps < 1:
            raise ModelError(f"basin: max_steps must be an integer >= 1, got {self.max_steps!r}")

    def axes(self, x_star) -> list:
        """The cell values of both coordinates.

        Parameters
        ----------
        x_star : array_like
            The fixed point (eq. 6 [rad, rad/s]).

        Returns
        -------
        list of numpy.ndarray
            The values of both coordinates [rad, rad/s] (absolute, ``x*`` added).
        """
        out = []
        for c, (lo, hi), n in zip(self.coords, self.ranges, self.resolution):
            v = np.linspace(lo, hi, n) if n > 1 else np.array([0.5 * (lo + hi)])
            out.append(x_star[STATE_NAMES.index(c)] + v)
        return out


@dataclass
class BasinResult:
    """A basin slice.

    Attributes
    ----------
    options : BasinOptions
        The slice's options.
    x_star : numpy.ndarray
        The fixed point (eq. 6 [rad, rad/s]).
    axes : list of numpy.ndarray
        The two coordinates' values, absolute [rad, rad/s].
    outcome : numpy.ndarray
        (n0, n1) strings of :data:`OUTCOMES`.
    failure : numpy.ndarray
        (n0, n1) failure codes or "".
    steps : numpy.ndarray
        (n0, n1) steps taken (to the failing step, to convergence, or max_steps).
    wall_s : float or None
        Wall time [s].
    info : dict
        Further entries, written by :meth:`to_dict`.
    """
    options: BasinOptions
    x_star: np.ndarray
    axes: list
    outcome: np.ndarray
    failure: np.ndarray
    steps: np.ndarray
    wall_s: Optional[float] = None
    info: dict = field(default_factory=dict)

    @property
    def converged_fraction(self) -> float:
        """The fraction of the cells that converged."""
        return float(np.mean(self.outcome == "converged"))

    def counts(self) -> dict:
        """Cells per outcome.

        Returns
        -------
        dict
            The count of each of :data:`OUTCOMES`, and ``fail:CODE`` per failure code.
        """
        out = {o: int(np.sum(self.outcome == o)) for o in OUTCOMES}
        for code in sorted(set(self.failure[self.outcome == "fail"].tolist())):
            out[f"fail:{code}"] = int(np.sum(self.failure == code))
        return out

    def to_dict(self) -> dict:
        """The slice as plain values.

        Returns
        -------
        dict
            Keys coords, ranges, resolution, tol, max_steps, x_star, axes, converged_fraction,
            counts, outcome, failure, steps, wall_s [s] and the entries of ``info``.
        """
        o = self.options
        return {"coords": list(o.coords), "ranges": [list(r) for r in o.ranges], "resolution": list(o.resolution),
                "tol": o.tol, "max_steps": o.max_steps, "x_star": self.x_star.tolist(),
                "axes": [a.tolist() for a in self.axes], "converged_fraction": self.converged_fraction,
                "counts": self.counts(), "outcome": self.outcome.tolist(), "failure": self.failure.tolist(),
                "steps": self.steps.tolist(), "wall_s": self.wall_s, **self.info}


def _walk_cell(P, x, x_star, tol, max_steps):
    """(outcome, failure code, steps) of an undisturbed walk from x."""
    for k in range(1, max_steps + 1):
        r = P(x, record=False)
        if not r.ok:
            return "fail", r.failure or "unknown", k
        x = r.x_end
        if np.max(np.abs(x - x_star)) <= tol:
            return "converged", "", k
    return "undecided", "", max_steps


def _row(task):
    P, states, x_star, tol, max_steps = task
    return [_walk_cell(P, x, x_star, tol, max_steps) for x in states]


def basin_slice(P, x_star, options: BasinOptions = BasinOptions(), map: Callable = map) -> BasinResult:
    """The basin slice of the step map ``P`` around its fixed point ``x_star``.

    Each cell walks undisturbed from its state (module description); rows of cells run
    through ``map``.

    Parameters
    ----------
    P : callable
        The step map, ``P(x, record=False) -> StepResult``; picklable (or a
        :class:`FactoryStepMap`) where ``map`` runs in other processes.
    x_star : array_like
        The fixed point (eq. 6 [rad, rad/s]).
    options : BasinOptions, optional
        The grid and the walks' rule.
    map : callable, optional
        ``map(fn, tasks)``, ordered like the builtin map (e.g. a process pool's).

    Returns
    -------
    BasinResult
        The cells' outcomes, failure codes and steps, with the wall time.
    """
    import time
    t0 = time.perf_counter()
    x_star = np.asarray(x_star, float)
    o = options
    a0, a1 = o.axes(x_star)
    i0, i1 = (STATE_NAMES.index(c) for c in o.coords)
    tasks = []
    for v0 in a0:
        states = []
        for v1 in a1:
            x = x_star.copy()
            x[i0], x[i1] = v0, v1
            states.append(x)
        tasks.append((P, states, x_star, o.tol, o.max_steps))
    rows = list(map(_row, tasks))
    outcome = np.array([[c[0] for c in r] for r in rows], dtype=object).astype(str)
    failure = np.array([[c[1] for c in r] for r in rows], dtype=object).astype(str)
    steps = np.array([[c[2] for c in r] for r in rows], int)
    return BasinResult(o, x_star, [a0, a1], outcome, failure, steps, wall_s=time.perf_counter() - t0)


def basin_figure(result: BasinResult, title: Optional[str] = None, degrees: bool = True):
    """Schwab & Wisse style figure of a basin slice.

    Converged cells coloured by the steps to convergence, failed cells by failure code (grey
    shades), undecided cells hatched, the fixed point marked.

    Parameters
    ----------
    result : BasinResult
        The slice.
    title : str, optional
        The title (default: the fraction of the cells that converge).
    degrees : bool, optional
        Angles in degrees [deg] (else [rad]); rates always in [rad/s].

    Returns
    -------
    matplotlib.figure.Figure
        The figure (Agg; save it with ``fig.savefig`` or :func:`save_basin_figure`).
    """
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch
    o = result.options
    scale = [math.degrees(1.0) if degrees and not c.endswith("_dot") else 1.0 for c in o.coords]
    unit = [("deg" if degrees else "rad") if not c.endswith("_dot") else "rad/s" for c in o.coords]
    ax0, ax1 = (a * s for a, s in zip(result.axes, scale))

    def edges(v):
        if len(v) == 1:
            return np.array([v[0] - 0.5, v[0] + 0.5])
        m = 0.5 * (v[1:] + v[:-1])
        return np.concatenate([[2 * v[0] - m[0]], m, [2 * v[-1] - m[-1]]])

    fig, ax = plt.subplots(figsize=(6.4, 5.0))
    conv = np.where(result.outcome == "converged", result.steps, np.nan).astype(float)
    X, Y = edges(ax0), edges(ax1)
    handles = []
    codes = sorted(set(result.failure[result.outcome == "fail"].tolist()))
    if codes:
        greys = ["#4d4d4d", "#8c8c8c", "#b3b3b3", "#d9d9d9", "#262626", "#666666"]
        F = np.full(result.outcome.shape, np.nan)
        for k, c in enumerate(codes):
            F[(result.outcome == "fail") & (result.failure == c)] = k
            handles.append(Patch(color=greys[k % len(greys)], label=f"fails: {c}"))
        ax.pcolormesh(X, Y, np.ma.masked_invalid(F.T), cmap=ListedColormap([greys[k % len(greys)] for k in range(len(codes))]),
                      vmin=-0.5, vmax=len(codes) - 0.5, shading="flat", rasterized=True)
    if np.isfinite(conv).any():
        im = ax.pcolormesh(X, Y, np.ma.masked_invalid(conv.T), cmap="viridis_r", shading="flat", rasterized=True)
        fig.colorbar(im, ax=ax).set_label(f"steps to converge (within {o.tol:g})")
    und = result.outcome == "undecided"
    if und.any():
        ax.pcolormesh(X, Y, np.ma.masked_where(~und.T, np.ones(und.T.shape)), cmap=ListedColormap(["#f4a261"]),
                      vmin=0, vmax=1, shading="flat", hatch="//", rasterized=True)
        handles.append(Patch(facecolor="#f4a261", hatch="//", label=f"undecided after {o.max_steps} steps"))
    i0, i1 = (STATE_NAMES.index(c) for c in o.coords)
    ax.plot([result.x_star[i0] * scale[0]], [result.x_star[i1] * scale[1]], "*", color="#d62728", ms=12,
            mec="white", label="fixed point")
    ax.legend(handles=handles + [plt.Line2D([], [], marker="*", ls="none", color="#d62728", label="fixed point")],
              fontsize=8, loc="best", framealpha=0.9)
    ax.set_xlabel(f"{o.coords[0]} [{unit[0]}]")
    ax.set_ylabel(f"{o.coords[1]} [{unit[1]}]")
    ax.set_title(title or f"basin slice: {100 * result.converged_fraction:.1f} % of "
                 f"{result.outcome.size} cells converge", fontsize=10)
    fig.tight_layout()
    return fig


def save_basin_figure(result: BasinResult, out_png, **kw):
    """:func:`basin_figure` written atomically to ``out_png``.

    Parameters
    ----------
    result : BasinResult
        The slice.
    out_png : str or os.PathLike
        The PNG file (150 dpi); its folder is created.
    **kw
        ``title``, ``degrees`` of :func:`basin_figure`.

    Returns
    -------
    pathlib.Path
        The path written.
    """
    from ..render import _save
    return _save(basin_figure(result, **kw), out_png, dpi=150)
