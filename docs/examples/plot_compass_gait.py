"""
The compass gait and its stability
===================================

The simplest walker shipped with exuwalker: Drake's compass gait (point feet, locked knees,
a 10 kg hip on 1 m legs) on its -3.0 deg slope. ``ew.find_gait`` finds its period-one gait
by Newton shooting on the step map and computes the multipliers.
"""
import numpy as np

import exuwalker as ew

g = ew.find_gait("compass_gait")
print(f"{g.stability}: max |lambda| = {np.abs(g.multipliers).max():.4f}")
print(f"period {g.period:.4f} s, step length {g.step_length:.4f} m, speed {g.speed:.4f} m/s")
print(f"cost of transport sin|alpha| = {g.cot:.4f}")

# %%
# One step of the gait, as in the paper's Fig. 3 (frames spaced along the slope):
ew.plot_frames(g, n_frames=6)

# %%
# The phase planes of leg 1 (Fig. 4): the walk from 5 % off the orbit, dashed, converging
# onto the cycle, drawn once with its heel strikes.
ew.plot_phase_planes(g, steps=6)
