# First nominal design (robot scale, 0.55 m legs, 6 kg, roll-over feet): walks only with kneecaps as rigid stops in the heel-strike impulse
# Human roll-over feet (docs/feet.md), viscoelastic kneecaps; how the parameter set was found: docs/nominal.md.
name: nominal_stop
gravity: 9.8
slope_deg: -2.6
hip:   {mass: 1.875, inertia: 0.001}
thigh: {mass: 1.875, inertia: 0.011816, length: 0.275, com: 0.17875}
shank: {mass: 0.1875, inertia: 0.001182, length: 0.275, com: 0.06875, com_offset: 0.0}
knee:  {stiffness: 2000.0, damping: 4.5, psi0_deg: 0.0, locked: false, cap_in_impact: stop}
foot:  {type: rollover}
contact: {scuffing: fail}
initial_state:   # the stable period-one gait at -2.6 deg (exuwalker gait models/nominal_stop.yaml; found on the fixed 1 ms step map)
  theta1_deg: 9.228105799059
  psi1_deg: 0.001564438011
  theta2_deg: -22.758036212113
  psi2_deg: 0.044553097493
  theta1_dot: -1.468881742182
  psi1_dot: 0.000000000000
  theta2_dot: 0.015146843937
  psi2_dot: -2.844420801936
solver: {step_size: 0.001}
