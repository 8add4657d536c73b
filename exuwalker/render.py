"""Figures and animations of walker results (paper Figs. 3, 4, 6, 7), matplotlib Agg only.

Nothing here runs a simulation: every function takes recorded results (a
:class:`~exuwalker.hybrid.results.Trajectory`, arrays, or a list of map panels), writes one file and
returns its path, or, given no file (None), returns the open matplotlib Figure. Output directories are created as needed and files are written atomically
(saved to a temporary file with the same extension in the same directory, then
``os.replace``), so a reader never sees a half-written figure.

Geometry (see :mod:`exuwalker.walker.kinematics`): ``Trajectory.q`` rows are [h_x, h_y, theta1,
psi1, theta2, psi2], the hip in the ground frame (x along the slope, y along its normal) and
world angles. Ground-frame angles are world angles minus ``params.slope``; a thigh at
ground-frame angle phi runs from the hip to the knee along L_a (sin phi, -cos phi), the shank
(angle phi_s = theta + psi - slope) from the knee to the ankle along R(phi_s) (0, -L_b), and a
foot point p of the shank frame (origin at the knee) lies at knee + R(phi_s) p. World
coordinates are the ground frame rotated by the slope, so for slope < 0 the ground line
descends to the right.
"""
from __future__ import annotations

import math
import os
import sys
import tempfile
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib import animation as _mpl_animation  # noqa: E402
from matplotlib.colors import BoundaryNorm, ListedColormap  # noqa: E402

from .walker.kinematics import rot  # noqa: E402

from .walker.feet import make_foot  # noqa: E402

__all__ = ["save_figure", "event_name", "leg_points", "walker_points", "stance_leg", "gait_frames", "phase_planes", "animation",
           "validation_overlay", "design_maps", "map_2d", "STANCE_COLOR", "SWING_COLOR",
           "STABLE_COLOR", "UNSTABLE_COLOR", "UNKNOWN_COLOR", "NOT_COMPUTED_COLOR", "render_study",
           "boundary_maps", "BOUNDARY_STYLES"]

STANCE_COLOR = "#1f4e9c"      # stance leg (dark blue)
SWING_COLOR = "#e07b00"       # swing leg (orange)
HIP_COLOR = "#333333"
GROUND_COLOR = "#6b6b6b"
STABLE_COLOR = "#fde725"      # viridis yellow: stable gait exists
UNSTABLE_COLOR = "#440154"    # viridis purple: no stable gait
UNKNOWN_COLOR = "#21918c"     # viridis teal: a gait exists, its stability is unknown
UNCERTAIN_COLOR = "#f4a261"   # orange: |lambda| within its estimated error of 1
NOT_COMPUTED_COLOR = "#bdbdbd"  # grey: task failed or not computed
UNKNOWN_2D_COLOR = "#6e6e6e"  # 2-D maps: value unknown (task failed or stability unknown)
NOMINAL_COLOR = "#1f77ff"     # nominal parameter marker (blue square)
MODEL_A_COLOR = "#ff7f0e"     # Fig. 6: model A solid orange
MODEL_B_COLOR = "black"       # Fig. 6: model B dashed black


# --------------------------------------------------------------------------- file handling
def _publish(tmp, out):
    """Give the temp file ordinary permissions (mkstemp makes it 0600) and move it in place."""
    mask = os.umask(0)
    os.umask(mask)
    os.chmod(tmp, 0o666 & ~mask)
    os.replace(tmp, out)


def save_figure(fig, out, **kw) -> Path:
    """Write ``fig`` atomically to ``out`` (.png, .pdf, .svg; a figure of :func:`animation`
    also to .gif) and keep it open; ``kw`` go to ``savefig`` (dpi, bbox_inches, ...)."""
    anim = getattr(fig, "animation", None)
    if anim is not None and Path(out).suffix.lower() == ".gif":
        fps = kw.pop("fps", 25)
        return _save(fig, out, close=False, suffix=".gif", writer=lambda tmp: anim.save(
            tmp, writer=_mpl_animation.PillowWriter(fps=fps), dpi=kw.get("dpi", 80)))
    return _save(fig, out, close=False, **kw)


def _save(fig, out, writer=None, suffix=None, close=True, **kw):
    """Save ``fig`` atomically to ``out`` (temp file in the same directory, then os.replace),
    close it (unless ``close`` is False) and return the path. ``writer(tmp_path)`` replaces
    ``fig.savefig`` (animations). Without ``out`` (None) nothing is written and the open
    Figure is returned."""
    if out is None:
        return fig
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=out.parent, prefix=f".{out.stem}-", suffix=out.suffix or suffix or "")
    os.close(fd)
    try:
        if writer is None:
            fig.savefig(tmp, **kw)
        else:
            writer(tmp)
        _publish(tmp, out)
    except BaseException as err:
        if os.path.exists(tmp):
            os.unlink(tmp)
        if isinstance(err, OSError) and not err.filename:     # disk full, size limit: name the file
            raise OSError(err.errno, err.strerror, str(out)) from err
        raise
    finally:
        if close:
            plt.close(fig)
    return out


# --------------------------------------------------------------------------- geometry
def _to_world(params, pts):
    """Ground-frame points (..., 2) -> world points (rotation by the slope)."""
    return np.asarray(pts, float) @ rot(params.slope).T


