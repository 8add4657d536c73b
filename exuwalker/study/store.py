"""The results folder of a study: checked for writability before any work, locked for the
run, resumable, every file written atomically.

Layout: ``manifest.json`` (study, package version, git revision, task list, content digest),
``study.yaml`` (verbatim copy), ``model.yaml`` (the resolved base model), ``tasks/<id>.json``
(one per finished task), ``points.csv`` (one row per gait point) and ``.lock`` (held with
``flock`` while a study runs). A task file counts as done only if it is a complete record of
a task of this study (its id, status, one row per slope, the manifest's digest)."""
from __future__ import annotations

import contextlib
import json
import os
import subprocess
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

import yaml

from ..io import atomic_write_text, check_writable_folder, write_csv, write_json
from ..walker.params import ModelError

__all__ = ["ResultsStore", "TaskFiles", "check_record", "POINT_COLUMNS"]


def check_record(rec, tid: str, digest: Optional[str], n_slopes: int) -> str:
    """Why ``rec`` (a parsed task file) is not a complete record of task ``tid``; '' if it is.
    ``digest`` None: a legacy folder without digests (not checked)."""
    if not isinstance(rec, dict) or not rec:
        return "empty or not a JSON object"
    if rec.get("id") != tid:
        return f"holds task {rec.get('id')!r}, not {tid!r}"
    if not isinstance(rec.get("task"), dict):
        return "has no task definition"
    if rec["task"].get("id") != tid:
        return f"holds the definition of task {rec['task'].get('id')!r}, not {tid!r}"
    if rec.get("status") not in ("ok", "failed"):
        return f"status is {rec.get('status')!r}"
    rows = rec.get("rows")
    if not isinstance(rows, list) or (rec["status"] == "ok" and len(rows) != n_slopes):
        return f"has {len(rows) if isinstance(rows, list) else 'no'} rows, expected {n_slopes}"
    if not all(isinstance(r, dict) for r in rows):
        return "rows are not JSON objects"
    if digest is not None and rec.get("study_digest") != digest:
        return "was made by a different study than manifest.json"
    return ""


def path_lock_file(out, create: bool = True) -> Optional[Path]:
    """The lock file of results folder ``out`` keyed by its absolute path, outside it (in a
    per-user folder of the temporary directory); None where that cannot be made."""
    import hashlib
    import tempfile
    key = hashlib.sha256(str(Path(out).resolve()).encode()).hexdigest()[:24]
    d = Path(tempfile.gettempdir()) / f"exuwalker-locks-{os.getuid() if hasattr(os, 'getuid') else 'user'}"
    try:
        if create:
            d.mkdir(mode=0o700, exist_ok=True)
    except OSError:
        return None
    return d / f"{key}.lock"


@dataclass
class TaskFiles:
    """What a results folder holds for a study: ``done`` (complete records), ``failed`` (done
    with status failed), ``invalid`` ({id: why} for unreadable or incomplete files, to be
    recomputed), ``foreign`` ({file name: why} for files that belong to another study)."""
    done: dict = field(default_factory=dict)
    failed: list = field(default_factory=list)
    invalid: dict = field(default_factory=dict)
    foreign: dict = field(default_factory=dict)


