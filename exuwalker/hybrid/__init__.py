"""The hybrid system's vocabulary, shared by every formulation (paper Sec. II-B).

A walking step is a sequence of *phases* (single stance, double stance; each kneecap on or off
its branch of eq. 2; each foot on one arc of its sole), separated by *events* where a *guard*
(a witness function of the state with a direction, as ``solve_ivp`` events) changes sign.
Events are located, an *action* (switch a mode, release a foot, the heel-strike *impact*)
is applied, and the integration restarts. The *step map* P takes the section state x of
eq. (6) just after a heel strike to the state just after the next one.

- :mod:`.guards`: :class:`Guard`, a witness function with a direction.
- :mod:`.phase`: one phase integrator (integrate, watch the guards and a :class:`PhaseRules`,
  locate, hand back).
- :mod:`.impact`: the plastic impact with one-sided rows (KKT system, consistent subset).
- :mod:`.error_control`: the local error control and the frozen step schedule.
- :mod:`.results`: :class:`Event`, :class:`Trajectory`, :class:`StepResult`.
- :mod:`.stepmap`: :class:`StepFailure`, the step-map protocol, :func:`walk`.

Nothing here knows a thigh or a kneecap (the walker's guards and failure rules are in
:mod:`exuwalker.walker.guards`), nor imports Exudyn or a formulation.
"""
