# Robustness over the design: d_max and the gait sensitivity norm at every stable gait of
# four Fig. 7 parameters of the consistent nominal (5 values each), on three slopes; about
# 1.5 minutes on 2 cores:
#   exuwalker study robustness_design && exuwalker render-study results/robustness_design
name: robustness_design
model: nominal
sweeps:
  - {parameter: knee.damping,     values: [2.0, 3.0, 4.5, 6.75, 10.0]}
  - {parameter: thigh.com,        values: [0.10, 0.12, 0.1375, 0.155, 0.17]}
  - {parameter: hip.mass,         values: [1.2, 1.5, 1.875, 2.3, 2.8]}
  - {parameter: shank.com_offset, values: [0.01, 0.02, 0.03, 0.04, 0.05]}
slopes: {start_deg: -2.2, stop_deg: -3.0, step_deg: 0.4}
search: {substeps: 2}
robustness: {measures: [d_max, gsn], rel_tol: 0.005, scan_points: 0, recheck: false}
