"""Everything that imports Exudyn: the five-body system (:mod:`.system`), the feet as Exudyn
items (:mod:`.feet_items`), the kinematic tree (:mod:`.tree_system`), the step map's tangent
(:mod:`.tangent`), and the step maps built on them from :mod:`exuwalker.hybrid`:

- :class:`~.bodies.StepMap`: five rigid bodies, generalized-alpha (every model);
- :class:`~.tree.TreeStepMap`: point feet and locked knees in minimal coordinates (kinematic
  tree, explicit DOPRI5);
- :class:`~.arc_tree.ArcTreeStepMap`: circular-arc or point feet with free knees, single stance
  in minimal coordinates (kinematic tree rooted at the stance arc's centre, :mod:`.arc_tree_system`,
  explicit DOPRI5), impacts and double stance on the five bodies.

:func:`make_step_map` creates the rigid step map a model asks for (``solver.formulation``).
"""
from .factory import formulation_of, make_step_map

__all__ = ["make_step_map", "formulation_of"]
