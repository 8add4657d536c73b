# Nominal walker: robot scale (0.55 m legs, 6 kg), roll-over feet, eq. (2) kneecaps taken literally (free caps); stable at -2.6 deg
# viscoelastic kneecaps of eq. (2) taken literally in the heel-strike impulse (cap_in_impact: free).
# Found by studies/nominal_search.py (docs/nominal.md, "The consistent nominal (free caps)").
name: nominal
gravity: 9.8
slope_deg: -2.6
hip:   {mass: 1.875, inertia: 0.001}
thigh: {mass: 1.875, inertia: 0.011816, length: 0.275, com: 0.1375}
shank: {mass: 0.1875, inertia: 0.001182, length: 0.275, com: 0.06875, com_offset: 0.03}
knee:  {stiffness: 750.0, damping: 4.5, psi0_deg: 0.0, locked: false, cap_in_impact: free}
foot:  {type: rollover}
contact: {scuffing: fail}
initial_state:   # the stable period-one gait at -2.6 deg (Exudyn, fixed h = 1e-4 s; reference: 2.6e-6)
  theta1_deg: 10.115346573601
  psi1_deg: 0.001637638155
  theta2_deg: -23.661159810395
  psi2_deg: 0.112376649534
  theta1_dot: -2.911062418981
  psi1_dot: 2.489034900387
  theta2_dot: -0.136756140336
  psi2_dot: -3.819192769186
# the default error-controlled step map (solver.tolerance 3e-5) finds this fixed point to
# 1.3e-5 (its estimate: 2.4e-5); the reference formulation agrees to 2.6e-6
