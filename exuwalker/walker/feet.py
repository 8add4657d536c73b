"""Foot curves: pure geometry of a convex foot fixed to the shank (no Exudyn).

Shank frame: origin at the knee, x perpendicular to the shank pointing forward (toes), y along
the shank from ankle to knee, so sole points have y near -L_b. Lengths in m, angles in rad.

A foot rolling on the ground line touches it where its outward normal points straight down.
For a shank at angle ``phi`` (relative to the ground line), that is the curve point whose
body-frame normal angle is ``a = -pi/2 - phi``. :meth:`Foot.contact` returns that point
p(a) (shank frame) and the arc length S(a) of the sole up to it; outside the sole the
contact stays at the heel or toe end (the foot pivots about its corner). The rolling
constraint (no slip, no sink) then reads [paper eq. (3), ref. 21]

    g_x = x_knee + (R(phi) p)_x - S - X0 = 0,   g_y = y_knee + (R(phi) p)_y = 0,

and its Jacobian w.r.t. (x_knee, y_knee, phi) is exactly [[1, 0, -r_y], [0, 1, r_x]],
r = R(phi) p: the curvature terms cancel (dS/da = |dp/da|).
"""
from __future__ import annotations

import math
from abc import ABC, abstractmethod
from pathlib import Path

import numpy as np
from scipy.interpolate import CubicSpline

__all__ = ["Foot", "PointFoot", "ArcFoot", "PointsFoot", "ArcChainFoot", "FootError", "make_foot", "rolling_foot",
           "ROLLOVER_CSV", "load_points_csv"]

ROLLOVER_CSV = Path(__file__).resolve().parents[1] / "data" / "rollover.csv"


class FootError(ValueError):
    """Invalid foot geometry; one line naming the field."""


class Foot(ABC):
    """Convex foot curve in the shank frame. Subclasses define :meth:`contact`."""

    #: body-frame normal angles of the heel and toe ends of the sole [rad]
    a_heel: float = -math.pi / 2
    a_toe: float = -math.pi / 2

    @abstractmethod
    def contact(self, phi: float) -> tuple[float, float, float]:
        """Contact point (px, py) in the shank frame and rolled arc length S [m] for a shank at
        angle ``phi`` [rad] relative to the ground line."""

    def contact_angle(self, phi: float) -> float:
        """Body-frame normal angle of the contact point (clamped to the sole) [rad]."""
        a = -math.pi / 2 - phi
        return min(max(a, self.a_heel), self.a_toe)

    def on_sole(self, phi: float) -> bool:
        """True while the contact lies inside the sole (not pivoting about heel or toe)."""
        a = -math.pi / 2 - phi
        return self.a_heel <= a <= self.a_toe

    def as_arc(self):
        """(centre, radius) if this foot is a circular arc (radius 0: a point), else None."""
        return None

    def outline(self, n: int = 60) -> np.ndarray:
        """(n, 2) points of the sole from heel to toe, shank frame [m], for drawing."""
        out = []
        for a in np.linspace(self.a_heel, self.a_toe, n):
            px, py, _ = self.contact(-math.pi / 2 - a)
            out.append((px, py))
        return np.array(out)

    def lowest(self, phi: float) -> tuple[float, float]:
        """Lowest point of the foot relative to the knee along the ground normal, rotated into
        the ground frame: returns (r_x, r_y) = R(phi) p."""
        px, py, _ = self.contact(phi)
        c, s = math.cos(phi), math.sin(phi)
        return c * px - s * py, s * px + c * py


class PointFoot(Foot):
    """A point foot at ``position`` (shank frame): a pure pivot, S = 0."""

    def __init__(self, position):
        self.p = (float(position[0]), float(position[1]))

    def contact(self, phi):
        return self.p[0], self.p[1], 0.0

    def as_arc(self):
        return self.p, 0.0

    def outline(self, n=2):
        return np.array([self.p])


class ArcFoot(Foot):
    """Circular arc of ``radius`` about ``center`` (shank frame) from normal angle heel to toe,
    angles measured about the centre from straight down (0) [rad]."""

    def __init__(self, radius, center, heel=-math.pi / 3, toe=math.pi / 3):
        if not heel < toe:
            raise FootError(f"foot.heel_deg must be < foot.toe_deg, got {math.degrees(heel):g} >= {math.degrees(toe):g}")
        self.r = float(radius)
        self.c = (float(center[0]), float(center[1]))
        self.a_heel = -math.pi / 2 + heel
        self.a_toe = -math.pi / 2 + toe

    def as_arc(self):
        return self.c, self.r

    def contact(self, phi):
        a = min(max(-math.pi / 2 - phi, self.a_heel), self.a_toe)
        return (self.c[0] + self.r * math.cos(a), self.c[1] + self.r * math.sin(a),
                self.r * (a + math.pi / 2))


