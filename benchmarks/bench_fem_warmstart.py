"""Benchmark: FEM forced transients started from the ROM orbit (warm) vs from rest.

Default device (Table 1: V_DC = 10 V, Omega = 100 rad/s, Q = 200), 8 elements, 600 steps
per drive period, integrator period correction on (the defaults of
``gyroval.fem.simulate``; ``--no-period-correction`` turns it off). Cases:

* v_ac = 1.0 V at 34.70 kHz (near the drive resonance, just above the 1 V bistable band);
* v_ac = 0.1 V at the ROM's linear drive resonance (``rom.frequencies.linear_frequencies``).

Warm start: ``rom.simulate.simulate_steady`` gives the ROM's steady orbit; its state
(p, q, dp/dt_hat, dq/dt_hat) at the start of a forcing period is mapped onto the beam with
``RomState(p, q, p' / kappa, q' / kappa)`` (t_hat = t / kappa). Rest: straight co-rotating
beam, voltages switched on at t = 0.

Each FEM run goes on until the Aitken estimate of the distance left is below 1e-6 of the
amplitude for 5 periods in a row (``steady_estimate="aitken"``, steady_rtol = 1e-6) or for
``--max-periods`` (1200: from rest, the linear decay exp(-pi n / Q) reaches 1e-5 after
~730 periods, and 1200 periods leave ~1e-8), so that its last extrema are the limit.
From each run's per-period extrema the script reports the period at which

* "change": the per-period change of the extrema is <= 1e-5 of the amplitude for 5 periods
  in a row (``simulate``'s default criterion, ``steady_estimate="change"``);
* "aitken": the Aitken remaining-distance estimate is <= 1e-5 (5 periods in a row), with
            the contraction bounded below by the first modes' decay per period
            (``simulate(..., steady_estimate="aitken")``);
* "true":   the extrema are within 1e-5 of the amplitude of the run's final extrema
            (the distance actually left);

and the warm/rest ratios of periods and of CPU time to each criterion (target <= 1/5).

    python benchmarks/bench_fem_warmstart.py [--elements 8] [--no-period-correction] [--case 1.0:34700 0.1:res ...]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from gyroval import fem as an
from gyroval.rom.frequencies import linear_frequencies
from gyroval.rom.model import GyroscopeROM
from gyroval.rom.params import DeviceParams
from gyroval.rom.simulate import simulate_steady

RTOL = 1e-5
RUN = 5  # periods in a row


def first_run(mask: np.ndarray, run: int = RUN) -> int | None:
    """1-based period at which ``mask`` has been true for ``run`` periods in a row."""
    c = 0
    for k, m in enumerate(mask):
        c = c + 1 if m else 0
        if c >= run:
            return k + 1
    return None


def criteria(hist: np.ndarray, r_min: float) -> dict[str, int | None]:
    amp = np.maximum(hist[:, 0] - hist[:, 1], hist[:, 2] - hist[:, 3])
    d = np.r_[np.inf, np.max(np.abs(np.diff(hist, axis=0)), axis=1) / amp[1:]]
    est = an.remaining_estimate(hist, r_min)
    true = np.max(np.abs(hist - hist[-1]), axis=1) / amp[-1]
    # "true" must hold from then on (the last rows are the limit by construction)
    k_true = None
    for k in range(len(true)):
        if np.all(true[k:] <= RTOL):
            k_true = k + 1
            break
    return {"change": first_run(d <= RTOL), "aitken": first_run(np.nan_to_num(est, nan=np.inf) <= RTOL),
            "true": k_true}


def fem_run(p: DeviceParams, f: float, v: float, n: int, initial, max_periods: int, corr: bool):
    """One run, stopped by the Aitken criterion at RTOL / 10: its last extrema are then the
    limit to ~1e-6, enough to judge the 1e-5 criteria afterwards."""
    t0 = time.process_time()
    r = an.simulate(*p.replace(v_ac_v=v).parts, f, n_elements=n, initial=initial, steady_estimate="aitken",
                    steady_rtol=RTOL / 10, steady_periods=RUN, max_periods=max_periods, min_periods=RUN + 3,
                    period_correction=corr)
    return r, r.history, time.process_time() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--elements", type=int, default=8)
    ap.add_argument("--max-periods", type=int, default=1200)
    ap.add_argument("--no-period-correction", dest="period_correction", action="store_false",
                    help="simulate(..., period_correction=False): drive at f itself (default: corrected)")
    ap.add_argument("--case", nargs="*", default=None,
                    help="v_ac:freq_hz pairs; freq 'res' = the ROM's linear drive resonance")
    a = ap.parse_args()
    p = DeviceParams()
    f_res = linear_frequencies(p)["drive_hz"]
    cases = [(1.0, 34700.0), (0.1, f_res)]
    if a.case:
        cases = [(float(c.split(":")[0]), f_res if c.split(":")[1] == "res" else float(c.split(":")[1]))
                 for c in a.case]
    rom = GyroscopeROM(p)
    print(f"period_correction = {a.period_correction}")
    print(f"device: V_DC = {p.v_dc_v} V, Omega = {p.omega_rad_s} rad/s, Q = {p.quality_factor}; "
          f"{a.elements} elements, {an.STEPS_PER_PERIOD} steps/period; criteria at {RTOL:g} of the amplitude")
    for v, f in cases:
        ref = simulate_steady(rom, f, v_ac_v=v)
        x, k = ref.state, rom.kappa_s
        warm0 = an.RomState(float(x[0]), float(x[1]), float(x[2] / k), float(x[3] / k))
        print(f"\nv_ac = {v} V, f = {f:.3f} Hz: ROM {ref.outcome} after {ref.periods} periods, "
              f"q in [{ref.q_min:.6f}, {ref.q_max:.6f}], p in [{ref.p_min:.6f}, {ref.p_max:.6f}]")
        out = {}
        for name, init in (("rest", None), ("warm", warm0)):
            r, hist, cpu = fem_run(p, f, v, a.elements, init, a.max_periods, a.period_correction)
            c = criteria(hist, an.slowest_decay_per_period(*p.parts, f))
            per = cpu / len(hist)
            out[name] = (c, per)
            print(f"  {name}: outcome {r.outcome}, {len(hist)} periods run, {per:.3f} CPU s/period, "
                  f"q in [{hist[-1, 3]:.6f}, {hist[-1, 2]:.6f}], p in [{hist[-1, 1]:.6f}, {hist[-1, 0]:.6f}]")
            amp = max(hist[-1, 0] - hist[-1, 1], hist[-1, 2] - hist[-1, 3])
            floor = np.median(np.max(np.abs(np.diff(hist[-50:], axis=0)), axis=1)) / amp
            print("        periods to " + ", ".join(f"{kk}: {vv}" for kk, vv in c.items())
                  + f"; per-period change over the last 50 periods (median): {floor:.1e}")
        print("  warm / rest:")
        for kk in ("change", "aitken", "true"):
            cw, cr = out["warm"][0][kk], out["rest"][0][kk]
            if cw is None or cr is None:
                print(f"    {kk:7s} n/a (criterion not reached)")
                continue
            print(f"    {kk:7s} periods {cw} / {cr} = {cw / cr:.3f};  CPU {cw * out['warm'][1]:.1f} s / "
                  f"{cr * out['rest'][1]:.1f} s = {cw * out['warm'][1] / (cr * out['rest'][1]):.3f}  (target <= 0.2)")


if __name__ == "__main__":
    main()