class ResultsStore:
    """One results folder ``out``."""

    def __init__(self, out):
        self.out = Path(out)
        self.tasks_dir = self.out / "tasks"
        self.manifest_path = self.out / "manifest.json"
        self.lock_path = self.out / ".lock"
        self._lock_file = None                      # the lock file while locked() holds it

    # ------------------------------------------------------------------ checks
    def prepare(self) -> None:
        """Create the folder and prove it is writable, or raise one line (before any work)."""
        out = self.out
        if out.exists() and not out.is_dir():
            raise ModelError(f"{out}: exists and is not a folder (--out must name a folder)")
        check_writable_folder(out, error=ModelError, what="the results folder")
        check_writable_folder(self.tasks_dir, error=ModelError, what="the results folder")

    def has_results(self) -> bool:
        return self.manifest_path.exists() or any(self.tasks_dir.glob("*.json"))

    def read_manifest(self, hint: str = "use another --out") -> Optional[dict]:
        """The manifest, None if there is none; an unreadable one raises (one line, ending with
        ``hint``: what to do, for a run; render-study has no --out)."""
        if not self.manifest_path.exists():
            return None
        try:
            m = json.loads(self.manifest_path.read_text())
        except (OSError, ValueError) as err:
            raise ModelError(f"{self.manifest_path}: unreadable ({err}); cannot tell which study made these "
                             f"results{', ' + hint if hint else ''}") from None
        if not isinstance(m, dict) or not isinstance(m.get("tasks"), list):
            raise ModelError(f"{self.manifest_path}: not a study manifest (no task list){'; ' + hint if hint else ''}")
        return m

    # ------------------------------------------------------------------ lock
    @contextlib.contextmanager
    def locked(self):
        """Hold an exclusive lock on the folder for the run; a second run gets one line. The
        file keeps the last run's pid until :meth:`claim` (a run refused by its checks leaves
        the folder as it was). Two locks: ``.lock`` in the folder (seen by any machine sharing
        it) and one keyed by the folder's path outside it (:func:`path_lock_file`), so that a
        folder deleted and created again under a running study does not let a second one in."""
        import fcntl
        files = []
        try:
            for path in (self.lock_path, path_lock_file(self.out)):
                if path is None:
                    continue
                f = open(path, "a+")
                files.append(f)
                try:
                    fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
                except BlockingIOError:
                    raise ModelError(f"{self.out}: in use by a running study{self._holder(f)}; wait for it to "
                                     "finish or use another --out") from None
            self._lock_file = files
            yield self
        finally:
            self._lock_file = None
            self._folder_id = None
            for f in files:
                f.close()                            # releases the lock

    def claim(self) -> None:
        """Write this process's pid into the held lock files (named to a second run) and note
        the folder (a study whose folder is removed under it stops, :meth:`check_folder`)."""
        files = self._lock_file
        if files is None:
            raise RuntimeError("ResultsStore.claim() outside locked()")
        for f in files:
            f.seek(0)
            f.truncate()
            f.write(f"{os.getpid()}\n")
            f.flush()
        st = os.stat(self.out)
        self._folder_id = (st.st_dev, st.st_ino)

    def check_folder(self) -> None:
        """Raise one line if the claimed results folder was removed (or replaced) while the
        study ran: its results would go to a folder without its manifest."""
        fid = getattr(self, "_folder_id", None)
        if fid is None:
            return
        try:
            st = os.stat(self.out)
            same = (st.st_dev, st.st_ino) == fid and self.manifest_path.exists()
        except OSError:
            same = False
        if not same:
            raise ModelError(f"{self.out}: the results folder was removed while the study ran; stopped "
                             f"(run the study again)")

    def check_unlocked(self) -> None:
        """Raise one line if a study is running in this folder (readers call this)."""
        import fcntl
        for path in (self.lock_path, path_lock_file(self.out, create=False)):
            if path is None or not path.exists():
                continue
            with open(path, "r") as f:
                try:
                    fcntl.flock(f, fcntl.LOCK_SH | fcntl.LOCK_NB)
                except BlockingIOError:
                    raise ModelError(f"{self.out}: a study is still running in this folder{self._holder(f)}; "
                                     "wait for it to finish") from None

    @staticmethod
    def _holder(f) -> str:
        try:
            f.seek(0)
            pid = f.read().strip()
        except OSError:
            pid = ""
        return f" (pid {pid})" if pid.isdigit() else ""

    # ------------------------------------------------------------------ task files
    def task_file(self, tid: str) -> Path:
        return self.tasks_dir / f"{tid}.json"

    def scan(self, ids, digest: Optional[str], n_slopes: int) -> TaskFiles:
        """Classify the task files against the task ids of the study."""
        res = TaskFiles()
        known = set(ids)
        if not self.tasks_dir.is_dir():
            return res
        for f in sorted(self.tasks_dir.glob("*.json")):
            tid = f.stem
            if tid not in known:
                res.foreign[f.name] = "not a task of this study"
                continue
            try:
                rec = json.loads(f.read_text())
            except (OSError, ValueError) as err:
                res.invalid[tid] = f"unreadable ({type(err).__name__})"
                continue
            why = check_record(rec, tid, digest, n_slopes)
            if why == "was made by a different study than manifest.json":
                res.foreign[f.name] = why
            elif why:
                res.invalid[tid] = why
            else:
                res.done[tid] = rec
                if rec["status"] == "failed":
                    res.failed.append(tid)
        return res

    def remove_temp_files(self) -> None:
        """Leftovers of an interrupted atomic write."""
        for f in self.tasks_dir.glob(".*.tmp"):
            with contextlib.suppress(OSError):
                f.unlink()

    def write_task(self, rec: dict) -> Path:
        self.check_folder()
        return write_json(self.task_file(rec["id"]), rec)

    def write_study(self, study, old: Optional[dict] = None) -> None:
        """manifest.json, study.yaml and model.yaml of ``study`` (``old``: the manifest of the
        run this one resumes). ``code_history`` lists every exuwalker version and revision that
        computed results in the folder, the first first."""
        atomic_write_text(self.out / "study.yaml", study.text)
        atomic_write_text(self.out / "model.yaml", yaml.safe_dump(study.base.to_dict(), sort_keys=False))
        now = time.strftime("%Y-%m-%dT%H:%M:%S")
        history, code = code_history(old), code_version()
        if not history or {k: history[-1].get(k) for k in code} != code:
            history.append(dict(code, at=now))
        write_json(self.manifest_path, dict(
            study=study.spec.name, study_file=str(study.path), model=str(study.base.source), package="exuwalker",
            **code, slopes_deg=study.slopes,
            n_tasks=len(study.tasks), tasks=[t["id"] for t in study.tasks], study_digest=study.digest,
            created=(old or {}).get("created") or now, updated=now, code_history=history))

    def write_points(self, study, records: dict, seeds: Optional[dict] = None, probes: Optional[list] = None) -> Path:
        """points.csv from the task records {id: record} in study task order (and the points
        of ``method: boundaries``: located ends, dips, seeds, closing probes)."""
        self.check_folder()
        return write_csv(self.out / "points.csv", *point_table(study.tasks, study.slopes, records, seeds, probes))

    # ------------------------------------------------------------------ method: boundaries
    @property
    def seeds_dir(self) -> Path:
        return self.tasks_dir / "seeds"

    def read_seed(self, sid: str, digest: str) -> Optional[dict]:
        """A stored seed-pass record of this study, None if absent, unreadable or foreign."""
        f = self.seeds_dir / f"{sid}.json"
        try:
            rec = json.loads(f.read_text())
        except (OSError, ValueError):
            return None
        if not isinstance(rec, dict) or rec.get("id") != sid or rec.get("study_digest") != digest:
            return None
        return rec

    def write_seed(self, rec: dict) -> Path:
        self.check_folder()
        self.seeds_dir.mkdir(exist_ok=True)
        return write_json(self.seeds_dir / f"{rec['id']}.json", rec)

    def write_boundaries(self, study, records: dict, seeds: dict, closings: list, arcs: Optional[list] = None) -> None:
        """boundaries.json (curves and windows per sweep) and summary.json (windows per value)."""
        from .boundary_documents import boundaries_document, boundaries_summary
        doc = boundaries_document(study, records, seeds, closings, arcs)
        write_json(self.out / "boundaries.json", doc)
        write_json(self.out / "summary.json", boundaries_summary(doc))


