"""Design studies of the public API: :func:`run_study`, :func:`load_results`,
:func:`shipped_studies` and :class:`StudyResults` (one tidy row per gait point, as a list of
dicts, a pandas DataFrame, CSV or Parquet).
"""
from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import Mapping, Optional, Union

from ..walker.params import ModelError

__all__ = ["run_study", "load_results", "shipped_studies", "StudyResults", "load_study"]


def shipped_studies() -> dict:
    """The example studies shipped with exuwalker.

    Returns
    -------
    dict
        Study name (``str``, e.g. ``"fig7_nominal_boundaries"``) -> path of its YAML file,
        sorted by name. Each name runs from any folder: ``exuwalker study NAME`` or
        ``ew.run_study("NAME", out=...)``.
    """
    from ..study.tasks import shipped_studies as _shipped
    return _shipped()


def load_study(study: Union[str, Path, Mapping]):
    """A validated study (:class:`exuwalker.study.Study`) from a study file, a shipped study's
    name or a mapping with the keys of a study file (whose ``model`` may be a file, relative
    to the current folder, or a shipped model's name; ``output`` is optional)."""
    from ..study.tasks import load_study as _load, study_from_mapping
    if isinstance(study, Mapping):
        return study_from_mapping(study)
    if not isinstance(study, (str, Path)):
        raise TypeError(f"study must be a study file, a shipped study's name or a mapping, "
                        f"got {type(study).__name__}")
    return _load(study)


def run_study(study: Union[str, Path, Mapping], out: Union[str, Path, None] = None,
              workers: Optional[int] = None, *, scheduler: Optional[str] = None, resume: bool = False,
              retry_failed: bool = False, progress: bool = False) -> "StudyResults":
    """Run a design study (paper Sec. IV, Fig. 7) and return its results.

    Parameters
    ----------
    study : str, pathlib.Path or mapping
        A study file, a shipped study's name (:func:`shipped_studies`) or a mapping with the
        keys of a study file (``name``, ``model``, ``sweeps``/``grid2d``, ``slopes``, ...; the
        model may be a shipped model's name; ``output`` is not needed when ``out`` is given).
    out : str or pathlib.Path, optional
        Results folder; default the study's ``output`` (for a shipped study
        ``results/NAME`` under the current folder).
    workers : int, optional
        Worker processes (default: all cores; 1 runs every task in this process).
    scheduler : str, optional
        A Dask scheduler address (``host:port``) or ``"local"`` (extra ``cluster``).
    resume : bool, default False
        Continue a study in ``out``: tasks already done are not computed again.
    retry_failed : bool, default False
        Resume and compute the failed tasks again.
    progress : bool, default False
        A progress bar on stderr.

    Returns
    -------
    StudyResults
        The results folder, loaded; ``summary`` holds the run's counts and wall times.

    Raises
    ------
    ModelError
        Bad input (one line naming the field and the value), before any work.
    """
    from ..study import run_study as _run
    st = load_study(study)
    folder = Path(out) if out is not None else st.output
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise ModelError(f"workers must be an integer >= 1, got {workers!r}")
    summary = _run(st, out=folder, workers=workers, scheduler=scheduler, resume=resume,
                   retry_failed=retry_failed, progress=progress)
    res = load_results(folder)
    res.summary = summary
    return res


def load_results(folder: Union[str, Path]) -> "StudyResults":
    """Load a study's results folder.

    Parameters
    ----------
    folder : str or pathlib.Path
        A folder written by ``exuwalker study`` or :func:`run_study`.

    Returns
    -------
    StudyResults

    Raises
    ------
    ModelError
        Not a results folder, a folder in use by a running study, or task files that are
        incomplete or belong to another study.
    """
    from ..study.maps import load_results as _load
    folder = Path(folder)
    return StudyResults(folder, _load(folder))


class StudyResults:
    """A study's results folder, loaded.

    Attributes
    ----------
    folder : pathlib.Path
        The results folder.
    manifest : dict
        The study's manifest (name, slope grid, task ids, code versions).
    tasks : dict
        Task id -> finished task record (its ``rows``: one per slope).
    summary : StudySummary or None
        The run's counts and wall times (set by :func:`run_study`).
    """

    def __init__(self, folder: Path, loaded: dict):
        self.folder = Path(folder)
        self.manifest = loaded["manifest"]
        self.tasks = loaded["tasks"]
        self.summary = None

    def __repr__(self):
        return (f"StudyResults({str(self.folder)!r}: {len(self.tasks)} of {len(self.manifest['tasks'])} tasks, "
                f"{len(self.rows())} gait points)")

    @property
    def name(self) -> str:
        """The study's name."""
        return self.manifest.get("study", "")

    def _table(self):
        """(header, rows) of the tidy table: ``points.csv`` as written by the last run (it
        has the rows of every pass), else built from the task records."""
        f = self.folder / "points.csv"
        if f.is_file():
            with open(f, newline="", encoding="utf-8") as fh:
                r = csv.reader(fh)
                header = next(r)
                return header, [[_cell(v) for v in row] for row in r]
        from ..study.store import point_table
        tasks = [rec["task"] for rec in self.tasks.values()]
        return point_table(tasks, self.manifest.get("slopes_deg") or [], self.tasks)

    def rows(self) -> list:
        """One dict per gait point (task, slope): the columns of ``points.csv`` (parameter
        names and values, ``slope_deg`` [deg], ``converged``, ``stable``, ``stability``,
        ``max_abs_multiplier``, error estimates, ``period`` [s], ``step_length`` [m],
        ``speed`` [m/s], ``cot``, ``reason``, the multipliers' moduli)."""
        header, rows = self._table()
        return [dict(zip(header, row)) for row in rows]

    def to_dataframe(self):
        """The tidy table as a pandas DataFrame (one row per gait point; the optional extra
        ``dataframe``: ``pip install 'exuwalker[dataframe]'``)."""
        try:
            import pandas as pd
        except ImportError:
            raise ImportError("StudyResults.to_dataframe needs pandas: pip install 'exuwalker[dataframe]'") from None
        header, rows = self._table()
        df = pd.DataFrame(rows, columns=header)
        for c in ("attempted", "converged", "stable"):
            if c in df:
                df[c] = df[c].astype("boolean")
        return df

    def to_csv(self, path: Union[str, Path]) -> Path:
        """Write the tidy table as CSV (atomically; no pandas needed); returns the path."""
        from ..io import write_csv
        return write_csv(Path(path), *self._table())

    def to_parquet(self, path: Union[str, Path]) -> Path:
        """Write the tidy table as Parquet (pandas and pyarrow: the extra ``dataframe``);
        returns the path."""
        import os
        import tempfile
        path = Path(path)
        df = self.to_dataframe()
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
        os.close(fd)
        try:
            df.to_parquet(tmp, index=False)
            os.replace(tmp, path)
        except BaseException:
            if os.path.exists(tmp):
                os.unlink(tmp)
            raise
        return path


def _cell(v: str):
    """A points.csv cell as a Python value: '' -> None, True/False, int, float, else text."""
    if v == "":
        return None
    if v in ("True", "False"):
        return v == "True"
    try:
        return int(v)
    except ValueError:
        pass
    try:
        f = float(v)
        return f if math.isfinite(f) or v.lower() in ("nan", "inf", "-inf") else v
    except ValueError:
        return v
