"""The paper's names of the model parameters (Fig. 2): symbols and axis labels with units,
keyed by the model file's dotted names."""
from __future__ import annotations

__all__ = ["LABELS", "SYMBOLS"]

#: x-axis labels (with units) of the paper's parameters
LABELS = {"hip.mass": "M [kg]", "hip.inertia": "I [kg m²]", "thigh.mass": "m_a [kg]",
          "shank.mass": "m_b [kg]", "thigh.inertia": "I_a [kg m²]", "shank.inertia": "I_b [kg m²]",
          "thigh.com": "l_a [m]", "shank.com": "l_b [m]", "shank.com_offset": "l_bx [m]",
          "thigh.length": "L_a [m]", "shank.length": "L_b [m]", "knee.stiffness": "k [N m/rad]",
          "knee.damping": "c [N m s/rad]", "knee.psi0_deg": r"$\psi_0$ [deg]", "gravity": "g [m/s²]"}
SYMBOLS = {"hip.mass": "M", "hip.inertia": "I", "thigh.mass": "m_a", "shank.mass": "m_b",
           "thigh.inertia": "I_a", "shank.inertia": "I_b", "thigh.com": "l_a", "shank.com": "l_b",
           "shank.com_offset": "l_bx", "thigh.length": "L_a", "shank.length": "L_b",
           "knee.stiffness": "k", "knee.damping": "c", "knee.psi0_deg": r"$\psi_0$"}
