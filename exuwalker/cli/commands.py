"""The commands (``cmd_simulate``, ``cmd_gait``, ``cmd_render``, ``cmd_validate``, ``cmd_demo``,
``cmd_models``, ``cmd_studies``, ``cmd_study``, ``cmd_render_study``), thin over the library."""
from __future__ import annotations

import contextlib
import json
import math
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from ..walker.params import ModelError, load_model, STATE_NAMES
from .args import ANIMATION_TYPES, FIGURE_TYPES, SHIPPED_MODELS, _load, _need_x0, model_description, out_dir, out_file, resolve_model, shipped_models


def _fmt_events(events):
    return ", ".join(f"{ {'heel_strike': 'HS', 'knee_strike': 'KS', 'toe_off': 'TO'}[e.kind]} {e.time:.4f} s"
                     for e in events)

# ----------------------------------------------------------------------------- simulate
TRAJECTORY_COLUMNS = (["t"] + [n for n in ("h_x", "h_y", "theta1", "psi1", "theta2", "psi2")]
                      + [n + "_dot" for n in ("h_x", "h_y", "theta1", "psi1", "theta2", "psi2")]
                      + ["Ft1", "Fn1", "Ft2", "Fn2", "contact_x1", "contact_x2", "energy"])

def walk_steps(P, x0, n_steps: int, record: bool):
    """Apply the step map ``P`` up to n_steps times from x0, yielding ``(k, result, part)`` as
    each step completes (stopping after a failure); ``part`` is the step's trajectory with
    physical leg identity and time/position continued across steps (as in hybrid.stepmap.walk,
    which keeps every step in memory), or None."""
    x = np.asarray(x0, float)
    t0 = x_off = 0.0
    for k in range(n_steps):
        r = P(x, record=record)
        part = None
        if record and r.trajectory is not None:
            tr = r.trajectory if k % 2 == 0 else r.trajectory.swapped()
            part = tr.shifted(t0, x_off)
        yield k, r, part
        if not r.ok:
            return
        t0 += r.period
        x_off += r.step_length
        x = r.x_end

class TrajectoryWriter:
    """Streams a walk's trajectory into ``folder``: trajectory.csv appended step by step (a
    hidden temporary file, renamed when complete) and the same rows in full precision in a
    binary spool, from which trajectory.npz is written at the end without holding the walk in
    memory. ``discard()`` removes everything unfinished (interrupt, error)."""

    def __init__(self, folder: Path):
        folder.mkdir(parents=True, exist_ok=True)
        self.folder = folder
        fd, self._csv_tmp = tempfile.mkstemp(dir=folder, prefix=".trajectory.csv.", suffix=".tmp")
        self._csv = os.fdopen(fd, "w")
        self._csv.write(",".join(TRAJECTORY_COLUMNS) + "\n")
        fd, self._bin_tmp = tempfile.mkstemp(dir=folder, prefix=".trajectory.bin.", suffix=".tmp")
        self._bin = os.fdopen(fd, "wb")
        self.rows = 0

    def append(self, tr) -> None:
        """Append one step's samples (a results.Trajectory)."""
        gap = tr.gap if tr.gap is not None else np.zeros((len(tr.t), 2))
        rows = np.column_stack([tr.t, tr.q, tr.qd, tr.force, tr.contact_x, tr.energy])
        try:
            np.savetxt(self._csv, rows, delimiter=",", fmt="%.10g")
            self._csv.flush()
            np.column_stack([rows, gap]).astype("<f8").tofile(self._bin)
            self._bin.flush()
        except OSError as err:              # disk full, file-size limit: name the file written
            raise OSError(err.errno, err.strerror, str(self.folder / "trajectory.csv")) from err
        self.rows += len(rows)

    def finish(self) -> list:
        """Publish trajectory.csv and trajectory.npz; returns their paths."""
        from ..io import save_npz
        try:
            for f in (self._csv, self._bin):
                f.flush()
                os.fsync(f.fileno())
                f.close()
        except OSError as err:
            raise OSError(err.errno, err.strerror, str(self.folder / "trajectory.csv")) from err
        csv_path, npz_path = self.folder / "trajectory.csv", self.folder / "trajectory.npz"
        n = len(TRAJECTORY_COLUMNS) + 2
        a = (np.memmap(self._bin_tmp, dtype="<f8", mode="r", shape=(self.rows, n)) if self.rows
             else np.zeros((0, n)))
        save_npz(npz_path, t=a[:, 0], q=a[:, 1:7], qd=a[:, 7:13], force=a[:, 13:17], contact_x=a[:, 17:19],
                 energy=a[:, 19], gap=a[:, 20:22], q_names=np.array(["h_x", "h_y", "theta1", "psi1", "theta2", "psi2"]))
        del a
        os.unlink(self._bin_tmp)
        os.chmod(self._csv_tmp, 0o644)
        os.replace(self._csv_tmp, csv_path)
        return [npz_path, csv_path]

    def discard(self) -> None:
        for f, tmp in ((self._csv, self._csv_tmp), (self._bin, self._bin_tmp)):
            with contextlib.suppress(OSError):      # closing flushes: it fails again on a full disk
                f.close()
            if os.path.exists(tmp):
                os.unlink(tmp)

