"""``exuwalker robustness MODEL [--slope DEG] [--json] [--workers N] [--measures LIST]``: the
robustness card of a model's stable gait (issue 33; :mod:`exuwalker.analysis.robustness`).

Bad input (the model, the arguments, a model without a stable gait on the slope) ends with one
line and exit status 2 before the card is computed; with ``--json`` stdout is then the JSON
object ``{"error": ...}``. ``--rough-terrain`` and ``--basin`` are HOOKS for the rough-terrain
mean first-passage time and the basin slice (:func:`_robustness_hooks`).
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys

from .cli import _gait, _load, _need_x0, formulation_line, positive_int, positive_number, slope_deg
from .walker.params import ModelError

__all__ = ["add_robustness_parser", "cmd_robustness", "print_card"]


def measures_list(text: str) -> tuple:
    """argparse type: a comma-separated list of robustness measures (d_max, u_max, I_max,
    I_min, gsn, gsn_step_length)."""
    from .analysis.robustness import MEASURES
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
    print(f"({card.wall_s:.1f} s wall, {workers} worker{'s' if workers != 1 else ''})")


def _robustness_hooks(args):
    """HOOKS for the rough-terrain mean first-passage time and the basin slice (their analyses
    are built separately; wire them here): until then the flags are refused before any work."""
    if args.rough_terrain is not None:
        raise ModelError("--rough-terrain: not yet available in this version")
    if args.basin is not None:
        raise ModelError("--basin: not yet available in this version")


def cmd_robustness(args):
    try:
        return _robustness(args)
    except ModelError as err:
        if args.json:                  # stdout stays valid JSON on failure too
            print(json.dumps({"error": str(err)}))
        raise


def _robustness(args):
    from .analysis.robustness import CardOptions, MapFactory, robustness_card
    from .exudyn import make_step_map
    p = _load(args)
    _need_x0(p)
    _robustness_hooks(args)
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
        from .study.executors import PoolExecutor
        from .study.robustness import executor_map
        executor = PoolExecutor(workers)
        map_ = executor_map(executor)
    else:
        map_ = map
    try:
        card = robustness_card(factory, g.fixed_point, opts, map_=map_, slope_deg=math.degrees(p.slope))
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
    # HOOKS (issue 33): the rough-terrain MFPT and the basin slice, wired by their analyses
    s.add_argument("--rough-terrain", type=positive_number, metavar="SIGMA_M",
                   help="mean first-passage time on rough terrain of std SIGMA_M [m] (not yet available; default: off)")
    s.add_argument("--basin", nargs=2, metavar="COORD", help="basin slice over two section coordinates (not yet available; default: off)")
    s.set_defaults(func=cmd_robustness)
