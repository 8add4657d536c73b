"""Independent reference formulation of the walker (numpy/scipy only, no Exudyn).

It shares only the parameter record, the foot curves and the result records with the Exudyn
model (``exuwalker.walker.params``, ``exuwalker.walker.feet``, ``exuwalker.hybrid.results``); its kinematics,
dynamics, constraints, impact map and event handling are written separately, so that a bug in
one model cannot hide in both. See :class:`ReferenceWalker`.
"""
from .walker import ReferenceWalker

__all__ = ["ReferenceWalker"]