def leg_points(params, foot, q_row, leg: int = 0, world: bool = True) -> dict:
    """Points of one leg for a row ``q_row`` = [h_x, h_y, theta1, psi1, theta2, psi2] of
    :attr:`Trajectory.q`; ``leg`` 0 = leg 1, 1 = leg 2.

    Returns a dict of arrays [m]: ``hip``, ``knee``, ``ankle`` (2,), ``foot`` (k, 2) the sole
    from heel to toe (``foot.outline()`` with the exact lowest point inserted), ``low`` (2,) the
    lowest point of the foot along the ground normal (the contact point when the foot is on
    the ground) and ``gap`` its height above the ground line [m]. World coordinates if
    ``world`` (ground frame rotated by ``params.slope``), else ground frame."""
    q = np.asarray(q_row, float)
    hip = q[:2].copy()
    phi_t = q[2 + 2 * leg] - params.slope
    phi_s = q[2 + 2 * leg] + q[3 + 2 * leg] - params.slope
    knee = hip + params.L_a * np.array([math.sin(phi_t), -math.cos(phi_t)])
    R = rot(phi_s)
    ankle = knee + R @ np.array([0.0, -params.L_b])
    low = knee + np.array(foot.lowest(phi_s))
    sole = foot.outline()
    if len(sole) > 1:
        # the sole is tabulated over the normal angle from heel to toe (Foot.outline); add the
        # contact angle so that the drawn sole touches the ground line exactly
        a_c = foot.contact_angle(phi_s)
        grid = np.unique(np.r_[np.linspace(foot.a_heel, foot.a_toe, len(sole)), a_c])
        sole = np.array([foot.contact(-math.pi / 2 - a)[:2] for a in grid])
    pts = knee + sole @ R.T
    out = dict(hip=hip, knee=knee, ankle=ankle, foot=pts, low=low)
    if world:
        out = {key: _to_world(params, v) for key, v in out.items()}
    out["gap"] = float(low[1])
    return out


def walker_points(params, foot, q_row, world: bool = True):
    """(leg 1 points, leg 2 points) of :func:`leg_points` for one row of Trajectory.q."""
    return (leg_points(params, foot, q_row, 0, world), leg_points(params, foot, q_row, 1, world))


def stance_leg(params, foot, q_row, force_row=None) -> int:
    """Index (0 = leg 1, 1 = leg 2) of the stance leg: the leg whose foot is lower; in double
    stance (both within 1e-6 m of the ground) the one with the larger normal force if given."""
    g = [leg_points(params, foot, q_row, i, world=False)["gap"] for i in (0, 1)]
    if abs(g[0]) < 1e-6 and abs(g[1]) < 1e-6 and force_row is not None:
        return 0 if force_row[1] >= force_row[3] else 1
    return int(np.argmin(g))


def _unique_times(t, *arrays):
    """Drop samples with repeated times (events store the pre- and post-switch states at the
    same time); keeps the last of each run. Returns t and the arrays filtered alike."""
    t = np.asarray(t, float)
    keep = np.ones(len(t), bool)
    keep[:-1] = np.diff(t) > 0
    return (t[keep],) + tuple(np.asarray(a)[keep] for a in arrays)


def _interp_rows(t, Y, tq):
    """Linear interpolation of each column of Y (n, k) at the times tq."""
    t, Y = _unique_times(t, Y)
    return np.column_stack([np.interp(tq, t, Y[:, j]) for j in range(Y.shape[1])])


def _draw_walker(ax, params, foot, q_row, stance=0, lw=2.0, alpha=1.0, zorder=3, hip_size=7, colors=None):
    """Stick figure of the walker (world coordinates); returns the artists. The stance leg
    is blue and the swing leg orange, or ``colors`` = (leg 1's, leg 2's) per physical leg."""
    arts = []
    for leg in (1 - stance, stance):           # swing leg behind, stance leg in front
        P = leg_points(params, foot, q_row, leg)
        if colors is not None:
            col = colors[leg]
        else:
            col = STANCE_COLOR if leg == stance else SWING_COLOR
        chain = np.array([P["hip"], P["knee"], P["ankle"]])
        arts += ax.plot(chain[:, 0], chain[:, 1], "-", color=col, lw=lw, alpha=alpha,
                        solid_capstyle="round", zorder=zorder)
        f = P["foot"]
        if len(f) > 1:
            # sole curve, closed to the ankle so the foot reads as a solid piece
            arts += ax.fill(np.r_[P["ankle"][0], f[:, 0]], np.r_[P["ankle"][1], f[:, 1]],
                            color=col, alpha=0.25 * alpha, lw=0, zorder=zorder - 0.5)
            arts += ax.plot(f[:, 0], f[:, 1], "-", color=col, lw=lw, alpha=alpha, zorder=zorder)
        else:
            arts += ax.plot(f[:, 0], f[:, 1], "o", color=col, ms=3, alpha=alpha, zorder=zorder)
        arts += ax.plot(*P["knee"], "o", color=col, ms=0.55 * hip_size, alpha=alpha, zorder=zorder + 0.5)
    hip = _to_world(params, np.asarray(q_row[:2], float))
    arts += ax.plot(*hip, "o", color=HIP_COLOR, ms=hip_size, alpha=alpha, zorder=zorder + 1)
    return arts


def _slope_line(ax, params, x0, x1, depth=None, **kw):
    """The ground line y = 0 from ground-frame x0 to x1, drawn in world coordinates, with a
    light grey band of ``depth`` [m] (default 0.06 leg lengths) below it."""
    g = _to_world(params, np.array([[x0, 0.0], [x1, 0.0]]))
    kw = {"color": GROUND_COLOR, "lw": 1.5, "zorder": 1, **kw}
    line, = ax.plot(g[:, 0], g[:, 1], **kw)
    depth = 0.06 * params.leg_length if depth is None else depth
    below = _to_world(params, np.array([[x0, 0.0], [x1, 0.0], [x1, -depth], [x0, -depth]]))
    ax.fill(below[:, 0], below[:, 1], color="#d9d9d9", lw=0, zorder=0.5)
    return line


