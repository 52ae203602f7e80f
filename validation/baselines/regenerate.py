"""Regenerate every shipped baseline from the code as it is (docs/validation.md, "Regression").

    python validation/baselines/regenerate.py [--only NAME ...] [--work DIR] [--workers N] [--dry-run]

Each baseline is its producing run (the `gyroval` command in :data:`RECIPES`, cold: a fresh
work directory, so no cached result of another code state is used) followed by
`gyroval regress --create` over the shipped file. Runs in the order listed; stops at the first
command that does not exit 0. ``--dry-run`` prints the commands only.
"""

from __future__ import annotations

import argparse
import shlex
import sys
import tempfile
from pathlib import Path

from gyroval.validation.cli.main import main as gyroval

HERE = Path(__file__).resolve().parent

#: baseline file name -> (the producing gyroval command, the metrics file it writes under --out)
RECIPES = {
    "quick.json": (["report", "--quick"], "metrics.json"),
    "modes.json": (["report", "--quick", "--modes", "1", "2", "3"], "metrics.json"),
    "default.json": (["report"], "metrics.json"),
    "envelope_small.json": (["envelope", "--vdc", "10", "30", "--vac", "0.1", "1.0", "--elements", "4",
                             "--budget", "0"], "envelope_metrics.json"),
    "envelope_default.json": (["envelope"], "envelope_metrics.json"),
}


def commands(name: str, work: Path, workers: int) -> list[list[str]]:
    """The two gyroval commands (argv without the program) that regenerate baseline ``name``."""
    run, metrics = RECIPES[name]
    out = work / Path(name).stem
    return [[*run, "--workers", str(workers), "--out", str(out)],
            ["regress", "--create", "--metrics", str(out / metrics), "--baseline", str(HERE / name)]]


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="regenerate.py", description=__doc__.splitlines()[0])
    p.add_argument("--only", nargs="+", choices=sorted(RECIPES), metavar="NAME", help="these baselines only")
    p.add_argument("--work", metavar="DIR", help="work directory (default: a new temporary one)")
    p.add_argument("--workers", type=int, default=2, help="worker processes of each run (default 2)")
    p.add_argument("--dry-run", action="store_true", help="print the commands, run nothing")
    args = p.parse_args(argv)
    work = Path(args.work) if args.work else Path(tempfile.mkdtemp(prefix="gyroval-baselines-"))

    for name in args.only or RECIPES:
        for argv_ in commands(name, work, args.workers):
            print("gyroval " + shlex.join(argv_), file=sys.stderr, flush=True)
            if not args.dry_run and (code := gyroval(argv_)) != 0:
                print(f"regenerate.py: {name}: `gyroval {argv_[0]}` exited {code}; stopped", file=sys.stderr)
                return code
    return 0


if __name__ == "__main__":
    sys.exit(main())