def cmd_simulate(args):
    from ..exudyn import make_step_map
    from ..hybrid.stepmap import Walk
    from ..io import write_json
    p = _load(args)
    x0 = _need_x0(p)
    folder = out_dir(args.out) if args.out is not None else None
    created = folder is not None and not folder.exists()     # removed again if it stays empty
    P = make_step_map(p)
    log = sys.stderr if args.json else sys.stdout        # --json: stdout holds the JSON only
    print(f"{p.name}: formulation {formulation_line(p)}", file=log, flush=True)
    writer = TrajectoryWriter(folder) if folder else None
    results, steps = [], []
    t0 = time.perf_counter()
    try:
        for k, r, part in walk_steps(P, x0, args.steps, record=writer is not None):
            if part is not None:
                writer.append(part)
            r.trajectory = None                              # nothing of the trajectory is kept
            results.append(r)
            if r.ok:
                steps.append({"step": k + 1, "events": [e.to_dict() for e in r.events], "period": r.period,
                              "step_length": r.step_length, "speed": r.speed, "x_end": r.x_end.tolist()})
                print(f"step {k + 1:3d}: {_fmt_events(r.events)}; length {r.step_length:.4f} m, "
                      f"speed {r.speed:.4f} m/s, ok", file=log, flush=True)
            else:
                print(f"step {k + 1:3d}: {r.failure}: {r.reason}", file=log, flush=True)
        wall = time.perf_counter() - t0
        outcome = Walk(results, None, []).outcome
        out = {"model": p.source, "slope_deg": math.degrees(p.slope), "steps": steps, "outcome": outcome,
               "wall_time_s": wall}
        if writer is not None:
            files = writer.finish()
            writer = None
            published = list(files)                          # removed again if what follows fails
            files.append(write_json(folder / "simulation.json", out))
            published = []
            out["files"] = [str(f) for f in files]
    except BaseException:
        if writer is not None:
            writer.discard()
        for f in locals().get("published") or ():         # nothing partial: all three files or none
            with contextlib.suppress(OSError):
                os.unlink(f)
        if created:
            with contextlib.suppress(OSError):
                folder.rmdir()                              # only if empty
        raise
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        print(f"outcome: {outcome['reason']} ({wall:.2f} s wall)")
        if folder:
            print("wrote " + ", ".join(out["files"]))
    return 0 if outcome["ok"] else 1

# ----------------------------------------------------------------------------- gait
def _gait(p):
    from ..exudyn import make_step_map
    from ..analysis.shooting import find_fixed_point
    x0 = _need_x0(p)
    P = make_step_map(p)
    g = find_fixed_point(P, x0)
    if g.converged and g.jacobian is not None:
        from ..analysis.shooting import noise_floor
        g.noise_floor = noise_floor(P, g.fixed_point, g.jacobian, g.period_k)
    return P, g

def formulation_line(p) -> str:
    """Which step map runs for model p, e.g. 'bodies (five rigid bodies, error control 3e-05)'."""
    from ..exudyn import formulation_of
    f = formulation_of(p)
    if f == "tree":
        return f"tree (minimal coordinates, explicit DOPRI5 at tolerance {p.solver.tree_tolerance:g})"
    if f == "arc_tree":
        return (f"arc_tree (single stance in minimal coordinates, explicit DOPRI5 at tolerance "
                f"{p.solver.arc_tree_tolerance:g}; impacts on five rigid bodies)")
    tol = p.solver.tolerance
    how = f"error control {tol:g}" if tol is not None else f"fixed steps {p.solver.step_size:g} s"
    return f"bodies (five rigid bodies, generalized-alpha, {how})"

