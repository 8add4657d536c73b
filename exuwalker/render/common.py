"""Shared pieces of the figures: colours, atomic files, the walker's geometry in world
coordinates and its stick figure (see :mod:`exuwalker.render`)."""
from __future__ import annotations

import math
import os
import tempfile
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib import animation as _mpl_animation  # noqa: E402

from ..walker.kinematics import rot  # noqa: E402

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
