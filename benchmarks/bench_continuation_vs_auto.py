"""Wall and CPU time of our continuation engine vs AUTO-07p (bifpy, transpile=True, compilation
included) on the same ROM curve: v_ac = 1 V, +-3 % around the first resonance, default device.

Run: python benchmarks/bench_continuation_vs_auto.py [--repeat N]. Both run in this process, one
after the other, N times; the ratio of the medians is printed (ours / AUTO, < 1: ours faster).
"""

import argparse
import statistics

from gyroval.validation.adapters.auto07p import auto_available, frequency_response as auto_frc
from gyroval.rom.frc import default_range_hz, frequency_response
from gyroval.validation.adapters.gyroscope_auto import auto_system
from gyroval.rom.model import GyroscopeROM
from gyroval.rom.params import DeviceParams
from timing import timed


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    if not auto_available():
        raise SystemExit("AUTO-07p not available: pip install '.[auto]' (needs gfortran)")
    rom = GyroscopeROM(DeviceParams())
    lo, hi = default_range_hz(rom)
    om = (float(rom.om_from_hz(lo)), float(rom.om_from_hz(hi)))
    ours_w, ours_c, auto_w, auto_c = [], [], [], []
    for _ in range(args.repeat):
        c, w, cpu = timed(lambda: frequency_response(rom, 1.0))
        ours_w.append(w), ours_c.append(cpu)
        a, w, cpu = timed(lambda: auto_frc(auto_system(rom, 1.0), om, amplitude="v_ac", amplitude_target=1.0))
        auto_w.append(w), auto_c.append(cpu)
    print(f"ours: {len(c.points)} points, {len(c.folds())} folds; AUTO: {len(a.points)} points, "
          f"{len(a.special('LP'))} LP")
    mw, mc, aw, ac = (statistics.median(x) for x in (ours_w, ours_c, auto_w, auto_c))
    print(f"wall  ours {mw:.2f} s   AUTO {aw:.2f} s   ratio ours/AUTO {mw / aw:.2f}")
    print(f"cpu   ours {mc:.2f} s   AUTO {ac:.2f} s   ratio ours/AUTO {mc / ac:.2f}  "
          "(AUTO's CPU excludes the gfortran child processes)")


if __name__ == "__main__":
    main()