#: columns of points.csv (then multiplier_abs_1 ... multiplier_abs_K)
POINT_COLUMNS = ["task", "task_status", "parameter1", "value1", "parameter2", "value2", "slope_deg",
                 "attempted", "converged", "stable", "stability", "max_abs_multiplier", "multiplier_error",
                 "fixed_point_error", "period", "step_length", "speed", "cot", "residual", "iterations",
                 "source", "reason"]


def point_table(tasks, slopes, records: dict, seeds: Optional[dict] = None, probes: Optional[list] = None):
    """(header, rows) of the tidy table: one row per (task, slope); a failed task gives one
    row per slope with its reason; ``stable`` empty = stability unknown or uncertain
    (``stability`` says which); ``multiplier_error`` and ``fixed_point_error`` are the gait's
    error estimates."""
    rows = []
    for t in tasks:
        rec = records.get(t["id"])
        if rec is None:
            continue
        names = list(t["changes"])
        vals = list(t["changes"].values())
        pv = [names[0], vals[0], names[1] if len(names) > 1 else None, vals[1] if len(vals) > 1 else None]
        if rec["status"] != "ok":
            for s in slopes:
                rows.append(([t["id"], rec["status"], *pv, s, False, None, None, None, None, None, None,
                              None, None, None, None, None, None, None, rec.get("reason", "")], []))
            continue
        more = [r for s_ in (seeds or {}).get(t["id"], []) for r in s_.get("extra_rows", [])]
        rows.extend(_point_row(t["id"], "ok", pv, r) for r in rec["rows"] + rec.get("extra_rows", []) + more)
    for p in probes or []:                   # closing probes and arclength pieces between values
        name, val = next(iter(p["task"]["changes"].items()))
        rows.extend(_point_row(p["id"], p["status"], [name, r.get("v0", val), None, None], r)
                    for r in p.get("extra_rows", []))
    k_max = max((len(m) for _, m in rows), default=0)
    header = POINT_COLUMNS + [f"multiplier_abs_{i + 1}" for i in range(k_max)]
    rob = [_robustness_cells(base) for base, _ in rows]          # (drops the carried task rows)
    table = [base + mods + [None] * (k_max - len(mods)) for base, mods in rows]
    if any(rob):                              # a study with robustness measures
        from .robustness import ROBUSTNESS_COLUMNS
        header += list(ROBUSTNESS_COLUMNS)
        table = [row + (cells or [None] * len(ROBUSTNESS_COLUMNS)) for row, cells in zip(table, rob)]
    return header, table


