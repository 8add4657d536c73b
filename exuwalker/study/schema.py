"""The study file (docs/studies.md) as pydantic models: strict types (no quoted numbers, no
booleans for numbers), finite numbers only, unknown keys forbidden. :func:`parse_study`
turns a YAML mapping into a :class:`StudyFile` or raises one line naming the field."""
from __future__ import annotations

import math
from typing import Annotated, Any, Literal, Optional, Union

import numpy as np
from pydantic import BaseModel, ConfigDict, Discriminator, Field, Tag, ValidationError, model_validator

from ..analysis.shooting import ACCEPT_TOL
from ..walker.params import ModelError, format_validation_error

__all__ = ["StudyFile", "Robustness", "Boundaries", "Range", "Axis", "Grid2D", "Slopes", "Search", "Record", "parse_study",
           "axis_values", "slope_count", "slope_grid", "MAX_VALUES", "MAX_SLOPES"]

#: at most this many values on one axis, and this many slopes per task
MAX_VALUES = 10_000
MAX_SLOPES = 100_000


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True, allow_inf_nan=False)


class Range(_Strict):
    """``num`` values from ``start`` to ``stop`` (inclusive), linear or logarithmic."""
    start: float
    stop: float
    num: int = Field(ge=1, le=MAX_VALUES)
    scale: Literal["linear", "log"] = "linear"

    @model_validator(mode="after")
    def _log_positive(self):
        if self.scale == "log" and (self.start <= 0 or self.stop <= 0):
            raise ValueError("log scale needs start and stop > 0")
        if self.num == 1 and self.start != self.stop:
            raise ValueError(f"num 1 gives the one value start ({self.start:g}) and ignores stop "
                             f"({self.stop:g}): give num >= 2, or stop equal to start")
        if self.num > 1 and self.start == self.stop:
            raise ValueError(f"start and stop are the same ({self.start:g}): num {self.num} would repeat one value")
        return self


def _values_kind(v):
    return "range" if isinstance(v, dict) or isinstance(v, Range) else "list"


Values = Annotated[Union[Annotated[Range, Tag("range")],
                         Annotated[list[float], Field(min_length=1, max_length=MAX_VALUES), Tag("list")]],
                   Discriminator(_values_kind)]


class Axis(_Strict):
    """One swept parameter: a dotted model-file name (``thigh.inertia``) or a paper symbol
    (``I_a``), its values, an optional axis label (with units) and log axis flag."""
    parameter: str
    values: Values
    label: Optional[str] = None
    log: Optional[bool] = None


class Grid2D(_Strict):
    """Two-parameter sweep; ``color``: min_stable_slope (the stable slope closest to level
    ground) or window_width (total width of the stable slope set) [deg]."""
    x: Axis
    y: Axis
    color: Literal["min_stable_slope", "window_width"] = "min_stable_slope"


class Slopes(_Strict):
    """Slope grid [deg] from start_deg to stop_deg (inclusive) in steps of step_deg; the coarse
    seeding grid every seed_every_deg (default 4 steps). Slopes lie in (-45, 45) deg."""
    start_deg: float = Field(gt=-45, lt=45)
    stop_deg: float = Field(gt=-45, lt=45)
    step_deg: float = Field(gt=0)
    seed_every_deg: Optional[float] = Field(default=None, gt=0)

    @model_validator(mode="after")
    def _size(self):
        n = slope_count(self)
        if n > MAX_SLOPES:
            raise ValueError(f"{n} slopes from {self.start_deg:g} to {self.stop_deg:g} deg in steps of "
                             f"{self.step_deg:g} deg exceed the limit of {MAX_SLOPES} per task")
        return self


class Search(_Strict):
    """Solver settings of a task: parameter continuation substeps for the farthest value,
    Newton tolerance |P(x) - x| and iteration limits (seeds get fewer iterations). The default
    tolerance 1e-7 keeps the Newton error of a fixed point (<= |(I - J)^-1| x 1e-7, ~5e-7 for the
    nominal) far below its integration error (error_estimate, ~1e-5 at the default
    solver.tolerance); at 1e-9 the error-controlled map's 1e-8 jitter between frozen schedules
    left converging points unconverged (measured: residuals stalling at 5e-8). A Newton
    iteration that stalls below ``stall_tol`` (1e-6, ten times below the fixed point's
    integration error, error_estimate ~1e-5) counts as converged and says so in its reason:
    on some designs the frozen map's floor lies above 1e-7 (measured: stalls at 1.7e-7 to
    3.2e-7 for l_bx = 0.03 m), and calling those gaits "no gait" split windows in two."""
    substeps: int = Field(default=4, ge=1, le=50)
    tol: float = Field(default=1e-7, gt=0)
    # the CLI's and the API's rule too; below ACCEPT_TOL the verdict would depend on the map's
    # floor (measured: stall_tol 1e-13 made the first design at -2.25 deg "no gait")
    stall_tol: float = Field(default=ACCEPT_TOL, ge=ACCEPT_TOL, le=1e-4)

    @model_validator(mode="after")
    def _tol_below_stall(self):
        if self.tol > self.stall_tol:
            raise ValueError(f"must have tol <= stall_tol ({self.stall_tol:g}), got tol {self.tol:g}")
        return self
    max_iter: int = Field(default=25, ge=1, le=1000)
    seed_max_iter: int = Field(default=12, ge=1, le=1000)
    stability: Literal["central", "forward", "tangent"] = "forward"   # multipliers' Jacobian (gait.shoot)


