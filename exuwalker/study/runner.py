"""Run (or resume) a study: check the results folder, lock it, connect the executor, write the
manifest, run the tasks that are not done, store each result atomically as it arrives, and
write points.csv. Every check that can refuse the run happens before any work."""
from __future__ import annotations

import collections
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

from ..walker.params import ModelError
from . import worker
from . import boundary_tasks
from .executors import make_executor
from .store import ResultsStore
from .tasks import Study

__all__ = ["run_study", "StudySummary"]


@dataclass
class StudySummary:
    """What a run did: task ids ``computed`` now, ``skipped`` (done before), ``failed`` (all
    failed tasks of the study after this run, {id: reason}), ``recomputed`` ({id: why} task
    files that were incomplete and were computed again), gait ``points`` and
    ``stable_points`` computed now, ``wall_s``, ``pass_s`` the wall time of each pass [s] of
    ``method: boundaries`` (tasks, seeds, closings, arclength)."""
    out: Path
    computed: list = field(default_factory=list)
    skipped: list = field(default_factory=list)
    failed: dict = field(default_factory=dict)
    recomputed: dict = field(default_factory=dict)
    points: int = 0
    stable_points: int = 0
    wall_s: float = 0.0
    pass_s: dict = field(default_factory=dict)


def _check_resume(store: ResultsStore, study: Study, resume: bool):
    """The manifest of an earlier run of this study, or None; raise one line if the folder
    holds results of another study (or any results without ``resume``)."""
    if store.has_results() and not resume:
        raise ModelError(f"{store.out}: results exist; use --resume to continue, or another --out")
    old = store.read_manifest()
    if old is None:
        return None
    if old.get("study_digest") != study.digest:
        why = ("was made by an older exuwalker without a study digest" if "study_digest" not in old
               else "was made by a different study (tasks, settings or model differ)")
        raise ModelError(f"{store.out}: results {why}; use another --out")
    return old


def _warn_other_code(store: ResultsStore, old: Optional[dict]) -> None:
    """One line on stderr when a resume continues results that another exuwalker version or
    revision computed: what is done is reused as it is (the digest is of the study, not of
    the code), so the folder then mixes code versions (manifest.json: code_history)."""
    from .store import code_history, code_version
    hist = code_history(old)
    if not hist:
        return
    last, now = hist[-1], code_version()
    if (last.get("version"), last.get("git_revision")) == (now["version"], now["git_revision"]):
        return
    def name(v):
        return f"{v.get('version')} ({(v.get('git_revision') or 'no git revision')[:10]})"
    print(f"{store.out}: resuming results of exuwalker {name(last)} with {name(now)}: the tasks done are "
          "not computed again (manifest.json lists both under code_history); for results of one code "
          "version use another --out", file=sys.stderr, flush=True)


def run_study(study: Study, out=None, workers: Optional[int] = None, scheduler: Optional[str] = None,
              resume: bool = False, progress: bool = True, only=None, retry_failed: bool = False,
              on_start=None) -> StudySummary:
    """Run (or resume) a study. ``workers``: processes (default: all cores; 1 = in this
    process); ``scheduler``: Dask scheduler address, or ``"local"`` for a LocalCluster of
    ``workers`` processes; ``only``: run only these task ids (a partial run); ``retry_failed``
    (implies resume): run failed tasks again; ``on_start()`` is called once every check has
    passed, before the first task. Ctrl-C raises KeyboardInterrupt at once and
    stores nothing of the tasks in progress."""
    resume = resume or retry_failed
    out = Path(out) if out is not None else study.output
    store = ResultsStore(out)
    # a Dask scheduler is connected before the results folder is made: a bad address leaves
    # nothing behind
    ex = make_executor(workers, scheduler) if scheduler else None
    try:
        return _run_in_folder(study, store, ex, workers, scheduler, resume, progress, only, retry_failed, on_start)
    finally:
        if ex is not None:
            ex.close()


