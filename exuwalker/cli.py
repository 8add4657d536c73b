"""The ``exuwalker`` command, thin over the library.

    exuwalker simulate MODEL --steps N [--slope DEG] [--json] [--out DIR]
    exuwalker gait MODEL [--slope DEG] [--json]
    exuwalker render MODEL (--frames FILE | --phase FILE | --gif GIF) [--steps N]
    exuwalker validate MODEL [--steps N] [--perturb REL] [--tolerance DEG] [--json] [--out DIR]
                       [--against reference|mujoco] [--contact-stiffness K] [--friction MU]
    exuwalker demo [--model MODEL] [--out DIR]
    exuwalker models
    exuwalker robustness MODEL [--slope DEG] [--json] [--workers N] [--measures LIST]
    exuwalker studies
    exuwalker study STUDY [--workers N] [--scheduler ADDRESS] [--out DIR] [--resume] [--retry-failed]
                          [--no-progress]
    exuwalker render-study OUT_DIR [--png FILE]
    exuwalker --version

MODEL is a model file or the name of a shipped model (``exuwalker models`` lists them);
STUDY a study file or the name of a shipped study (``exuwalker studies``).
Bad input (model file, arguments, output paths) ends with one line naming the field and the
value and exit status 2, before any computation: ``exuwalker: <file>: <field> <problem>, got
<value>``. Ctrl-C ends any command with ``exuwalker: interrupted`` and exit status 130.
"""
from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import sys
import tempfile
import time
from pathlib import Path

try:                                     # Ctrl-C while the command starts: no traceback either
    import numpy as np

    from .walker.params import ModelError, load_model, STATE_NAMES, shipped_models_dir
except KeyboardInterrupt:
    sys.stderr.write("exuwalker: interrupted\n")
    sys.exit(130)


SHIPPED_MODELS = shipped_models_dir()

#: file types the renderers write (matplotlib savefig for figures, Pillow for the animation)
FIGURE_TYPES = (".png", ".pdf", ".svg")
ANIMATION_TYPES = (".gif",)