def _robustness_cells(base) -> list:
    """The robustness numbers of a points.csv row (the task row rides along as the hidden last
    item of its columns, see :func:`_point_row`), [] where none were computed."""
    r = base.pop() if base and isinstance(base[-1], _TaskRow) else None
    if r is None or not r.get("robustness"):
        return []
    from .robustness import robustness_values
    return robustness_values(r)


class _TaskRow(dict):
    """A task row carried to point_table with its points.csv columns."""


def _point_row(tid, status, pv, r):
    """(columns, multiplier moduli) of one gait row of points.csv."""
    mods = [abs(complex(*z)) for z in (r.get("multipliers") or [])]
    err = r.get("error_estimate") or {}
    return ([tid, status, *pv, r["slope_deg"], r["attempted"], r["converged"], r["stable"], r.get("stability"),
             r["max_abs_multiplier"], err.get("multipliers"), err.get("fixed_point"), r["period"], r["step_length"],
             r["speed"], (r.get("metrics") or {}).get("cot"), r.get("residual"), r.get("iterations"),
             r.get("source"), r.get("reason", ""), _TaskRow(r)], mods)


def code_version() -> dict:
    """{version, git_revision, git_dirty} of the running exuwalker."""
    from .. import __version__
    rev, dirty = git_revision()
    return dict(version=__version__, git_revision=rev, git_dirty=dirty)


def code_history(manifest: Optional[dict]) -> list:
    """The manifest's code_history (from its version and revision for an older manifest)."""
    if not manifest:
        return []
    if manifest.get("code_history"):
        return [dict(h) for h in manifest["code_history"]]
    return [dict(version=manifest.get("version"), git_revision=manifest.get("git_revision"),
                 git_dirty=manifest.get("git_dirty"), at=manifest.get("updated"))]


def git_revision():
    """(commit, dirty) of the checkout the package runs from, (None, None) outside git."""
    root = Path(__file__).resolve().parents[2]
    try:
        r = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True, timeout=10)
        rev = r.stdout.strip() if r.returncode == 0 else None
        d = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=root,
                           capture_output=True, text=True, timeout=10)
        dirty = bool(d.stdout.strip()) if d.returncode == 0 else None
        return rev, dirty
    except (OSError, subprocess.SubprocessError):
        return None, None