# --------------------------------------------------------------------------- Fig. 3
def gait_frames(params, trajectory, out_png, n_frames: int = 8, spread=None, stance=None,
                title=None, dpi=150) -> Path:
    """Fig. 3: stick figures of the walker at ``n_frames`` equally spaced times of
    ``trajectory`` (first and last sample included), side by side along the slope.

    Each frame is drawn at its true position in world coordinates plus ``k * spread`` along
    the slope (frame k), so the stance foot stays on the drawn slope line; ``spread`` [m]
    defaults to 0.75 leg lengths (0 gives a stroboscopic overlay). The stance leg (blue) is
    ``stance`` (0 = leg 1, 1 = leg 2) or, if None, found per frame as the lower foot; the swing
    leg is orange. Equal aspect, lengths in m."""
    foot = make_foot(params)
    tr = trajectory
    n_frames = max(int(n_frames), 1)
    if spread is None:
        spread = 0.75 * params.leg_length
    tq = np.linspace(tr.t[0], tr.t[-1], n_frames)
    Q = _interp_rows(tr.t, tr.q, tq)
    F = _interp_rows(tr.t, tr.force, tq)
    L = params.leg_length
    width = max(6.0, min(16.0, 1.1 * n_frames + 2.0))
    fig, ax = plt.subplots(figsize=(width, 3.4))
    xs = []
    for k, (qk, fk) in enumerate(zip(Q, F)):
        q = qk.copy()
        q[0] += k * spread
        s = stance if stance is not None else stance_leg(params, foot, q, fk)
        _draw_walker(ax, params, foot, q, stance=s)
        xs.append(q[0])
        # time label under the frame, just below the ground line
        lab = _to_world(params, np.array([q[0], -0.09 * L]))
        ax.text(lab[0], lab[1], f"{tq[k] - tq[0]:.2f} s", ha="center", va="top", fontsize=8,
                color="#444444")
    _slope_line(ax, params, min(xs) - 0.45 * L, max(xs) + 0.45 * L)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.plot([], [], "-", color=STANCE_COLOR, lw=2, label="stance leg")
    ax.plot([], [], "-", color=SWING_COLOR, lw=2, label="swing leg")
    ax.legend(loc="upper right", fontsize=8, frameon=False)
    apart = (f"frames drawn {spread / L:.2f} leg lengths apart along the slope" if spread
             else "frames at their true positions")
    ax.set_title(title or f"Gait progression over {tq[-1] - tq[0]:.3f} s in {n_frames} frames, equally spaced "
                          f"in time\n({apart}; slope {math.degrees(params.slope):.2f}°)", fontsize=10)
    ax.margins(x=0.02, y=0.08)
    fig.tight_layout()
    return _save(fig, out_png, dpi=dpi, bbox_inches="tight", pad_inches=0.08)


# --------------------------------------------------------------------------- Fig. 4
_EVENT_STYLE = {"HS1": dict(marker="o", color="#d62728"), "KS1": dict(marker="s", color="#2ca02c"),
                "HS2": dict(marker="^", color="#9467bd"), "KS2": dict(marker="D", color="#8c564b"),
                "TO1": dict(marker="v", color="#17becf"), "TO2": dict(marker="P", color="#bcbd22")}
_EXTRA_MARKERS = ["X", "*", "h", "p", "<", ">", "d"]


def _event_index(t, te):
    """Index of the sample at event time te: the first sample at or after te (for an impact
    stored twice at the same time, the pre-impact state)."""
    i = int(np.searchsorted(t, te - 1e-9, side="left"))
    return min(max(i, 0), len(t) - 1)


#: legend text of an event label (Fig. 4)
_EVENT_NAMES = {"HS": "heel strike", "KS": "knee strike", "TO": "toe-off"}


def event_name(label: str) -> str:
    """Legend text of an event label: ``"HS2"`` -> ``"HS2: heel strike, leg 2"``."""
    name = _EVENT_NAMES.get(label[:2])
    return f"{label}: {name}, leg {label[2:]}" if name and label[2:].isdigit() else label


