"""The formulations of the walker's step map, each built from :mod:`exuwalker.hybrid`:

- :class:`~.bodies.StepMap`: five rigid bodies in Exudyn, generalized-alpha (every model);
- :class:`~.tree.TreeStepMap`: point feet and locked knees in minimal coordinates (Exudyn
  kinematic tree, explicit DOPRI5).

:func:`make_step_map` creates the rigid step map a model asks for (``solver.formulation``).
"""
from __future__ import annotations

__all__ = ["make_step_map", "formulation_of"]


def formulation_of(params) -> str:
    """The rigid formulation that runs for a model: ``solver.formulation`` as given, or, for
    ``auto``, the fastest one valid for it (tree for point feet with locked knees, else bodies)."""
    f = getattr(params.solver, "formulation", "bodies")
    if f != "auto":
        return f
    from ..walker.feet import make_foot
    arc = make_foot(params).as_arc()
    return "tree" if (params.knee_locked and arc is not None and arc[1] == 0.0) else "bodies"


def make_step_map(params):
    """The step map of a model's formulation (see :func:`formulation_of`)."""
    if formulation_of(params) == "tree":
        from .tree import TreeStepMap
        return TreeStepMap(params)
    from .bodies import StepMap
    return StepMap(params)
