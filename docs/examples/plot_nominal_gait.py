"""
The nominal walker with knees
=============================

The shipped ``nominal`` model: knees with viscoelastic kneecaps (eq. 2, taken literally) and
roll-over feet, on -2.6 deg. The gait's verdict accounts for the estimated error of its
leading multiplier (``error_estimate``).
"""
import exuwalker as ew

g = ew.find_gait("nominal", stability="tangent")
print(f"{g.stability}, max |lambda| {abs(g.multipliers[0]):.3f} "
      f"(estimated error {g.error_estimate['multipliers']:.1e})")
print(f"period {g.period:.3f} s, step {g.step_length:.3f} m, knee strike at "
      f"{g.metrics['knee_strike_time']:.3f} s, swing-foot clearance {1e3 * g.metrics['min_clearance']:.1f} mm")

# %%
# One step of the gait (Fig. 3): the swing knee flexes for clearance, strikes its cap before
# heel strike and stays on it.
ew.plot_frames(g)
