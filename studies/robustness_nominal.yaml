# Robustness over the design (issue 33): the step-down tolerance d_max and the gait sensitivity
# norm at every stable gait of three knee dampings and three thigh COM distances around the
# consistent nominal (free caps), on two slopes around its -2.6 deg. A few minutes on 2 cores.
#   exuwalker study studies/robustness_nominal.yaml && exuwalker render-study results/robustness_nominal
name: robustness_nominal
model: ../models/nominal.yaml            # relative to this file
sweeps:
  - {parameter: knee.damping, values: [3.0, 4.5, 6.0]}
  - {parameter: thigh.com,    values: [0.12, 0.1375, 0.155]}
slopes: {start_deg: -2.4, stop_deg: -2.8, step_deg: 0.4}
search: {substeps: 2}
robustness: {measures: [d_max, gsn], rel_tol: 0.005, scan_points: 0, recheck: false}
output: ../results/robustness_nominal
