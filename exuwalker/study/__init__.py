"""YAML design studies (paper Sec. IV, Fig. 7): for each value of a swept model parameter, the
slopes on which a stable passive gait exists; run on all cores or on a Dask cluster.

The layer, along its seams (docs/studies.md, docs/architecture.md "Study layer"):

* :mod:`.schema`    the study file (pydantic, strict, finite numbers, one-line errors)
* :mod:`.tasks`     :class:`Study`: base model, slope grid, tasks, all validated up front; content digest
* :mod:`.worker`    the per-task continuation algorithm (:func:`run_task`)
* :mod:`.executors` this process, a process pool or Dask; Ctrl-C and parent death handled
* :mod:`.store`     the results folder: writable check, lock, resumable task files, points.csv
* :mod:`.runner`    :func:`run_study` ties them together
* :mod:`.maps`      map data of a results folder (no drawing; :mod:`exuwalker.render` draws)

The study layer draws nothing: :func:`exuwalker.render.render_study` draws a results folder.
"""
from ..walker.params import ModelError
from .maps import load_results, study_maps, task_rows, windows
from .runner import StudySummary, run_study
from .schema import StudyFile
from .tasks import Study, load_study
from .worker import run_task

__all__ = ["StudyFile", "Study", "StudySummary", "load_study", "run_task", "run_study", "load_results",
           "study_maps", "task_rows", "windows", "StudyError"]

StudyError = ModelError