def _run_in_folder(study, store, ex, workers, scheduler, resume, progress, only, retry_failed, on_start):
    """run_study from the results folder on (``ex``: a connected Dask executor, or None)."""
    out = store.out
    store.prepare()
    with store.locked():
        old = _check_resume(store, study, resume)
        ids = [t["id"] for t in study.tasks]
        scan = store.scan(ids, study.digest, len(study.slopes))
        if scan.foreign:
            name, why = sorted(scan.foreign.items())[0]
            raise ModelError(f"{store.tasks_dir / name}: {why}; use another --out")
        done = dict(scan.done)
        if retry_failed:
            for tid in scan.failed:
                done.pop(tid)
        todo = [t for t in study.tasks if t["id"] not in done and (only is None or t["id"] in only)]
        summary = StudySummary(out=out, skipped=[i for i in ids if i in done],
                               recomputed={k: v for k, v in scan.invalid.items() if only is None or k in only})
        records = dict(done)
        traced = study.spec.method == "boundaries" and only is None     # seed and closing passes, boundaries.json
        # (a boundaries study has seed and closing passes to run even when every task is done)
        n_par = len(study.tasks) if traced else len(todo)
        store.claim()                               # the checks passed: this run holds the folder
        if ex is None:
            ex = make_executor(workers, scheduler, n_par)
        try:
            store.remove_temp_files()
            _warn_other_code(store, old)
            store.write_study(study, old)
            if on_start is not None:
                on_start()
            t0 = time.perf_counter()
            _run(ex, study, store, todo, records, summary, progress)
            if traced:
                marks = [("tasks", time.perf_counter())]
                seeds = _seed_passes(ex, study, store, records, summary)
                marks.append(("seeds", time.perf_counter()))
                closings, probes, arcs = _closing_and_arc_passes(ex, study, store, records, seeds, summary)
                marks.append(("closings and arclength", time.perf_counter()))
                probes = probes + arcs
                summary.wall_s = time.perf_counter() - t0
                prev = t0
                for name, t in marks:
                    summary.pass_s[name], prev = t - prev, t
        finally:
            ex.close()
        summary.failed = {tid: r.get("reason", "") for tid, r in records.items() if r["status"] != "ok"}
        if traced:
            store.write_boundaries(study, records, seeds, closings, arcs)
        store.write_points(study, records, seeds if traced else None, probes if traced else None)
    return summary


def _seed_passes(ex, study, store, records, summary) -> dict:
    """The seed passes of ``method: boundaries``: each value is seeded from the windows of its
    neighbours that overlap no window it has (boundaries.missing_windows), until no new
    window appears or ``boundaries.seed_rounds`` passes are done; the first pass also seeds
    every value from the neighbours' windows that do overlap one of its own, at a coarse slope
    where it has a gait, to find a second, coexisting gait (boundary_tasks._seed_pass). A value is
    never seeded twice from the same hint. Seed results
    are stored (tasks/seeds/) and reused on resume when their hints are the same. Returns
    {task id: [seed records]}."""
    from .boundary_documents import coexistence_hints, merged_windows, missing_windows, window_hints
    seeds: dict = {}
    slack = study.spec.slopes.step_deg
    tasks = {t["id"]: t for t in study.tasks}
    # the hints each value was seeded from in an earlier pass: a seed is a function of its
    # value and hint, so a hint seeded again gives the same result (seen: c = 1.26 N m s/rad
    # seeded twice from the same neighbour window that has no gait there, 83 s each time)
    tried: dict = {}
    for rnd in range(study.spec.boundaries.seed_rounds):
        specs, this_round = [], []
        for tids in study.sweep_task_ids():
            per_value = [merged_windows(records.get(t), seeds.get(t, [])) for t in tids]
            changes = [tasks[tid]["changes"] for tid in tids]
            hints = {j: [dict(h_, kind="missing", from_changes=changes[w["from"]], **{"from": w["from"]})
                         for w in ws for h_ in window_hints(w["window"], *_value_rows(records, seeds, tids[w["from"]]))]
                     for j, ws in missing_windows(per_value, slack).items()}
            if rnd == 0:
                for j, hs in coexistence_hints(per_value, [records.get(t) for t in tids], slack).items():
                    hints.setdefault(j, []).extend(dict(h_, from_changes=changes[h_["from"]]) for h_ in hs)
            for j, plain in sorted(hints.items()):
                tid = tids[j]
                plain = [h_ for h_ in plain if h_ not in tried.get(tid, [])]
                if not plain:
                    continue
                tried.setdefault(tid, []).extend(plain)
                sid = f"{tid}~seed{rnd}"
                old = store.read_seed(sid, study.digest)
                if old is not None and old.get("seed_hints") == plain:
                    this_round.append(old)
                    continue
                sp = study.task_spec(tasks[tid])
                sp["task"] = dict(tasks[tid], id=sid)
                sp.update(seed_hints=plain, neighbours=records[tid]["rows"])
                specs.append(sp)
        if specs:
            print(f"seed pass {rnd + 1}: {len(specs)} values seeded from their neighbours' windows", file=sys.stderr,
                  flush=True)
        this_round += _run_stored(ex, study, store, specs, summary,
                                  lambda sp: {"seed_hints": sp["seed_hints"]}).values()
        for res in this_round:
            seeds.setdefault(res["id"].split("~")[0], []).append(res)
        if not any(r.get("windows") for r in this_round):
            break
    return seeds


