"""The parser of the ``exuwalker`` command and its entry point :func:`main`."""
from __future__ import annotations

import json
import sys


from ..walker.params import ModelError
from .args import _Parser, perturbation, positive_int, positive_number, slope_deg, tolerance_deg
from .commands import cmd_demo, cmd_gait, cmd_models, cmd_render, cmd_render_study, cmd_simulate, cmd_studies, cmd_study, cmd_validate


# ----------------------------------------------------------------------------- main
def build_parser():
    """The argument parser of every command, with each flag's help text and default. One long
    function on purpose: it is the declaration of the command line, read top to bottom in the
    order of the README's command list."""
    from .. import __version__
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

    from .robustness import add_robustness_parser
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
        from .exit import json_requested
        if e.code and json_requested(sys.argv[1:] if argv is None else argv):
            print(json.dumps({"error": _Parser.last_error or "invalid arguments", "exit_status": e.code}))
        return e.code
    if args.cmd is None:                     # no command: what there is to run
        sys.stderr.write(ap.format_help())
        return 2
    # a Ctrl-C is a KeyboardInterrupt everywhere (SIGTERM takes the same path, exit 143); inside
    # Exudyn's solver, which can swallow it, exuwalker.exudyn.system.solve_steps records the
    # signal and raises it after Exudyn returns. Exit statuses: exuwalker.cli.exit
    from .exit import run_guarded
    return run_guarded(args.func, args, bool(getattr(args, "json", False)), ModelError)