class Record(_Strict):
    """Optional columns of each row (converged, stable, multipliers, period, step_length,
    speed and the reason are always recorded)."""
    fixed_point: bool = True
    metrics: bool = True
    events: bool = False


class Boundaries(_Strict):
    """Settings of ``method: boundaries``: window ends located to ``slope_tol_deg`` [deg];
    ``dip_margin``: a minimum of max |lambda| below 1 + dip_margin between unstable coarse
    gaits is searched for a narrow stable window; ``error_estimate``: the integration error of
    each located end (slope error of stability boundaries); ``period_two``: look for a
    period-two gait past each period doubling (``all`` values, only at the ``nominal`` value
    of each sweep, or ``none``: a check costs about as much as the rest of the value); ``seed_rounds``: passes that seed a value from
    its neighbours' windows that it lacks; ``closing_bisections``: where a window is seen at
    one value and not at the next, the parameter interval is halved this many times to find
    where it closes (each half a probe at an intermediate value); ``arclength_steps``: every
    stability or constraint curve is traced between neighbouring values by pseudo-arclength
    continuation in about this many steps (the last lands on the next value and is compared
    with the end located there; 0: no tracing, the curves are polylines through the values),
    for the boundary types in ``arclength_types`` (default the stability types; the constraint
    types scuffing and knee_collapse can be added: on the first design's Fig. 7 75 of 100
    scuffing pieces agreed, the others failed because a Newton guess from a gait at zero
    clearance scuffs at the next parameter value, and they cost 73 % of the pass)."""
    slope_tol_deg: float = Field(default=0.01, gt=0, le=1.0)
    dip_margin: float = Field(default=0.05, ge=0, le=1.0)
    error_estimate: bool = True
    period_two: Literal["all", "nominal", "none"] = "all"
    seed_rounds: int = Field(default=2, ge=0, le=10)
    closing_bisections: int = Field(default=2, ge=0, le=6)
    arclength_steps: int = Field(default=2, ge=0, le=20)
    arclength_types: list[Literal["fold", "period_doubling", "neimark_sacker", "scuffing", "knee_collapse"]] = \
        ["fold", "period_doubling", "neimark_sacker"]


class Robustness(_Strict):
    """Robustness measures at every stable gait point (issue 33,
    :mod:`exuwalker.analysis.robustness`): ``measures`` (d_max, u_max [m], I_max, I_min [N s],
    gsn [s/m] with gsn_step_length [m/m]); the edges located to ``rel_tol`` (relative bracket
    length), with a scan of ``scan_points`` walks beyond each edge for survival islands (0:
    none) and the bracket re-checked at a tighter integration tolerance (``recheck``); a walk
    survives ``n_steps`` steps. The card is computed serially inside each task (the tasks run
    in parallel)."""
    measures: list[Literal["d_max", "u_max", "I_max", "I_min", "gsn", "gsn_step_length"]] = \
        Field(min_length=1, max_length=6)
    rel_tol: float = Field(default=0.005, gt=0, lt=1)
    scan_points: int = Field(default=0, ge=0, le=50)
    recheck: bool = True
    n_steps: int = Field(default=50, ge=1, le=1000)


class StudyFile(_Strict):
    name: str
    method: Literal["grid", "boundaries"] = "grid"
    model: str
    model_overrides: dict[str, Any] = {}     # checked in parse_study, then by the model
    sweeps: list[Axis] = []
    grid2d: list[Grid2D] = []
    slopes: Slopes
    search: Search = Search()
    boundaries: Boundaries = Boundaries()
    record: Record = Record()
    robustness: Optional[Robustness] = None
    output: str = "results/study"


def slope_count(s: Slopes) -> int:
    """Number of grid slopes (without building the grid)."""
    return int(math.floor(abs(s.stop_deg - s.start_deg) / s.step_deg + 1e-9)) + 1


def slope_grid(s: Slopes) -> list[float]:
    """The slope grid [deg], start to stop inclusive."""
    sign = 1.0 if s.stop_deg >= s.start_deg else -1.0
    return [float(np.round(s.start_deg + sign * k * s.step_deg, 10)) for k in range(slope_count(s))]


