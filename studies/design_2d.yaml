# 2-D design map (first design): thigh inertia I_a x knee damping c, on the 0.25 deg slope grid.
#
# 2-D design map: thigh inertia I_a x knee damping c; colour = the smallest slope (in
# magnitude, i.e. the most efficient gait) with a stable passive gait, and the width of the
# stable slope window.
#   exuwalker study studies/design_2d.yaml && exuwalker render-study results/design_2d
name: design_2d
model: ../models/nominal_stop.yaml
sweeps: []
grid2d:
  - x: {parameter: thigh.inertia, values: {start: 0.009, stop: 0.015, num: 5}}
    y: {parameter: knee.damping, values: {start: 2.0, stop: 8.0, num: 5}}
    color: min_stable_slope
slopes: {start_deg: -0.5, stop_deg: -6.0, step_deg: 0.25, seed_every_deg: 1.0}
search: {substeps: 4}
output: ../results/design_2d
