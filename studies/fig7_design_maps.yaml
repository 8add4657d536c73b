# Paper Fig. 7 of the first design (stop caps) on a 0.25 deg slope grid: 14 sweeps.
#
# Paper Fig. 7: for each model parameter swept around the nominal design (one panel each), the
# slopes on which a stable passive gait exists. Masses, inertias and COM distances 0.5x-2x
# (log, 9 values: the middle one is the nominal), lengths +-0.08 m, k 200-5000 N m/rad and
# c 0.5-20 N m s/rad (log), l_bx -0.02..0.04 m, psi0 -2..2 deg.
#   exuwalker study studies/fig7_design_maps.yaml            # all cores; --resume to continue
#   exuwalker render-study results/fig7
name: fig7
model: ../models/nominal_stop.yaml            # relative to this file
sweeps:
  - {parameter: hip.mass,         values: {start: 0.9375,   stop: 3.75,     num: 9, scale: log}}   # M
  - {parameter: hip.inertia,      values: {start: 0.0005,   stop: 0.002,    num: 9, scale: log}}   # I
  - {parameter: thigh.mass,       values: {start: 0.9375,   stop: 3.75,     num: 9, scale: log}}   # m_a
  - {parameter: shank.mass,       values: {start: 0.09375,  stop: 0.375,    num: 9, scale: log}}   # m_b
  - {parameter: thigh.inertia,    values: {start: 0.005908, stop: 0.023632, num: 9, scale: log}}   # I_a
  - {parameter: shank.inertia,    values: {start: 0.000591, stop: 0.002364, num: 9, scale: log}}   # I_b
  - {parameter: thigh.com,        values: {start: 0.09,     stop: 0.27,     num: 9}}               # l_a (<= L_a)
  - {parameter: shank.com,        values: {start: 0.034375, stop: 0.1375,   num: 9, scale: log}}   # l_b
  - {parameter: shank.com_offset, values: {start: -0.02,    stop: 0.04,     num: 7}}               # l_bx
  - {parameter: thigh.length,     values: {start: 0.195,    stop: 0.355,    num: 9}}               # L_a
  - {parameter: shank.length,     values: {start: 0.195,    stop: 0.355,    num: 9}}               # L_b
  - {parameter: knee.stiffness,   values: {start: 200,      stop: 5000,     num: 9, scale: log}}   # k
  - {parameter: knee.damping,     values: {start: 0.5,      stop: 20,       num: 9, scale: log}}   # c
  - {parameter: knee.psi0_deg,    values: {start: -2.0,     stop: 2.0,      num: 9}}               # psi0
slopes: {start_deg: -0.5, stop_deg: -6.0, step_deg: 0.25, seed_every_deg: 1.0}
search: {substeps: 4}
output: ../results/fig7
