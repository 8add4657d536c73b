"""Robustness measures at the CLI and study level (issue 33): the executors as the ``map_`` of
:mod:`exuwalker.analysis.robustness`, and the card of a gait point of a study.

The analyses take an executor-like ``map_(fn, *iterables)``; :func:`executor_map` makes one of
an executor of :mod:`.executors` (a process pool, Dask), so that the card's independent pieces
(the four edges, the GSN's walks) run in parallel.
"""
from __future__ import annotations

__all__ = ["executor_map", "add_robustness", "robustness_values", "ROBUSTNESS_COLUMNS"]

#: the points.csv columns of a study's robustness measures (numbers; empty where unknown)
ROBUSTNESS_COLUMNS = ("d_max", "u_max", "I_max", "I_min", "gsn", "gsn_step_length")


def _call(spec):
    """Run one mapped call in a worker: ``spec["call"] = (fn, args)``."""
    fn, args = spec["call"]
    return {"value": fn(*args), "id": spec["task"]["id"]}


def executor_map(executor):
    """``map_(fn, *iterables) -> list`` (ordered like the builtin map) running the calls as
    tasks of ``executor`` (``run(fn, specs, finish)``); ``fn`` and its arguments must be
    picklable. A task whose worker died raises RuntimeError with the executor's reason."""
    def map_(fn, *iterables):
        calls = list(zip(*iterables))
        specs = [{"task": {"id": i}, "call": (fn, args)} for i, args in enumerate(calls)]
        out = [None] * len(calls)

        def finish(res):
            if res.get("status") == "failed":
                raise RuntimeError(f"robustness task {res['id']}: {res.get('reason')}")
            out[res["id"]] = res["value"]
        executor.run(_call, specs, finish)
        return out
    return map_


def _options(cfg: dict):
    from ..analysis.robustness import CardOptions, EdgeOptions
    measures = tuple(cfg["measures"])
    if "gsn_step_length" in measures and "gsn" not in measures:
        measures += ("gsn",)                 # the two norms come from the same walks
    return CardOptions(measures=measures, edge=EdgeOptions(rel_tol=cfg["rel_tol"], scan_points=cfg["scan_points"],
                                                            recheck=cfg["recheck"], n_steps=cfg["n_steps"]))


def add_robustness(cfg: dict, rows: list, map_at, check_interrupt=None) -> None:
    """A study task's robustness measures (``robustness:`` of the study file, as a dict ``cfg``):
    the card of every stable row with a fixed point, in ``row["robustness"]`` (the card's
    to_dict(), or ``{"error": why}`` where the gait does not survive its own undisturbed walk).
    ``map_at(slope_deg)`` gives the task's step map; the cards run in this process."""
    from ..analysis.robustness import NotAStableGait, robustness_card
    o = _options(cfg)
    for r in rows:
        if r.get("stable") is not True or r.get("fixed_point") is None:
            continue
        if check_interrupt is not None:
            check_interrupt()
        P = map_at(r["slope_deg"])
        try:
            card = robustness_card(lambda: P, r["fixed_point"], o, slope_deg=r["slope_deg"])
        except NotAStableGait as e:
            r["robustness"] = {"error": str(e)}
            continue
        d = card.to_dict()
        d.pop("fixed_point", None)
        r["robustness"] = d


def robustness_values(row: dict) -> list:
    """The ROBUSTNESS_COLUMNS numbers of a task row (None where not computed or unknown)."""
    d = row.get("robustness") or {}
    out = []
    for k in ROBUSTNESS_COLUMNS:
        v = d.get(k)
        out.append(v.get("value") if isinstance(v, dict) else v)
    return out
