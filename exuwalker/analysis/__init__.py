"""Analyses on any step map: periodic gaits, their multipliers and error estimates
(:mod:`.shooting`), continuation over a parameter (:mod:`.continuation`), pseudo-arclength
continuation of a boundary (:mod:`.arclength`) and the location and typing of stability
boundaries (:mod:`.boundaries`). Nothing here imports Exudyn or the study layer.
"""
