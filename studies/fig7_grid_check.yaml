# Two sweeps of Fig. 7 (M and c, first design) on the 0.25 deg grid, to check the traced boundaries.
#
# Two sweeps of Fig. 7 (M and c, first design) on the 0.25 deg slope grid of
# fig7_design_maps.yaml: the check of the traced boundaries against a grid (docs/studies.md).
#   exuwalker study studies/fig7_grid_check.yaml
#   python studies/compare_grid_boundaries.py results/fig7_grid_check results/fig7_boundaries
name: fig7_grid_check
model: ../models/nominal_stop.yaml            # relative to this file
sweeps:
  - {parameter: hip.mass,         values: {start: 0.9375,   stop: 3.75,     num: 9, scale: log}}   # M
  - {parameter: knee.damping,     values: {start: 0.5,      stop: 20,       num: 9, scale: log}}   # c
slopes: {start_deg: -0.5, stop_deg: -6.0, step_deg: 0.25, seed_every_deg: 1.0}
search: {substeps: 4}
output: ../results/fig7_grid_check
