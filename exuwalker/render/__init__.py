"""Figures and animations of walker results (paper Figs. 3, 4, 6, 7), matplotlib Agg only.

Nothing here runs a simulation: every function takes recorded results (a
:class:`~exuwalker.hybrid.results.Trajectory`, arrays, or a list of map panels), writes one file and
returns its path, or, given no file (None), returns the open matplotlib Figure. Output directories are created as needed and files are written atomically
(saved to a temporary file with the same extension in the same directory, then
``os.replace``), so a reader never sees a half-written figure.

Geometry (see :mod:`exuwalker.walker.kinematics`): ``Trajectory.q`` rows are [h_x, h_y, theta1,
psi1, theta2, psi2], the hip in the ground frame (x along the slope, y along its normal) and
world angles. Ground-frame angles are world angles minus ``params.slope``; a thigh at
ground-frame angle phi runs from the hip to the knee along L_a (sin phi, -cos phi), the shank
(angle phi_s = theta + psi - slope) from the knee to the ankle along R(phi_s) (0, -L_b), and a
foot point p of the shank frame (origin at the knee) lies at knee + R(phi_s) p. World
coordinates are the ground frame rotated by the slope, so for slope < 0 the ground line
descends to the right.
"""
from __future__ import annotations

from .common import (  # noqa: F401 (the colours and helpers are re-exported)
    GROUND_COLOR, HIP_COLOR, MODEL_A_COLOR, MODEL_B_COLOR, NOMINAL_COLOR, NOT_COMPUTED_COLOR, STABLE_COLOR,
    STANCE_COLOR, SWING_COLOR, UNCERTAIN_COLOR, UNKNOWN_2D_COLOR, UNKNOWN_COLOR, UNSTABLE_COLOR, _save, leg_points,
    save_figure, stance_leg, walker_points)
from .gait import animation, event_name, gait_frames, phase_planes, validation_overlay
from .maps import BOUNDARY_STYLES, boundary_maps, design_maps, map_2d, render_study

__all__ = ["save_figure", "event_name", "leg_points", "walker_points", "stance_leg", "gait_frames", "phase_planes",
           "animation", "validation_overlay", "design_maps", "map_2d", "STANCE_COLOR", "SWING_COLOR",
           "STABLE_COLOR", "UNSTABLE_COLOR", "UNKNOWN_COLOR", "NOT_COMPUTED_COLOR", "render_study",
           "boundary_maps", "BOUNDARY_STYLES"]
