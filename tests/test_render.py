"""Figures and animation of exuwalker.render: each writes a sane, non-empty file atomically,
and the stick figure is geometrically right (stance foot on the slope line)."""
import math
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from exuwalker import render
from exuwalker.walker.feet import make_foot
from exuwalker.walker.params import load_model
from exuwalker.hybrid.results import Trajectory

MODEL = Path(__file__).resolve().parents[1] / "models" / "nominal_stop.yaml"


@pytest.fixture(scope="module")
def walk():
    """Two recorded steps of the nominal walker, legs kept physical (leg 1 = columns 2, 3),
    the first step on its own, and the physical-leg events (time, label)."""
    from exuwalker.exudyn.bodies import StepMap
    p = load_model(MODEL)
    P = StepMap(p)
    x, parts, events, t0, x0 = p.x0, [], [], 0.0, 0.0
    first = None
    for k in range(2):
        r = P(x, record=True)
        assert r.ok, r.reason
        tr = r.trajectory
        if first is None:
            first = tr
        if k % 2:
            tr = tr.swapped()
        for e in r.events:
            if e.kind in ("heel_strike", "knee_strike"):
                leg = e.leg if k % 2 == 0 else 3 - e.leg
                events.append((t0 + e.time, ("HS" if e.kind == "heel_strike" else "KS") + str(leg)))
        parts.append(tr.shifted(t0, x0))
        t0 += r.period
        x0 += r.step_length
        x = r.x_end
    return p, first, Trajectory.concatenate(parts), events


def _check_image(path, wmin=200, wmax=4000, hmin=150, hmax=4000, fmt="PNG"):
    path = Path(path)
    assert path.is_file() and path.stat().st_size > 2000
    with Image.open(path) as im:
        assert im.format == fmt
        w, h = im.size
        assert wmin <= w <= wmax and hmin <= h <= hmax, im.size
    # atomic write: no temporary files left next to the output
    assert not [f for f in path.parent.iterdir() if f.name.startswith(".")]


def _normal(p):
    """Unit normal of the slope line in world coordinates."""
    return np.array([-math.sin(p.slope), math.cos(p.slope)])


# ------------------------------------------------------------------ geometry
def test_leg_points_straight_leg_geometry():
    """Leg 1 perpendicular to the ground (theta = slope, psi = 0): knee and ankle straight
    below the hip along the ground normal."""
    p = load_model(MODEL)
    foot = make_foot(p)
    q = np.array([0.3, p.leg_length + 0.05, p.slope, 0.0, p.slope + 0.2, -0.3])
    P = render.leg_points(p, foot, q, 0, world=False)
    assert np.allclose(P["knee"], [0.3, 0.05 + p.L_b])
    assert np.allclose(P["ankle"], [0.3, 0.05])
    W = render.leg_points(p, foot, q, 0, world=True)
    # world = ground frame rotated by the slope: distances kept, normal offset = ground y
    assert np.isclose(np.linalg.norm(W["hip"] - W["ankle"]), p.leg_length)
    assert np.isclose(W["ankle"] @ _normal(p), 0.05)
    assert P["gap"] == pytest.approx(P["low"][1])


def test_stance_foot_on_slope_line(walk):
    """In every sample of one step (leg 1 in stance) the lowest point of the stance foot lies
    on the slope line within 1e-6 m, it is a point of the drawn sole, and no point of the
    drawn sole is below the line."""
    p, first, _, _ = walk
    foot = make_foot(p)
    n = _normal(p)
    for q, f in zip(first.q, first.force):
        P = render.leg_points(p, foot, q, 0)
        assert abs(P["low"] @ n) < 1e-6
        assert np.min(np.hypot(*(P["foot"] - P["low"]).T)) < 1e-12
        assert np.min(P["foot"] @ n) > -1e-6
        assert render.stance_leg(p, foot, q, f) == 0
        # the swing foot is not below the ground either
        assert render.leg_points(p, foot, q, 1)["gap"] > -1e-6


def test_slope_descends_to_the_right(walk):
    p, first, _, _ = walk
    assert p.slope < 0
    foot = make_foot(p)
    a = render.leg_points(p, foot, first.q[0], 0)["low"]
    b = render.leg_points(p, foot, first.q[-1], 1)["low"]      # next contact, further along
    assert b[0] > a[0] and b[1] < a[1]


# ------------------------------------------------------------------ figures
def test_gait_frames(walk, tmp_path):
    p, first, _, _ = walk
    out = render.gait_frames(p, first, tmp_path / "sub" / "frames.png", n_frames=6)
    assert out == tmp_path / "sub" / "frames.png"
    _check_image(out, wmin=600)
    with Image.open(out) as im:
        assert im.size[0] > 1.5 * im.size[1]           # frames side by side along the slope