def axis_values(ax: Axis) -> list[float]:
    """The values of a swept axis, in file order."""
    v = ax.values
    if isinstance(v, Range):
        out = np.geomspace(v.start, v.stop, v.num) if v.scale == "log" else np.linspace(v.start, v.stop, v.num)
        return [float(np.round(x, 12)) for x in out]
    return [float(x) for x in v]


#: pydantic error types the model formatter does not know, in the study's words
_EXTRA = {"finite_number": "must be a finite number", "too_short": "must not be empty",
          "too_long": f"has too many values (at most {MAX_VALUES})",
          "int_parsing": "must be an integer", "int_type": "must be an integer",
          "int_from_float": "must be an integer"}
#: union member tags pydantic puts into the field path (not part of the YAML path)
_TAGS = {"range", "list", "bool", "int", "float", "str"}


def _one_line(err: ValidationError) -> str:
    """First error as one line in the words of params.format_validation_error, with union
    member tags dropped from the field path."""
    def untagged(x):
        return dict(x, loc=tuple(p for p in x["loc"] if not (isinstance(p, str) and (p in _TAGS or "[" in p))))
    errs = [untagged(x) for x in err.errors()]
    e, loc = errs[0], errs[0]["loc"]
    if e["type"] in _EXTRA:
        got = e.get("input")
        return f"{'.'.join(map(str, loc)) or 'study'} {_EXTRA[e['type']]}, got {got!r}"

    class _One:
        def errors(self):
            return errs
    msg = format_validation_error(_One())
    return "study" + msg[len("model"):] if not loc else msg


def _inconsistent(spec: StudyFile, d: dict) -> str:
    """What makes a study that passed the field checks meaningless ('' if nothing): a
    blank name, model or output, no sweep at all, a slope grid that does not reach its
    stop, a seeding grid off the slope grid, boundaries settings without method: boundaries,
    a location tolerance not below the coarse step, an arclength type listed twice."""
    for key in ("name", "model", "output"):
        if not getattr(spec, key).strip():
            return f"{key} must not be empty, got {getattr(spec, key)!r}"
    if not spec.sweeps and not spec.grid2d:
        return "sweeps: a study needs at least one sweep (sweeps:) or 2-D sweep (grid2d:), got none"
    s = spec.slopes
    k = abs(s.stop_deg - s.start_deg) / s.step_deg
    if abs(k - round(k)) > 1e-6 * max(1.0, k):
        end = s.start_deg + math.copysign(math.floor(k) * s.step_deg, s.stop_deg - s.start_deg)
        return (f"slopes.stop_deg {s.stop_deg:g} is not on the grid from {s.start_deg:g} deg in steps of "
                f"{s.step_deg:g} deg (it would end at {end:g} deg: give that, or a step that divides the range)")
    if s.seed_every_deg is not None:
        r = s.seed_every_deg / s.step_deg
        if r < 1.0 - 1e-9 or abs(r - round(r)) > 1e-6 * r:
            return f"slopes.seed_every_deg must be a multiple of slopes.step_deg ({s.step_deg:g}), got {s.seed_every_deg:g}"
    if spec.method == "grid" and "boundaries" in d:
        return "boundaries: settings of method: boundaries, but the study's method is grid (add method: boundaries, " \
               "or remove them)"
    b = spec.boundaries
    if spec.method == "boundaries" and b.slope_tol_deg >= s.step_deg:
        return (f"boundaries.slope_tol_deg must be smaller than the coarse slope step slopes.step_deg "
                f"({s.step_deg:g}), got {b.slope_tol_deg:g}")
    dup = [t for i, t in enumerate(b.arclength_types) if t in b.arclength_types[:i]]
    if dup:
        return f"boundaries.arclength_types lists {dup[0]} twice, got {list(b.arclength_types)}"
    r = spec.robustness
    if r is not None:
        dup = [m for i, m in enumerate(r.measures) if m in r.measures[:i]]
        if dup:
            return f"robustness.measures lists {dup[0]} twice, got {list(r.measures)}"
        if not spec.record.fixed_point:
            return "robustness: the measures start from each gait's fixed point: record.fixed_point must be true, got false"
    return ""


def parse_study(d, where) -> StudyFile:
    """Validate a study mapping; errors are one line ``<where>: <field> <problem>, got <value>``."""
    if not isinstance(d, dict):
        raise ModelError(f"{where}: study file must be a YAML mapping")
    try:
        spec = StudyFile.model_validate(d)
    except ValidationError as err:
        raise ModelError(f"{where}: {_one_line(err)}") from None
    why = _inconsistent(spec, d)
    if why:
        raise ModelError(f"{where}: {why}")
    for key, val in spec.model_overrides.items():
        if isinstance(val, float) and not math.isfinite(val):
            raise ModelError(f"{where}: model_overrides.{key} must be a finite number, got {val!r}")
        if val is not None and not isinstance(val, (bool, int, float, str)):
            raise ModelError(f"{where}: model_overrides.{key} must be a number, true/false, a word or null, "
                             f"got {val!r}")
    return spec