# ----------------------------------------------------------------------------- argument types
def positive_int(text: str) -> int:
    """argparse type: an integer >= 1 (``--steps``, ``--workers``)."""
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1, got {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1, got {text!r}")
    return v


def _finite(text: str, lo: float, hi: float, what: str) -> float:
    try:
        v = float(text)
    except ValueError:
        v = float("nan")
    if not (math.isfinite(v) and lo < v < hi):
        raise argparse.ArgumentTypeError(f"must be {what}, got {text!r}")
    return v


def slope_deg(text: str) -> float:
    """argparse type: a slope [deg], finite, -45 < slope < 45 (as in the model file)."""
    return _finite(text, -45.0, 45.0, "a number of degrees between -45 and 45")


def perturbation(text: str) -> float:
    """argparse type: a relative change, finite, -1 < value < 1."""
    return _finite(text, -1.0, 1.0, "a finite number between -1 and 1")


def tolerance_deg(text: str) -> float:
    """argparse type: an angle tolerance [deg], finite and > 0."""
    return _finite(text, 0.0, math.inf, "a finite number of degrees > 0")


def positive_number(text: str) -> float:
    """argparse type: a finite number > 0 (``--contact-stiffness``, ``--friction``)."""
    return _finite(text, 0.0, math.inf, "a finite number > 0")


class _Parser(argparse.ArgumentParser):
    """argparse with errors in one line (no usage block): ``exuwalker simulate: argument
    --steps: must be an integer >= 1, got '0'``."""

    #: the last error's line (for --json's error object)
    last_error = ""

    def error(self, message):
        _Parser.last_error = f"{self.prog}: {message}"
        self.exit(2, f"{self.prog}: {message} (see {self.prog} --help)\n")


# ----------------------------------------------------------------------------- models and paths
def shipped_models() -> dict:
    """Shipped model name -> path, sorted by name."""
    from .api.models import shipped_models as _shipped
    return _shipped()


def model_description(path: Path) -> str:
    """The first comment line of a model or study file (its one-line description), with the
    lines it runs on into (ending in a comma or a colon)."""
    text = []
    for line in path.read_text(encoding="utf-8").splitlines():
        if not line.startswith("#") or (text and not text[-1].endswith((",", ":"))):
            break
        text.append(line.lstrip("#").strip())
    return " ".join(text)


def resolve_model(arg: str) -> Path:
    """A MODEL argument: an existing file, else the name of a shipped model (``nominal`` or
    ``nominal.yaml``); else a one-line ModelError."""
    from .api.models import resolve_model as _resolve
    if not str(arg).strip():
        raise ModelError(f"MODEL must name a model file or a shipped model (exuwalker models), got {str(arg)!r}")
    return _resolve(arg)


def _writable_ancestor(folder: Path, flag: str, arg) -> None:
    """Check that ``folder`` (existing or not) can be created and written into: its nearest
    existing ancestor is a folder in which a file can be created; errors name ``flag arg``."""
    a = folder
    while not a.exists() and a != a.parent:
        a = a.parent
    if not a.is_dir():
        raise ModelError(f"{flag} {arg}: {a} is a file, not a folder")
    try:
        with tempfile.TemporaryFile(dir=a, prefix=".exuwalker-probe-"):
            pass
    except OSError as err:
        raise ModelError(f"{flag} {arg}: cannot write in {a} ({err.strerror})") from None


def out_dir(arg, flag: str = "--out") -> Path:
    """An output folder argument, checked before any work: not empty, not an existing file,
    writable."""
    if not str(arg).strip():
        raise ModelError(f"{flag} must name a folder, got {str(arg)!r}")
    path = Path(arg)
    if path.exists() and not path.is_dir():
        raise ModelError(f"{flag} {arg}: exists and is not a folder")
    _writable_ancestor(path, flag, arg)
    return path


def out_file(arg, flag: str, types) -> Path:
    """An output file argument, checked before any work: a known file type (``types``, suffixes
    with the dot), not a folder, in a writable folder."""
    if not str(arg).strip():
        raise ModelError(f"{flag} must name a file ({', '.join(types)}), got {str(arg)!r}")
    path = Path(arg)
    if path.suffix.lower() not in types:
        raise ModelError(f"{flag} {arg}: unknown file type {path.suffix or '(no extension)'}; "
                         f"use {', '.join(types)}")
    if path.is_dir():
        raise ModelError(f"{flag} {arg}: is a folder")
    _writable_ancestor(path.parent, flag, arg)
    return path


def _load(args):
    over = {}
    if getattr(args, "slope", None) is not None:
        over["slope_deg"] = args.slope
    return load_model(resolve_model(args.model), **over)


def _need_x0(p):
    if p.x0 is None:
        raise ModelError(f"{p.source}: initial_state is required for this command")
    return p.x0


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
        from .io import save_npz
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
    from .exudyn import make_step_map
    from .hybrid.stepmap import Walk
    from .io import write_json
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
    from .exudyn import make_step_map
    from .analysis.shooting import find_fixed_point
    x0 = _need_x0(p)
    P = make_step_map(p)
    g = find_fixed_point(P, x0)
    if g.converged and g.jacobian is not None:
        from .analysis.shooting import noise_floor
        g.noise_floor = noise_floor(P, g.fixed_point, g.jacobian, g.period_k)
    return P, g


def formulation_line(p) -> str:
    """Which step map runs for model p, e.g. 'bodies (five rigid bodies, error control 3e-05)'."""
    from .exudyn import formulation_of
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
    from .analysis.shooting import ACCEPT_TOL, ShootingOptions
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
    from . import render
    from .exudyn import make_step_map
    from .hybrid.stepmap import walk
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
    from .validation import validate_model
    if args.against == "reference":
        for flag, v in (("--contact-stiffness", args.contact_stiffness), ("--friction", args.friction)):
            if v is not None:
                raise ModelError(f"{flag} {v:g}: applies only with --against mujoco (the reference "
                                 "formulation has no compliant contact)")
    p = _load(args)
    _need_x0(p)
    folder = out_dir(args.out) if args.out is not None else None
    if args.against != "reference":
        from .engines.mujoco_walker import mujoco_available
        if not mujoco_available():
            print("exuwalker: --against mujoco needs the optional extra: pip install -e '.[validation]'",
                  file=sys.stderr)
            return 2
        from .validation import validate_against_engine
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
        from .validation import print_engine_report, print_report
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
    from .io import write_json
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
    from .study.tasks import shipped_studies as _shipped
    studies = _shipped()
    w = max(len(n) for n in studies)
    for name, path in studies.items():
        print(f"{name:{w}s}  {model_description(path)}\n{'':{w}s}  {path}")
    return 0


# ----------------------------------------------------------------------------- study
def cmd_study(args):
    from .study import load_study, run_study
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
    from .render import render_study
    if not str(args.out_dir).strip():
        raise ModelError(f"OUT_DIR must name a study results folder, got {args.out_dir!r}")
    png = out_file(args.png, "--png", FIGURE_TYPES) if args.png is not None else None
    for f in render_study(args.out_dir, png=png):
        print(f"wrote {f}")
    return 0


# ----------------------------------------------------------------------------- main
def build_parser():
    from . import __version__
    ap = _Parser(prog="exuwalker", description="A passive dynamic biped walker with knees, kneecaps and "
                 "roll-over feet in Exudyn: gaits, stability, validation and design studies (paper Fig. 3-7).",
                 epilog="exuwalker COMMAND --help describes a command's arguments and options.")
    ap.add_argument("--version", action="version", version=f"exuwalker {__version__}")
    sub = ap.add_subparsers(dest="cmd", title="commands", metavar="COMMAND")
    model_help = "model file, or the name of a shipped model (exuwalker models lists them)"
    slope_help = "slope [deg], negative downhill (default: the model's slope_deg)"

    s = sub.add_parser("simulate", help="walk N steps from the model's initial state")
    s.add_argument("model", help=model_help)
    s.add_argument("--steps", type=positive_int, default=10, help="walking steps (default: 10)")
    s.add_argument("--slope", type=slope_deg, help=slope_help)
    s.add_argument("--json", action="store_true",
                   help="JSON on stdout; the per-step lines go to stderr (default: text)")
    s.add_argument("--out", help="folder for trajectory.npz, trajectory.csv and simulation.json "
                                 "(default: write no files)")
    s.set_defaults(func=cmd_simulate)

    s = sub.add_parser("gait", help="find the periodic gait and its stability")
    s.add_argument("model", help=model_help)
    s.add_argument("--slope", type=slope_deg, help=slope_help)
    s.add_argument("--json", action="store_true", help="the gait as JSON on stdout (default: text)")
    s.set_defaults(func=cmd_gait)

    s = sub.add_parser("render", help="Fig. 3 frames, Fig. 4 phase planes, animation")
    s.add_argument("model", help=model_help)
    s.add_argument("--frames", metavar="FILE", help="Fig. 3 gait frames, .png, .pdf or .svg (default: not drawn)")
    s.add_argument("--phase", metavar="FILE", help="Fig. 4 phase planes, .png, .pdf or .svg (default: not drawn)")
    s.add_argument("--gif", metavar="FILE", help="animation of two steps, .gif (default: not drawn)")
    s.add_argument("--steps", type=positive_int, default=10,
                   help="steps from the off-orbit start in the phase planes (default: 10)")
    s.add_argument("--slope", type=slope_deg, help=slope_help)
    s.add_argument("--no-solve", action="store_true",
                   help="draw from initial_state, do not solve for the gait (default: solve)")
    s.set_defaults(func=cmd_render)

    s = sub.add_parser("validate", help="compare the Exudyn model with the reference formulation (or MuJoCo)")
    s.add_argument("model", help=model_help)
    s.add_argument("--steps", type=positive_int, default=10, help="walking steps compared (default: 10)")
    s.add_argument("--slope", type=slope_deg, help=slope_help)
    s.add_argument("--json", action="store_true", help="the report as JSON on stdout (default: text)")
    s.add_argument("--out", metavar="DIR", help="folder for fig6_validation.png and validation.json "
                                                "(default: write no files)")
    s.add_argument("--perturb", type=perturbation, default=0.05, metavar="REL",
                   help="relative change of theta1_dot from initial_state: the off-orbit start; 0 = as given "
                        "(default: 0.05)")
    s.add_argument("--tolerance", type=tolerance_deg, metavar="DEG",
                   help="exit status 1 if an angle differs by more than DEG degrees (or the two walk a "
                        "different number of steps) (default: no check)")
    s.add_argument("--against", choices=("reference", "mujoco"), default="reference",
                   help="reference: Exudyn vs the reference formulation; mujoco: the reference formulation "
                        "vs the independent MuJoCo model with compliant contact (extra 'validation') "
                        "(default: reference)")
    s.add_argument("--contact-stiffness", type=positive_number, metavar="K",
                   help="with --against mujoco: contact stiffness [N/m] (default: 1e7)")
    s.add_argument("--friction", type=positive_number, metavar="MU",
                   help="with --against mujoco: Coulomb friction coefficient (default: the model's "
                        "contact.friction, else 0.8)")
    s.set_defaults(func=cmd_validate)

    s = sub.add_parser("demo", help="the nominal gait, its summary and figures")
    s.add_argument("--model", help="model file or shipped model name (default: the shipped nominal)")
    s.add_argument("--out", metavar="DIR", default="exuwalker-demo",
                   help="folder for the figures, the animation and gait.json (default: exuwalker-demo)")
    s.set_defaults(func=cmd_demo)

    s = sub.add_parser("models", help="list the shipped models (name, description, path)")
    s.set_defaults(func=cmd_models)

    from .cli_robustness import add_robustness_parser
    add_robustness_parser(sub, model_help)

    s = sub.add_parser("studies", help="list the shipped example studies (name, description, path)")
    s.set_defaults(func=cmd_studies)

    s = sub.add_parser("study", help="run a YAML design study (Fig. 7 maps) on all cores or a Dask cluster")
    s.add_argument("study", help="study file, or the name of a shipped study (exuwalker studies lists them)")
    s.add_argument("--workers", type=int, metavar="N",
                   help="worker processes; 1 = in this process (default: all cores)")
    s.add_argument("--scheduler", metavar="ADDRESS",
                   help="Dask scheduler address (host:port), or 'local' for a local cluster (extra 'cluster') "
                        "(default: no Dask)")
    s.add_argument("--out", metavar="DIR", help="results folder (default: the study's output; for a shipped "
                                                "study results/NAME under the current folder)")
    s.add_argument("--resume", action="store_true",
                   help="continue a study: skip the tasks already done (default: a fresh folder)")
    s.add_argument("--retry-failed", action="store_true",
                   help="resume and run the failed tasks again (default: leave them)")
    s.add_argument("--no-progress", action="store_true", help="no progress bar (default: a bar on stderr)")
    s.set_defaults(func=cmd_study)

    s = sub.add_parser("render-study", help="design maps (Fig. 7) of a study results folder")
    s.add_argument("out_dir", metavar="OUT_DIR", help="a study's results folder")
    s.add_argument("--png", metavar="FILE",
                   help="file for the Fig. 7 grid, .png, .pdf or .svg (default: OUT_DIR/design_maps.png)")
    s.set_defaults(func=cmd_render_study)
    return ap


def main(argv=None):
    ap = build_parser()
    try:
        args = ap.parse_args(argv)
    except SystemExit as e:                  # argparse: --help, or a one-line error (exit 2)
        from .cli_exit import json_requested
        if e.code and json_requested(sys.argv[1:] if argv is None else argv):
            print(json.dumps({"error": _Parser.last_error or "invalid arguments", "exit_status": e.code}))
        return e.code
    if args.cmd is None:                     # no command: what there is to run
        sys.stderr.write(ap.format_help())
        return 2
    # a Ctrl-C is a KeyboardInterrupt everywhere (SIGTERM takes the same path, exit 143); inside
    # Exudyn's solver, which can swallow it, exuwalker.exudyn.system.solve_steps records the
    # signal and raises it after Exudyn returns. Exit statuses: exuwalker.cli_exit
    from .cli_exit import run_guarded
    return run_guarded(args.func, args, bool(getattr(args, "json", False)), ModelError)


if __name__ == "__main__":
    sys.exit(main())
