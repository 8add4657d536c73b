"""
Following a gait over the slope
===============================

``ew.continue_gait`` follows a gait branch over the values of one parameter, each Newton
solve warm-started from the last gaits, and flags where stability is lost. Here the compass
gait over the slope.
"""
import matplotlib.pyplot as plt
import numpy as np

import exuwalker as ew

slopes = np.linspace(-3.0, -1.0, 9)
branch = ew.continue_gait("compass_gait", "slope_deg", slopes)
done = [bp for bp in branch if bp.gait.converged]
for bp in done:
    print(f"{bp.value:6.2f} deg: {bp.gait.stability:8s} max |lambda| {bp.gait.max_multiplier:.4f}"
          + (f" [{bp.bifurcation}]" if bp.bifurcation else ""))

fig, ax = plt.subplots(2, 1, sharex=True, figsize=(6, 5))
ax[0].plot([bp.value for bp in done], [bp.gait.max_multiplier for bp in done], "o-")
ax[0].axhline(1.0, color="k", lw=0.8, ls="--")
ax[0].set_ylabel(r"max $|\lambda|$")
ax[1].plot([bp.value for bp in done], [bp.gait.step_length for bp in done], "o-", color="C2")
ax[1].set_ylabel("step length [m]")
ax[1].set_xlabel("slope [deg]")
fig.tight_layout()