def _rows(rec) -> list:
    """The first-pass rows of a task record (none for a failed or missing task)."""
    return rec["rows"] if rec is not None and rec.get("status") == "ok" else []


def _value_rows(records, seeds, tid) -> tuple[list, list]:
    """(first-pass rows, every other row solved) of the value of task ``tid``: the rows its
    windows' seeds are chosen from (boundaries.window_hints)."""
    rec = records.get(tid)
    return _rows(rec), _solved_rows(rec, seeds.get(tid, []))


def _solved_rows(rec, seed_recs) -> list:
    """The rows a value solved besides its first pass: its own located ends and those of its
    seeds from missing windows (not of a seed toward a coexisting gait: its gaits may lie on
    the other branch)."""
    own = [rec] if rec is not None and rec.get("status") == "ok" else []
    seeds = [x for x in seed_recs if x.get("status") == "ok"
             and not any(h.get("kind") == "coexistence" for h in x.get("seed_hints") or ())]
    return [r for x in own + seeds for r in (x.get("extra_rows") or [])] \
        + [r for x in seeds for r in (x.get("rows") or [])]


def _run_stored(ex, study, store, specs, summary, fields) -> dict:
    """Run seed or probe task specs; each result is stamped with the study digest and
    ``fields(spec)`` (what decides its reuse on resume) and stored under tasks/seeds/.
    Returns {id: result}."""
    by_id = {sp["task"]["id"]: sp for sp in specs}
    out = {}

    def finish(res):
        _store_seed(study, store, summary, res, fields(by_id[res["id"]]))
        out[res["id"]] = res
    if specs:
        ex.run(worker.run_task, specs, finish)
    return out


def _store_seed(study, store, summary, res, fields: dict) -> None:
    """Stamp a seed, probe or arc result with the study digest and ``fields`` (what decides
    its reuse on resume), store it under tasks/seeds/ and count its extra gait points."""
    res["study_digest"] = study.digest
    res.update(fields)
    store.write_seed(res)
    summary.points += len(res.get("extra_rows", []))


def _closing_and_arc_passes(ex, study, store, records, seeds, summary) -> tuple[list, list, list]:
    """The closing passes and the arclength pass of ``method: boundaries``, run as one
    pipeline on the executor: each region end's probes follow one another as they finish
    (:func:`_closing_starts`; a probe is seeded from the window its predecessor found), and a
    sweep's curve pieces (:func:`_arc_specs`) start as soon as the last of its region ends is
    closed, while the probes of other sweeps still run. Before, every bisection round waited
    for its slowest probe and the arclength pass for the last round (first design, 2 cores:
    105 s of closing passes for 154 s of probes, one probe 45 s). The results are those of
    rounds run one after the other. Returns (closings, probe records, arc records), each in
    the order the passes one after the other gave."""
    from .boundary_documents import sweep_windows
    slack = study.spec.slopes.step_deg
    rounds = study.spec.boundaries.closing_bisections
    active = _closing_starts(study, records, seeds)
    sweeps = {sw[0]: sw for sw in sweep_windows(study, records, seeds)}
    pending = collections.Counter(c["sweep"] for c in active)
    owner, fields, order = {}, {}, {}       # probe id -> closing; spec id -> stamps; id -> sort key
    probes, arcs, arcs_started = [], [], set()

    def arcs_of(i):
        if i in arcs_started or pending[i] > 0:
            return []
        arcs_started.add(i)
        specs = []
        for n, (aid, sp, old) in enumerate(_arc_specs(study, store, sweeps[i], [c for c in active if c["sweep"] == i])):
            order[aid] = (1, i, n)
            if old is not None:
                arcs.append(old)
            else:
                fields[aid] = {"arc_spec": sp["arc"]}
                specs.append(sp)
        return specs

    def next_probe(c):
        """The spec of closing c's next probe (a stored one is taken at once), else the
        sweep's curve pieces once its last closing is done."""
        while c["rnd"] < rounds:
            sp, old = _probe(study, store, c, c["rnd"])
            pid = sp["task"]["id"] if sp is not None else old["id"]
            order[pid] = (0, c["rnd"], c["index"])
            if old is None:
                owner[pid] = c
                fields[pid] = {"probe_hints": sp["probe_hints"], "sweep": sp["task"]["index"],
                               "value": next(iter(sp["task"]["changes"].values()))}
                return [sp]
            probes.append(old)
            _probe_done(c, old, slack)
        pending[c["sweep"]] -= 1
        return arcs_of(c["sweep"])

    specs = [sp for c in active for sp in next_probe(c)]
    specs += [sp for i in sweeps for sp in arcs_of(i)]
    n_probes = sum(1 for sp in specs if sp["task"]["id"] in owner)
    if specs:
        print(f"closing and arclength passes: {len(active)} region ends to close in up to {rounds} probes each "
              f"({n_probes} to run now), {len(specs) - n_probes} curve pieces to trace now", file=sys.stderr, flush=True)

    def finish(res):
        _store_seed(study, store, summary, res, fields[res["id"]])
        c = owner.pop(res["id"], None)
        if c is None:
            arcs.append(res)
            return None
        probes.append(res)
        _probe_done(c, res, slack)
        return next_probe(c)
    if specs:
        ex.run(worker.run_task, specs, finish)
    for r in arcs:
        if r["status"] == "ok":
            r["arc"].update({k: r["arc_spec"][k] for k in ("sweep", "region", "side", "type", "p")})
    closings = [dict(sweep=c["sweep"], j_in=c["j_in"], k_in=c["k_in"], side=c["side"],
                     between=[c["p_in"], c["p_out"]], kind=c["kind"], found=c["found"]) for c in active]
    return closings, sorted(probes, key=lambda r: order[r["id"]]), sorted(arcs, key=lambda r: order[r["id"]])