class PointsFoot(Foot):
    """Convex sole through points (shank frame, heel to toe or toe to heel), interpolated C2.

    The points are joined by a cubic spline in arc length (C2); the tangent angle along it must
    increase strictly (convexity, checked). The curve is then re-tabulated as p(a), S(a) over
    the normal angle a on a uniform grid and fitted with C2 cubic splines, so contact() is
    O(1) and the rolling constraint is C2 in the coordinates (a piecewise-linear table makes
    the normal force noisy)."""

    n_table = 400

    def __init__(self, points, field="foot.points"):
        P = np.asarray(points, dtype=float)
        if P.ndim != 2 or P.shape[1] != 2:
            raise FootError(f"{field} must be a list of [x, y] pairs, got shape {P.shape}")
        if len(P) < 5:
            raise FootError(f"{field} needs at least 5 points, got {len(P)}")
        if not np.all(np.isfinite(P)):
            raise FootError(f"{field} must be finite numbers")
        d = np.diff(P, axis=0)
        seg = np.hypot(d[:, 0], d[:, 1])
        if np.any(seg <= 1e-12):
            raise FootError(f"{field}: repeated point at index {int(np.argmin(seg)) + 1}")
        cross = d[:-1, 0] * d[1:, 1] - d[:-1, 1] * d[1:, 0]
        if np.all(cross < 0):                 # given toe -> heel: reverse to counter-clockwise
            P, d, seg = P[::-1], -d[::-1], seg[::-1]
            cross = d[:-1, 0] * d[1:, 1] - d[:-1, 1] * d[1:, 0]
        if not np.all(cross > 0):
            bad = int(np.argmax(cross <= 0)) + 1
            raise FootError(f"{field} is not convex at point {bad} ({P[bad, 0]:g}, {P[bad, 1]:g})")
        u = np.concatenate([[0.0], np.cumsum(seg)])
        sp = CubicSpline(u, P, axis=0, bc_type="not-a-knot")
        uu = np.linspace(0, u[-1], 20 * len(P) + 2000)
        dP = sp(uu, 1)
        ang = np.unwrap(np.arctan2(dP[:, 1], dP[:, 0]))   # tangent angle; normal = tangent - pi/2
        a = ang - math.pi / 2
        if np.any(np.diff(a) <= 0):
            k = int(np.argmax(np.diff(a) <= 0))
            i = int(np.searchsorted(u, uu[k]))
            raise FootError(f"{field}: the smooth curve through the points is not convex near point {i}")
        if a[-1] - a[0] >= 2 * math.pi:
            raise FootError(f"{field}: sole turns by more than 360 degrees")
        if not (a[0] < -math.pi / 2 < a[-1]):
            raise FootError(f"{field}: sole must contain the point below the shank "
                            "(normal straight down for an upright shank)")
        # re-tabulate over the normal angle (uniform grid), arc length from the fine curve
        Pf = sp(uu)
        Sf = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(Pf, axis=0).T))])
        ag = np.linspace(a[0], a[-1], self.n_table + 1)
        uq = np.interp(ag, a, uu)
        pg = sp(uq)
        Sg = np.interp(uq, uu, Sf)
        S_ref = np.interp(np.interp(-math.pi / 2, a, uu), uu, Sf)   # S = 0 below an upright shank
        tab = CubicSpline(ag, np.column_stack([pg, Sg - S_ref]), axis=0)
        self.a_heel, self.a_toe = float(ag[0]), float(ag[-1])
        self._a0, self._da, self._n = float(ag[0]), float(ag[1] - ag[0]), self.n_table
        self._c = np.ascontiguousarray(tab.c)      # (4, n, 3)
        self.points = P
        self._arc = _fit_circle(P)

    def as_arc(self):
        """The points lie on a circle (to 1e-9 of its radius): use it exactly."""
        return self._arc

    def segment(self, a):
        """Spline interval i and offset dx [rad] of normal angle a (clamped to the sole), and
        whether a lies outside the sole."""
        if a <= self.a_heel:
            return 0, 0.0, True
        if a >= self.a_toe:
            return self._n - 1, self._da, True
        i = min(int((a - self._a0) / self._da), self._n - 1)
        return i, a - (self._a0 + i * self._da), False

    def contact(self, phi):
        a = -math.pi / 2 - phi
        if a != a:                              # NaN from a diverging Newton iteration
            return a, a, a
        i, dx, _ = self.segment(a)
        c = self._c[:, i, :]
        v = ((c[0] * dx + c[1]) * dx + c[2]) * dx + c[3]
        return float(v[0]), float(v[1]), float(v[2])


