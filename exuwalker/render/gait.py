"""Figures of walks and gaits: Fig. 3 gait frames, Fig. 4 phase planes, the animation and
the Fig. 6 overlay of two formulations (see :mod:`exuwalker.render`)."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..walker.feet import make_foot
from .common import (GROUND_COLOR, MODEL_A_COLOR, MODEL_B_COLOR, STANCE_COLOR, SWING_COLOR, _draw_walker,
                     _interp_rows, _mpl_animation, _save, _slope_line, _to_world, _unique_times, plt, stance_leg)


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
    rad/s. Read clockwise, as in the paper. With locked knees (``params.knee_locked``) only
    panel (a) is drawn.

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
    if getattr(params, "knee_locked", False):       # a locked knee has no phase plane of its own
        cols = cols[:1]
    fig, axes = plt.subplots(1, len(cols), figsize=(5.5 * len(cols) - 1.0, 4.2), squeeze=False)
    axes = list(axes[0])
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
    ncol = (2 if len(axes) > 1 else 1) if orbit is not None else min(len(l_), 4 if len(axes) > 1 else 2)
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
    fig.legend(handles=[plt.Line2D([], [], ls="-", color=MODEL_A_COLOR, lw=1.6, label=f"{labels[0]} (solid)"),
                        plt.Line2D([], [], ls="--", color=MODEL_B_COLOR, lw=1.1, label=f"{labels[1]} (dashed)")],
               loc="lower center", ncol=2, fontsize=9, frameon=False)
    fig.subplots_adjust(left=0.07, right=0.98, top=0.9, bottom=0.14)
    return _save(fig, out_png, dpi=dpi)