def test_phase_planes(walk, tmp_path):
    p, _, traj, events = walk
    labels = {lab for _, lab in events}
    assert {"HS1", "HS2", "KS1", "KS2"} <= labels
    out = render.phase_planes(p, traj, events, tmp_path / "phase.png")
    _check_image(out, wmin=800)
    out = render.phase_planes(p, traj, [(0.1, "custom")], tmp_path / "phase_rad.png", degrees=False)
    _check_image(out)


def test_animation(walk, tmp_path):
    p, first, _, _ = walk
    m = first.t <= 0.2
    short = Trajectory(*(getattr(first, f)[m] for f in ("t", "q", "qd", "force", "contact_x", "energy")))
    out = render.animation(p, short, tmp_path / "anim" / "walk.gif", fps=20, dpi=50)
    _check_image(out, wmin=150, wmax=1000, hmin=100, hmax=1000, fmt="GIF")
    with Image.open(out) as im:
        assert im.n_frames == len(np.arange(short.t[0], short.t[-1] + 1e-12, 1 / 20))


def test_validation_overlay(walk, tmp_path):
    p, _, traj, _ = walk
    qb = traj.q.copy()
    qb[:, 2:4] += np.radians(0.5) * np.sin(3 * traj.t)[:, None]
    out = render.validation_overlay(traj.t, traj.q, traj.t * 1.001, qb, ("Exudyn", "reference"),
                                    tmp_path / "overlay.png")
    _check_image(out, wmin=800)
    out = render.validation_overlay(traj.t, np.degrees(traj.q[:, 2:4]), traj.t, np.degrees(qb[:, 2:4]),
                                    ("A", "B"), tmp_path / "overlay_deg.png", degrees_in=True)
    _check_image(out)
    with pytest.raises(ValueError):
        render.validation_overlay(traj.t, traj.q[:, :3], traj.t, qb, ("A", "B"), tmp_path / "bad.png")


def _panel(name, nominal, log, m=9, n=7):
    vals = np.geomspace(nominal / 4, nominal * 4, m) if log else np.linspace(0.5 * nominal, 1.5 * nominal, m)
    slopes = np.linspace(-6, -0.5, n)
    stable = np.abs(slopes[None, :] + 2.6 - 0.5 * np.arange(m)[:, None] / m) < 1.5
    return dict(name=name, label=f"{name} [unit]", values=vals, slopes_deg=slopes, stable=stable,
                nominal_value=nominal, nominal_slope_deg=-2.6, log=log)


def test_design_maps(tmp_path):
    panels = [_panel("M", 1.875, False), _panel("m_a", 1.875, False), _panel("k", 2000.0, True),
              _panel("c", 4.5, True), _panel("I_a", 0.0118, True)]
    out = render.design_maps(panels, tmp_path / "maps.png", ncols=3)
    _check_image(out, wmin=800, hmin=400)
    with pytest.raises(ValueError):
        bad = _panel("M", 1.0, False)
        bad["stable"] = bad["stable"].T
        render.design_maps([bad], tmp_path / "bad.png")
    assert not (tmp_path / "bad.png").exists()


def test_map_2d(tmp_path):
    x = np.linspace(0.5, 1.5, 6)
    y = np.linspace(-6, -1, 5)
    z = np.add.outer(x, 0.1 * y)
    z[z < 0.3] = np.nan
    out = render.map_2d(x, y, z, "scale [-]", "slope [deg]", "speed [m/s]", tmp_path / "m.png",
                        mark=(1.0, -2.6))
    _check_image(out)
    out = render.map_2d(x, y, np.full((6, 5), np.nan), "a [-]", "b [-]", "c [-]", tmp_path / "nan.png")
    _check_image(out)
    with pytest.raises(ValueError):
        render.map_2d(x, y, z.T, "a", "b", "c", tmp_path / "bad.png")


def test_one_slope_per_value_is_drawn_as_points_and_the_legend_stays_inside():
    """A panel with one slope per value shows one point per value (no band of made-up width
    in slope), and the legend and title of a one-panel map lie inside the figure."""
    from matplotlib.collections import PathCollection, QuadMesh
    from exuwalker.render import design_maps
    P = dict(name="k", label="k [N m/rad]", values=[500.0, 1000.0, 2000.0], slopes_deg=[-2.6],
             stable=[[0.0], [1.0], [0.75]], nominal_value=1000.0, nominal_slope_deg=-2.6, log=True)
    fig = design_maps([P], None, title="a title long enough to need wrapping in a figure of one panel only")
    ax = fig.axes[0]
    assert not [c for c in ax.collections if isinstance(c, QuadMesh)]
    (pts,) = [c for c in ax.collections if isinstance(c, PathCollection)]
    assert len(pts.get_offsets()) == 3
    fig.canvas.draw()
    box = fig.bbox
    for artist in (fig.legends[0], fig._suptitle):
        e = artist.get_window_extent()
        assert e.x0 >= box.x0 - 1 and e.x1 <= box.x1 + 1 and e.y0 >= box.y0 - 1 and e.y1 <= box.y1 + 1