class ArcChainFoot(Foot):
    """Tangent-continuous chain of circular arcs (a piecewise-circular sole): arc k has radius
    ``radii[k]`` and covers the normal angles ``bounds[k] <= a <= bounds[k + 1]`` [rad]; its
    centre follows from tangent continuity, c_k = c_(k-1) + (r_(k-1) - r_k) n(bounds[k]) with
    n(a) = (cos a, sin a), starting from the arc k0 containing a = -pi/2 (straight below an
    upright shank) whose contact point there is ``p0`` (shank frame). The curvature jumps at
    the bounds, the contact point and normal do not; S = 0 at a = -pi/2.

    Each arc rolls on the ground with Exudyn's own items (see :mod:`exuwalker.exudyn.system`), so any
    convex sole fitted by a chain (:meth:`fit`) runs without Python user functions; the
    contact passing a bound is a hybrid event that switches the rolling arc."""

    def __init__(self, radii, bounds, p0):
        r = np.asarray(radii, float)
        b = np.asarray(bounds, float)
        if len(b) != len(r) + 1 or len(r) < 1 or np.any(np.diff(b) <= 0) or np.any(r < 0):
            raise FootError("foot arcs: need n radii >= 0 and n + 1 increasing bounds")
        if not (b[0] <= -math.pi / 2 <= b[-1]):
            raise FootError("foot arcs: the sole must contain the point below the shank")
        self.radii, self.bounds = r, b
        self.a_heel, self.a_toe = float(b[0]), float(b[-1])
        k0 = self.arc_of_angle(-math.pi / 2)
        n = lambda a: np.array([math.cos(a), math.sin(a)])          # noqa: E731
        c = [None] * len(r)
        c[k0] = np.asarray(p0, float) - r[k0] * n(-math.pi / 2)
        for k in range(k0 + 1, len(r)):
            c[k] = c[k - 1] + (r[k - 1] - r[k]) * n(b[k])
        for k in range(k0 - 1, -1, -1):
            c[k] = c[k + 1] + (r[k + 1] - r[k]) * n(b[k + 1])
        self.centers = np.array(c)
        # S at the start of each arc, S(-pi/2) = 0
        S = np.concatenate([[0.0], np.cumsum(r * np.diff(b))])
        self._S0 = S - (S[k0] + r[k0] * (-math.pi / 2 - b[k0]))

    @classmethod
    def fit(cls, foot: "Foot", n_arcs: int) -> "ArcChainFoot":
        """Chain of ``n_arcs`` arcs equally spaced in normal angle over the sole of ``foot``,
        each with the sole's arc length over its angle range (mean radius of curvature), and
        the same contact point below an upright shank."""
        b = np.linspace(foot.a_heel, foot.a_toe, int(n_arcs) + 1)
        S = np.array([foot.contact(-math.pi / 2 - a)[2] for a in b])
        radii = np.diff(S) / np.diff(b)
        px, py, _ = foot.contact(0.0)
        return cls(radii, b, (px, py))

    def arc_of_angle(self, a: float) -> int:
        """Index of the arc that holds normal angle a (clamped to the sole)."""
        k = int(np.searchsorted(self.bounds, a, side="right")) - 1
        return min(max(k, 0), len(self.radii) - 1)

    def arc_of(self, phi: float) -> int:
        """Index of the arc in contact for a shank at angle phi."""
        return self.arc_of_angle(-math.pi / 2 - phi)

    def contact(self, phi):
        a = min(max(-math.pi / 2 - phi, self.a_heel), self.a_toe)
        k = self.arc_of_angle(a)
        c, r = self.centers[k], self.radii[k]
        return (float(c[0] + r * math.cos(a)), float(c[1] + r * math.sin(a)),
                float(self._S0[k] + r * (a - self.bounds[k])))

    def deviation(self, foot: "Foot", n: int = 400) -> float:
        """Largest distance between this chain's and ``foot``'s contact points over the sole [m]."""
        d = 0.0
        for a in np.linspace(self.a_heel, self.a_toe, n):
            p, q = self.contact(-math.pi / 2 - a), foot.contact(-math.pi / 2 - a)
            d = max(d, math.hypot(p[0] - q[0], p[1] - q[1]))
        return d


