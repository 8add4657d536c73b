"""States and model variants of the tests (a helper, not a test): a model with changed keys,
a double-stance start."""

import numpy as np
from scipy.optimize import brentq

from exuwalker.walker.params import model_from_dict

def _model(p, **changes):
    d = p.to_dict()
    for key, val in changes.items():
        node = d
        parts = key.split(".")
        for k in parts[:-1]:
            node = node[k]
        node[parts[-1]] = val
    d.pop("initial_state", None)
    return model_from_dict(d)


def _double_stance_start(w, th1_ground, th1_dot, vn=-0.01):
    """State with leg 2's foot on the ground, its contact point moving down at vn [m/s]."""
    p = w.p
    th1 = th1_ground + p.slope

    def gap(th2):
        z = np.array([th1, p.psi0, th2, p.psi0])
        return w.contact_point(w.full_q(z, -w.curve(z[0] + z[1] - p.slope)[3]), 2)[0][1]

    th2 = brentq(gap, -0.8, -0.01, xtol=1e-15)
    z = np.array([th1, p.psi0, th2, p.psi0])
    X1 = -w.curve(z[0] + z[1] - p.slope)[3]

    def vn_of(th2d):
        q, qd, _, _ = w._reduce(z, np.array([th1_dot, 0, th2d, 0]), X1)
        return (w.foot_constraint(q, 2)[1] @ qd)[1]

    th2d = brentq(lambda v: vn_of(v) - vn, -10, 10)
    return np.array([th1, p.psi0, th2, p.psi0, th1_dot, 0.0, th2d, 0.0])
