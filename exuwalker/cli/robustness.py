"""``exuwalker robustness MODEL [--slope DEG] [--json] [--workers N] [--measures LIST]``: the
robustness card of a model's stable gait (issue 33; :mod:`exuwalker.analysis.robustness`).

Bad input (the model, the arguments, a model without a stable gait on the slope) ends with one
line and exit status 2 before the card is computed; with ``--json`` stdout is then the JSON
object ``{"error": ...}``. ``--rough-terrain SIGMA_M`` adds the Monte Carlo mean first-passage
time on rough terrain (:mod:`exuwalker.analysis.rough_terrain`; the card's ``mfpt``), ``--basin
COORD COORD`` a basin slice (:mod:`exuwalker.analysis.basin`; the card's ``basin`` summary, the
per-cell result to ``--basin-out``, the figure to ``--png``), both on the card's workers.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys

from .args import _load, _need_x0, positive_int, slope_deg
from .commands import _gait, formulation_line
from ..walker.params import ModelError

__all__ = ["add_robustness_parser", "cmd_robustness", "print_card"]


def measures_list(text: str) -> tuple:
    """argparse type: a comma-separated list of robustness measures (d_max, u_max, I_max,
    I_min, gsn, gsn_step_length)."""
    from ..analysis.robustness import MEASURES
    names = tuple(n.strip() for n in text.split(",") if n.strip())
    bad = [n for n in names if n not in MEASURES]
    if bad or not names:
        raise argparse.ArgumentTypeError(f"must be a comma-separated list of {', '.join(MEASURES)}, got {text!r}")
    return names


def _fmt_edge(label, e, unit, scale, positive=False):
    if e is None:
        return None
    sg = -1.0 if positive and e.sign < 0 else 1.0
    if e.value is None:
        return f"{label:14s} unknown ({e.reason})"
    lo, hi = (sg * scale * b for b in e.bracket)
    isl = {True: "yes", False: "no", None: "unknown"}[e.islands_beyond]
    chk = {True: "agrees", False: "DISAGREES", None: "not re-checked"}[e.recheck]
    return (f"{label:14s} {sg * scale * e.value:+9.4f} {unit}  bracket [{lo:.4f}, {hi:.4f}], beyond it: "
            f"{e.failure}; survival islands beyond: {isl}; tighter tolerance {chk}")


def print_card(card, p, g, workers):
    print(f"robustness card of {p.name} on slope {math.degrees(p.slope):.3f} deg; formulation {formulation_line(p)}")
    m = g.metrics
    print(f"gait: {g.stability}, max |lambda| {g.max_multiplier:.4f}, period {m['period']:.4f} s, "
          f"step length {m['step_length']:.4f} m")
    for line in (_fmt_edge("step down d_max", card.d_max, "mm", 1e3),
                 _fmt_edge("step up u_max", card.u_max, "mm", 1e3, positive=True),
                 _fmt_edge("push I_max", card.I_max, "N s", 1.0),
                 _fmt_edge("push I_min", card.I_min, "N s", 1.0)):
        if line:
            print(line)
    G = card.gsn
    if G is not None:
        if G.gsn is None:
            print(f"GSN            unknown ({G.reason})")
        else:
            lin = "linear range" if G.linear else "NOT in the linear range"
            agree = "agrees" if G.routes_agree else "does not agree" if G.routes_agree is False else "unknown"
            print(f"GSN step time  {G.gsn:.4f} s/m (difference step {G.step * 1e3:g} mm: {G.gsn_half:.4f} at half "
                  f"of it, {lin}; linearization {G.gsn_linearized:.4f}, {agree}; {G.n_terms} steps)")
            print(f"GSN step length {G.gsn_step_length:.4f} m/m (half step {G.gsn_step_length_half:.4f}; "
                  f"linearization {G.gsn_step_length_linearized:.4f})")
    M = card.mfpt
    if M is not None:
        cens = f", {M['censored']} of {M['n_walks']} walks censored at {M['max_steps']} (a lower bound)" \
            if M["censored"] else ""
        print(f"rough terrain  MFPT {M['mean']:.2f} +- {M['stderr']:.2f} heel strikes at sigma {1e3 * M['sigma']:g} mm "
              f"({M['n_walks']} walks, {M['method']}{cens}); failures {M['failures']}")
    B = card.basin
    if B is not None:
        print(f"basin slice    {100 * B['converged_fraction']:.1f} % of {B['resolution'][0]} x {B['resolution'][1]} "
              f"cells over {B['coords'][0]}, {B['coords'][1]} converge; {B['counts']}"
              + (f"; figure {B['png']}" if "png" in B else "") + (f"; cells {B['out']}" if "out" in B else ""))
    print(f"({card.wall_s:.1f} s wall, {workers} worker{'s' if workers != 1 else ''})")


def _extra_options(args):
    """The rough-terrain and basin options of the command line (None where not asked), checked
    before any work: bad values end with one line naming the flag."""
    from ..analysis.basin import BasinOptions
    from ..analysis.rough_terrain import RoughTerrainOptions
    rough = basin = None
    if args.rough_terrain is not None:
        try:
            rough = RoughTerrainOptions(sigma=args.rough_terrain, n_walks=args.walks, max_steps=args.max_steps,
                                        seed=args.seed)
        except ModelError as err:
            raise ModelError(f"--rough-terrain: {err}") from None
    elif args.walks != 200 or args.max_steps != 1000 or args.seed != 0:
        raise ModelError("--walks/--max-steps/--seed: only with --rough-terrain SIGMA_M")
    if args.basin is not None:
        r = args.basin_range
        n = args.basin_resolution
        try:
            basin = BasinOptions(coords=tuple(args.basin), ranges=((r[0], r[1]), (r[2], r[3])),
                                 resolution=(n[0], n[-1]) if len(n) in (1, 2) else tuple(n))
        except ModelError as err:
            raise ModelError(f"--basin: {err}") from None
        for flag, v in (("--png", args.png), ("--basin-out", args.basin_out)):
            if v is not None:
                from .args import out_file
                out_file(v, flag, (".png", ".pdf", ".svg") if flag == "--png" else (".json",))
    elif args.png or args.basin_out or args.basin_range != DEFAULT_RANGE or args.basin_resolution != [21]:
        raise ModelError("--png/--basin-out/--basin-range/--basin-resolution: only with --basin COORD COORD")
    return rough, basin


#: default --basin-range: offsets from the fixed point [rad, rad/s]
DEFAULT_RANGE = [-0.3, 0.3, -0.3, 0.3]


def _run_extras(args, factory, g, map_, card, log):
    """The rough-terrain MFPT and the basin slice on the card's map (card.mfpt, card.basin)."""
    from ..analysis.basin import FactoryStepMap, basin_slice, save_basin_figure
    from ..analysis.rough_terrain import mfpt_monte_carlo
    from ..io import write_json
    rough, basin = args._extras
    P = FactoryStepMap(factory)
    if rough is not None:
        print(f"rough terrain: {rough.n_walks} walks at sigma {rough.sigma:g} m", file=log, flush=True)
        r = mfpt_monte_carlo(P, g.fixed_point, rough, map=map_)
        card.mfpt = {k: v for k, v in r.to_dict().items() if k != "detail"}
    if basin is not None:
        n0, n1 = basin.resolution
        print(f"basin slice: {n0} x {n1} cells over {basin.coords[0]}, {basin.coords[1]}", file=log, flush=True)
        b = basin_slice(P, g.fixed_point, basin, map=map_)
        d = b.to_dict()
        card.basin = {k: d[k] for k in ("coords", "ranges", "resolution", "tol", "max_steps", "converged_fraction",
                                        "counts", "wall_s")}
        if args.png:
            card.basin["png"] = str(save_basin_figure(b, args.png))
        if args.basin_out:
            card.basin["out"] = str(write_json(args.basin_out, d))