def print_gait(g, p):
    print(f"model {p.name} on slope {math.degrees(p.slope):.3f} deg; formulation {formulation_line(p)}")
    print(f"converged: {g.converged}   stability: {g.stability}" + (f"   ({g.reason})" if g.reason else ""))
    e = g.error_estimate
    if e:
        print(f"estimated error: fixed point {e['fixed_point']:.1e} (rad, rad/s), "
              f"leading multiplier {e['multipliers']:.1e} (step map {e['step']:.1e})")
    print(_residual_line(g))
    if g.converged and g.fixed_point is not None:      # a failed solve's last iterate is no fixed point
        print("fixed point x* (eq. 6, rad, rad/s):")
        for n, v in zip(STATE_NAMES, g.fixed_point):
            print(f"  {n:11s} {v: .9f}")
    if g.multipliers is not None:
        print("multipliers: " + ", ".join(f"{z.real:.5f}{z.imag:+.5f}j" if abs(z.imag) > 1e-9 else f"{z.real:.5f}"
                                           for z in g.multipliers))
    m = g.metrics
    if m:
        print(f"period {m['period']:.5f} s, step length {m['step_length']:.5f} m, speed {m['speed']:.4f} m/s, "
              f"COT sin|alpha| = {m['cot']:.5f} (energy balance {m.get('cot_energy', float('nan')):.5f})")
        print(f"knee strike {m['knee_strike_time']:.4f} s, double stance {m['double_stance_time']:.4f} s, "
              f"min clearance {1e3 * m.get('min_clearance', float('nan')):.2f} mm, "
              f"friction needed {m.get('friction_needed', float('nan')):.3f}")
    if g.step is not None:
        print("events: " + _fmt_events(g.step.events))

def _residual_line(g) -> str:
    """|P(x) - x| against the rule (exuwalker.analysis.shooting.ACCEPT_TOL) and the noise floor."""
    from ..analysis.shooting import ACCEPT_TOL, ShootingOptions
    floor = ("" if g.noise_floor is None else f"; the step map's noise floor there {g.noise_floor:.1e}")
    if g.residual != g.residual:
        return f"residual |P(x)-x|: none (no Newton iteration: {g.reason or 'no gait'})"
    return (f"residual |P(x)-x| = {g.residual:.2e} after {g.iterations} iterations (converged below tol "
            f"{ShootingOptions().tol:g}, or where Newton stalls below {ACCEPT_TOL:g}){floor}")

def _gait_json(g, p) -> dict:
    """The gait as JSON; without a gait ``fixed_point`` is null and Newton's last iterate is
    ``last_iterate``."""
    d = g.to_dict(slope_deg=math.degrees(p.slope))
    if not g.converged:
        d["last_iterate"], d["fixed_point"] = d.get("fixed_point"), None
    return d

def cmd_gait(args):
    p = _load(args)
    t0 = time.perf_counter()
    P, g = _gait(p)
    wall = time.perf_counter() - t0
    if args.json:
        d = _gait_json(g, p)
        d["formulation"] = formulation_line(p)
        d["wall_time_s"] = wall
        print(json.dumps(d, indent=2))
    else:
        print_gait(g, p)
        print(f"({wall:.1f} s wall)")
    return 0 if g.converged else 1

# ----------------------------------------------------------------------------- render
#: the Fig. 4 start: theta1_dot this much (relative) off the fixed point
OFF_ORBIT = 0.05

def _off_orbit(x_star):
    """Initial conditions off the periodic orbit, for Fig. 4-style convergence plots."""
    x = np.array(x_star, float)
    x[4] *= 1.0 + OFF_ORBIT          # 5 % faster stance leg
    return x

