"""The physical walker without an engine (paper Sec. II, Fig. 2): the parameter record and its
validation (:mod:`.params`), the foot curves (:mod:`.feet`), poses and velocities from the
section state (:mod:`.kinematics`), the section state and its relabelling (:mod:`.state`), and
the walker's guards and failure rules (:mod:`.guards`). Nothing here imports Exudyn.
"""