def _closing_starts(study, records, seeds) -> list:
    """The region ends of ``method: boundaries`` to close: where a region of stable windows
    ends at a value whose neighbour was computed and has no matching window, the parameter
    interval between them is halved ``boundaries.closing_bisections`` times by probes at
    intermediate values (geometric means on log axes), each seeded from the last value that
    has the window (boundaries.window_hints). A window found there that spans the region's
    end window and another window of the end value (strictly overlapping both) is the two
    regions' merged window, not this region's: there the region ends by merging (``kind``
    "merges"; seen on the first design at l_bx = 0.04 m, whose second window -1.654..-1.514
    deg splits off the main window between 0.035 and 0.04 m: the probes at 0.035 and 0.0325
    found the main window, and the region was drawn to 0.0325 and said to close there). A
    closing is {sweep, j_in, k_in (the region's end: value index in increasing order, window
    index), side, between [value with, value without] (``p_in``, ``p_out`` while open), kind
    ("closes" or "merges"), found [(value, window), ...]}, ``rnd`` its probes so far."""
    from .boundary_documents import match_windows, spans_two_windows, sweep_windows
    slack = study.spec.slopes.step_deg
    active = []
    for i, a, tids, vals, info, per_value in sweep_windows(study, records, seeds):
        order = sorted(range(len(vals)), key=lambda j: vals[j])
        ws_sorted = [per_value[j] or [] for j in order]
        for chain in match_windows(ws_sorted, slack):
            for (j_in, k_in), j_out, side in ((chain[-1], chain[-1][0] + 1, "up"), (chain[0], chain[0][0] - 1, "down")):
                if not 0 <= j_out < len(order) or per_value[order[j_out]] is None:
                    continue
                end = ws_sorted[j_in][k_in]
                others = [w for k, w in enumerate(ws_sorted[j_in]) if k != k_in]
                c = dict(sweep=i, info=info, param=a.parameter, key=f"{tids[order[j_in]]}-{side}{k_in}",
                         j_in=j_in, k_in=k_in, side=side, p_in=vals[order[j_in]], p_out=vals[order[j_out]],
                         window=end, others=others, found=[], kind="closes",
                         rows=_value_rows(records, seeds, tids[order[j_in]]), rnd=0, index=len(active))
                if any(spans_two_windows(w, end, others) for w in ws_sorted[j_out]):
                    c["kind"] = "merges"
                active.append(c)
    return active


def _probe(study, store, c, rnd):
    """(spec, None) of closing c's probe number ``rnd``, or (None, its stored result) where a
    probe with the same value and hints is stored."""
    from .boundary_documents import window_hints
    p_m = (math.sqrt(c["p_in"] * c["p_out"]) if c["info"]["log"] else 0.5 * (c["p_in"] + c["p_out"]))
    hints = [dict(h_, from_changes={c["param"]: c["p_in"]}) for h_ in window_hints(c["window"], *c["rows"])]
    pid = f"{c['key']}~close{rnd}"
    old = store.read_seed(pid, study.digest)
    if old is not None and old.get("probe_hints") == hints and old.get("value") == p_m:
        return None, old
    task = dict(id=pid, kind="probe", index=c["sweep"], changes={c["param"]: p_m}, axes=[c["info"]], pos=[-1])
    sp = study.task_spec(task)
    sp["probe_hints"] = hints
    return sp, None


