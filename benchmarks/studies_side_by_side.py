"""Two whole studies side by side in one run: each in its own process with one worker, started
together, so that both see the same machine (this VM's speed drifts by up to 2.2x within
hours: only a ratio measured this way means anything).

    python benchmarks/studies_side_by_side.py A.yaml B.yaml [--out-dir DIR] [--json out.json]

Default pair: the default Fig. 7 boundaries study (studies/fig7_boundaries.yaml without its
scuffing pieces, as `exuwalker study` runs it by default) against the 0.25 deg grid of the
same sweeps (studies/fig7_design_maps.yaml): the comparison the boundaries issue asks for.

Each study's wall time and CPU time (user + system of its process, polled from /proc) are
recorded. When the first study ends, it is started again in a scratch folder and kept
running until the second ends (killed then, its results discarded): the second study never
runs on a quieter machine than the first did. Prints and writes the ratio of the two times
and each study's CPU share (CPU / wall: ~1 when the two did not disturb each other). Runs the
installed ``exuwalker`` (run it from outside the repository for a non-editable install).
Takes as long as the longer study (the default pair: ~1.5-2 h on this 2-core VM).
"""
from __future__ import annotations

import argparse
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]


def _default_boundaries(tmp: Path) -> Path:
    """studies/fig7_boundaries.yaml without the scuffing pieces (its documented default run)."""
    src = ROOT / "studies" / "fig7_boundaries.yaml"
    doc = yaml.safe_load(src.read_text())
    doc["boundaries"].pop("arclength_types", None)
    doc["model"] = str((src.parent / doc["model"]).resolve())
    out = tmp / "fig7_boundaries_default.yaml"
    out.write_text(yaml.safe_dump(doc, sort_keys=False))
    return out


def _cpu_s(pid: int) -> float | None:
    """User + system CPU time [s] of a running process (None once it has ended)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            fields = f.read().rsplit(")", 1)[1].split()
    except OSError:
        return None
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _start(study: Path, out: Path, log: Path) -> subprocess.Popen:
    exe = shutil.which("exuwalker")
    if exe is None:
        sys.exit("exuwalker is not installed (pip install .)")
    return subprocess.Popen([exe, "study", str(study), "--out", str(out), "--workers", "1", "--no-progress"],
                            stdout=log.open("w"), stderr=subprocess.STDOUT, start_new_session=True)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("studies", nargs="*", type=Path, help="two study files (default: boundaries vs grid)")
    ap.add_argument("--out-dir", type=Path, default=None, help="results folders go here (default: a temp dir)")
    ap.add_argument("--json", type=Path, default=ROOT / "benchmarks" / "results" / "studies_side_by_side.json")
    a = ap.parse_args(argv)
    tmp = Path(tempfile.mkdtemp(prefix="exuwalker-sbs-"))
    studies = a.studies or [_default_boundaries(tmp), ROOT / "studies" / "fig7_design_maps.yaml"]
    if len(studies) != 2:
        ap.error("give two study files (or none for the default pair)")
    for s in studies:
        if not s.is_file():
            ap.error(f"study file not found: {s}")
    out_dir = a.out_dir or tmp
    out_dir.mkdir(parents=True, exist_ok=True)
    names = [f"{i}_{s.stem}" for i, s in enumerate(studies)]
    for n in names:
        if (out_dir / n).exists():
            ap.error(f"{out_dir / n} exists: give another --out-dir")
    t0 = time.perf_counter()
    procs = [_start(s, out_dir / n, out_dir / f"{n}.log") for s, n in zip(studies, names)]
    cpu = [0.0, 0.0]
    wall: list = [None, None]
    filler = None
    try:
        while any(w is None for w in wall):
            for i, p in enumerate(procs):
                if wall[i] is not None:
                    continue
                c = _cpu_s(p.pid)
                if c is not None:
                    cpu[i] = c
                if p.poll() is not None:
                    wall[i] = time.perf_counter() - t0
                    if p.returncode != 0:
                        raise SystemExit(f"{studies[i]} failed (exit {p.returncode}): see {out_dir / names[i]}.log")
                    if filler is None and any(w is None for w in wall):     # keep the machine as busy
                        filler = _start(studies[i], tmp / f"filler_{names[i]}", tmp / "filler.log")
            time.sleep(2.0)
    finally:
        for p in procs + ([filler] if filler else []):
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGTERM)
                p.wait()
    res = dict(studies=[str(s) for s in studies], results=[str(out_dir / n) for n in names],
               wall_s=wall, cpu_s=cpu, cpu_share=[c / w for c, w in zip(cpu, wall)],
               ratio_wall=wall[0] / wall[1], ratio_cpu=cpu[0] / cpu[1],
               note="one worker each, started together; the first to end was restarted as a filler until the "
                    "second ended")
    for s, w, c in zip(studies, wall, cpu):
        print(f"{s.name}: {w / 60:.1f} min wall, {c / 60:.1f} min CPU")
    print(f"ratio first / second: wall {res['ratio_wall']:.3f}, CPU {res['ratio_cpu']:.3f}")
    a.json.parent.mkdir(parents=True, exist_ok=True)
    from exuwalker.io import write_json
    write_json(a.json, res)
    print(f"wrote {a.json}")


if __name__ == "__main__":
    main()
