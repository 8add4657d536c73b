"""The kneed walker in MuJoCo: an independent model with compliant ground contact, like the
paper's MSC Adams model (Sec. III).

It shares nothing with the Exudyn model or the reference formulation except the parameter
record (:func:`exuwalker.walker.params.load_model`) and the pure sole geometry of
:mod:`exuwalker.walker.feet`. Everything else -- bodies, joints, contact, kneecaps, integration and
event detection -- is MuJoCo or written here. ``import mujoco`` happens only in this module,
when a walker is built (the optional extra ``validation``).

Model (docs/validation.md, "Independent engine (MuJoCo)")
---------------------------------------------------------
* Planar tree in MuJoCo's x-z plane = the ground frame of docs/model.md (x along the slope in
  the walking direction, z along the ground normal, ground = plane z = 0), gravity tilted by
  the slope: (-g sin alpha, 0, -g cos alpha). Hip body (point mass M) on two slide joints
  (x, z); per leg a thigh hinge (angle theta_i - alpha: ground-frame angle from the downward
  normal, ccw +, axis -y) and a knee hinge (psi_i). Inertias from the YAML: thigh m_a, I_a
  with the COM l_a below the hip; shank m_b, I_b with the COM at (l_bx, -l_b) in the shank
  frame. The hip inertia I decouples (free hip axis): the hip body has no rotation.
* Feet: the sole is a circular arc (centre c, radius r in the shank frame, from
  :func:`exuwalker.walker.feet.rolling_foot`); a planar circle rolling on a line is a sphere of radius
  r at c touching the plane (one contact point, straight below the centre). The contact must
  stay on the sole's angular range [heel, toe]; every sample with contact outside it is
  counted and reported (``outside_sole``).
* Contact: MuJoCo's soft constraint (elliptic cone, condim 3, Coulomb mu), direct solref
  (-s, -b) with s = K / m_ref, b = 2 zeta sqrt(s): MuJoCo's contact spring is mass-normalised,
  so the stiffness K [N/m] is the one a contact carrying m_ref (default: the walker's total
  mass) sees; constant impedance d = 0.9 (solimp). zeta = 10 by default: overdamped, because a
  critically damped contact (zeta = 1) rebounds at heel strike and the new stance foot
  chatters. 20 noslip iterations make Coulomb friction hard (MuJoCo's soft friction creeps
  like 1/sqrt(K)). The trailing foot of the start state x0, which the rigid impact releases,
  has its contact off until it is above the ground (the stance foot's sink lowers it).
* Kneecaps, eq. (2): per knee a MuJoCo actuator with affine gain, torque
  (k psi0 - k psi - c psi_dot) * u, u = 1 on the engaged branch (psi >= psi0), else 0; the
  torque is evaluated by MuJoCo at every integrator stage. The branch switch is located to
  O(dt^2) (the step that crosses psi = psi0 is redone up to the crossing).
* Events (physical legs): heel strike HS = touch-down of the swing foot ahead of the stance
  contact by ``solver.hs_min_distance``; toe off TO = the trailing foot's contact ends; knee
  strike KS = the swing knee reaching its cap. Failures (fall, knee collapse, no heel strike,
  scuffing) end the run with a reason; slip is measured, not a failure.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..walker.feet import ArcFoot, PointFoot, rolling_foot

__all__ = ["MujocoWalker", "EngineRun", "DEFAULT_FRICTION", "DEFAULT_DAMPING_RATIO", "mujoco_available",
           "auto_timestep", "rigid_walk", "compare_runs", "compare_with_engine", "foot_circle"]

#: Coulomb coefficient when the model sets none (a realistic floor)
DEFAULT_FRICTION = 0.8
#: radius of the sphere that stands for a point foot [m]
POINT_FOOT_RADIUS = 1e-4
#: contact damping ratio: overdamped, so that heel strike does not rebound (zeta = 1 bounces)
DEFAULT_DAMPING_RATIO = 10.0


def auto_timestep(b: float) -> float:
    """Default time step [s]: 1e-5 s, smaller for stiff contact damping b [1/s] so that
    b dt <= 0.5 (RK4 is stable to b dt ~ 2.8; the results converge in dt, see docs)."""
    return min(1e-5, 0.5 / b)


def mujoco_available() -> bool:
    """True if the optional MuJoCo extra is installed."""
    try:
        import mujoco  # noqa: F401
    except ImportError:
        return False
    return True


def _mujoco():
    try:
        import mujoco
    except ImportError as err:
        raise ImportError("the MuJoCo engine needs the optional extra: pip install -e '.[validation]'") from err
    return mujoco


def foot_circle(p) -> tuple[tuple[float, float], float, float, float]:
    """(centre (x, y) [m], radius [m], heel and toe normal angles [rad]) of the sole in the
    shank frame; a point foot becomes a circle of radius POINT_FOOT_RADIUS touching at the
    point. Non-circular soles are not supported (ValueError)."""
    f = rolling_foot(p, constraint="auto")
    if isinstance(f, PointFoot):
        r = POINT_FOOT_RADIUS
        return (f.p[0], f.p[1] + r), r, -math.pi, 0.0
    if isinstance(f, ArcFoot):
        return f.c, f.r, f.a_heel, f.a_toe
    raise ValueError(f"{p.source}: the MuJoCo engine needs a circular-arc or point foot "
                     f"(this sole is {type(f).__name__})")


@dataclass
class EngineRun:
    """Samples and events of one MuJoCo run. ``t`` (n,) [s]; ``q``, ``qd`` (n, 6) =
    [h_x, h_y, theta1, psi1, theta2, psi2] of eq. (1) (ground-frame hip [m], world angles
    [rad]) and rates; ``force`` (n, 4) = (F_t, F_n) on foot 1 and foot 2 [N]; ``pen`` (n, 2)
    penetrations [m]; ``slip`` (n, 2) contact-point slip velocities [m/s] (NaN off the
    ground); ``events`` [(t, label)] with HS/TO/KS + physical leg; ``heel_strikes`` one dict
    per heel strike (time, leg, state at touch-down and at the end of compression);
    ``ok``/``reason``/``failure``; ``stats`` summary numbers."""
    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    force: np.ndarray
    pen: np.ndarray
    slip: np.ndarray
    events: list
    heel_strikes: list
    ok: bool
    failure: str | None
    reason: str
    stats: dict = field(default_factory=dict)


class MujocoWalker:
    """The walker of parameter record ``p`` as a MuJoCo model (see the module docstring).

    ``stiffness`` K [N/m] and ``damping_ratio`` zeta of the contact (mass-normalised with
    ``ref_mass`` [kg], default the total mass; zeta = 10: overdamped, no rebound at heel
    strike); ``friction`` mu (default: the model's ``contact.friction``, else 0.8);
    ``impedance`` d in (0, 1) (solimp, constant); ``timestep`` [s] (default
    :func:`auto_timestep`); ``integrator`` RK4 | implicitfast | Euler; ``cone`` elliptic |
    pyramidal; ``noslip_iterations`` (MuJoCo's post-solve that makes Coulomb friction hard;
    0: soft friction, which creeps)."""

    def __init__(self, p, stiffness: float = 1e7, damping_ratio: float = DEFAULT_DAMPING_RATIO,
                 friction: float | None = None, impedance: float = 0.9, timestep: float | None = None,
                 integrator: str = "RK4", cone: str = "elliptic", noslip_iterations: int = 20,
                 ref_mass: float | None = None):
        mj = _mujoco()
        if p.knee_locked:
            raise ValueError(f"{p.source}: the MuJoCo engine models free knees with kneecaps (knee.locked is true)")
        if not 0.0 < impedance < 1.0:
            raise ValueError(f"impedance must be in (0, 1), got {impedance}")
        self.p = p
        self.mu = float(friction if friction is not None else
                        (p.contact.friction if p.contact.friction is not None else DEFAULT_FRICTION))
        self.m_total = p.M + 2 * p.m_a + 2 * p.m_b
        self.ref_mass = float(ref_mass) if ref_mass is not None else self.m_total
        self.K = float(stiffness)
        self.zeta = float(damping_ratio)
        self.s = self.K / self.ref_mass                         # mass-normalised stiffness [1/s^2]
        self.b = 2.0 * self.zeta * math.sqrt(self.s)            # mass-normalised damping [1/s]
        self.d_imp = float(impedance)
        self.dt = float(timestep) if timestep is not None else auto_timestep(self.b)
        self.integrator = integrator
        self.cone = cone
        self.noslip = int(noslip_iterations)
        self.center, self.r, self.a_heel, self.a_toe = foot_circle(p)
        self.model = mj.MjModel.from_xml_string(self.xml())
        self.data = mj.MjData(self.model)
        self._mj = mj
        m = self.model
        self.foot_geom = [mj.mj_name2id(m, mj.mjtObj.mjOBJ_GEOM, f"foot{i}") for i in (1, 2)]
        self.floor_geom = mj.mj_name2id(m, mj.mjtObj.mjOBJ_GEOM, "floor")
        self._f6 = np.zeros(6)
        #: after a touch-down (and at the start) every time step is sampled for this long [s]
        self.dense_window = 3e-3

    def settings(self) -> dict:
        """The engine's modelling choices (JSON-friendly)."""
        return {"engine": "mujoco " + self._mj.__version__, "contact_stiffness_N_per_m": self.K,
                "ref_mass_kg": self.ref_mass, "damping_ratio": self.zeta, "solref": [-self.s, -self.b],
                "impedance": self.d_imp, "friction": self.mu, "timestep_s": self.dt, "integrator": self.integrator,
                "cone": self.cone, "condim": 3, "noslip_iterations": self.noslip,
                "foot_circle": {"center_m": list(self.center), "radius_m": self.r,
                                "sole_deg": [math.degrees(self.a_heel + math.pi / 2),
                                             math.degrees(self.a_toe + math.pi / 2)]}}

    # ------------------------------------------------------------------ model
    def xml(self) -> str:
        """The MJCF text of the walker (SI units, radians)."""
        p = self.p
        g, a = p.g, p.slope
        cx, cy = self.center
        eps = 1e-9

        def inertia(v):
            v = max(float(v), eps)
            return f"{v:.12g} {v:.12g} {v:.12g}"

        contact = (f'condim="3" friction="{self.mu:.12g} 0 0" solref="{-self.s:.12g} {-self.b:.12g}" '
                   f'solimp="{self.d_imp:.12g} {self.d_imp:.12g} 0.001 0.5 2"')
        legs = []
        for i in (1, 2):
            legs.append(f"""
      <body name="thigh{i}">
        <joint name="theta{i}" type="hinge" axis="0 -1 0"/>
        <inertial pos="0 0 {-p.l_a:.12g}" mass="{p.m_a:.12g}" diaginertia="{inertia(p.I_a)}"/>
        <body name="shank{i}" pos="0 0 {-p.L_a:.12g}">
          <joint name="psi{i}" type="hinge" axis="0 -1 0"/>
          <inertial pos="{p.l_bx:.12g} 0 {-p.l_b:.12g}" mass="{p.m_b:.12g}" diaginertia="{inertia(p.I_b)}"/>
          <geom name="foot{i}" type="sphere" size="{self.r:.12g}" pos="{cx:.12g} 0 {cy:.12g}"
                contype="1" conaffinity="0" mass="0" {contact}/>
        </body>
      </body>""")
        acts = "\n".join(
            f'    <general name="cap{i}" joint="psi{i}" gaintype="affine" '
            f'gainprm="{p.k * p.psi0:.12g} {-p.k:.12g} {-p.c:.12g}" biastype="none" ctrllimited="false"/>'
            for i in (1, 2))
        return f"""<mujoco model="exuwalker-{p.name}">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{self.dt:.12g}" integrator="{self.integrator}" gravity="{-g * math.sin(a):.15g} 0 {-g * math.cos(a):.15g}"
          cone="{self.cone}" noslip_iterations="{self.noslip}" iterations="200" tolerance="1e-12"/>
  <worldbody>
    <geom name="floor" type="plane" size="0 0 1" contype="0" conaffinity="1" {contact}/>
    <body name="hip">
      <joint name="hip_x" type="slide" axis="1 0 0"/>
      <joint name="hip_z" type="slide" axis="0 0 1"/>
      <inertial pos="0 0 0" mass="{p.M:.12g}" diaginertia="{inertia(p.I)}"/>{''.join(legs)}
    </body>
  </worldbody>
  <actuator>
{acts}
  </actuator>
</mujoco>
"""

    # ------------------------------------------------------------------ geometry (ground frame)
    def static_sink(self) -> float:
        """Sink of the stance foot at the start: MuJoCo's soft-contact rest depth
        (1 - d) a_u / s [m] with the unconstrained acceleration a_u taken as g cos(alpha) (the
        foot of a walking leg accelerates faster when released, so the real depth is larger,
        e.g. 30 um instead of 6 um at 1e6 N/m; the difference settles in the first steps)."""
        return (1.0 - self.d_imp) * self.p.g * math.cos(self.p.slope) / self.s

    def section_to_state(self, x, sink: float | None = None):
        """qpos, qvel (6,) for the section state x of eq. (6) (leg 1 in stance): foot 1 rolls
        without slip, its lowest point at ground x = 0, sunk by ``sink`` [m] (default the
        static sink)."""
        p = self.p
        x = np.asarray(x, float)
        sink = self.static_sink() if sink is None else float(sink)
        th1, ps1, th2, ps2 = x[0] - p.slope, x[1], x[2] - p.slope, x[3]
        w1, wp1, w2, wp2 = x[4:]
        phi = th1 + ps1
        cx, cy = self.center
        c, s = math.cos(phi), math.sin(phi)
        rc = (c * cx - s * cy, s * cx + c * cy)                  # knee -> circle centre
        leg = (p.L_a * math.sin(th1) + rc[0], -p.L_a * math.cos(th1) + rc[1])
        centre = (0.0, self.r - sink)
        hip = (centre[0] - leg[0], centre[1] - leg[1])
        ws = w1 + wp1
        v_centre = (-self.r * ws, 0.0)                           # rolling without slip
        v_leg = (p.L_a * math.cos(th1) * w1 - ws * rc[1], p.L_a * math.sin(th1) * w1 + ws * rc[0])
        v_hip = (v_centre[0] - v_leg[0], v_centre[1] - v_leg[1])
        qpos = np.array([hip[0], hip[1], th1, ps1, th2, ps2])
        qvel = np.array([v_hip[0], v_hip[1], w1, wp1, w2, wp2])
        return qpos, qvel

    def set_state(self, qpos, qvel, t=0.0):
        """Set MuJoCo's state and the kneecap branches (psi >= psi0: engaged)."""
        d = self.data
        self._mj.mj_resetData(self.model, d)
        d.qpos[:] = qpos
        d.qvel[:] = qvel
        d.time = t
        self.engaged = [bool(qpos[3] >= self.p.psi0), bool(qpos[5] >= self.p.psi0)]
        d.ctrl[:] = [1.0 if e else 0.0 for e in self.engaged]
        self._mj.mj_forward(self.model, d)

    # ------------------------------------------------------------------ measurements
    def q_world(self):
        """[h_x, h_y, theta1, psi1, theta2, psi2] (world thigh angles) and rates now."""
        d, a = self.data, self.p.slope
        q = np.array(d.qpos, float)
        q[2] += a
        q[4] += a
        return q, np.array(d.qvel, float)

    def contact_state(self):
        """Per foot: (F_t, F_n) [N], penetration [m], slip velocity of the contact point [m/s]
        (NaN without contact), contact normal angle in the shank frame [rad]."""
        mj, m, d = self._mj, self.model, self.data
        force = np.zeros(4)
        pen = np.zeros(2)
        slip = np.full(2, np.nan)
        ang = np.zeros(2)
        qv = d.qvel
        for i in (0, 1):
            cz = d.geom_xpos[self.foot_geom[i], 2]
            pen[i] = self.r - cz
            phi = d.qpos[2 + 2 * i] + d.qpos[3 + 2 * i]
            ang[i] = -math.pi / 2 - phi
        for k in range(d.ncon):
            con = d.contact[k]
            gs = (con.geom1, con.geom2)
            if self.floor_geom not in gs:
                continue
            i = 0 if self.foot_geom[0] in gs else 1
            mj.mj_contactForce(m, d, k, self._f6)
            fr = con.frame.reshape(3, 3)          # rows: normal (geom1 -> geom2), tangents (world)
            f_world = self._f6[0] * fr[0] + self._f6[1] * fr[1] + self._f6[2] * fr[2]   # on geom2
            if self.foot_geom[i] != con.geom2:
                f_world = -f_world
            force[2 * i] += f_world[0]
            force[2 * i + 1] += f_world[2]
            # slip: x velocity of the material point of the foot at the contact
            ws = qv[2 + 2 * i] + qv[3 + 2 * i]
            slip[i] = self._centre_velocity(i)[0] + ws * self.r
        return force, pen, slip, ang

    def _centre_velocity(self, i):
        """Ground-frame velocity of foot circle i's centre (from the joint rates)."""
        p, q, v = self.p, self.data.qpos, self.data.qvel
        th, phi = q[2 + 2 * i], q[2 + 2 * i] + q[3 + 2 * i]
        wt, ws = v[2 + 2 * i], v[2 + 2 * i] + v[3 + 2 * i]
        cx, cy = self.center
        c, s = math.cos(phi), math.sin(phi)
        rc = (c * cx - s * cy, s * cx + c * cy)
        return (v[0] + p.L_a * math.cos(th) * wt - ws * rc[1], v[1] + p.L_a * math.sin(th) * wt + ws * rc[0])

    # ------------------------------------------------------------------ stepping
    def _step(self):
        """One time step with the kneecap branch of eq. (2) switched at the located crossing:
        a step that crosses psi = psi0 is redone up to the (linearly estimated) crossing."""
        mj, m, d, p = self._mj, self.model, self.data, self.p
        t0, q0, v0, w0 = d.time, d.qpos.copy(), d.qvel.copy(), d.qacc_warmstart.copy()
        mj.mj_step(m, d)
        crossed = []
        for i in (0, 1):
            psi_old, psi_new = q0[3 + 2 * i], d.qpos[3 + 2 * i]
            if self.engaged[i] != (psi_new >= p.psi0):
                frac = (p.psi0 - psi_old) / (psi_new - psi_old) if psi_new != psi_old else 1.0
                crossed.append((min(max(frac, 0.0), 1.0), i))
        if not crossed:
            return None
        frac, i = min(crossed)
        if frac > 1e-3:
            d.time, d.qpos[:], d.qvel[:], d.qacc_warmstart[:] = t0, q0, v0, w0
            m.opt.timestep = frac * self.dt
            try:
                mj.mj_step(m, d)
            finally:
                m.opt.timestep = self.dt
        self.engaged[i] = not self.engaged[i]
        d.ctrl[i] = 1.0 if self.engaged[i] else 0.0
        return i

    def run(self, x0, n_steps: int = 10, sink: float | None = None, record_every: int = 10,
            t_max: float | None = None) -> EngineRun:
        """Walk from the section state x0 (eq. 6, leg 1 in stance just after its heel strike)
        until ``n_steps`` heel strikes (each followed by the end of its compression phase),
        a failure, or ``t_max`` [s]. Samples every ``record_every`` time steps and at events;
        contact statistics (friction use, sole range, slip) are taken at the samples. One long
        function because it is MuJoCo's stepping loop: the event detection, the contact
        statistics and the sampling share the loop's state at every time step."""
        p, sv, d, m = self.p, self.p.solver, self.data, self.model
        qpos, qvel = self.section_to_state(x0, sink)
        self.set_state(qpos, qvel)
        t_max = t_max if t_max is not None else n_steps * sv.max_step_time
        fall_h = sv.fall_height * p.leg_length
        collapse = p.psi0 - math.radians(sv.knee_collapse_deg)
        g1, g2 = self.foot_geom
        stance, swing = 0, 1
        rec = {k: [] for k in ("t", "q", "qd", "force", "pen", "slip")}
        events, strikes = [], []
        cleared = [False, False]            # the swing foot has been >= 1 mm above the ground
        ks_armed = [qpos[3] < p.psi0, qpos[5] < p.psi0]
        pending = None                      # heel strike waiting for its end of compression
        stats = {"outside_sole_samples": 0, "outside_sole_max_deg": 0.0, "max_slip_speed": 0.0,
                 "slip_distance": [0.0, 0.0], "max_friction_ratio": 0.0, "scuffs": 0, "n_time_steps": 0}
        t_step_start = 0.0
        failure, reason = None, ""
        dense_until = self.dense_window          # every time step is sampled this long after a touch-down

        def sample():
            q, qd = self.q_world()
            f, pen, slip, ang = self.contact_state()
            rec["t"].append(d.time)
            rec["q"].append(q)
            rec["qd"].append(qd)
            rec["force"].append(f)
            rec["pen"].append(pen)
            rec["slip"].append(slip)
            for i in (0, 1):
                if f[2 * i + 1] > 1e-3 * self.m_total * p.g:
                    out = max(self.a_heel - ang[i], ang[i] - self.a_toe, 0.0)
                    if out > 0:
                        stats["outside_sole_samples"] += 1
                        stats["outside_sole_max_deg"] = max(stats["outside_sole_max_deg"], math.degrees(out))
                    stats["max_friction_ratio"] = max(stats["max_friction_ratio"], abs(f[2 * i]) / f[2 * i + 1])
                    stats["max_slip_speed"] = max(stats["max_slip_speed"], abs(slip[i]))
                    h_rec = d.time - rec["t"][-2] if len(rec["t"]) > 1 else 0.0
                    stats["slip_distance"][i] += abs(slip[i]) * h_rec

        # the trailing foot leaves the ground in the rigid post-impact state x0; sinking the
        # stance foot lowers it too, so its contact stays off until it is above the ground
        trailing_off = bool(self.r - d.geom_xpos[g2, 2] > -1e-9)
        m.geom_contype[g2] = 0 if trailing_off else 1
        self._mj.mj_forward(m, d)
        sample()
        pen = np.array([self.r - d.geom_xpos[g1, 2], self.r - d.geom_xpos[g2, 2]])
        in_contact = [bool(pen[0] > 0), False]
        q_prev, qd_prev = self.q_world()
        qd_prev2, t_prev, t_prev2 = qd_prev, d.time, d.time
        n = 0
        try:
            while True:
                if trailing_off and d.geom_xpos[g2, 2] - self.r > 0.0:
                    m.geom_contype[g2] = 1
                    trailing_off = False
                pen_prev = pen
                ks = self._step()
                n += 1
                t = d.time
                pen = np.array([self.r - d.geom_xpos[g1, 2], self.r - d.geom_xpos[g2, 2]])
                psi = (d.qpos[3], d.qpos[5])
                # knee strike: the swing knee reaches its cap after it has flexed
                if ks is not None and ks == swing and self.engaged[swing] and ks_armed[swing]:
                    events.append((t, f"KS{swing + 1}"))
                    ks_armed[swing] = False
                if psi[swing] < p.psi0 - 1e-6:
                    ks_armed[swing] = True
                for i in (0, 1):
                    touching = bool(pen[i] > 0.0)
                    if i == swing and pen[i] < -1e-3:
                        cleared[i] = True
                    if touching and not in_contact[i]:
                        s_ = pen_prev[i] / (pen_prev[i] - pen[i])        # gap crossing, linear
                        t_td = t - self.dt + s_ * self.dt
                        ahead = d.geom_xpos[self.foot_geom[i], 0] > d.geom_xpos[self.foot_geom[stance], 0] + sv.hs_min_distance
                        if i == swing and ahead:
                            events.append((t_td, f"HS{i + 1}"))
                            # state at touch-down: Taylor step from the last contact-free sample
                            # (acceleration from its two last rates)
                            tau = t_td - t_prev
                            qdd = (qd_prev - qd_prev2) / (t_prev - t_prev2) if t_prev > t_prev2 else 0.0 * qd_prev
                            pending = {"time": t_td, "leg": i + 1, "step_time": t_td - t_step_start,
                                       "q_touchdown": q_prev + tau * qd_prev + 0.5 * tau * tau * qdd,
                                       "qd_touchdown": qd_prev + tau * qdd, "pen_max": pen[i]}
                            stance, swing = i, 1 - i
                            cleared[swing] = False
                            ks_armed[swing] = bool(psi[swing] < p.psi0)
                            t_step_start = t_td
                            dense_until = t_td + self.dense_window
                            sample()
                        elif i == swing and cleared[i]:
                            stats["scuffs"] += 1
                            events.append((t_td, f"SC{i + 1}"))
                            if p.contact.scuffing == "fail":
                                failure, reason = "scuffing", (f"foot {i + 1} touched the ground not ahead of the "
                                                               f"stance foot at t = {t_td:.5f} s")
                    if not touching and in_contact[i] and i != stance:
                        events.append((t, f"TO{i + 1}"))
                    in_contact[i] = touching
                if n % record_every == 0 or t < dense_until:
                    sample()
                qd_prev2, t_prev2 = qd_prev, t_prev
                q_prev, qd_prev = self.q_world()
                t_prev = t
                if pending is not None:
                    i = pending["leg"] - 1
                    pending["pen_max"] = max(pending["pen_max"], pen[i])
                    if pen[i] < pen_prev[i] or not in_contact[i]:   # end of compression
                        pending.update(t_end_compression=t, q_after=q_prev, qd_after=qd_prev)
                        strikes.append(pending)
                        pending = None
                        sample()
                        if len(strikes) >= n_steps:
                            break
                q = q_prev
                if q[1] < fall_h:
                    failure, reason = "fall", f"hip height {q[1]:.4f} m below {fall_h:.4f} m at t = {t:.5f} s"
                elif qd_prev[0] < 0.0:
                    failure, reason = "fall", f"hip moving backwards ({qd_prev[0]:.4g} m/s) at t = {t:.5f} s"
                elif q[3 + 2 * stance] < collapse:
                    failure, reason = ("knee_collapse", f"stance knee psi = {math.degrees(q[3 + 2 * stance]):.2f} deg "
                                                        f"at t = {t:.5f} s")
                elif t - t_step_start > sv.max_step_time:
                    failure, reason = "no_heel_strike", f"no heel strike within {sv.max_step_time:g} s"
                elif t > t_max:
                    failure, reason = "no_heel_strike", f"time limit {t_max:g} s reached"
                elif not np.all(np.isfinite(q)):
                    failure, reason = "solver_failure", f"non-finite state at t = {t:.5f} s"
                if failure is not None:
                    sample()
                    break
        finally:
            m.geom_contype[g2] = 1
        stats["n_time_steps"] = n
        stats["slip_distance"] = [float(v) for v in stats["slip_distance"]]
        stats["max_friction_ratio"] = float(stats["max_friction_ratio"])
        stats["max_slip_speed"] = float(stats["max_slip_speed"])
        arr = {k: np.array(v) for k, v in rec.items()}
        return EngineRun(arr["t"], arr["q"], arr["qd"], arr["force"], arr["pen"], arr["slip"], events, strikes,
                         failure is None, failure, reason or f"{len(strikes)} heel strikes", stats)

    # ------------------------------------------------------------------ section states
    @staticmethod
    def section_state(q, qd, stance_leg: int) -> np.ndarray:
        """Section state x of eq. (6) relabelled so that ``stance_leg`` (1 or 2) is leg 1."""
        if stance_leg == 1:
            idx = [2, 3, 4, 5]
        else:
            idx = [4, 5, 2, 3]
        return np.concatenate([np.asarray(q)[idx], np.asarray(qd)[idx]])


# ---------------------------------------------------------------------- comparison with a rigid model
def rigid_walk(p, x0, n_steps: int):
    """The rigid model for the comparison: the reference formulation (exuwalker.reference,
    DOP853, every event located) walked with :func:`exuwalker.hybrid.stepmap.walk` (physical legs)."""
    from ..reference import ReferenceWalker
    from ..hybrid.stepmap import walk
    R = ReferenceWalker(p)
    return walk(lambda x, record=True: R.step(x, record=record), np.asarray(x0, float), n_steps, record=True)


def compare_runs(run: EngineRun, rigid) -> dict:
    """max |engine - rigid| of eq. (1)'s coordinates over the common time span (rigid resampled
    at the engine's sample times, cubic Hermite), per-step heel-strike and knee-strike time
    differences, and pre-impact section-state differences (physical legs tracked)."""
    from ..hybrid.results import hermite_resample
    A = rigid.trajectory
    t_end = min(run.t[-1], A.t[-1])
    sel = run.t <= t_end
    qb = hermite_resample(A.t, A.q, A.qd, run.t[sel])
    dq = np.abs(run.q[sel] - qb)
    names = ("h_x", "h_y", "theta1", "psi1", "theta2", "psi2")
    k_max = int(np.argmax(dq[:, 2:].max(axis=1)))
    out = {"compared_until_s": float(t_end),
           "max_abs_diff": {n: float(np.degrees(dq[:, i].max())) if i >= 2 else float(1e3 * dq[:, i].max())
                            for i, n in enumerate(names)},
           "max_abs_diff_units": {"h_x": "mm", "h_y": "mm", "theta1": "deg", "psi1": "deg", "theta2": "deg",
                                  "psi2": "deg"},
           "max_angle_diff_deg": float(np.degrees(dq[:, 2:].max())),
           "max_angle_diff_time_s": float(run.t[sel][k_max])}
    # before the first heel strike of either model: the contact law without any impact
    r_hs0 = [t for t, lab in rigid.events if lab.startswith("HS")]
    t_first = min([t_end] + r_hs0[:1] + [s["time"] for s in run.heel_strikes[:1]])
    pre = run.t[sel] < t_first
    if pre.any():
        out["max_abs_diff_before_first_heel_strike_deg"] = {
            n: float(np.degrees(dq[pre, i].max())) for i, n in enumerate(names) if i >= 2}
    # rigid events in physical legs, absolute times
    r_hs = [t for t, lab in rigid.events if lab.startswith("HS")]
    r_ks = [t for t, lab in rigid.events if lab.startswith("KS")]
    e_hs = [s["time"] for s in run.heel_strikes]
    e_ks = [t for t, lab in run.events if lab.startswith("KS")]
    steps = []
    for k in range(min(len(r_hs), len(e_hs))):
        row = {"step": k + 1, "heel_strike": float(e_hs[k] - r_hs[k])}
        if k < len(r_ks) and k < len(e_ks):
            row["knee_strike"] = float(e_ks[k] - r_ks[k])
        steps.append(row)
    out["event_time_diff_s"] = steps
    num = [abs(v) for r in steps for kk, v in r.items() if kk != "step"]
    out["max_event_time_diff_s"] = max(num) if num else None
    # pre-impact section states (just before each heel strike), relabelled to the striking leg = leg 1
    sec = []
    ok_steps = [r for r in rigid.steps if r.ok]
    for k, (s, r) in enumerate(zip(run.heel_strikes, ok_steps)):
        stance_rigid = 1 + (k % 2)                     # physical stance leg of rigid step k
        qm, qdm = r.info["q_minus"], r.info["qd_minus"]   # step-local labels: leg 2 strikes
        xr = np.concatenate([qm[[4, 5, 2, 3]], qdm[[4, 5, 2, 3]]])
        xe = MujocoWalker.section_state(s["q_touchdown"], s["qd_touchdown"], s["leg"])
        if s["leg"] != 3 - stance_rigid:
            sec.append(float("nan"))
            continue
        sec.append(float(np.abs(xe - xr).max()))
    out["section_state_diff_max"] = sec
    out["section_state"] = "pre-impact (at touch-down), leg that strikes = leg 1"
    return out


def compare_with_engine(p, x0, n_steps: int = 10, **engine_kw) -> dict:
    """Walk the rigid reference formulation and the MuJoCo model from the section state x0 for
    ``n_steps`` steps and compare them (:func:`compare_runs`). ``engine_kw`` go to
    :class:`MujocoWalker`. Returns a JSON-friendly report (same keys as
    :func:`exuwalker.validation.validate_model`, plus the engine's settings and contact
    statistics)."""
    import time
    t0 = time.perf_counter()
    rigid = rigid_walk(p, x0, n_steps)
    t1 = time.perf_counter()
    W = MujocoWalker(p, **engine_kw)
    run = W.run(x0, n_steps=n_steps)
    t2 = time.perf_counter()
    rep = {"reference": {"outcome": rigid.outcome, "steps": len(rigid.completed), "wall_time_s": t1 - t0,
                         "cap_in_impact": p.cap_in_impact},
           "engine": {"name": "mujoco", "outcome": {"ok": run.ok, "failure": run.failure, "reason": run.reason},
                      "steps": len(run.heel_strikes), "wall_time_s": t2 - t1, "settings": W.settings(),
                      "contact": run.stats,
                      "events": [(float(t), lab) for t, lab in run.events]}}
    notes = []
    if p.cap_in_impact == "stop":
        notes.append("the rigid model uses knee.cap_in_impact: stop (rigid hard stop in the heel-strike impulse); "
                     "the engine's eq. (2) cap is a finite torque, whose rigid limit is 'free': compare with a "
                     "free-cap model")
    need = _friction_need(rigid)
    rep["reference"]["friction_needed"] = need
    if need is not None and need > W.mu:
        notes.append(f"the rigid gait needs friction {need:.3f} > mu = {W.mu:g}: the compliant feet slip "
                     f"(slip distance {max(run.stats['slip_distance']) * 1e3:.3f} mm)")
    rep["notes"] = notes
    if len(run.t) < 2 or rigid.trajectory is None or len(rigid.trajectory.t) < 2:
        rep["error"] = "a model produced no trajectory"
        return rep
    rep.update(compare_runs(run, rigid))
    rep["_runs"] = (run, rigid)          # for figures; removed before JSON output
    return rep


def _friction_need(rigid):
    """max |F_t| / F_n of the rigid model's feet on the ground (None without samples)."""
    tr = rigid.trajectory
    if tr is None or len(tr.t) == 0:
        return None
    r = []
    for j in (0, 2):
        fn = tr.force[:, j + 1]
        m = fn > 1e-9
        if m.any():
            r.append(float(np.max(np.abs(tr.force[m, j]) / fn[m])))
    return max(r) if r else None
