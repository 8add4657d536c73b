"""Garcia et al. (1998) simplest walker inside the kneed walker (a helper of the tests, not a
test): the model, its section state, and the published reference values (see
tests/analysis/test_classical.py)."""
import math

import numpy as np

from exuwalker.walker.params import model_from_dict

GAMMA = 0.009

LONG = dict(theta=0.2003109, theta_dot=-0.1998325, period=3.8825, mult=0.5891)

SHORT = dict(theta=0.1939374, theta_dot=-0.2038669, period=3.0961, mult=4.0039)


def garcia_params(beta, h=0.01):
    d = {"name": "garcia", "gravity": 1.0, "slope_deg": -math.degrees(GAMMA),
         "hip": {"mass": 1.0, "inertia": 0.0},
         "thigh": {"mass": 1e-5 * beta, "inertia": 0.0, "length": 0.5, "com": 0.25},
         "shank": {"mass": beta, "inertia": 0.0, "length": 0.5, "com": 0.5},
         "knee": {"stiffness": 0.0, "damping": 0.0, "locked": True},
         "foot": {"type": "point"}, "contact": {"scuffing": "ignore"},
         "solver": {"step_size": h, "max_step_time": 6.0, "hs_min_distance": 0.05}}
    return model_from_dict(d)


def section_state(theta, theta_dot):
    return np.array([theta - GAMMA, 0.0, -theta - GAMMA, 0.0,
                     theta_dot, 0.0, theta_dot * math.cos(2 * theta), 0.0])
