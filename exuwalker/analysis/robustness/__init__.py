"""Robustness of a gait (issue 33): how much a disturbance it survives.

- :mod:`.walks`: the survival primitive :func:`disturbed_walk` (a walk from the fixed point
  with a disturbance, :class:`~exuwalker.walker.disturbance.Disturbance`);
- :mod:`.edges`: the step-down, step-up and push tolerances (edges of the surviving interval);
- :mod:`.gsn`: the gait sensitivity norm (Hobbelen & Wisse 2007), by central differences and
  by the step map's linearization;
- :mod:`.card`: the :class:`RobustnessCard` of a gait.

Analyses never import :mod:`exuwalker.study`; parallel evaluation takes an executor-like
``map_`` callable.
"""
from .walks import CONVERGED_TOL, DisturbedWalk, disturbed_walk
from .edges import Edge, EdgeOptions, NotAStableGait, locate_edge, push_tolerance, step_down_tolerance, step_up_tolerance
from .gsn import GSN, GSNOptions, gait_sensitivity_norm
from .card import CardOptions, MapFactory, MEASURES, SMALLER_IS_BETTER, RobustnessCard, robustness_card

__all__ = ["CONVERGED_TOL", "DisturbedWalk", "disturbed_walk", "Edge", "EdgeOptions", "NotAStableGait", "locate_edge",
           "push_tolerance", "step_down_tolerance", "step_up_tolerance", "GSN", "GSNOptions",
           "gait_sensitivity_norm", "CardOptions", "MapFactory", "MEASURES", "SMALLER_IS_BETTER", "RobustnessCard",
           "robustness_card"]