def _fit_circle(P, rtol=1e-9):
    """Least-squares circle through points; (centre, radius) if every point is within
    rtol * radius of it, else None."""
    A = np.column_stack([2 * P, np.ones(len(P))])
    b = (P ** 2).sum(axis=1)
    sol, *_ = np.linalg.lstsq(A, b, rcond=None)
    c = sol[:2]
    r = math.sqrt(max(sol[2] + c @ c, 0.0))
    if r <= 0 or np.max(np.abs(np.hypot(*(P - c).T) - r)) > rtol * r:
        return None
    return (float(c[0]), float(c[1])), r


def load_points_csv(path, field="foot.file") -> np.ndarray:
    """Read x, y columns (m) from a UTF-8 CSV file (comma or semicolon separated): lines
    starting with '#' and blank lines are skipped, the first other line may be a header;
    every other line holds exactly two finite numbers. Any problem is a FootError naming
    ``field``, the file and the line."""
    try:
        raw = Path(path).read_bytes()
    except OSError as err:
        raise FootError(f"{field}: cannot read {path} ({err.strerror})") from None
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as err:
        raise FootError(f"{field}: {path}: not UTF-8 text (byte 0x{raw[err.start]:02x} at offset {err.start})") from None
    rows, first = [], True
    for n, line in enumerate(text.splitlines(), 1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        parts = [s.strip() for s in line.replace(";", ",").split(",")]
        if parts and parts[-1] == "":
            parts = parts[:-1]                  # a trailing separator
        try:
            xy = [float(v) for v in parts]
        except ValueError:
            if first:                           # a header line
                first = False
                continue
            raise FootError(f"{field}: {path}: line {n} must be two numbers x, y [m], got {line!r}") from None
        first = False
        if len(xy) != 2:
            raise FootError(f"{field}: {path}: line {n} has {len(xy)} column{'s' if len(xy) != 1 else ''}, "
                            f"expected 2 (x, y in m), got {line!r}")
        if not all(math.isfinite(v) for v in xy):
            raise FootError(f"{field}: {path}: line {n} must be finite numbers, got {line!r}")
        rows.append(xy)
    if not rows:
        raise FootError(f"{field}: {path}: no points (one line 'x, y' [m] per point)")
    return np.array(rows)


def rollover_points(L_b: float, leg_length: float, scale: float = 1.0) -> np.ndarray:
    """The shipped roll-over shape in the shank frame: the CSV holds (x/L, y/L) relative to the
    ankle (shank end), L = leg length; returns (x, y) = (L x^, -L_b + L y^) [m]."""
    P = load_points_csv(ROLLOVER_CSV, "foot.type rollover")
    L = leg_length * scale
    return np.column_stack([L * P[:, 0], -L_b + L * P[:, 1]])


def make_foot(p) -> Foot:
    """Build the foot curve of a :class:`~exuwalker.walker.params.WalkerParams`."""
    f = p.foot
    if f.type == "point":
        return PointFoot(f.position if f.position is not None else (0.0, -p.L_b))
    if f.type == "arc":
        if len(f.center) != 2:
            raise FootError(f"foot.center must be [x, y], got {f.center}")
        return ArcFoot(f.radius, f.center, math.radians(f.heel_deg), math.radians(f.toe_deg))
    if f.type == "rollover":
        return PointsFoot(rollover_points(p.L_b, p.leg_length, f.scale), field="foot (rollover.csv)")
    if f.type == "points":
        if (f.file is None) == (f.points is None):
            raise FootError("foot: give exactly one of foot.file and foot.points")
        if f.file is not None:
            path = Path(f.file)
            if not path.is_absolute():
                path = p.base_dir / path
            return PointsFoot(load_points_csv(path), field=f"foot.file {path}")
        return PointsFoot(f.points)
    raise FootError(f"foot.type unknown: {f.type}")


def rolling_foot(p, foot: Foot | None = None, constraint: str | None = None) -> Foot:
    """The sole as the Exudyn model rolls it, for ``solver.foot_constraint`` (or
    ``constraint``): a point set that is a circle becomes that circle (auto, arcs), a
    non-circular sole a chain of ``solver.foot_arcs`` arcs (arcs), else the sole as given."""
    foot = foot if foot is not None else make_foot(p)
    constraint = constraint or p.solver.foot_constraint
    if constraint == "general":
        return foot
    arc = foot.as_arc()
    if arc is not None:
        if isinstance(foot, PointsFoot):
            return ArcFoot(arc[1], arc[0], foot.a_heel + math.pi / 2, foot.a_toe + math.pi / 2)
        return foot
    if constraint == "arcs":
        return ArcChainFoot.fit(foot, p.solver.foot_arcs)
    return foot