def _probe_done(c, res, slack) -> None:
    """Closing c after its probe ``res``: the region goes on to the probe's value where the
    probe has its window, ends there by merging where the probe's window spans two, and is
    closed before it otherwise."""
    from .boundary_documents import _overlap, spans_two_windows
    c["rnd"] += 1
    match = [w for w in (res.get("windows") or []) if res["status"] == "ok" and _overlap(w, c["window"], slack)]
    if any(spans_two_windows(w, c["window"], c["others"]) for w in match):
        c["p_out"], c["kind"] = res["value"], "merges"
    elif match:
        c["p_in"], c["window"] = res["value"], match[0]
        c["rows"] = _rows(res), _solved_rows(res, [])
        c["found"].append((res["value"], match[0]))
    else:
        c["p_out"] = res["value"]


def _arc_specs(study, store, sweep, closings) -> list:
    """The arclength pieces of one sweep (``boundaries.arclength``; ``sweep`` an item of
    boundaries.sweep_windows, ``closings`` its closings, done): every piece of a stability or
    constraint curve between two neighbouring values (boundaries.arc_segments) is traced from
    the lower value's located end by pseudo-arclength continuation (boundary_tasks._arc), landing on
    the upper value, where the landing is compared with the end located there. Stored under
    tasks/seeds/ and reused on resume when the piece is the same. Returns [(id, spec to run or
    None, stored arc record or None)] in the order of the pieces (records: {id, arc: {sweep,
    region, side, type, p, points, end, landing, located, landing_error, ...}, extra_rows})."""
    from .boundary_documents import arc_segments
    b = study.spec.boundaries
    if not b.arclength_steps:
        return []
    slack = study.spec.slopes.step_deg
    i, a, tids, vals, info, per_value = sweep
    order = sorted(range(len(vals)), key=lambda j: vals[j])
    ext = {}
    for c in closings:
        ext.setdefault((c["j_in"], c["k_in"]), []).extend((v, w) for v, w in c["found"])
    out = []
    for n, seg in enumerate(arc_segments([vals[j] for j in order], [per_value[j] for j in order], slack, ext,
                                         types=tuple(b.arclength_types))):
        arc = dict(sweep=i, parameter=a.parameter, log=bool(info["log"]), n_sub=b.arclength_steps,
                   **{k: seg[k] for k in ("region", "side", "type", "p")},
                   ends=[{k: e.get(k) for k in ("slope", "type", "bracket", "lam_inside", "lam_outside",
                                                "x_inside", "monitors_inside", "monitor_zero", "jacobian_inside")}
                         for e in seg["ends"]])
        aid = f"sweep{i}-r{seg['region']}-{seg['side']}{n}~arc"
        old = store.read_seed(aid, study.digest)
        if old is not None and old.get("arc_spec") == arc:
            out.append((aid, None, old))
            continue
        task = dict(id=aid, kind="arc", index=i, changes={a.parameter: seg["p"][0]}, axes=[info], pos=[-1])
        sp = study.task_spec(task)
        sp["arc"] = arc
        out.append((aid, sp, None))
    return out


def _run(ex, study, store, todo, records, summary, progress):
    specs = [study.task_spec(t) for t in todo]
    t0 = time.perf_counter()
    bar = None
    if progress and specs:
        from tqdm import tqdm
        bar = tqdm(total=len(summary.skipped) + len(todo), initial=len(summary.skipped), unit="task",
                   desc=study.spec.name, dynamic_ncols=True, smoothing=0.1)
    n_failed = 0

    def finish(res):
        nonlocal n_failed
        res["study_digest"] = study.digest
        store.write_task(res)
        records[res["id"]] = res
        summary.computed.append(res["id"])
        n_failed += res["status"] != "ok"
        summary.points += sum(1 for r in res["rows"] if r.get("attempted")) + len(res.get("extra_rows", []))
        summary.stable_points += sum(1 for r in res["rows"] + res.get("extra_rows", []) if r.get("stable") is True)
        if bar is not None:
            bar.update(1)
            el = time.perf_counter() - t0
            bar.set_postfix_str(f"{summary.points} pts, {60 * summary.points / max(el, 1e-9):.0f} pts/min, "
                                f"{n_failed} failed")

    try:
        ex.run(worker.run_task, specs, finish)
    finally:
        if bar is not None:
            bar.close()
        summary.wall_s = time.perf_counter() - t0
