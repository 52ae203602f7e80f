"""Wall and CPU time of `gyroval report` (default or --quick), cold task cache, against a baseline
revision of the code in the same job.

Run: python benchmarks/bench_report_time.py [--quick] [--base REV] [--workers N] [--only base|new].
The baseline is ``git archive REV`` of this repository unpacked in a temporary folder; the new code
is this checkout. Each side runs the CLI in a fresh process with an empty --out (so an empty task
cache; the solid's reduced basis comes from its disk cache, ~/.cache/gyroval/solid, for both);
wall time, CPU time (user + sys of the process and its workers) and the report's own
``cost.*`` metrics are printed, with the ratios base / new. On shared cores the wall times are
inflated by the other load: compare the CPU times, and the ratio of walls only of runs made
back to back.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def package_dir(src: Path, into: Path) -> Path:
    """A folder holding ``gyroval/{rom,fem,validation}`` linked to the source tree ``src``."""
    pkg = into / "pkg" / "gyroval"
    pkg.mkdir(parents=True)
    for sub in ("rom", "fem", "validation"):
        (pkg / sub).symlink_to(src / sub)
    return pkg.parent


def run_report(pythonpath: Path, out: Path, quick: bool, workers: int) -> dict:
    """One cold `gyroval report` run: wall and CPU seconds (this child and its pool), its cost metrics."""
    env = {**os.environ, "PYTHONPATH": str(pythonpath), "MPLBACKEND": "Agg"}
    cmd = [sys.executable, "-m", "gyroval.validation.cli", "report", "--out", str(out), "--workers", str(workers),
           "--json"] + (["--quick"] if quick else [])
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        raise SystemExit(f"report failed ({proc.returncode}): {proc.stderr[-2000:]}")
    m = json.loads((out / "metrics.json").read_text())["metrics"]
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return {"wall_s": wall, "cpu_s": cpu, "cost": {k: v["value"] for k, v in m.items() if k.startswith("cost.")}}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--base", default="main", help="baseline git revision (default main)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--only", choices=("base", "new"))
    ap.add_argument("--keep", metavar="DIR", help="keep both report folders under DIR")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        keep = Path(args.keep) if args.keep else tmp
        res = {}
        for side in ("base", "new"):
            if args.only and side != args.only:
                continue
            if side == "base":
                src = tmp / "base-src"
                src.mkdir()
                archive = subprocess.run(["git", "-C", str(ROOT), "archive", args.base], check=True,
                                         capture_output=True).stdout
                subprocess.run(["tar", "-x", "-C", str(src)], input=archive, check=True)
            else:
                src = ROOT
            res[side] = run_report(package_dir(src, tmp / side), keep / f"report-{side}", args.quick, args.workers)
            r = res[side]
            print(f"{side}: wall {r['wall_s']:.1f} s, CPU {r['cpu_s']:.1f} s; "
                  + ", ".join(f"{k[5:]} {v:.1f}" for k, v in r["cost"].items()), flush=True)
        if len(res) == 2:
            print(f"base / new: wall {res['base']['wall_s'] / res['new']['wall_s']:.2f}, "
                  f"CPU {res['base']['cpu_s'] / res['new']['cpu_s']:.2f}")
        print(f"load average at the end: {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")


if __name__ == "__main__":
    main()