def phase_planes(params, trajectory, events, out_png, degrees: bool = True, leg: int = 0,
                 title=None, dpi=150, orbit=None, off_orbit=None) -> Path:
    """Fig. 4: phase planes of one physical leg, (a) theta vs theta_dot and (b) psi vs psi_dot,
    as a dashed line over the whole (multi-step) ``trajectory``; ``leg`` 0 = leg 1 (columns
    theta1, psi1). ``events`` is a list of (time [s], label), e.g. ``(0.54, "HS2")``; each label
    gets its own marker and legend entry, placed at the sample at the event time (the
    pre-impact state for heel strikes). Angles in deg and deg/s if ``degrees`` else rad and
    rad/s. Read clockwise, as in the paper. ``params`` is accepted for a uniform signature.

    With ``orbit`` (a Trajectory of the converged cycle: two steps from the fixed point) the
    ``trajectory`` is the walk from an off-orbit start (``off_orbit``: its relative change of
    theta1_dot, for the legend), drawn dashed, and the cycle is drawn once, solid; then
    ``events`` are the cycle's."""
    tr = trajectory
    c = 1.0 if not degrees else 180.0 / math.pi
    ua, ur = ("deg", "deg/s") if degrees else ("rad", "rad/s")
    n = leg + 1
    cols = [(2 + 2 * leg, rf"$\theta_{n}$", rf"$\dot\theta_{n}$", "(a) leg angle"),
            (3 + 2 * leg, rf"$\psi_{n}$", rf"$\dot\psi_{n}$", "(b) knee angle")]
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.2))
    labels = []
    for lab in (lab for _, lab in events):
        if lab not in labels:
            labels.append(lab)
    order = list(_EVENT_STYLE)
    labels.sort(key=lambda l_: order.index(l_) if l_ in order else len(order))
    style = {}
    extra = iter(_EXTRA_MARKERS)
    for i, lab in enumerate(labels):
        style[lab] = _EVENT_STYLE.get(lab) or dict(marker=next(extra, "o"), color=f"C{i % 10}")
    start = (f"start {100 * off_orbit:g} % off the orbit" if off_orbit is not None else "start off the orbit")
    marked = orbit if orbit is not None else tr
    for ax, (j, name, dname, panel) in zip(axes, cols):
        if orbit is not None:
            ax.plot(c * tr.q[:, j], c * tr.qd[:, j], "--", color="#8a8a8a", lw=0.8, dashes=(4, 2.5),
                    label=f"leg {n}, {start} ({_steps_of(events, tr)} steps, converging)", zorder=2)
            ax.plot(c * orbit.q[:, j], c * orbit.qd[:, j], "-", color="#1a1a1a", lw=1.3,
                    label=f"leg {n}, converged cycle (once)", zorder=3)
        else:
            ax.plot(c * tr.q[:, j], c * tr.qd[:, j], "--", color="#1a1a1a", lw=0.9, dashes=(4, 2.5),
                    label=f"leg {n}", zorder=2)
        for lab in labels:
            idx = [_event_index(marked.t, te) for te, l_ in events if l_ == lab]
            ax.plot(c * marked.q[idx, j], c * marked.qd[idx, j], ls="none", ms=7, mec="black", mew=0.6,
                    label=event_name(lab), zorder=4, **style[lab])
        ax.set_xlabel(f"{name} [{ua}]")
        ax.set_ylabel(f"{dname} [{ur}]")
        ax.set_title(panel, fontsize=10)
        ax.grid(True, lw=0.4, alpha=0.5)
        ax.axhline(0, color="#999999", lw=0.6, zorder=1)
    h, l_ = axes[0].get_legend_handles_labels()
    ncol = 2 if orbit is not None else min(len(l_), 4)
    rows = -(-len(l_) // ncol)
    fig.legend(h, l_, loc="lower center", ncol=ncol, fontsize=9, frameon=False)
    if title:
        fig.suptitle(title, fontsize=11)
    fig.tight_layout(rect=(0, 0.055 * rows + 0.02, 1, 0.95 if title else 1))
    return _save(fig, out_png, dpi=dpi)


def _steps_of(events, tr) -> str:
    """The number of steps of a walk, as text, from its time span and the cycle's events
    (two heel strikes per cycle of two steps)."""
    hs = sorted(te for te, lab in events if lab.startswith("HS"))
    if len(hs) < 2:
        return "several"
    return f"{round((tr.t[-1] - tr.t[0]) / (hs[-1] - hs[-2])):d}"


# --------------------------------------------------------------------------- animation
def animation(params, trajectory, out_gif, fps: int = 25, window=None, stance=None,
              dpi=80, speed: float = 1.0) -> Path:
    """GIF of the walker (matplotlib PillowWriter): one frame every ``speed / fps`` seconds of
    simulated time (``speed`` = 1: real time), camera following the hip along the slope,
    slope line, time text. ``window`` [m] is the visible width (default 2.2 leg lengths);
    each leg keeps its colour (leg 1 blue, leg 2 orange) and a legend says which is which.
    Without ``out_gif`` (None) the Figure is returned, its ``animation`` attribute the
    ``matplotlib.animation.FuncAnimation``."""
    foot = make_foot(params)
    tr = trajectory
    L = params.leg_length
    window = window or 2.2 * L
    dt = speed / fps
    tq = np.arange(tr.t[0], tr.t[-1] + 1e-12, dt)
    if len(tq) == 0:
        tq = np.array([tr.t[0]])
    Q = _interp_rows(tr.t, tr.q, tq)
    F = _interp_rows(tr.t, tr.force, tq)
    fig, ax = plt.subplots(figsize=(5.6, 4.0))
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    x_all = Q[:, 0]
    _slope_line(ax, params, x_all.min() - window, x_all.max() + window, depth=window)
    # tick marks along the ground every 0.1 m make the motion visible against a moving camera
    ticks = np.arange(math.floor((x_all.min() - window) * 10) / 10, x_all.max() + window, 0.1)
    tk = _to_world(params, np.column_stack([ticks, np.zeros_like(ticks)]))
    tk2 = _to_world(params, np.column_stack([ticks, -0.025 * L * np.ones_like(ticks)]))
    for a, b in zip(tk, tk2):
        ax.plot([a[0], b[0]], [a[1], b[1]], color=GROUND_COLOR, lw=0.8, zorder=1)
    txt = ax.text(0.02, 0.96, "", transform=ax.transAxes, va="top", fontsize=10, family="monospace")
    ax.set_title(f"exuwalker, slope {math.degrees(params.slope):.2f}°", fontsize=10)
    artists = []

    def draw(k):
        for a in artists:
            a.remove()
        artists.clear()
        q = Q[k]
        s = stance if stance is not None else stance_leg(params, foot, q, F[k])
        artists.extend(_draw_walker(ax, params, foot, q, stance=s, colors=(STANCE_COLOR, SWING_COLOR)))
        c = _to_world(params, np.array([q[0], 0.5 * L]))
        ax.set_xlim(c[0] - 0.5 * window, c[0] + 0.5 * window)
        ax.set_ylim(c[1] - 0.45 * window * 0.7, c[1] + 0.45 * window * 0.7)
        txt.set_text(f"t = {tq[k] - tq[0]:6.3f} s")
        return artists + [txt]

    ax.plot([], [], "-", color=STANCE_COLOR, lw=2, label="leg 1")
    ax.plot([], [], "-", color=SWING_COLOR, lw=2, label="leg 2")
    ax.legend(loc="upper right", fontsize=8, frameon=True, framealpha=0.8)
    fig.tight_layout()
    anim = _mpl_animation.FuncAnimation(fig, draw, frames=len(tq), interval=1000 / fps, blit=False)
    fig.animation = anim
    if out_gif is None:
        draw(0)
        return fig
    out = Path(out_gif)
    return _save(fig, out, suffix=".gif",
                 writer=lambda tmp: anim.save(tmp, writer=_mpl_animation.PillowWriter(fps=fps), dpi=dpi))


# --------------------------------------------------------------------------- Fig. 6
def _two_cols(y):
    """theta1, psi1 columns [rad] from (n, 2) or a Trajectory.q-like (n, 6) array."""
    y = np.asarray(y, float)
    if y.ndim != 2 or y.shape[1] not in (2, 6):
        raise ValueError(f"expected (n, 2) [theta1, psi1] or (n, 6) Trajectory.q, got shape {y.shape}")
    return y[:, :2] if y.shape[1] == 2 else y[:, 2:4]


def validation_overlay(t_a, y_a, t_b, y_b, labels=("model A", "model B"), out_png="overlay.png",
                       degrees_in: bool = False, zoom=None, title=None, dpi=150) -> Path:
    """Fig. 6: theta1 (a) and psi1 (b) vs time [s] in degrees, model A solid (orange), model B
    dashed (black). ``y_a``, ``y_b``: (n, 2) columns [theta1, psi1] or (n, 6) rows of
    Trajectory.q, in rad (in deg if ``degrees_in``). B is interpolated onto A's times over the
    common interval; each panel gets an inset zoomed at its largest |A - B| (half width
    ``zoom`` [s], default 3 % of the time span) and the title gives the max |diff|."""
    ta, ya = _unique_times(t_a, _two_cols(y_a))
    tb, yb = _unique_times(t_b, _two_cols(y_b))
    c = 1.0 if degrees_in else 180.0 / math.pi
    ya, yb = c * ya, c * yb
    lo, hi = max(ta[0], tb[0]), min(ta[-1], tb[-1])
    m = (ta >= lo) & (ta <= hi)
    if not m.any():
        raise ValueError("the two time series do not overlap")
    diff = np.column_stack([ya[m, j] - np.interp(ta[m], tb, yb[:, j]) for j in (0, 1)])
    span = max(ta[-1], tb[-1]) - min(ta[0], tb[0])
    zoom = zoom or 0.01 * span
    fig = plt.figure(figsize=(11, 6.2))
    gs = fig.add_gridspec(2, 2, width_ratios=(3.2, 1), wspace=0.18, hspace=0.3)
    axes = [fig.add_subplot(gs[0, 0])]
    axes.append(fig.add_subplot(gs[1, 0], sharex=axes[0]))
    maxd = []
    for j, (ax, name, panel) in enumerate(zip(axes, (r"$\theta_1$", r"$\psi_1$"), ("(a)", "(b)"))):
        ax.plot(ta, ya[:, j], "-", color=MODEL_A_COLOR, lw=1.6, label=labels[0])
        ax.plot(tb, yb[:, j], "--", color=MODEL_B_COLOR, lw=1.1, label=labels[1])
        ax.set_ylabel(f"{name} [deg]")
        ax.grid(True, lw=0.4, alpha=0.5)
        k = int(np.argmax(np.abs(diff[:, j])))
        d, tk = float(abs(diff[k, j])), float(ta[m][k])
        maxd.append(d)
        ax.set_title(f"{panel} {name}: max |diff| = {d:.3g} deg at t = {tk:.3f} s", fontsize=10,
                     loc="left")
        # detailed view of the largest difference, right of the panel
        ins = fig.add_subplot(gs[j, 1])
        w = (ta >= tk - zoom) & (ta <= tk + zoom)
        wb = (tb >= tk - zoom) & (tb <= tk + zoom)
        ins.plot(ta[w], ya[w, j], "-", color=MODEL_A_COLOR, lw=1.8)
        ins.plot(tb[wb], yb[wb, j], "--", color=MODEL_B_COLOR, lw=1.2)
        ins.axvline(tk, color="#888888", lw=0.6, ls=":")
        ins.set_xlim(tk - zoom, tk + zoom)
        vals = np.r_[ya[w, j], yb[wb, j]]
        if len(vals):
            pad = 0.1 * max(np.ptp(vals), 1e-9)
            ins.set_ylim(vals.min() - pad, vals.max() + pad)
        ins.tick_params(labelsize=7)
        ins.grid(True, lw=0.4, alpha=0.5)
        ins.set_title(f"detail: |diff| = {d:.3g} deg", fontsize=9)
        ins.set_xlabel("time [s]", fontsize=8)
        y0, y1 = ins.get_ylim()
        ax.indicate_inset((tk - zoom, y0, 2 * zoom, y1 - y0), inset_ax=ins, edgecolor="#555555",
                          alpha=0.8)
    axes[1].set_xlabel("time [s]")
    fig.suptitle(title or f"{labels[0]} vs {labels[1]}: max |diff| = {max(maxd):.3g} deg "
                          f"(θ1 {maxd[0]:.3g}, ψ1 {maxd[1]:.3g})", fontsize=11)
    fig.subplots_adjust(left=0.07, right=0.98, top=0.9, bottom=0.09)
    return _save(fig, out_png, dpi=dpi)


# --------------------------------------------------------------------------- Fig. 7
def _edges(v, log=False):
    """Cell edges around sample values v (sorted), midpoints in linear or log space."""
    v = np.asarray(v, float)
    if len(v) == 1:
        return np.array([v[0] / 1.1, v[0] * 1.1]) if log else np.array([v[0] - 0.5, v[0] + 0.5])
    u = np.log(v) if log else v
    e = np.r_[u[0] - 0.5 * (u[1] - u[0]), 0.5 * (u[1:] + u[:-1]), u[-1] + 0.5 * (u[-1] - u[-2])]
    return np.exp(e) if log else e


def _log_axis(axis, v):
    """Log scale with readable plain-number ticks at 1, 2, 5 x 10^k (minor labels off)."""
    from matplotlib import ticker
    axis.axes.set_xscale("log") if axis is axis.axes.xaxis else axis.axes.set_yscale("log")
    v = np.asarray(v, float)
    decades = math.log10(v.max() / v.min()) if v.min() > 0 else 3
    subs = (1.0,) if decades > 3.5 else (1.0, 2.0, 5.0) if decades > 0.7 else (1.0, 1.5, 2.0, 3.0, 5.0, 7.0)
    axis.set_major_locator(ticker.LogLocator(base=10, subs=subs))
    axis.set_major_formatter(ticker.FuncFormatter(lambda t, _: f"{t:g}"))
    axis.set_minor_formatter(ticker.NullFormatter())


_SYMBOL = __import__("re").compile(r"^([A-Za-z]+)_([A-Za-z0-9]+)(?=\s|$)")


def _math(text):
    """Render a leading paper symbol with a subscript (``I_a [kg m^2]``) as mathtext."""
    if not text or "$" in text:
        return text
    return _SYMBOL.sub(lambda m: f"${m.group(1)}_{{{m.group(2)}}}$", text)


def _fmt(v):
    return f"{v:.4g}"


def _panel_grid(n, ncols, height):
    """(fig, visible axes, ncols, nrows) of a grid of n panels, the unused axes hidden."""
    ncols = max(1, min(int(ncols), n)) if n else 1
    nrows = max(1, math.ceil(n / ncols))
    fig, axes = plt.subplots(nrows, ncols, figsize=(3.3 * ncols, height * nrows), squeeze=False)
    for ax in list(axes.flat)[n:]:
        ax.set_visible(False)
    return fig, list(axes.flat)[:n], ncols, nrows


def _label_panel(ax, k, ncols, xlabel, name):
    """Axis labels and the lettered title of panel k of a Fig. 7 grid."""
    ax.set_xlabel(_math(xlabel), fontsize=9)
    if k % ncols == 0:
        ax.set_ylabel(r"slope $\alpha$ [deg]", fontsize=9)
    ax.set_title(f"({chr(ord('a') + k)}) {_math(name)}", fontsize=10)
    ax.tick_params(labelsize=8)


def _map_handles(any_uncertain, uncertain_label):
    """Legend patches every Fig. 7 map starts with."""
    from matplotlib.patches import Patch
    handles = [Patch(color=STABLE_COLOR, label="stable gait"), Patch(color=UNSTABLE_COLOR, label="no stable gait")]
    if any_uncertain:
        handles.append(Patch(color=UNCERTAIN_COLOR, label=uncertain_label))
    return handles


def design_maps(panels, out_png, ncols: int = 4, title=None, dpi=150) -> Path:
    """Fig. 7: grid of stability maps, one panel per swept parameter.

    Each panel is a dict: ``name`` (panel title, e.g. "m_a"), ``label`` (x-axis label with
    units), ``values`` (m,) parameter values, ``slopes_deg`` (n,) slopes [deg], ``stable``
    (m, n): 1 (or True) = a stable gait exists for values[i] on slopes_deg[j], 0 = no stable
    gait, 0.5 = a gait whose stability is unknown, 0.75 = uncertain (its leading multiplier within
    its estimated error of 1), NaN = not computed (task failed);
    ``nominal_value``, ``nominal_slope_deg`` and ``log`` (log x axis). Yellow = stable, purple
    = no stable gait, teal = stability unknown, orange = uncertain, grey = not computed (named in the
    legend when present); the nominal design is a blue square with a tag of its value (x-axis
    units). Panels are lettered (a), (b), ..."""
    panels = list(panels)
    for k, P in enumerate(panels):
        shape = np.shape(P["stable"])
        if shape != (len(P["values"]), len(P["slopes_deg"])):
            raise ValueError(f"panel {P.get('name', k)}: stable has shape {shape}, expected "
                             f"({len(P['values'])}, {len(P['slopes_deg'])}) = (values, slopes_deg)")
    n = len(panels)
    fig, axes, ncols, nrows = _panel_grid(n, ncols, 2.8)
    # codes 0 (no stable gait), 0.5 (unknown), 0.75 (uncertain), 1 (stable)
    cmap = ListedColormap([UNSTABLE_COLOR, UNKNOWN_COLOR, UNCERTAIN_COLOR, STABLE_COLOR]).with_extremes(
        bad=NOT_COMPUTED_COLOR)
    norm = BoundaryNorm([-0.5, 0.25, 0.625, 0.875, 1.5], cmap.N)
    codes = [np.asarray(P["stable"], float) for P in panels]
    any_unknown = any(bool(np.any(c == 0.5)) for c in codes)
    any_uncertain = any(bool(np.any(c == 0.75)) for c in codes)
    any_missing = any(bool(np.isnan(c).any()) for c in codes)
    for k, ax in enumerate(axes):
        P = panels[k]
        x = np.asarray(P["values"], float)
        y = np.asarray(P["slopes_deg"], float)
        S = np.asarray(P["stable"], float)
        log = bool(P.get("log", False))
        ix, iy = np.argsort(x), np.argsort(y)
        x, y, S = x[ix], y[iy], S[np.ix_(ix, iy)]
        ax.pcolormesh(_edges(x, log), _edges(y), np.ma.masked_invalid(S.T), cmap=cmap, norm=norm,
                      shading="flat", rasterized=True)
        if log:
            _log_axis(ax.xaxis, x)
        nv, ns = P.get("nominal_value"), P.get("nominal_slope_deg")
        if nv is not None and ns is not None:
            ax.plot([nv], [ns], "s", color=NOMINAL_COLOR, ms=7, mec="white", mew=0.8, zorder=5)
            ax.annotate(_fmt(nv), (nv, ns), xytext=(6, 6), textcoords="offset points", fontsize=8,
                        color="black", zorder=6,
                        bbox=dict(boxstyle="round,pad=0.2", fc="white", ec=NOMINAL_COLOR, lw=0.8))
        _label_panel(ax, k, ncols, P.get("label", P.get("name", "")), P.get("name", ""))
    from matplotlib.patches import Patch
    handles = _map_handles(any_uncertain, "uncertain (|multiplier| within its error of 1)")
    if any_unknown:
        handles.append(Patch(color=UNKNOWN_COLOR, label="stability unknown"))
    if any_missing:
        handles.append(Patch(color=NOT_COMPUTED_COLOR, label="not computed (task failed or missing)"))
    handles.append(plt.Line2D([], [], marker="s", ls="none", color=NOMINAL_COLOR, label="nominal"))
    fig.legend(handles=handles, loc="lower center", ncol=len(handles), fontsize=9, frameon=False)
    if title:
        fig.suptitle(title, fontsize=11)
    fig.tight_layout(rect=(0, 0.05 if nrows < 3 else 0.03, 1, 0.97 if title else 1))
    return _save(fig, out_png, dpi=dpi)


def map_2d(x, y, z, xlabel, ylabel, zlabel, out_png, title=None, xlog=False, ylog=False,
           mark=None, cmap="viridis", dpi=150, unknown=None) -> Path:
    """Colour map of a 2-D sweep: ``z`` (len(x), len(y)) with z[i, j] the value at (x[i],
    y[j]) (same layout as ``stable`` of :func:`design_maps`); NaN = no stable gait, drawn
    light grey and named in the legend. ``unknown`` (same shape, bool): cells whose value is
    not known (task failed, or a gait of unknown stability could change it), drawn hatched
    dark grey and named in the legend. ``mark`` = (x, y) draws the nominal point (blue
    square). Labels should carry units."""
    x = np.asarray(x, float)
    y = np.asarray(y, float)
    Z = np.asarray(z, float)
    if Z.shape != (len(x), len(y)):
        raise ValueError(f"z has shape {Z.shape}, expected (len(x), len(y)) = ({len(x)}, {len(y)})")
    U = np.zeros(Z.shape, bool) if unknown is None else np.asarray(unknown, bool)
    if U.shape != Z.shape:
        raise ValueError(f"unknown has shape {U.shape}, expected {Z.shape}")
    ix, iy = np.argsort(x), np.argsort(y)
    x, y, Z, U = x[ix], y[iy], Z[np.ix_(ix, iy)], U[np.ix_(ix, iy)]
    Z = np.where(U, np.nan, Z)
    fig, ax = plt.subplots(figsize=(6.2, 4.6))
    cm = plt.get_cmap(cmap).with_extremes(bad="#d0d0d0")
    Zm = np.ma.masked_invalid(Z.T)
    if Zm.count():
        im = ax.pcolormesh(_edges(x, xlog), _edges(y, ylog), Zm, cmap=cm, shading="flat",
                           rasterized=True)
        cb = fig.colorbar(im, ax=ax)
        cb.set_label(zlabel)
    else:
        ax.pcolormesh(_edges(x, xlog), _edges(y, ylog), Zm, cmap=cm, shading="flat", vmin=0, vmax=1)
    if xlog:
        _log_axis(ax.xaxis, x)
    if ylog:
        _log_axis(ax.yaxis, y)
    if U.any():
        ax.pcolormesh(_edges(x, xlog), _edges(y, ylog), np.ma.masked_where(~U.T, np.ones(U.T.shape)),
                      cmap=ListedColormap([UNKNOWN_2D_COLOR]), vmin=0, vmax=1, shading="flat", hatch="//",
                      rasterized=True)
    if mark is not None:
        ax.plot([mark[0]], [mark[1]], "s", color=NOMINAL_COLOR, ms=8, mec="white", mew=0.8, label="nominal")
    if np.isnan(Z).any():
        from matplotlib.patches import Patch
        handles = ([Patch(color="#d0d0d0", label="no stable gait")] if (np.isnan(Z) & ~U).any() else [])
        if U.any():
            handles.append(Patch(facecolor=UNKNOWN_2D_COLOR, hatch="//", label="unknown (task failed or "
                                 "stability unknown)"))
        ax.legend(handles=handles
                  + ([plt.Line2D([], [], marker="s", ls="none", color=NOMINAL_COLOR, label="nominal")]
                     if mark is not None else []), fontsize=8, loc="best", framealpha=0.9)
    elif mark is not None:
        ax.legend(fontsize=8, loc="best")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title or zlabel, fontsize=10)
    fig.tight_layout()
    return _save(fig, out_png, dpi=dpi)