def cmd_robustness(args):
    try:
        return _robustness(args)
    except ModelError as err:
        if args.json:                  # stdout stays valid JSON on failure too
            print(json.dumps({"error": str(err)}))
        raise


def _robustness(args):
    from ..analysis.robustness import CardOptions, MapFactory, robustness_card
    from ..exudyn import make_step_map
    p = _load(args)
    _need_x0(p)
    args._extras = _extra_options(args)
    workers = args.workers or os.cpu_count() or 1
    log = sys.stderr if args.json else sys.stdout
    print(f"{p.name}: finding the gait on slope {math.degrees(p.slope):.3f} deg", file=log, flush=True)
    P, g = _gait(p)
    if not (g.converged and g.stability == "stable"):
        why = g.reason if not g.converged else f"{g.stability}, max |lambda| {g.max_multiplier:.4f}"
        raise ModelError(f"MODEL {args.model}: no stable gait on slope {math.degrees(p.slope):.3f} deg ({why})")
    print(f"{p.name}: computing {', '.join(args.measures)} on {workers} worker(s)", file=log, flush=True)
    opts = CardOptions(measures=args.measures)
    factory = MapFactory(make_step_map, (p,))
    executor = None
    if workers > 1:
        from ..study.executors import PoolExecutor
        from ..study.robustness import executor_map
        executor = PoolExecutor(workers)
        map_ = executor_map(executor)
    else:
        map_ = map
    try:
        card = robustness_card(factory, g.fixed_point, opts, map_=map_, slope_deg=math.degrees(p.slope))
        _run_extras(args, factory, g, map_, card, log)
    finally:
        if executor is not None:
            executor.close()
    if args.json:
        d = card.to_dict()
        d.update(model=p.source, name=p.name, formulation=formulation_line(p), stability=g.stability,
                 max_abs_multiplier=g.max_multiplier, workers=workers)
        print(json.dumps(d, indent=2))
    else:
        print_card(card, p, g, workers)
    return 0


