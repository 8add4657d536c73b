"""The formulations of the walker's step map, each built from :mod:`exuwalker.hybrid`:

- :class:`~.bodies.StepMap`: five rigid bodies in Exudyn, generalized-alpha (every model);
- :class:`~.tree.TreeStepMap`: point feet and locked knees in minimal coordinates (Exudyn
  kinematic tree, explicit DOPRI5);
- :class:`~.arc_tree.ArcTreeStepMap`: circular-arc or point feet with free knees, single stance
  in minimal coordinates (Exudyn kinematic tree rooted at the stance arc's centre, explicit
  DOPRI5), double stance and impacts on the five bodies.

:func:`make_step_map` creates the rigid step map a model asks for (``solver.formulation``).
"""
from __future__ import annotations

__all__ = ["make_step_map", "formulation_of"]


def formulation_of(params) -> str:
    """The rigid formulation that runs for a model: ``solver.formulation`` as given, or, for
    ``auto``, the fastest one valid for it: tree for point feet with locked knees, arc_tree for
    circular-arc, point or arc-chain feet (``solver.foot_constraint: arcs``) with free knees,
    rolled by Exudyn's C++ items (not ``solver.foot_constraint: general``) and scuffing not
    ignored, else bodies."""
    f = getattr(params.solver, "formulation", "bodies")
    if f != "auto":
        return f
    from ..walker.feet import ArcChainFoot, make_foot, rolling_foot
    arc = make_foot(params).as_arc()
    if params.knee_locked:
        return "tree" if (arc is not None and arc[1] == 0.0) else "bodies"
    if params.solver.foot_constraint != "general" and params.contact.scuffing != "ignore":
        foot = rolling_foot(params)
        if foot.as_arc() is not None or isinstance(foot, ArcChainFoot):
            return "arc_tree"
    return "bodies"


def make_step_map(params):
    """The step map of a model's formulation (see :func:`formulation_of`)."""
    f = formulation_of(params)
    if f == "tree":
        from .tree import TreeStepMap
        return TreeStepMap(params)
    if f == "arc_tree":
        from .arc_tree import ArcTreeStepMap
        return ArcTreeStepMap(params)
    from .bodies import StepMap
    return StepMap(params)
