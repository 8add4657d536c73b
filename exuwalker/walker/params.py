"""Parameter record of the walker (paper Fig. 2) and its YAML model files.

A model file (YAML, SI units, angles in degrees) becomes an immutable, validated
:class:`WalkerParams` (SI units, radians). Validation is done with pydantic; every error is
reported as one line naming the field and the value, raised as :class:`ModelError`.

Conventions (docs/model.md): the walker walks in +x; angles are counter-clockwise positive;
``theta_i`` is the absolute angle of thigh i (hip -> knee) from the downward vertical of the
world; ``psi_i`` = shank angle - theta_i (0 = straight leg, flexed < 0); the kneecap engages for
psi >= psi0 (eq. 2); ``slope`` (the paper's alpha) < 0 means the ground descends along +x.

Input rules (docs/model.md, "Valid values"): every number must be a finite YAML number (ints are
taken as floats; ``true``, quoted numbers such as ``"1.5"``, ``.nan`` and ``.inf`` are refused)
within bounds that no walker built or simulated here comes near, so that a slip of units or
a typo fails at load time instead of being reported as a fall:

==========================  =====================  ===================================================
quantity                    bounds                 why
==========================  =====================  ===================================================
masses                      0 < m <= 1e4 kg        ten tonnes; any positive mass below (Garcia's
                                                   nondimensional walker has a 1e-8 thigh)
lengths, COM distances      1e-4 .. 100 m          0.1 mm to 100 m (|com_offset|, foot geometry too)
segment inertia (COM)       0 .. 1e8 kg m^2        and at most mass * length^2 of the segment (no
                                                   rigid segment of that length can exceed it)
hip inertia                 0 .. 1e8 kg m^2        largest mass times largest length squared
knee stiffness              0 .. 1e9 N m/rad       beyond it the kneecap is rigid for any step size
knee damping                0 .. 1e6 N m s/rad
cap angle psi0              -90 .. 90 deg
gravity                     0 < g <= 100 m/s^2     ten times the Earth's
slope                       -45 < slope < 45 deg   no passive gait walks down a steeper slope
initial angles              -180 .. 180 deg
initial rates               -1e3 .. 1e3 rad/s      sqrt(g_max / L_min)
friction coefficient        0 < mu <= 10
==========================  =====================  ===================================================

YAML is read by :func:`load_yaml_text` / :func:`read_yaml` (one safe loader for model and
study files): UTF-8 only, at most ``MAX_YAML_BYTES``, no aliases or anchors' uses (``*name``:
a few bytes of aliases can expand to gigabytes), no duplicate keys, and ``1e3`` is a number
(YAML 1.2) rather than the string PyYAML's YAML 1.1 makes of it.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated, Any, Literal, Optional, Union

import numpy as np
import yaml

from .. import io as _io
from ..io import MAX_YAML_BYTES
from pydantic import BaseModel, ConfigDict, Field, StrictBool, StrictInt, Strict, ValidationError, field_validator

__all__ = ["ModelError", "WalkerParams", "load_model", "model_from_dict", "format_validation_error",
           "STATE_NAMES", "load_yaml_text", "read_yaml", "read_yaml_text", "MAX_YAML_BYTES"]

#: names of the minimal state x of eq. (6), in order
STATE_NAMES = ("theta1", "psi1", "theta2", "psi2", "theta1_dot", "psi1_dot", "theta2_dot", "psi2_dot")


from .errors import ModelError  # noqa: E402 (the error type of every input check, re-exported)


# ----------------------------------------------------------------------------- YAML input
def load_yaml_text(text: str, source: str) -> Any:
    """Parse YAML text with the project's one safe loader (:func:`exuwalker.io.parse_yaml`);
    any problem is a one-line :class:`ModelError`."""
    return _io.parse_yaml(text, source, ModelError)


def read_yaml_text(path: Union[str, Path]) -> str:
    """The text of a UTF-8 YAML file (:func:`exuwalker.io.read_yaml_text`), or a ModelError."""
    return _io.read_yaml_text(path, ModelError)


def read_yaml(path: Union[str, Path]) -> Any:
    """Read a YAML file with :func:`read_yaml_text` and :func:`load_yaml_text`."""
    return load_yaml_text(read_yaml_text(path), str(path))


# ----------------------------------------------------------------------------- model schema
class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, strict=False)


#: a finite number: int or float, never bool, a string, NaN or inf
Real = Annotated[float, Strict(), Field(allow_inf_nan=False)]

MASS = dict(gt=0.0, le=1e4)           # [kg] no lower bound but 0: nondimensional models (Garcia) use 1e-8
LENGTH = dict(ge=1e-4, le=100.0)      # [m]
DIST = dict(ge=0.0, le=100.0)         # [m] COM distances
INERTIA = dict(ge=0.0, le=1e8)        # [kg m^2]
ANGLE = dict(ge=-180.0, le=180.0)     # [deg]
RATE = dict(ge=-1e3, le=1e3)          # [rad/s]


class Hip(_Strict):
    """Hip mass M [kg] and moment of inertia I [kg m^2] (I decouples: frictionless hip axis)."""
    mass: Real = Field(**MASS)
    inertia: Real = Field(**INERTIA)


class Thigh(_Strict):
    """Upper leg: mass m_a [kg], inertia I_a about its COM [kg m^2], length L_a [m],
    COM distance l_a from the hip along the thigh [m]."""
    mass: Real = Field(**MASS)
    inertia: Real = Field(**INERTIA)
    length: Real = Field(**LENGTH)
    com: Real = Field(**DIST)


class Shank(_Strict):
    """Lower leg: mass m_b, inertia I_b, length L_b, COM distance l_b from the knee along the
    shank, and perpendicular COM offset l_bx (+ forward, toward the toes) [SI]."""
    mass: Real = Field(**MASS)
    inertia: Real = Field(**INERTIA)
    length: Real = Field(**LENGTH)
    com: Real = Field(**DIST)
    com_offset: Real = Field(default=0.0, ge=-100.0, le=100.0)


class Knee(_Strict):
    """Viscoelastic kneecap of eq. (2): stiffness k [N m/rad], damping c [N m s/rad], cap angle
    psi0 [deg in YAML]. ``locked`` makes the knee rigid at psi0 (compass-gait limit).
    ``cap_in_impact``: how an engaged cap acts in the heel-strike impulse. ``free`` (default,
    the consistent rigid limit of eq. 2: a finite viscoelastic torque passes no impulse) = the
    cap takes no impulse and catches the knee after the impact; this is the paper's kneecap, a
    stiff elastic stop. ``stop`` = an idealised rigid hard stop (takes a compressive impulse,
    released if it would pull): different hardware, kept for comparison."""
    stiffness: Real = Field(ge=0.0, le=1e9)
    damping: Real = Field(ge=0.0, le=1e6)
    psi0_deg: Real = Field(default=0.0, ge=-90.0, le=90.0)
    locked: StrictBool = False
    cap_in_impact: Literal["stop", "free"] = "free"


class RolloverFoot(_Strict):
    """The shipped human roll-over shape (models/feet/rollover.csv), scaled by leg length."""
    type: Literal["rollover"]
    scale: Real = Field(default=1.0, gt=0, le=100.0)


class PointsFoot(_Strict):
    """Any convex foot curve through points [[x, y], ...] in the shank frame [m] (or a CSV)."""
    type: Literal["points"]
    file: Optional[str] = None
    points: Optional[list[Annotated[list[Annotated[Real, Field(ge=-100.0, le=100.0)]],
                                    Field(min_length=2, max_length=2)]]] = None


class ArcFoot(_Strict):
    """Circular-arc foot: radius [m], centre [x, y] in the shank frame [m], and the sole from
    heel_deg to toe_deg, angles of the contact normal about the centre (0 = straight down)."""
    type: Literal["arc"]
    radius: Real = Field(**LENGTH)
    center: list[Annotated[Real, Field(ge=-100.0, le=100.0)]] = Field(min_length=2, max_length=2)
    heel_deg: Real = Field(default=-60.0, **ANGLE)
    toe_deg: Real = Field(default=60.0, **ANGLE)


class PointFoot(_Strict):
    """Point foot at ``position`` in the shank frame (default: the shank end [0, -L_b])."""
    type: Literal["point"]
    position: Optional[list[Annotated[Real, Field(ge=-100.0, le=100.0)]]] = Field(default=None, min_length=2,
                                                                                 max_length=2)


FootSpec = Union[RolloverFoot, PointsFoot, ArcFoot, PointFoot]


class Contact(_Strict):
    """Ground contact options. ``scuffing``: fail or ignore a swing foot that touches the ground
    before it is ahead of the stance foot; ``friction``: Coulomb coefficient, or null for
    unlimited friction (no slip check)."""
    scuffing: Literal["fail", "ignore"] = "fail"
    friction: Optional[Real] = Field(default=None, gt=0, le=10.0)


class InitialState(_Strict):
    """Section state just after heel strike of leg 1 (leg 1 = stance): angles in degrees,
    rates in rad/s."""
    theta1_deg: Real = Field(**ANGLE)
    psi1_deg: Real = Field(**ANGLE)
    theta2_deg: Real = Field(**ANGLE)
    psi2_deg: Real = Field(**ANGLE)
    theta1_dot: Real = Field(**RATE)
    psi1_dot: Real = Field(**RATE)
    theta2_dot: Real = Field(**RATE)
    psi2_dot: Real = Field(**RATE)


class Solver(_Strict):
    """Numerical settings. tolerance [m/s, rad/s]: the step map's local error control (error
    per unit step of the body coordinates, see exuwalker.hybrid.error_control): generalized-
    alpha takes the steps it needs, at most step_size [s] (spectral radius rho_inf); null
    switches error control off and integrates with fixed steps of step_size (an expert
    override: then nothing bounds the error). Event times located to event_tolerance [s]; a
    walking step longer than
    max_step_time [s] fails; heel strike needs the swing foot at least hs_min_distance [m] ahead
    of the stance foot; a fall is the hip below fall_height [fraction of leg length]; a stance
    knee flexed beyond knee_collapse_deg below its cap is a collapse. jacobian_update: Exudyn's
    Newton recomputes the Jacobian once per time step (modified Newton, the same solution to
    the Newton tolerance) or at every iteration. foot_constraint: auto (circular and point
    feet with Exudyn's C++ items, any other sole with the Python rolling constraint), general
    (always the Python constraint) or arcs (a non-circular sole as a chain of foot_arcs
    tangent-continuous arcs fitted to it, C++ items only). formulation: auto (the fastest one
    valid for the model: tree for point feet with locked knees, arc_tree for circular-arc or
    point feet with free knees, else bodies), bodies (five rigid bodies, generalized-alpha),
    tree (point feet and locked knees: single stance in minimal coordinates on Exudyn's
    explicit adaptive DOPRI5 with relative and absolute tolerance tree_tolerance; see
    exuwalker.exudyn.tree) or arc_tree (circular-arc or point feet, free knees: single stance
    in minimal coordinates rooted at the stance arc's centre on DOPRI5 with absolute tolerance
    arc_tree_tolerance [m, rad, m/s, rad/s]; see exuwalker.exudyn.arc_tree)."""
    step_size: Real = Field(default=1e-3, ge=1e-6, le=0.1)
    tolerance: Optional[Real] = Field(default=3e-5, ge=1e-14, le=1.0)
    rho_inf: Real = Field(default=0.85, gt=0, le=1)
    newton_tolerance: Real = Field(default=1e-10, gt=0, le=1e-2)
    event_tolerance: Real = Field(default=1e-10, gt=0, le=1e-2)
    max_step_time: Real = Field(default=4.0, gt=0, le=1e3)
    hs_min_distance: Real = Field(default=0.02, ge=0, le=100.0)
    fall_height: Real = Field(default=0.5, gt=0, lt=1)
    knee_collapse_deg: Real = Field(default=10.0, gt=0, le=180.0)
    kneecap_function: Literal["symbolic", "python"] = "symbolic"
    foot_constraint: Literal["auto", "general", "arcs"] = "auto"
    foot_arcs: StrictInt = Field(default=16, ge=1, le=200)
    formulation: Literal["auto", "bodies", "tree", "arc_tree"] = "auto"
    tree_tolerance: Real = Field(default=1e-10, ge=1e-12, le=1e-2)
    arc_tree_tolerance: Real = Field(default=1e-6, ge=1e-12, le=1e-2)
    restart_step_size: Real = Field(default=2e-5, ge=1e-8, le=0.1)
    restart_window: Real = Field(default=1e-3, ge=0, le=10.0)
    jacobian_update: Literal["every_step", "every_iteration"] = "every_step"


class ModelFile(_Strict):
    name: str = "walker"
    gravity: Real = Field(default=9.81, gt=0, le=100.0)
    slope_deg: Real = 0.0
    hip: Hip
    thigh: Thigh
    shank: Shank
    knee: Knee
    foot: FootSpec = Field(discriminator="type")
    contact: Contact = Contact()
    initial_state: Optional[InitialState] = None
    solver: Solver = Solver()

    @field_validator("slope_deg")
    @classmethod
    def _slope(cls, v):
        if not -45.0 < v < 45.0:
            raise ValueError("must be between -45 and 45 degrees")
        return v


class WalkerParams:
    """Immutable, validated parameter record in SI units and radians.

    Attributes mirror the paper: ``M, I, m_a, I_a, L_a, l_a, m_b, I_b, L_b, l_b, l_bx, k, c,
    psi0, g, slope`` (rad), plus ``knee_locked``, ``cap_in_impact``, ``foot`` (the spec),
    ``contact``, ``solver``, ``x0`` (initial section state, eq. 6, rad and rad/s or None),
    ``source`` (file path or None) and ``name``. ``replace(**changes)`` makes a modified copy
    (dotted model-file names or paper names)."""

    def __init__(self, spec: ModelFile, source: Optional[str] = None, base_dir: Optional[Path] = None):
        object.__setattr__(self, "_spec", spec)
        object.__setattr__(self, "source", source)
        object.__setattr__(self, "base_dir", Path(base_dir) if base_dir else Path.cwd())
        s = spec
        vals = dict(name=s.name, g=s.gravity, slope=math.radians(s.slope_deg),
                    M=s.hip.mass, I=s.hip.inertia,
                    m_a=s.thigh.mass, I_a=s.thigh.inertia, L_a=s.thigh.length, l_a=s.thigh.com,
                    m_b=s.shank.mass, I_b=s.shank.inertia, L_b=s.shank.length, l_b=s.shank.com,
                    l_bx=s.shank.com_offset, k=s.knee.stiffness, c=s.knee.damping,
                    psi0=math.radians(s.knee.psi0_deg), knee_locked=s.knee.locked,
                    cap_in_impact=s.knee.cap_in_impact, foot=s.foot, contact=s.contact,
                    solver=s.solver)
        if s.initial_state is not None:
            i = s.initial_state
            x0 = np.array([math.radians(i.theta1_deg), math.radians(i.psi1_deg),
                           math.radians(i.theta2_deg), math.radians(i.psi2_deg),
                           i.theta1_dot, i.psi1_dot, i.theta2_dot, i.psi2_dot])
            x0.setflags(write=False)
        else:
            x0 = None
        vals["x0"] = x0
        for k, v in vals.items():
            object.__setattr__(self, k, v)

    def __setattr__(self, key, value):
        raise AttributeError("WalkerParams is immutable; use replace()")

    def __reduce__(self):
        return (_rebuild, (self._spec.model_dump(), self.source, str(self.base_dir)))

    @property
    def leg_length(self) -> float:
        """L = L_a + L_b [m]."""
        return self.L_a + self.L_b

    def to_dict(self) -> dict:
        """The model file content (YAML units) as a plain dict."""
        return self._spec.model_dump(exclude_none=True)

    def replace(self, **changes) -> "WalkerParams":
        """Copy with changes given by dotted model-file names (``thigh.inertia=0.01``,
        ``slope_deg=-3``) or by the paper's names (``I_a=0.01``, ``slope=-0.05`` in rad,
        ``psi0`` in rad, ``x0=array``). A slope change turns the initial_state's thigh angles
        with the ground (same pose relative to the slope) unless ``x0`` is given too."""
        d = self._spec.model_dump()
        old_slope = d["slope_deg"]
        for key, val in changes.items():
            path = _PAPER_NAMES.get(key, key)
            if key in ("slope", "psi0"):
                val = math.degrees(val)
            if key == "x0":
                if val is None:
                    d["initial_state"] = None
                    continue
                val = np.asarray(val, float)
                d["initial_state"] = {n + ("_deg" if i < 4 else ""): float(math.degrees(v) if i < 4 else v)
                                      for i, (n, v) in enumerate(zip(STATE_NAMES, val))}
                continue
            node = d
            parts = path.split(".")
            for p in parts[:-1]:
                if not isinstance(node.get(p), dict):
                    raise ModelError(f"{path}: unknown parameter")
                node = node[p]
            if parts[-1] not in node and parts[-1] not in _optional_keys(parts):
                raise ModelError(f"{path}: unknown parameter")
            node[parts[-1]] = val
        ds = d["slope_deg"] - old_slope
        if ds and "x0" not in changes and d.get("initial_state"):
            # keep the initial pose relative to the ground: world thigh angles turn with it
            d["initial_state"]["theta1_deg"] += ds
            d["initial_state"]["theta2_deg"] += ds
        return model_from_dict(d, source=self.source, base_dir=self.base_dir)

    def get(self, dotted: str) -> Any:
        """Value of a dotted model-file name (YAML units), e.g. ``thigh.inertia``."""
        node = self._spec.model_dump()
        for p in _PAPER_NAMES.get(dotted, dotted).split("."):
            if not isinstance(node, dict) or p not in node:
                raise ModelError(f"{dotted}: unknown parameter")
            node = node[p]
        return node

    def __repr__(self):
        return f"WalkerParams(name={self.name!r}, slope={math.degrees(self.slope):.4g} deg)"

    def __eq__(self, other):
        return isinstance(other, WalkerParams) and self._spec == other._spec

    def __hash__(self):
        return hash(yaml.safe_dump(self._spec.model_dump(), sort_keys=True))


def _optional_keys(parts):
    return {"friction", "position", "file", "points", "scale", "heel_deg", "toe_deg"}


#: paper symbols -> dotted model-file names
_PAPER_NAMES = {"M": "hip.mass", "I": "hip.inertia", "m_a": "thigh.mass", "I_a": "thigh.inertia",
                "L_a": "thigh.length", "l_a": "thigh.com", "m_b": "shank.mass", "I_b": "shank.inertia",
                "L_b": "shank.length", "l_b": "shank.com", "l_bx": "shank.com_offset",
                "k": "knee.stiffness", "c": "knee.damping", "psi0": "knee.psi0_deg",
                "psi0_deg": "knee.psi0_deg", "g": "gravity", "slope": "slope_deg"}


def _rebuild(d, source, base_dir):
    return model_from_dict(d, source=source, base_dir=base_dir)


_MSG = {"greater_than": "must be > {gt}", "greater_than_equal": "must be >= {ge}",
        "less_than": "must be < {lt}", "less_than_equal": "must be <= {le}",
        "extra_forbidden": "unknown key", "missing": "is required",
        "float_parsing": "must be a number", "float_type": "must be a number",
        "bool_parsing": "must be true or false", "bool_type": "must be true or false",
        "string_type": "must be a string", "list_type": "must be a list",
        "literal_error": "must be one of {expected}", "model_type": "must be a mapping",
        "dict_type": "must be a mapping", "model_attributes_type": "must be a mapping", "union_tag_invalid": "must be one of {expected_tags}",
        "union_tag_not_found": "needs a 'type' key", "finite_number": "must be a finite number",
        "int_type": "must be an integer", "int_parsing": "must be an integer",
        "int_from_float": "must be an integer", "too_short": "must have {min_length} items",
        "too_long": "must have {max_length} items"}


#: why the solver's bounds are where they are (appended to a bound error of these keys); the
#: lower bounds are where a more accurate setting stops working (docs/model.md, "Valid values")
_RANGE_NOTES = {
    "solver.step_size": "valid 1e-06 .. 0.1 s: at 1e-8 s the nominal walker's first step ends in a spurious "
                        "stance lift-off at 1 ms, and below 1e-6 s a walking step takes minutes",
    "solver.restart_step_size": "valid 1e-08 .. 0.1 s: at 1e-10 s Exudyn's Newton iteration fails at the first "
                                "restart, at 1e-9 s the restart windows take minutes per walking step",
    "solver.tolerance": "valid 1e-14 .. 1, or null for fixed steps: measured down to 1e-14, where a walking "
                        "step takes two minutes",
    "search.stall_tol": "valid 1e-06 .. 0.0001: Newton stalls on the step map's noise floor, measured up to "
                        "3.2e-7; below 1e-6 the verdict would depend on where a machine's floor lies",
    "solver.tree_tolerance": "valid 1e-12 .. 0.01: at 1e-14 DOPRI5 reaches its minimum step and goes on with a "
                             "larger error than asked for",
}

_BOUNDS = ("greater_than", "greater_than_equal", "less_than", "less_than_equal")
_UNITS = {"mass": "kg", "inertia": "kg m^2", "length": "m", "com": "m", "com_offset": "m", "radius": "m",
          "stiffness": "N m/rad", "damping": "N m s/rad", "gravity": "m/s^2", "hs_min_distance": "m",
          "step_size": "s", "event_tolerance": "s", "max_step_time": "s", "restart_step_size": "s",
          "restart_window": "s"}


def _unit(key: str) -> str:
    """Unit of a model-file key as written in the file ('' if none)."""
    if key.endswith("_deg"):
        return "deg"
    if key.endswith("_dot"):
        return "rad/s"
    return _UNITS.get(key, "")


def format_validation_error(err: ValidationError, units: bool = False) -> str:
    """First pydantic error as one line: ``thigh.mass must be > 0, got -1`` (``units``: the
    bound with the unit of a model-file key, ``thigh.mass must be > 0 kg, got -1``)."""
    e = err.errors()[0]
    parts = list(e["loc"])
    if len(parts) >= 2 and parts[0] == "foot" and parts[1] in ("rollover", "points", "arc", "point"):
        del parts[1]                  # pydantic's union tag is not part of the YAML path
    if e["type"] in ("union_tag_invalid", "union_tag_not_found"):
        parts.append("type")
        e = dict(e, input=(e.get("input") or {}).get("type") if isinstance(e.get("input"), dict) else e.get("input"))
    loc = ".".join(str(p) for p in parts)
    tmpl = _MSG.get(e["type"])
    ctx = e.get("ctx", {}) or {}
    ctx = {k: (f"{v:g}" if isinstance(v, float) else v) for k, v in ctx.items()}
    if tmpl:
        try:
            msg = tmpl.format(**ctx)
        except (KeyError, IndexError):
            msg = tmpl
    else:
        msg = e["msg"].lower()
    if e["type"] == "value_error":
        msg = str(ctx.get("error", e["msg"]))
    elif units and e["type"] in _BOUNDS and parts and _unit(str(parts[-1])):
        msg += " " + _unit(str(parts[-1]))
    note = _RANGE_NOTES.get(loc) if e["type"] in _BOUNDS else None
    got = e.get("input")
    if e["type"] == "float_type" and isinstance(got, str) and _parses_as_float(got):
        msg += " (unquoted)"
    elif e["type"] in ("too_short", "too_long"):
        msg = f"must have {ctx.get('min_length', ctx.get('max_length'))} items"
    tail = "" if e["type"] in ("missing", "model_type") or isinstance(got, dict) else f", got {got!r}"
    if e["type"] == "missing":
        # a misspelt required key shows up as the key missing plus an unknown key beside it
        typo = next((x["loc"][-1] for x in err.errors()[1:] if x["type"] == "extra_forbidden"
                     and tuple(x["loc"][:-1]) == tuple(e["loc"][:-1])), None)
        if typo is not None:
            where = ".".join(str(p) for p in parts[:-1])
            tail = f" ({where + ' has' if where else 'there is'} the unknown key {typo!r}: a typo?)"
    return f"{loc or 'model'} {msg}{tail}" + (f" ({note})" if note else "")


def _parses_as_float(s: str) -> bool:
    try:
        float(s)
        return True
    except ValueError:
        return False


def model_from_dict(d: dict, source: Optional[str] = None, base_dir: Optional[Path] = None) -> WalkerParams:
    """Validate a model dict (YAML units) and build the parameter record; the foot curve and the
    initial state are checked too (convexity, swing foot above ground)."""
    if not isinstance(d, dict):
        raise ModelError("model file must be a YAML mapping")
    try:
        spec = ModelFile.model_validate(d)
    except ValidationError as err:
        raise ModelError(format_validation_error(err, units=True)) from None
    from .checks import check_initial_state, check_segments, check_shank_and_foot
    check_segments(spec)
    p = WalkerParams(spec, source=source, base_dir=base_dir)
    # foot geometry and initial state checks need the foot module (pure geometry)
    from .feet import rolling_foot, FootError
    try:
        foot = rolling_foot(p)               # the sole as the model rolls it
    except FootError as err:
        raise ModelError(str(err)) from None
    if spec.solver.formulation == "tree":
        # the minimal-coordinate tree holds only a point foot and straight knees
        # (exuwalker.exudyn.tree_system): say so here, not in a traceback when the step map is built
        arc = foot.as_arc()
        if arc is None or arc[1] != 0.0:
            raise ModelError(f"solver.formulation: tree needs point feet (foot.type: point), got foot.type "
                             f"{spec.foot.type}")
        if not p.knee_locked:
            raise ModelError("solver.formulation: tree needs locked knees (knee.locked: true), got knee.locked false")
    if spec.solver.formulation == "arc_tree":
        # the arc tree rolls one circular arc (or a point) per foot and has free knees
        # (exuwalker.exudyn.arc_tree_system)
        from .feet import ArcChainFoot
        if foot.as_arc() is None and not isinstance(foot, ArcChainFoot):
            raise ModelError(f"solver.formulation: arc_tree needs a circular-arc or point foot, or an arc chain "
                             f"(solver.foot_constraint: arcs), got a non-circular foot.type {spec.foot.type} with "
                             f"solver.foot_constraint {spec.solver.foot_constraint}")
        if p.knee_locked:
            raise ModelError("solver.formulation: arc_tree needs free knees (knee.locked: false), got knee.locked true")
        if spec.solver.foot_constraint == "general":
            raise ModelError("solver.formulation: arc_tree rolls the foot with Exudyn's C++ items, got "
                             "solver.foot_constraint general")
    check_shank_and_foot(p, foot)            # cross-field rules: exuwalker.walker.checks
    if p.x0 is not None:
        check_initial_state(p, foot, p.x0)
    return p


def shipped_models_dir() -> Path:
    """The shipped models: package data in an installed exuwalker; in a checkout
    exuwalker/models is a symlink to the top-level models/ folder."""
    package = Path(__file__).resolve().parents[1]        # exuwalker/
    d = package / "models"
    return d if d.is_dir() else package.parent / "models"


def shipped_model(name: str) -> Optional[Path]:
    """The shipped model called ``name`` (``nominal`` or ``nominal.yaml``, no folder), or None."""
    n = Path(name)
    if n.parent != Path(".") or n.suffix not in ("", ".yaml", ".yml"):
        return None
    f = shipped_models_dir() / f"{n.stem}.yaml"
    return f if f.is_file() else None


def load_model(path: Union[str, Path], **overrides) -> WalkerParams:
    """Read and validate a model YAML file; ``overrides`` as in :meth:`WalkerParams.replace`."""
    path = Path(path)
    d = read_yaml(path)
    try:
        p = model_from_dict(d, source=str(path), base_dir=path.parent)
        return p.replace(**overrides) if overrides else p
    except ModelError as err:
        raise ModelError(f"{path}: {err}") from None
