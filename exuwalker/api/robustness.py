"""Robustness of a gait in the public API: :func:`robustness` (the robustness card:
step-down, step-up and push tolerances, gait sensitivity norm; issue 33)."""
from __future__ import annotations

import math
import os
from typing import Optional, Sequence

from ..walker.params import ModelError

__all__ = ["robustness"]


def robustness(gait, measures: Optional[Sequence[str]] = None, workers: Optional[int] = 1):
    """The robustness card of a stable gait.

    Parameters
    ----------
    gait : GaitResult, WalkerParams, str or pathlib.Path
        A stable gait of :func:`~exuwalker.api.gaits.find_gait`, or a model (its gait is
        found first, on its own slope).
    measures : sequence of str, optional
        Which measures: ``d_max`` (largest step down [m]), ``u_max`` (step up [m]),
        ``I_max``/``I_min`` (largest forward/backward push at the hip [N s]), ``gsn`` (gait
        sensitivity norm); default all of them.
    workers : int or None, default 1
        Worker processes (None: all cores; 1: in this process).

    Returns
    -------
    RobustnessCard
        The measures with their brackets and what fails beyond them; ``to_dict()``.

    Raises
    ------
    ModelError
        The gait is not stable (a card needs a stable gait), or an unknown measure.
    """
    from ..analysis.robustness import CardOptions, MapFactory, robustness_card
    from ..exudyn import make_step_map
    from .gaits import find_gait
    g = gait if hasattr(gait, "converged") else find_gait(gait)
    p = getattr(g, "model", None)
    if p is None:
        raise ModelError("robustness: the gait has no model (use ew.find_gait)")
    if not (g.converged and g.stability == "stable"):
        raise ModelError(f"robustness: needs a stable gait, got {g.stability}"
                         + (f" ({g.reason})" if g.reason else ""))
    try:
        opts = CardOptions(measures=tuple(measures)) if measures is not None else CardOptions()
    except ValueError as err:
        raise ModelError(f"measures: {err}") from None
    n = workers or os.cpu_count() or 1
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ModelError(f"workers must be an integer >= 1, got {workers!r}")
    factory = MapFactory(make_step_map, (p,))
    if n == 1:
        return robustness_card(factory, g.fixed_point, opts, slope_deg=math.degrees(p.slope))
    from ..study.executors import PoolExecutor
    from ..study.robustness import executor_map
    ex = PoolExecutor(n)
    try:
        return robustness_card(factory, g.fixed_point, opts, map_=executor_map(ex), slope_deg=math.degrees(p.slope))
    finally:
        ex.close()