#: line style and colour of each boundary type (docs/studies.md, "Boundaries")
BOUNDARY_STYLES = {
    "fold": dict(ls="-", color="#d62728", label="fold (multiplier +1)"),
    "period_doubling": dict(ls="--", color="#e377c2", label="period doubling (multiplier -1)"),
    "neimark_sacker": dict(ls="-.", color="#17becf", label="Neimark-Sacker (complex pair on |z| = 1)"),
    "scuffing": dict(ls=":", color="#ff7f0e", label="scuffing (swing-foot clearance 0)"),
    "knee_collapse": dict(ls=(0, (5, 1, 1, 1, 1, 1)), color="#8c564b", label="knee collapse"),
    "slip": dict(ls=(0, (3, 1)), color="#2ca02c", label="slip (friction need = mu)"),
    "fall": dict(ls=(0, (1, 2)), color="#7f7f7f", label="fall"),
    "branch_end": dict(ls=(0, (2, 2)), color="#9467bd", label="branch ends (no fixed point)"),
    "unknown": dict(ls=(0, (1, 1)), color="#000000", label="unknown"),
}
_OTHER_STYLE = dict(ls=(0, (6, 2)), color="#555555")


def boundary_maps(doc, out_png, ncols: int = 4, title=None, dpi=150) -> Path:
    """Fig. 7 from traced boundaries (a ``method: boundaries`` study's boundaries.json): per
    swept parameter the stable regions (yellow, between the lower and upper boundary curves of
    matched windows; a window seen at one value only is a bar), each boundary curve in the
    line style of its type (:data:`BOUNDARY_STYLES`, legend of the types present; window ends
    at the studied slope range are not boundaries and are drawn as plain region edges), the
    nominal design as a blue square."""
    sweeps = list(doc["sweeps"])
    n = len(sweeps)
    fig, axes, ncols, nrows = _panel_grid(n, ncols, 2.9)
    s_lo, s_hi = sorted(doc["slopes_deg"])
    seen = {}
    any_uncertain = False
    for k, ax in enumerate(axes):
        S = sweeps[k]
        vals = np.asarray(S["values"], float)
        log = bool(S.get("log"))
        ax.set_facecolor(UNSTABLE_COLOR)
        span = (vals.min(), vals.max()) if len(vals) > 1 else (vals[0] * 0.9, vals[0] * 1.1)
        bar = 0.012 * ((math.log(span[1] / span[0])) if log and span[0] > 0 else (span[1] - span[0]) or 1.0)
        def bar_at(v0, lo0, hi0, color, z):
            x0 = v0 * math.exp(-bar) if log else v0 - bar
            x1 = v0 * math.exp(bar) if log else v0 + bar
            ax.fill_between([x0, x1], [lo0] * 2, [hi0] * 2, color=color, lw=0, zorder=z)
        for reg in S["regions"]:
            v = np.asarray(reg["values"], float)
            lo, hi = np.minimum(reg["lo"], reg["hi"]), np.maximum(reg["lo"], reg["hi"])
            unc = reg.get("uncertain") or [False] * len(v)
            if all(unc):
                for v0, a0, b0 in zip(v, lo, hi):
                    bar_at(v0, a0, b0, UNCERTAIN_COLOR, 2)
                any_uncertain = True
                continue
            if len(v) > 1 and reg.get("lo_path") and reg.get("hi_path"):
                # the region between its traced sides (arclength points between the values)
                poly = np.asarray(reg["lo_path"] + reg["hi_path"][::-1], float)
                ax.fill(poly[:, 0], poly[:, 1], color=STABLE_COLOR, lw=0, zorder=1)
            elif len(v) > 1:
                ax.fill_between(v, lo, hi, color=STABLE_COLOR, lw=0, zorder=1)
            else:
                bar_at(v[0], lo[0], hi[0], STABLE_COLOR, 1)
            for v0, a0, b0, u in zip(v, lo, hi, unc):
                if u:
                    bar_at(v0, a0, b0, UNCERTAIN_COLOR, 2)
                    any_uncertain = True
        for c in S["curves"]:
            if c["type"] == "slope_range":
                continue
            st = BOUNDARY_STYLES.get(c["type"], dict(_OTHER_STYLE, label=c["type"].replace("_", " ")))
            seen[c["type"]] = st
            pts = np.asarray(c["points"], float)           # located at the values: markers
            path = np.asarray(c.get("path") or c["points"], float)
            ax.plot(path[:, 0], path[:, 1], ls=st["ls"], color=st["color"], lw=1.6, zorder=3)
            ax.plot(pts[:, 0], pts[:, 1], ls="none", color=st["color"], marker="o", ms=2.5, zorder=3)
        if log:
            ax.set_xscale("log")
            _log_axis(ax.xaxis, vals)
        ax.set_xlim(span)
        ax.set_ylim(s_lo, s_hi)
        nv, ns = S.get("nominal"), doc.get("nominal_slope_deg")
        if nv is not None and ns is not None:
            ax.plot([nv], [ns], "s", color=NOMINAL_COLOR, ms=7, mec="white", mew=0.8, zorder=5)
        _label_panel(ax, k, ncols, S.get("label", S["parameter"]), S.get("symbol", S["parameter"]))
    handles = _map_handles(any_uncertain, "uncertain window (|multiplier| within its error of 1)")
    handles += [plt.Line2D([], [], ls=st["ls"], color=st["color"], lw=1.6, label=st["label"]) for st in seen.values()]
    handles.append(plt.Line2D([], [], marker="s", ls="none", color=NOMINAL_COLOR, label="nominal"))
    fig.legend(handles=handles, loc="lower center", ncol=min(4, len(handles)), fontsize=8, frameon=False)
    if title:
        fig.suptitle(title, fontsize=11)
    rows_legend = math.ceil(len(handles) / 4)
    fig.tight_layout(rect=(0, min(0.3, 0.035 * rows_legend * 3 / max(nrows, 1)), 1, 0.97 if title else 1))
    return _save(fig, out_png, dpi=dpi)


