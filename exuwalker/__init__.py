"""exuwalker: a passive dynamic biped walker with knees, viscoelastic kneecaps and biomimetic
(roll-over shaped) feet, simulated in Exudyn; gaits, stability, validation and design maps."""
__version__ = "0.1.0"
