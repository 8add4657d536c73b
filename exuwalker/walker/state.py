"""The section state x of eq. (6) (just after heel strike, leg 1 the new stance leg) and its
relabelling of the legs."""
from __future__ import annotations

import numpy as np

__all__ = ["relabel"]


def relabel(x):
    """Exchange legs 1 and 2 in a state of eq. (6)."""
    x = np.asarray(x, float)
    return x[[2, 3, 0, 1, 6, 7, 4, 5]]
