"""The robustness card of a model's stable gait (issue 33; target for the nominal: <= 60 s on
2 cores): d_max, u_max, I_max, I_min and the gait sensitivity norm, timed on a process pool of
``--workers`` (the four edges and the GSN as five parallel tasks) and, side by side in the same
run, in this process alone (``--serial``), with the CPU seconds of the driver and its worker
processes and the load average before and after (the machine is shared: a wall time under a
load average above the core count says little; the CPU seconds and the ratio say more). The
busiest worker's CPU seconds (``cpu_critical_path_s``) are about the card's wall time on
otherwise idle cores (the driver only waits).

    python benchmarks/robustness_card.py [--model nominal] [--workers 2] [--serial]
                                         [--out benchmarks/results/robustness_card.json]
"""
import argparse
import math
import os
import resource
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

from exuwalker.analysis.robustness import CardOptions, MapFactory, robustness_card   # noqa: E402
from exuwalker.analysis.shooting import find_fixed_point                              # noqa: E402
from exuwalker.exudyn import make_step_map                                            # noqa: E402
from exuwalker.io import write_json                                                   # noqa: E402
from exuwalker.walker.params import load_model, shipped_model                         # noqa: E402


def cpu_seconds():
    """(this process, its waited-for children) user + system CPU seconds."""
    s, c = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return s.ru_utime + s.ru_stime, c.ru_utime + c.ru_stime


def timed_card(p, x_star, workers):
    from exuwalker.study.executors import PoolExecutor
    from exuwalker.study.robustness import executor_map
    load0 = os.getloadavg()[0]
    c0 = cpu_seconds()
    t0 = time.perf_counter()
    ex = PoolExecutor(workers) if workers > 1 else None
    cpu_workers, per_worker = 0.0, []
    try:
        card = robustness_card(MapFactory(make_step_map, (p,)), x_star, CardOptions(),
                               map_=executor_map(ex) if ex else map, slope_deg=math.degrees(p.slope))
        wall = time.perf_counter() - t0
        if ex is not None:          # the pool's processes are the forkserver's children: read them
            per_worker = [proc_cpu_seconds(pr.pid) for pr in (ex._ex._processes or {}).values()]
            cpu_workers = sum(per_worker)
    finally:
        if ex is not None:
            ex.close()
    c1 = cpu_seconds()
    # the busiest process's CPU seconds: the card's wall time on otherwise idle cores
    critical = max(per_worker) if per_worker else c1[0] - c0[0]
    return card, dict(workers=workers, wall_s=wall, cpu_driver_s=c1[0] - c0[0], cpu_workers_s=cpu_workers,
                      cpu_per_worker_s=per_worker, cpu_critical_path_s=critical,
                      load_average_before=load0, load_average_after=os.getloadavg()[0])


def proc_cpu_seconds(pid) -> float:
    """user + system CPU seconds of a live process (Linux /proc)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--model", default="nominal")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--serial", action="store_true", help="also in this process alone, side by side")
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "robustness_card.json"))
    a = ap.parse_args()
    p = load_model(shipped_model(a.model) or a.model)
    P = make_step_map(p)
    t0 = time.perf_counter()
    g = find_fixed_point(P, p.x0)
    t_gait = time.perf_counter() - t0
    assert g.stability == "stable", g.reason
    runs = []
    card, t = timed_card(p, g.fixed_point, a.workers)
    runs.append(t)
    print(f"{a.workers} workers: {t['wall_s']:.1f} s wall, CPU {t['cpu_driver_s'] + t['cpu_workers_s']:.1f} s "
          f"(busiest worker {t['cpu_critical_path_s']:.1f} s), load {t['load_average_before']:.1f} -> "
          f"{t['load_average_after']:.1f}", flush=True)
    if a.serial:
        card1, t1 = timed_card(p, g.fixed_point, 1)
        runs.append(t1)
        print(f"1 worker: {t1['wall_s']:.1f} s wall, CPU {t1['cpu_driver_s']:.1f} s; "
              f"ratio {t['wall_s'] / t1['wall_s']:.2f}", flush=True)
        same = card1.to_dict()
        for k in ("d_max", "u_max", "I_max", "I_min"):
            assert same[k]["value"] == card.to_dict()[k]["value"], k
    d = card.to_dict()
    out = dict(model=a.model, slope_deg=math.degrees(p.slope), gait_s=t_gait, runs=runs,
               card={k: d[k] for k in ("d_max", "u_max", "I_max", "I_min", "gsn", "gsn_step_length")},
               gsn_detail=d["gsn_detail"], cpu_count=os.cpu_count(),
               command="python benchmarks/robustness_card.py --model %s --workers %d%s"
                       % (a.model, a.workers, " --serial" if a.serial else ""))
    write_json(Path(a.out), out)
    for k in ("d_max", "u_max", "I_max", "I_min"):
        e = out["card"][k]
        print(f"{k}: {e['value']:.6g} bracket {e['bracket']} islands beyond: {e['islands_beyond']}")
    print(f"gsn {d['gsn']:.4f} s/m, gsn_step_length {d['gsn_step_length']:.4f} m/m; wrote {a.out}")


if __name__ == "__main__":
    main()
