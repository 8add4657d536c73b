"""The robustness card of a gait (issue 33): d_max, u_max, I_max, I_min and the gait sensitivity
norm, computed on one step map from the gait's fixed point.

Parallel evaluation: the four edges (each a sequential bisection) and the gait sensitivity norm
(its linearization, then its four walks) are independent and run as five tasks of one ``map_``
call (an executor's map over processes, or the builtin map), the GSN first (the longest). Tasks
rebuild the step map in their process from a picklable ``make_map`` (e.g. :class:`MapFactory`),
once per process.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable, Optional

import numpy as np

from .edges import Edge, EdgeOptions, locate_edge
from .gsn import GSN, GSNOptions, gait_sensitivity_norm

__all__ = ["CardOptions", "RobustnessCard", "robustness_card", "MapFactory", "EDGE_MEASURES"]

#: the card's edge measures: (kind, sign)
EDGE_MEASURES = {"d_max": ("step_down", +1), "u_max": ("step_down", -1),
                 "I_max": ("push", +1), "I_min": ("push", -1)}
MEASURES = tuple(EDGE_MEASURES) + ("gsn", "gsn_step_length")

#: the measures of which a smaller value is the more robust gait (a smaller sensitivity, a
#: more negative backward push); of the others the larger is
SMALLER_IS_BETTER = frozenset({"gsn", "gsn_step_length", "I_min"})


@dataclass(frozen=True)
class CardOptions:
    """Options of the robustness card.

    Attributes
    ----------
    measures : tuple of str
        Which of :data:`MEASURES` to compute (gsn and gsn_step_length come together).
    edge : EdgeOptions
        The options of the edges.
    gsn : GSNOptions
        The options of the gait sensitivity norm.

    Raises
    ------
    ValueError
        An unknown measure.
    """
    measures: tuple = MEASURES
    edge: EdgeOptions = EdgeOptions()
    gsn: GSNOptions = GSNOptions()

    def __post_init__(self):
        bad = [m for m in self.measures if m not in MEASURES]
        if bad:
            raise ValueError(f"unknown robustness measure {bad[0]!r} (expected some of {', '.join(MEASURES)})")


@dataclass(frozen=True)
class MapFactory:
    """A picklable, hashable recipe for a step map.

    Calling it returns the step map, built once per process.

    Attributes
    ----------
    build : callable
        ``build(*args)`` (a module-level function, e.g. make_step_map).
    args : tuple
        Its hashable ``args`` (e.g. the WalkerParams).
    """
    build: Callable
    args: tuple = ()

    def __call__(self):
        P = _MAPS.get(self)
        if P is None:
            P = _MAPS[self] = self.build(*self.args)
        return P


_MAPS: dict = {}


def _card_task(make_map, x_star, options, name):
    """One piece of the card in this process: an edge (by its measure name) or the GSN."""
    P, x = make_map(), np.asarray(x_star, float)
    if name == "gsn":
        return gait_sensitivity_norm(P, x, options.gsn)
    kind, sign = EDGE_MEASURES[name]
    return locate_edge(P, x, kind, sign, options.edge)


@dataclass
class RobustnessCard:
    """The robustness measures of one gait.

    Attributes
    ----------
    d_max, u_max, I_max, I_min : Edge or None
        The edges (:class:`~exuwalker.analysis.robustness.edges.Edge`): step down [m], step
        up [m] (reported as a positive height by :meth:`value` and :meth:`to_dict`; the
        Edge's value is negative), push downhill and uphill [N s]; None if not computed.
    gsn : GSN or None
        The gait sensitivity norm record.
    mfpt : dict or None
        Optional: rough terrain (:mod:`~exuwalker.analysis.rough_terrain`).
    basin : dict or None
        Optional: a basin slice's summary (:mod:`~exuwalker.analysis.basin`).
    slope_deg : float or None
        The slope [deg], as recorded.
    fixed_point : list of float or None
        The fixed point (eq. 6 [rad, rad/s]).
    wall_s : float
        Wall time [s].
    extra : dict
        Further entries (not written by :meth:`to_dict`).
    """
    d_max: Optional[Edge] = None
    u_max: Optional[Edge] = None
    I_max: Optional[Edge] = None
    I_min: Optional[Edge] = None
    gsn: Optional[GSN] = None
    mfpt: Optional[dict] = None
    basin: Optional[dict] = None
    slope_deg: Optional[float] = None
    fixed_point: Optional[list] = None
    wall_s: float = float("nan")
    extra: dict = field(default_factory=dict)

    @staticmethod
    def _edge(e: Optional[Edge], positive: bool = False):
        if e is None:
            return None
        s = -1.0 if positive and e.sign < 0 else 1.0
        d = e.to_dict()
        d["value"] = None if e.value is None else s * e.value
        d["bracket"] = None if e.bracket is None else [None if b is None else s * b for b in e.bracket]
        return d

    def value(self, name: str) -> Optional[float]:
        """A measure as a number.

        Parameters
        ----------
        name : str
            One of :data:`MEASURES`.

        Returns
        -------
        float or None
            The measure (d_max, u_max [m], I_max, I_min [N s], gsn [s/m], gsn_step_length
            [m/m]; u_max positive); None if unknown or not computed.
        """
        if name in ("gsn", "gsn_step_length"):
            return None if self.gsn is None else getattr(self.gsn, name)
        e = getattr(self, name)
        if e is None or e.value is None:
            return None
        return -e.value if name == "u_max" else e.value

    def to_dict(self) -> dict:
        """The ``--json`` object of ``exuwalker robustness`` (issue 33).

        Returns
        -------
        dict
            Keys d_max, u_max, I_max, I_min (each {value, bracket, islands_beyond, ...} or
            None; u_max's value and bracket positive), gsn [s/m], gsn_step_length [m/m],
            gsn_detail, mfpt (or None), basin (only if present), slope_deg [deg],
            fixed_point, wall_s [s].
        """
        return {"d_max": self._edge(self.d_max), "u_max": self._edge(self.u_max, positive=True),
                "I_max": self._edge(self.I_max), "I_min": self._edge(self.I_min),
                "gsn": self.value("gsn"), "gsn_step_length": self.value("gsn_step_length"),
                "gsn_detail": None if self.gsn is None else self.gsn.to_dict(),
                "mfpt": self.mfpt, **({"basin": self.basin} if self.basin is not None else {}),
                "slope_deg": self.slope_deg,
                "fixed_point": self.fixed_point, "wall_s": self.wall_s}


def robustness_card(make_map: Callable, x_star, options: CardOptions = CardOptions(),
                    map_: Callable = map, slope_deg: Optional[float] = None) -> RobustnessCard:
    """The robustness card of the gait with fixed point ``x_star``.

    The measures run as one task each (the GSN first) of one ``map_`` call (module
    description).

    Parameters
    ----------
    make_map : callable
        ``make_map() -> step map`` (picklable, e.g. :class:`MapFactory`, when ``map_`` runs in
        other processes).
    x_star : array_like
        The fixed point (eq. 6 [rad, rad/s]) of a stable gait of that map.
    options : CardOptions, optional
        Which measures, and their options.
    map_ : callable, optional
        ``map_(fn, *iterables)``, ordered like the builtin map (default: in this process).
    slope_deg : float, optional
        The slope [deg], recorded on the card.

    Returns
    -------
    RobustnessCard
        The measures computed, with the wall time.

    Raises
    ------
    NotAStableGait
        The undisturbed walk from ``x_star`` does not survive (from an edge's task).
    """
    import functools
    t0 = time.perf_counter()
    x_star = np.asarray(x_star, float)
    o = options
    card = RobustnessCard(slope_deg=slope_deg, fixed_point=[float(v) for v in x_star])
    names = (["gsn"] if "gsn" in o.measures or "gsn_step_length" in o.measures else []) + \
        [m for m in EDGE_MEASURES if m in o.measures]
    for n_, res in zip(names, map_(functools.partial(_card_task, make_map, x_star.tolist(), o), names)):
        setattr(card, n_, res)
    card.wall_s = time.perf_counter() - t0
    return card
