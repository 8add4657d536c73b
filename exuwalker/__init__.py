"""exuwalker: a planar passive dynamic biped walker with knees, viscoelastic kneecaps and
biomimetic (roll-over shaped) feet, simulated in Exudyn; gaits, stability, validation and
design maps (the paper's Fig. 3-7).

The public API, ``import exuwalker as ew``::

    p = ew.load_model("nominal")                  # a shipped model, or a file; dotted overrides
    g = ew.find_gait(p)                           # fixed point, multipliers, stability, metrics
    ew.plot_frames(g); ew.plot_phase_planes(g)    # Fig. 3, Fig. 4 (matplotlib Figures)
    res = ew.run_study({...}, out="results/s")    # a design study (Fig. 7) from a mapping
    df = res.to_dataframe()                       # one row per gait point (extra 'dataframe')

Names are loaded on first use (PEP 562): importing exuwalker imports neither Exudyn,
matplotlib nor MuJoCo.
"""
from __future__ import annotations

import importlib

__version__ = "0.1.0"

#: public name -> module of exuwalker that defines it
_API = {
    "load_model": "api.models", "shipped_models": "api.models", "ModelError": "api.models",
    "WalkerParams": "api.models",
    "simulate": "api.gaits", "find_gait": "api.gaits", "continue_gait": "api.gaits",
    "validate": "api.gaits", "step_map": "api.gaits",
    "run_study": "api.studies", "load_results": "api.studies", "shipped_studies": "api.studies",
    "load_study": "api.studies", "StudyResults": "api.studies",
    "plot_frames": "api.figures", "plot_phase_planes": "api.figures", "animate": "api.figures",
    "plot_design_maps": "api.figures", "robustness": "api.robustness",
    "GaitResult": "analysis.shooting", "BranchPoint": "analysis.continuation",
    "Walk": "hybrid.stepmap", "StepResult": "hybrid.results", "Trajectory": "hybrid.results",
}

__all__ = sorted(_API) + ["__version__"]


def __getattr__(name):
    mod = _API.get(name)
    if mod is None:
        raise AttributeError(f"module 'exuwalker' has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{mod}", __name__), name)
    globals()[name] = value               # later look-ups skip this function
    return value


def __dir__():
    return sorted(set(globals()) | set(_API))