def render_outputs(p, x_star, frames=None, phase=None, gif=None, steps=10):
    """Fig. 3 frames and animation of one step of the gait at x_star; Fig. 4 phase planes over
    `steps` steps from off-orbit initial conditions. Returns the written paths."""
    from .. import render
    from ..exudyn import make_step_map
    from ..hybrid.stepmap import walk
    P = make_step_map(p)
    out = []
    if frames or gif:
        w1 = walk(P, x_star, 2 if gif else 1)
        if frames:
            one = walk(P, x_star, 1).trajectory
            out.append(render.gait_frames(p, one, frames))
        if gif:
            out.append(render.animation(p, w1.trajectory, gif))
    if phase:
        w = walk(P, _off_orbit(x_star), steps)
        cycle = walk(P, x_star, 2)
        out.append(render.phase_planes(p, w.trajectory, cycle.events, phase, orbit=cycle.trajectory,
                                       off_orbit=OFF_ORBIT))
    return out

def cmd_render(args):
    if args.frames is None and args.phase is None and args.gif is None:
        raise ModelError("render: give --frames FILE, --phase FILE or --gif FILE")
    p = _load(args)
    frames = out_file(args.frames, "--frames", FIGURE_TYPES) if args.frames is not None else None
    phase = out_file(args.phase, "--phase", FIGURE_TYPES) if args.phase is not None else None
    gif = out_file(args.gif, "--gif", ANIMATION_TYPES) if args.gif is not None else None
    x0 = _need_x0(p)
    if not args.no_solve:
        _, g = _gait(p)
        if g.converged:
            x0 = g.fixed_point
        else:
            print(f"exuwalker: no periodic gait ({g.reason}); rendering from initial_state", file=sys.stderr)
    for f in render_outputs(p, x0, frames, phase, gif, args.steps):
        print(f"wrote {f}")
    return 0

# ----------------------------------------------------------------------------- validate
def tolerance_excess(rep: dict, tol_deg: float) -> dict:
    """What fails the tolerance in a validation report: every angle coordinate whose max
    |Exudyn - reference| [deg] exceeds tol_deg (name -> "1.2e-03 deg"), "steps" if the two
    walked a different number of steps (the comparison covers only the common time), and
    "comparison" if there is none."""
    bad = {}
    if "max_abs_diff" not in rep:
        bad["comparison"] = rep.get("error", "none")
    else:
        units = rep["max_abs_diff_units"]
        bad.update({n: f"{v:.3g} deg" for n, v in rep["max_abs_diff"].items()
                    if units[n] == "deg" and not v <= tol_deg})
    other = "exudyn" if "exudyn" in rep else "engine"
    ne, nr = rep[other]["steps"], rep["reference"]["steps"]
    if ne != nr:
        bad["steps"] = f"{other} {ne} vs reference {nr}"
    return bad

def cmd_validate(args):
    from ..validation import validate_model
    if args.against == "reference":
        for flag, v in (("--contact-stiffness", args.contact_stiffness), ("--friction", args.friction)):
            if v is not None:
                raise ModelError(f"{flag} {v:g}: applies only with --against mujoco (the reference "
                                 "formulation has no compliant contact)")
    p = _load(args)
    _need_x0(p)
    folder = out_dir(args.out) if args.out is not None else None
    if args.against != "reference":
        from ..engines.mujoco_walker import mujoco_available
        if not mujoco_available():
            print("exuwalker: --against mujoco needs the optional extra: pip install -e '.[validation]'",
                  file=sys.stderr)
            return 2
        from ..validation import validate_against_engine
        kw = {k: v for k, v in (("stiffness", args.contact_stiffness), ("friction", args.friction)) if v is not None}
        rep = validate_against_engine(p, args.against, n_steps=args.steps, out_dir=folder,
                                      perturb=args.perturb, **kw)
    else:
        rep = validate_model(p, n_steps=args.steps, out_dir=folder, perturb=args.perturb)
    bad = {}
    if args.tolerance is not None:
        bad = tolerance_excess(rep, args.tolerance)
        rep["tolerance_deg"] = args.tolerance
        rep["within_tolerance"] = not bad
    if args.json:
        print(json.dumps(rep, indent=2))
    else:
        from ..validation import print_engine_report, print_report
        (print_report if args.against == "reference" else print_engine_report)(rep)
    if args.tolerance is not None:
        verdict = "within tolerance" if not bad else "FAILED: " + ", ".join(f"{n} {v}" for n, v in bad.items())
        print(f"max angle difference vs tolerance {args.tolerance:g} deg: {verdict}",
              file=sys.stderr if args.json else sys.stdout)
    return 1 if bad else 0

