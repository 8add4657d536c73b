"""A validated study: the base model, the slope grid and the task list, checked up front
(every task's model is built and validated before any work starts), and the content digest
that identifies the study in its results folder."""
from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Optional

from ..io import load_yaml, parse_yaml
from ..walker.params import ModelError, WalkerParams, load_model, shipped_model
from .schema import Axis, Range, StudyFile, axis_values, parse_study, slope_grid

__all__ = ["Study", "load_study", "study_from_mapping", "shipped_studies", "shipped_study", "canonical_name",
           "MAX_TASKS"]

#: at most this many tasks in one study
MAX_TASKS = 100_000


def canonical_name(name: str) -> str:
    """The dotted model-file name of a parameter given by its dotted name or paper symbol."""
    from ..walker.params import _PAPER_NAMES
    return _PAPER_NAMES.get(name, name)


def _slug(name: str) -> str:
    return name.replace(".", "_")


def check_parameter(base: WalkerParams, name: str) -> None:
    """Raise ModelError (without the field prefix) unless ``name`` is a numeric model
    parameter whose sweep changes the gait."""
    canon = canonical_name(name)
    if canon == "slope_deg":
        raise ModelError(f"cannot sweep the slope, got {name!r} (the slope grid is set by slopes:)")
    if canon == "initial_state" or canon.startswith("initial_state."):
        raise ModelError(f"sweeping the initial state does nothing (every gait starts from the continued "
                         f"fixed point), got {name!r}")
    try:
        val = base.get(name)
    except ModelError:
        raise ModelError(f"unknown model parameter, got {name!r}") from None
    if isinstance(val, bool) or not isinstance(val, (int, float)):
        raise ModelError(f"is not a numeric model parameter (its value in the base model is {val!r}), "
                         f"got {name!r}")


def axis_info(a: Axis, vals, base: WalkerParams) -> dict:
    """What the worker needs about an axis: the parameter, its nominal value, the span of the
    sweep (with the nominal) and whether the continuation is geometric (log axis)."""
    nominal = float(base.get(a.parameter))
    log = a.log if a.log is not None else (isinstance(a.values, Range) and a.values.scale == "log")
    return dict(parameter=a.parameter, nominal=nominal, span=[min(vals + [nominal]), max(vals + [nominal])],
                log=bool(log and min(vals) > 0 and nominal > 0))


def _model_path(study_path: Path, model: str) -> Path:
    """The study's ``model:``: a file relative to the study file, else (no such file) the
    name of a shipped model (``nominal_stop`` or ``nominal_stop.yaml``), as on the command line."""
    path = (Path(study_path).parent / model).resolve()
    return path if path.exists() else (shipped_model(model) or path)


