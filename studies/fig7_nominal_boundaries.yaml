# Paper Fig. 7 of the consistent nominal (free caps) as traced stability boundaries: 14 sweeps.
#
# Fig. 7 of the consistent nominal design (models/nominal.yaml: free caps, eq. (2) taken
# literally) as traced boundaries. Sweeps 0.5x-2x around its values (log) as in
# fig7_boundaries.yaml, re-centred where the design differs from the first one:
# l_a 0.1375 m (0.5x-2x, up to L_a), l_bx 0.03 m (-0.01..0.07 m), k 750 N m/rad (0.25x-4x).
#   exuwalker study studies/fig7_nominal_boundaries.yaml      # all cores; --resume to continue
#   exuwalker render-study results/fig7_nominal_boundaries
name: fig7_nominal_boundaries
model: ../models/nominal.yaml                 # relative to this file
method: boundaries
sweeps:
  - {parameter: hip.mass,         values: {start: 0.9375,   stop: 3.75,     num: 9, scale: log}}   # M
  - {parameter: hip.inertia,      values: {start: 0.0005,   stop: 0.002,    num: 9, scale: log}}   # I
  - {parameter: thigh.mass,       values: {start: 0.9375,   stop: 3.75,     num: 9, scale: log}}   # m_a
  - {parameter: shank.mass,       values: {start: 0.09375,  stop: 0.375,    num: 9, scale: log}}   # m_b
  - {parameter: thigh.inertia,    values: {start: 0.005908, stop: 0.023632, num: 9, scale: log}}   # I_a
  - {parameter: shank.inertia,    values: {start: 0.000591, stop: 0.002364, num: 9, scale: log}}   # I_b
  - {parameter: thigh.com,        values: {start: 0.06875,  stop: 0.275,    num: 9, scale: log}}   # l_a (<= L_a)
  - {parameter: shank.com,        values: {start: 0.034375, stop: 0.1375,   num: 9, scale: log}}   # l_b
  - {parameter: shank.com_offset, values: {start: -0.01,    stop: 0.07,     num: 9}}               # l_bx
  - {parameter: thigh.length,     values: {start: 0.195,    stop: 0.355,    num: 9}}               # L_a
  - {parameter: shank.length,     values: {start: 0.195,    stop: 0.355,    num: 9}}               # L_b
  - {parameter: knee.stiffness,   values: {start: 187.5,    stop: 3000,     num: 9, scale: log}}   # k
  - {parameter: knee.damping,     values: {start: 0.5,      stop: 20,       num: 9, scale: log}}   # c
  - {parameter: knee.psi0_deg,    values: {start: -2.0,     stop: 2.0,      num: 9}}               # psi0
slopes: {start_deg: -0.5, stop_deg: -5.5, step_deg: 1.0, seed_every_deg: 1.0}
search: {substeps: 4, stability: tangent}   # multipliers from the tangent Jacobian (docs/studies.md)
boundaries: {slope_tol_deg: 0.01, period_two: nominal}
output: ../results/fig7_nominal_boundaries
