"""Cost of the N-mode ROM's FRC (N = 3 against N = 1).

One v_ac (1 V), +-3 % around the drive resonance, default device, collocation (the CLI's
default), for N = 1, 2 and 3, interleaved in this process (N = 1 first in each round) so that
the ratio sees the same machine load. Wall and CPU time; the ratio of the medians is printed.

Run: python benchmarks/bench_nmode_frc.py [--repeat N]
"""

import argparse
import statistics

from gyroval.rom.frc import frequency_response
from gyroval.rom.model import GyroscopeROM
from gyroval.rom.params import DeviceParams
from timing import timed


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--modes", type=int, nargs="+", default=[1, 2, 3])
    args = ap.parse_args()
    roms = {n: GyroscopeROM(DeviceParams(), n_modes=n) for n in args.modes}
    wall = {n: [] for n in roms}
    cpu = {n: [] for n in roms}
    curves = {}
    for _ in range(args.repeat):
        for n, rom in roms.items():
            curves[n], w, c = timed(lambda rom=rom: frequency_response(rom, 1.0))
            wall[n].append(w)
            cpu[n].append(c)
    base = args.modes[0]
    for n in roms:
        c = curves[n]
        folds = ", ".join(f"{sp['freq_hz']:.3f}" for sp in c.folds())
        print(f"N = {n}: {len(c.points)} points, folds {folds} Hz; wall {statistics.median(wall[n]):.2f} s, "
              f"CPU {statistics.median(cpu[n]):.2f} s; ratio to N = {base}: wall "
              f"{statistics.median(wall[n]) / statistics.median(wall[base]):.2f}, CPU "
              f"{statistics.median(cpu[n]) / statistics.median(cpu[base]):.2f}")


if __name__ == "__main__":
    main()