class Study:
    """A validated study: ``spec`` (StudyFile), ``path``, ``text`` (file content), ``base``
    (WalkerParams of the base model with overrides), ``slopes`` (grid, deg), ``tasks`` and
    ``digest`` (of the study's content, independent of where the files are)."""

    def __init__(self, spec: StudyFile, path: Path, text: str):
        self.spec, self.path, self.text = spec, Path(path), text
        model_path = _model_path(self.path, spec.model)
        try:
            base = load_model(model_path)
        except ModelError as err:
            raise ModelError(f"{path}: model: {err}") from None
        if spec.model_overrides:
            try:
                base = base.replace(**spec.model_overrides)
            except ModelError as err:
                raise ModelError(f"{path}: model_overrides: {err}") from None
        if base.x0 is None:
            raise ModelError(f"{path}: model: {model_path} has no initial_state (needed as the first guess)")
        self.base = base
        for where, a in self.axes():
            try:
                check_parameter(base, a.parameter)
            except ModelError as err:
                raise ModelError(f"{path}: {where}.parameter {err}") from None
        seen_sweeps = {}
        for where, a in self.axes():
            seen, dup = set(), None
            for v in axis_values(a):
                if v in seen:
                    dup = v
                    break
                seen.add(v)
            if dup is not None:
                raise ModelError(f"{path}: {where}.values has {dup:g} twice (a task would be computed twice)")
            if where.startswith("sweeps."):
                canon = canonical_name(a.parameter)
                if canon in seen_sweeps:
                    raise ModelError(f"{path}: {where}.parameter {canon} is swept already by {seen_sweeps[canon]}, "
                                     f"got {a.parameter!r} (one sweep per parameter; merge their values)")
                seen_sweeps[canon] = where
        for i, g in enumerate(spec.grid2d):
            if canonical_name(g.x.parameter) == canonical_name(g.y.parameter):
                raise ModelError(f"{path}: grid2d.{i}.y.parameter is the same parameter as x "
                                 f"({canonical_name(g.x.parameter)}), got {g.y.parameter!r}")
        n_tasks = sum(len(axis_values(a)) for a in spec.sweeps) + sum(
            len(axis_values(g.x)) * len(axis_values(g.y)) for g in spec.grid2d)
        if n_tasks > MAX_TASKS:
            raise ModelError(f"{path}: sweeps and grid2d make {n_tasks} tasks, more than the limit of {MAX_TASKS}")
        self.slopes = slope_grid(spec.slopes)
        self._check_slopes()
        self.tasks = self._make_tasks()
        self._check_tasks()
        self.digest = content_digest(self)

    def axes(self):
        """(field path, Axis) of every swept axis."""
        for i, a in enumerate(self.spec.sweeps):
            yield f"sweeps.{i}", a
        for i, g in enumerate(self.spec.grid2d):
            yield f"grid2d.{i}.x", g.x
            yield f"grid2d.{i}.y", g.y

    #: True for a study shipped with the package (loaded by name): its ``output`` lies under
    #: the current folder, not beside the study file
    shipped = False

    @property
    def output(self) -> Path:
        """The default results folder: ``output`` relative to the study file; for a shipped
        study ``results/<last part of output>`` under the current folder."""
        if self.shipped:
            return (Path.cwd() / "results" / Path(self.spec.output).name).resolve()
        return (self.path.parent / self.spec.output).resolve()

    def _check_slopes(self):
        for key, s in (("start_deg", self.slopes[0]), ("stop_deg", self.slopes[-1])):
            try:
                self.base.replace(slope_deg=s, x0=None)
            except ModelError as err:
                raise ModelError(f"{self.path}: slopes.{key} {s:g}: {err}") from None

    def _make_tasks(self) -> list[dict]:
        tasks = []
        for i, a in enumerate(self.spec.sweeps):
            vals = axis_values(a)
            info = axis_info(a, vals, self.base)
            for j, v in enumerate(vals):
                tasks.append(dict(id=f"s{i:02d}-{_slug(a.parameter)}-{j:03d}", kind="sweep", index=i,
                                  changes={a.parameter: v}, axes=[info], pos=[j]))
        for i, g in enumerate(self.spec.grid2d):
            xs, ys = axis_values(g.x), axis_values(g.y)
            xi, yi = axis_info(g.x, xs, self.base), axis_info(g.y, ys, self.base)
            for j, xv in enumerate(xs):
                for k, yv in enumerate(ys):
                    tasks.append(dict(id=f"g{i:02d}-{_slug(g.x.parameter)}-{_slug(g.y.parameter)}-{j:03d}-{k:03d}",
                                      kind="grid2d", index=i, changes={g.x.parameter: xv, g.y.parameter: yv},
                                      axes=[xi, yi], pos=[j, k]))
        ids = [t["id"] for t in tasks]
        if len(set(ids)) != len(ids):
            dup = next(i for i in ids if ids.count(i) > 1)
            raise ModelError(f"{self.path}: two sweeps make the same task id {dup!r} (the same parameter "
                             "swept twice under one name?)")
        return tasks

    def _check_tasks(self):
        """Build every task's model (at the base slope) and validate it: a value that makes the
        model invalid is reported before any work, naming the field and the value."""
        seen = set()
        for t in self.tasks:
            key = tuple(sorted(t["changes"].items()))
            if key in seen:
                continue
            seen.add(key)
            try:
                self.base.replace(**t["changes"], x0=None)
            except ModelError as err:
                raise ModelError(f"{self.path}: {self._where(t)}: {err}") from None

    def _where(self, t) -> str:
        vals = ", ".join(f"{k} = {v:g}" for k, v in t["changes"].items())
        if t["kind"] == "sweep":
            return f"sweeps.{t['index']}.values.{t['pos'][0]} ({vals})"
        return f"grid2d.{t['index']} values x.{t['pos'][0]}, y.{t['pos'][1]} ({vals})"

    def sweep_task_ids(self) -> list[list[str]]:
        """Task ids of every 1-D sweep, in value order."""
        out = [[] for _ in self.spec.sweeps]
        for t in self.tasks:
            if t["kind"] == "sweep":
                out[t["index"]].append(t["id"])
        return out

    def task_spec(self, task) -> dict:
        """Everything a worker needs for one task (plain, picklable)."""
        s = self.spec
        seed_every = s.slopes.seed_every_deg or 4 * s.slopes.step_deg
        return dict(task=task, base=self.base.to_dict(), base_dir=str(self.base.base_dir),
                    slopes=self.slopes, seed_every=max(1, int(round(seed_every / s.slopes.step_deg))),
                    search=s.search.model_dump(), record=s.record.model_dump(), method=s.method,
                    boundaries=s.boundaries.model_dump(),
                    robustness=None if s.robustness is None else s.robustness.model_dump())