def add_robustness_parser(sub, model_help):
    """The ``robustness`` subcommand's arguments."""
    s = sub.add_parser("robustness", help="robustness card: step-down, step-up, push tolerances, gait sensitivity norm")
    s.add_argument("model", help=model_help)
    s.add_argument("--slope", type=slope_deg, help="slope [deg], negative downhill (default: the model's slope_deg)")
    s.add_argument("--json", action="store_true",
                   help="the card as JSON on stdout, progress to stderr (default: text)")
    s.add_argument("--workers", type=positive_int, help="worker processes (default: all cores; 1 = in this process)")
    s.add_argument("--measures", type=measures_list, default=("d_max", "u_max", "I_max", "I_min", "gsn"),
                   help="comma-separated: d_max,u_max,I_max,I_min,gsn (default all)")
    s.add_argument("--rough-terrain", type=float, metavar="SIGMA_M",
                   help="mean first-passage time on rough terrain: heel strikes at -e_k, e_k ~ N(0, SIGMA_M^2) [m] (default: off)")
    s.add_argument("--walks", type=int, default=200, help="rough-terrain Monte Carlo walks (default 200)")
    s.add_argument("--max-steps", type=int, default=1000,
                   help="cap on a rough-terrain walk [heel strikes]; walks reaching it are reported as censored (default 1000)")
    s.add_argument("--seed", type=int, default=0, help="seed of the rough-terrain terrain draws (default 0)")
    s.add_argument("--basin", nargs=2, metavar="COORD",
                   help="basin slice over two section coordinates (e.g. theta1_dot theta2_dot; default: off)")
    s.add_argument("--basin-range", nargs=4, type=float, default=DEFAULT_RANGE, metavar=("LO1", "HI1", "LO2", "HI2"),
                   help="basin ranges as offsets from the fixed point [rad, rad/s] (default -0.3 0.3 -0.3 0.3)")
    s.add_argument("--basin-resolution", nargs="+", type=int, default=[21], metavar="N",
                   help="basin cells per coordinate: N or N1 N2 (default 21)")
    s.add_argument("--png", help="basin figure (.png, .pdf, .svg; default: none)")
    s.add_argument("--basin-out", help="basin per-cell result (.json; default: none)")
    s.set_defaults(func=cmd_robustness)
