# Paper Fig. 7 of the first design (stop caps) as traced stability boundaries: 14 sweeps.
#
# Paper Fig. 7 as traced boundaries (method: boundaries, docs/studies.md "Boundaries"): the same
# 14 sweeps as fig7_design_maps.yaml (the grid), on the same first design (stop caps). Each
# value is scanned on a 1 deg coarse slope grid, then every end of a stable window is located
# to 0.01 deg and typed (fold, period doubling, Neimark-Sacker, scuffing, knee collapse, ...).
#   exuwalker study studies/fig7_boundaries.yaml            # all cores; --resume to continue
#   exuwalker render-study results/fig7_boundaries
name: fig7_boundaries
model: ../models/nominal_stop.yaml            # relative to this file
method: boundaries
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
slopes: {start_deg: -0.5, stop_deg: -5.5, step_deg: 1.0, seed_every_deg: 1.0}
search: {substeps: 4, stability: tangent}   # multipliers from the tangent Jacobian (docs/performance.md)
boundaries: {slope_tol_deg: 0.01, period_two: nominal,              # the run of docs/studies.md also traced
             arclength_types: [fold, period_doubling, neimark_sacker, scuffing]}   # the scuffing curves
output: ../results/fig7_boundaries