def _referenced_files(base: WalkerParams) -> dict:
    """Content digests of the files the base model reads (a points foot's CSV)."""
    out = {}
    foot = base.foot
    f = getattr(foot, "file", None)
    if f:
        p = (Path(base.base_dir) / f)
        try:
            out[str(f)] = hashlib.sha256(p.read_bytes()).hexdigest()
        except OSError:
            out[str(f)] = None
    return out


def content_digest(study: Study) -> str:
    """Digest of what determines the results: the parsed study (without its name, file paths
    and output folder), the resolved base model, the files it reads and the task list. Moving
    the checkout or the study file does not change it."""
    spec = study.spec.model_dump(exclude={"name", "model", "output"})
    if study.spec.method == "grid":          # (the digest of a grid study is what it was before)
        spec.pop("method")
        spec.pop("boundaries")
    if spec.get("robustness") is None:       # (and of a study without robustness measures)
        spec.pop("robustness", None)
    blob = json.dumps(dict(spec=spec, base=study.base.to_dict(), files=_referenced_files(study.base),
                           slopes=study.slopes, tasks=study.tasks), sort_keys=True, allow_nan=False)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def shipped_studies_dir() -> Path:
    """The shipped example studies: package data in an installed exuwalker; in a checkout
    exuwalker/studies is a symlink to the top-level studies/ folder."""
    here = Path(__file__).resolve().parent.parent
    d = here / "studies"
    return d if d.is_dir() else here.parent / "studies"


def shipped_studies() -> dict:
    """Shipped study name -> path, sorted by name."""
    return {f.stem: f for f in sorted(shipped_studies_dir().glob("*.yaml"))}


def shipped_study(name: str) -> Optional[Path]:
    """The shipped study called ``name`` (``ci_small`` or ``ci_small.yaml``, no folder), or None."""
    n = Path(name)
    if n.parent != Path(".") or n.suffix not in ("", ".yaml", ".yml"):
        return None
    f = shipped_studies_dir() / f"{n.stem}.yaml"
    return f if f.is_file() else None


def load_study(path) -> Study:
    """Read and validate a study file, or a shipped study by its name (``exuwalker studies``);
    errors are one line ``<file>: <field> <problem>``."""
    path = Path(path)
    shipped = None if path.exists() else shipped_study(str(path))
    text, d = load_yaml(shipped or path, error=ModelError)
    st = Study(parse_study(d, shipped or path), shipped or path, text)
    st.shipped = shipped is not None
    return st


def study_from_mapping(d, where: Optional[str] = None) -> Study:
    """A study from a mapping with the keys of a study file (Python use). Its ``model`` is a
    file relative to the current folder or a shipped model's name; ``output`` may be left
    out (``results/<name>``, relative to the current folder). Errors are one line
    ``<where>: <field> <problem>`` (``where`` defaults to ``study <name>``)."""
    import yaml
    if not isinstance(d, dict):
        d = dict(d)
    d = dict(d)
    name = d.get("name")
    where = where or f"study {name}" if isinstance(name, str) else (where or "study")
    if isinstance(name, str) and name.strip() and "output" not in d:
        d["output"] = f"results/{name.strip()}"
    spec = parse_study(d, where)
    model = Path(spec.model)
    if not model.is_file() and shipped_model(spec.model) is None:
        from ..walker.params import shipped_models_dir
        names = ", ".join(sorted(f.stem for f in shipped_models_dir().glob("*.yaml")))
        raise ModelError(f"{where}: model {spec.model}: no such file and no shipped model of that name "
                         f"(shipped: {names})")
    try:
        text = yaml.safe_dump(d, sort_keys=False, allow_unicode=True)
    except yaml.YAMLError as err:
        raise ModelError(f"{where}: cannot be written as YAML ({err})") from None
    path = Path.cwd() / f"{spec.name}.yaml"             # (no such file: a mapping's stand-in)
    try:
        return Study(spec, path, text)
    except ModelError as err:                          # name the mapping, not its stand-in file
        msg = str(err)
        raise ModelError(f"{where}: {msg[len(str(path)) + 2:]}" if msg.startswith(f"{path}: ") else msg) from None


def study_from_text(text: str, where: Optional[str] = None) -> StudyFile:
    """The StudyFile of a stored study.yaml text (results folders), read as load_study does."""
    where = where or "study.yaml"
    return parse_study(parse_yaml(text, where, ModelError), where)
