"""Figures of the public API: :func:`plot_frames` (paper Fig. 3), :func:`plot_phase_planes`
(Fig. 4), :func:`animate` and :func:`plot_design_maps` (Fig. 7). Each returns the matplotlib
Figure and, given ``out``, also writes it there (atomically; the file type from the
extension: .png, .pdf, .svg; .gif for the animation).

The gait figures take a gait (:func:`~exuwalker.api.gaits.find_gait`) or a walk
(:func:`~exuwalker.api.gaits.simulate`); the design maps take a results folder or
:class:`~exuwalker.api.studies.StudyResults`.
"""
from __future__ import annotations

from pathlib import Path
from typing import Optional, Union

import numpy as np

from ..walker.params import ModelError

__all__ = ["plot_frames", "plot_phase_planes", "animate", "plot_design_maps", "OFF_ORBIT"]

#: the Fig. 4 start: theta1_dot this much (relative) off the fixed point
OFF_ORBIT = 0.05


def _gait_of(gait):
    """(model, fixed point, step map) of a converged gait; one line if it is not one."""
    p = getattr(gait, "model", None)
    if p is None or not hasattr(gait, "converged"):
        raise ModelError(f"expected a gait from find_gait, got {type(gait).__name__}")
    if not gait.converged:
        raise ModelError(f"no gait to draw ({gait.reason or gait.stability})")
    from ..exudyn import make_step_map
    return p, np.asarray(gait.fixed_point, float), make_step_map(p)


def _walk_of(obj, steps: int):
    """(model, Walk of ``steps`` steps): a walk as given, or ``steps`` steps from a gait's
    fixed point."""
    if hasattr(obj, "trajectory") and hasattr(obj, "events") and hasattr(obj, "model"):
        if obj.trajectory is None:
            raise ModelError("the walk has no trajectory (simulate(..., record=True) records one)")
        return obj.model, obj
    from ..hybrid.stepmap import walk
    p, x, P = _gait_of(obj)
    return p, walk(P, x, steps, record=True)


def plot_frames(gait, out: Union[str, Path, None] = None, *, n_frames: int = 8, spread: Optional[float] = None,
                title: Optional[str] = None):
    """Fig. 3: stick figures of one walking step, frames spaced along the slope.

    Parameters
    ----------
    gait : GaitResult or Walk
        A converged gait (one step from its fixed point is drawn) or a walk (all of it).
    out : str or pathlib.Path, optional
        Also write the figure there (.png, .pdf, .svg).
    n_frames : int, default 8
        Frames, equally spaced in time (first and last sample included).
    spread : float, optional
        Extra offset [m] between frames along the slope (default 0.75 leg lengths; 0 draws
        them where they are).
    title : str, optional
        Figure title (default: the step's duration and the slope).

    Returns
    -------
    matplotlib.figure.Figure
    """
    from .. import render
    p, w = _walk_of(gait, 1)
    fig = render.gait_frames(p, w.trajectory, None, n_frames=n_frames, spread=spread, title=title)
    return _written(fig, out, bbox_inches="tight", pad_inches=0.08)


def plot_phase_planes(gait, out: Union[str, Path, None] = None, *, steps: int = 10, off_orbit: float = OFF_ORBIT,
                      degrees: bool = True, title: Optional[str] = None):
    """Fig. 4: phase planes of leg 1 (thigh and knee), converging onto the gait.

    The walk starts ``off_orbit`` (relative, in theta1_dot) off the fixed point and is drawn
    dashed for ``steps`` steps; the converged cycle (two steps from the fixed point, one per
    leg's stance and swing) is drawn once, solid, with its events marked.

    Parameters
    ----------
    gait : GaitResult
        A converged gait.
    out : str or pathlib.Path, optional
        Also write the figure there (.png, .pdf, .svg).
    steps : int, default 10
        Steps of the walk from the off-orbit start.
    off_orbit : float, default 0.05
        Relative change of theta1_dot at the start (0.05: 5 % faster stance leg).
    degrees : bool, default True
        Angles in deg and deg/s (else rad, rad/s).
    title : str, optional
        Figure title.

    Returns
    -------
    matplotlib.figure.Figure
    """
    from .. import render
    from ..hybrid.stepmap import walk
    p, x, P = _gait_of(gait)
    start = x.copy()
    start[4] *= 1.0 + off_orbit
    transient = walk(P, start, steps, record=True)
    cycle = walk(P, x, 2, record=True)
    fig = render.phase_planes(p, transient.trajectory, cycle.events, None, degrees=degrees, title=title,
                              orbit=cycle.trajectory, off_orbit=off_orbit)
    return _written(fig, out)