# --------------------------------------------------------------------------- study results
def render_study(out, png=None, ncols: int = 4, dpi: int = 110) -> list[Path]:
    """Fig. 7-style grid (design_maps.png) and one PNG per 2-D sweep of a study results folder,
    plus summary.json (stable windows per value); the data come from
    :func:`exuwalker.study.maps.study_maps` (which refuses a folder in use or inconsistent)."""
    from .io import check_writable_folder, write_json
    from .walker.params import ModelError
    from .study.maps import study_maps
    out = Path(out)
    m = study_maps(out)
    if m["missing"]:
        n, n_all = len(m["missing"]), len(m["manifest"]["tasks"])
        print(f"{out}: {n} of {n_all} tasks not computed yet (an interrupted run?), drawn as not computed; "
              f"continue it with exuwalker study {m['manifest'].get('study_file') or 'STUDY'} --out {out} --resume",
              file=sys.stderr, flush=True)
    if m["boundaries"] is not None:
        for folder in {out, Path(png).parent if png else out}:
            check_writable_folder(folder, error=ModelError, what="the figures")
        from .study.boundary_documents import boundaries_summary
        files = [boundary_maps(m["boundaries"], png or out / "design_maps.png", ncols=ncols,
                               title=f"{m['spec'].name}: slopes with a stable passive gait (traced boundaries, "
                                     f"located to {m['boundaries']['slope_tol_deg']:g} deg)", dpi=dpi)]
        files.append(write_json(out / "summary.json", boundaries_summary(m["boundaries"])))
        return files
    for folder in {out, Path(png).parent if png else out}:
        check_writable_folder(folder, error=ModelError, what="the figures")
    files = []
    if m["panels"]:
        files.append(design_maps(m["panels"], png or out / "design_maps.png", ncols=ncols,
                                 title=f"{m['spec'].name}: slopes with a stable passive gait", dpi=dpi))
    for mp in m["maps"]:
        files.append(map_2d(mp["x"], mp["y"], mp["z"], mp["xlabel"], mp["ylabel"], mp["zlabel"],
                            out / f"{mp['name']}.png", xlog=mp["xlog"], ylog=mp["ylog"], mark=mp["mark"],
                            dpi=dpi, unknown=mp["unknown"]))
    summary = dict(study=m["spec"].name, n_panels=len(m["panels"]), sweeps=m["summary"])
    if m["spec"].robustness is not None and m["panels"]:      # robustness maps (render_robustness)
        from .render_robustness import best_designs, robustness_maps
        measures = [x for x in m["spec"].robustness.measures]
        for meas in measures:
            files.append(robustness_maps(m["panels"], meas, out / f"robustness_{meas}.png", ncols=ncols, dpi=dpi,
                                         title=f"{m['spec'].name}: {meas} at every stable gait\n"
                                               "(star: the most robust design at each slope)"))
        summary["robustness_best"] = {P["name"]: {meas: [dict(slope_deg=sl, value=v, measure=r)
                                                         for sl, v, r in best_designs(P, meas)]
                                                  for meas in measures} for P in m["panels"]}
    for mp in m["maps"] if m["spec"].robustness is not None else []:     # 2-D sweeps
        from .render_robustness import MEASURE_LABELS
        for meas, Z in mp["robustness"].items():
            label, scale = MEASURE_LABELS[meas]
            files.append(map_2d(mp["x"], mp["y"], Z * scale, mp["xlabel"], mp["ylabel"],
                                f"{label}, most robust slope", out / f"{mp['name']}_{meas}.png",
                                xlog=mp["xlog"], ylog=mp["ylog"], mark=mp["mark"], dpi=dpi))
    files.append(write_json(out / "summary.json", summary))
    return files
