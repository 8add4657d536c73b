"""
A small design study from Python
================================

A design study (the paper's Fig. 7) given as a mapping with the keys of a study file: three
values of the thigh inertia I_a of the first design on one slope. ``ew.run_study`` runs it and
returns its results, one row per gait point.
"""
import tempfile

import exuwalker as ew

study = {
    "name": "thigh_inertia",
    "model": "nominal_stop",                      # a shipped model
    "model_overrides": {"solver.step_size": 0.0015},
    "sweeps": [{"parameter": "thigh.inertia", "values": [0.0105, 0.011816, 0.0125]}],
    "slopes": {"start_deg": -2.5, "stop_deg": -2.5, "step_deg": 0.25},
    "search": {"substeps": 1},
}
res = ew.run_study(study, out=tempfile.mkdtemp(), workers=1)
for r in res.rows():
    print(f"I_a = {r['value1']:.6f} kg m², slope {r['slope_deg']:+.2f} deg: {r['stability']:8s} "
          f"max |lambda| {r['max_abs_multiplier']:.3f}")

# %%
# With pandas (the extra ``dataframe``) the same rows are a DataFrame:
# ``res.to_dataframe()``; ``res.to_csv(...)`` and ``res.to_parquet(...)`` write them.
#
# The design map of the study (Fig. 7): one panel per swept parameter; with one slope per
# value each gait is a point.
ew.plot_design_maps(res)