def animate(gait, out: Union[str, Path, None] = None, *, steps: int = 2, fps: int = 25, speed: float = 1.0):
    """An animation of the walker (camera following the hip).

    Parameters
    ----------
    gait : GaitResult or Walk
        A converged gait (``steps`` steps from its fixed point) or a walk.
    out : str or pathlib.Path, optional
        Write the animation there (.gif).
    steps : int, default 2
        Steps animated from a gait's fixed point.
    fps : int, default 25
        Frames per second.
    speed : float, default 1.0
        Simulated seconds per real second.

    Returns
    -------
    matplotlib.figure.Figure
        The animation's figure; its ``animation`` attribute is the
        ``matplotlib.animation.FuncAnimation`` (e.g. ``fig.animation.to_jshtml()``).
    """
    from .. import render
    p, w = _walk_of(gait, steps)
    fig = render.animation(p, w.trajectory, None, fps=fps, speed=speed)
    return _written(fig, out, fps=fps)


def plot_design_maps(results, out: Union[str, Path, None] = None, *, map2d: Optional[int] = None,
                     ncols: int = 4):
    """Fig. 7: the slopes with a stable passive gait, one panel per swept parameter.

    Parameters
    ----------
    results : str, pathlib.Path or StudyResults
        A study's results folder, or its results loaded by
        :func:`~exuwalker.api.studies.load_results`.
    out : str or pathlib.Path, optional
        Also write the figure there (.png, .pdf, .svg).
    map2d : int, optional
        Draw the study's 2-D map of this index (``grid2d``) instead of the 1-D panels.
    ncols : int, default 4
        Panels per row.

    Returns
    -------
    matplotlib.figure.Figure
    """
    from .. import render
    from ..study.maps import study_maps
    folder = Path(getattr(results, "folder", results))
    m = study_maps(folder)
    if map2d is None and m["boundaries"] is not None:
        return _written(render.boundary_maps(
            m["boundaries"], None, ncols=ncols, title=f"{m['spec'].name}: slopes with a stable passive gait "
                                                      f"(traced boundaries, located to "
                                                      f"{m['boundaries']['slope_tol_deg']:g} deg)"), out)
    if map2d is None and m["panels"]:
        return _written(render.design_maps(m["panels"], None, ncols=ncols,
                                           title=f"{m['spec'].name}: slopes with a stable passive gait"), out)
    if not m["maps"]:
        raise ModelError(f"{folder}: the study has no {'2-D map' if map2d is not None else 'map'} to draw")
    i = map2d or 0
    if not 0 <= i < len(m["maps"]):
        raise ModelError(f"map2d must be between 0 and {len(m['maps']) - 1}, got {map2d}")
    mp = m["maps"][i]
    return _written(render.map_2d(mp["x"], mp["y"], mp["z"], mp["xlabel"], mp["ylabel"], mp["zlabel"], None,
                                  xlog=mp["xlog"], ylog=mp["ylog"], mark=mp["mark"], unknown=mp["unknown"]), out)


def _written(fig, out, **kw):
    """The figure, written to ``out`` first if given (atomically; dpi 150, a GIF at 80)."""
    if out is not None:
        from ..render import save_figure
        kw.setdefault("dpi", 80 if str(out).lower().endswith(".gif") else 150)
        save_figure(fig, out, **kw)
    return fig