# ----------------------------------------------------------------------------- demo, models
def cmd_demo(args):
    model = resolve_model(args.model) if args.model else SHIPPED_MODELS / "nominal.yaml"
    p = load_model(model)
    _need_x0(p)
    out = out_dir(args.out)
    print(f"exuwalker demo: finding the periodic gait of {model} ...", flush=True)
    t0 = time.perf_counter()
    P, g = _gait(p)
    print_gait(g, p)
    print(f"({time.perf_counter() - t0:.1f} s)", flush=True)
    if not g.converged:
        return 1
    files = render_outputs(p, g.fixed_point, frames=out / "fig3_gait_frames.png",
                           phase=out / "fig4_phase_planes.png", gif=out / "walk.gif", steps=10)
    from ..io import write_json
    files.append(write_json(out / "gait.json", g.to_dict(slope_deg=math.degrees(p.slope))))
    print(f"wrote into {out}/: " + ", ".join(Path(f).name for f in files))
    return 0

def cmd_models(args):
    models = shipped_models()
    w = max(len(n) for n in models)
    for name, path in models.items():
        print(f"{name:{w}s}  {model_description(path)}\n{'':{w}s}  {path}")
    return 0

def cmd_studies(args):
    from ..study.tasks import shipped_studies as _shipped
    studies = _shipped()
    w = max(len(n) for n in studies)
    for name, path in studies.items():
        print(f"{name:{w}s}  {model_description(path)}\n{'':{w}s}  {path}")
    return 0

# ----------------------------------------------------------------------------- study
def cmd_study(args):
    from ..study import load_study, run_study
    if args.workers is not None and args.workers < 1:
        raise ModelError(f"--workers must be >= 1, got {args.workers}")
    if args.out is not None and not args.out.strip():
        raise ModelError(f"--out must name a folder, got {args.out!r}")
    if args.scheduler is not None and not args.scheduler.strip():
        raise ModelError(f"--scheduler must be a Dask scheduler address (host:port) or 'local', got {args.scheduler!r}")
    if not str(args.study).strip():
        raise ModelError(f"STUDY must name a study file or a shipped study (exuwalker studies), got {args.study!r}")
    st = load_study(args.study)
    out = Path(args.out) if args.out is not None else st.output
    n = args.workers
    where = f"Dask scheduler {args.scheduler}" if args.scheduler else f"{n or 'all'} worker process(es)"
    kind = "coarse slopes, boundaries located" if st.spec.method == "boundaries" else "slopes"
    banner = f"study {st.spec.name}: {len(st.tasks)} tasks x {len(st.slopes)} {kind} -> {out} ({where})"
    s = run_study(st, out=out, workers=n, scheduler=args.scheduler, resume=args.resume,
                  retry_failed=args.retry_failed, progress=not args.no_progress,
                  on_start=lambda: print(banner, file=sys.stderr, flush=True))
    for tid, why in s.recomputed.items():
        print(f"exuwalker: {out / 'tasks' / (tid + '.json')}: {why}; computed again", file=sys.stderr)
    rate = 60 * s.points / s.wall_s if s.wall_s > 0 else float("nan")
    print(f"{len(s.computed)} tasks computed, {len(s.skipped)} already done, {len(s.failed)} failed; "
          f"{s.points} gait points ({s.stable_points} stable) in {s.wall_s:.1f} s ({rate:.0f} points/min)")
    if s.pass_s:
        print("passes: " + ", ".join(f"{k} {v:.1f} s" for k, v in s.pass_s.items()))
    for tid, why in s.failed.items():
        print(f"  failed {tid}: {why}")
    files = "boundaries.json, summary.json, points.csv" if st.spec.method == "boundaries" else "points.csv"
    print(f"results in {out}/ ({files}; exuwalker render-study {out})")
    if s.failed:
        print(f"exuwalker: {len(s.failed)} of {len(st.tasks)} tasks failed; after fixing the cause: "
              f"exuwalker study {args.study} --out {out} --resume --retry-failed", file=sys.stderr)
        return 1
    return 0

def cmd_render_study(args):
    from ..render import render_study
    if not str(args.out_dir).strip():
        raise ModelError(f"OUT_DIR must name a study results folder, got {args.out_dir!r}")
    png = out_file(args.png, "--png", FIGURE_TYPES) if args.png is not None else None
    for f in render_study(args.out_dir, png=png):
        print(f"wrote {f}")
    return 0
