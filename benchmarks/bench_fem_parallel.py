"""Benchmark: independent one-period integrations on a process pool (fem.parallel.PeriodPool),
against the serial map in the same run.

Default device, v_ac = 1 V, 8 elements, 600 steps per period, at 34 681.439 Hz (the stable
orbit next to the upper fold, converged first by Newton-Krylov):

* ``linearise``: one Newton-Picard linearisation (p = 8, central products: P(x), then one
  batch of 2 p + 1 = 17 periods, then M Q Jp, 2 periods), serial vs the pool (warm: imports and
  the exudyn build done), best of ``--repeat``; the values must be equal bit for bit;
* ``orbit``: one FEM orbit (fem.orbit.periodic_orbit) at each of the two check points
  (34 669.114 Hz from rom-unstable, 34 681.439 Hz from rom-lower), serial (one worker: GMRES)
  and on the pool (block GMRES, ``--workers`` products per round), alternating, best of
  ``--repeat``, from the ROM start state (computed once; its time printed): wall and CPU time
  (this process plus the pool's workers), periods and rounds, residual and multipliers of both,
  the pool's time per round beyond one serial period (the serial run's time outside its periods
  taken off), and the wall ratio of the whole call with the ROM start; the slower of two serial
  solves run at once in two processes against one alone (what two busy cores cost each other, the
  ratio's ceiling at the pool's rounds divided by it); then the same orbit with block sizes 4, 8 and 16 on the
  serial map (rounds counted, periods integrated; a budget of 20 W periods), and the wall on
  W workers modelled as the serial time outside periods + rounds x (one period + the pool's
  measured time per round beyond one period);
* ``fold``: the upper fold by fem.frc.fem_fold, serial vs the pool; every map call is logged
  with its batch size, so the wall time on W workers is modelled as
  sum over calls of ceil(size / W) x (period + per-task overhead), with the period and the
  overhead measured here (the 16-worker statement of docs/fem-model.md).

    python benchmarks/bench_fem_parallel.py [linearise|orbit|fold|all] [--workers 2] [--repeat 3]
        [--processes] [--compare-processes] [--skip-blocks]
"""

from __future__ import annotations

import argparse
import math
import os
import time

import numpy as np

from gyroval.fem.frc import FemMapInFrequency, N_DOMINANT, fem_fold, rom_fold_starts
from gyroval.fem.orbit import EXTREMA_TOL, rom_orbits_at, rom_state_of
from gyroval.fem.parallel import PeriodPool
from gyroval.fem.period_map import FemPeriodMap
from gyroval.rom.continuation.newton_krylov import newton_krylov_orbit
from gyroval.rom.continuation.newton_picard import MapOrbitProblem
from gyroval.rom.model import GyroscopeROM
from gyroval.rom.params import DeviceParams

F = 34681.439


def _load() -> str:
    return "load average " + ", ".join(f"{v:.1f}" for v in os.getloadavg())


def _best(fn, repeat: int):
    best, out = math.inf, None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return out, best


def linearise(p: DeviceParams, n: int, pool: PeriodPool, repeat: int) -> None:
    rom = GyroscopeROM(p)
    m = FemPeriodMap(*p.replace(v_ac_v=1.0).parts, F, n_elements=n)
    z0 = m.vector_from_state(rom_state_of(rom, rom_orbits_at(rom, F, 1.0)["rom-lower"]))
    orb = newton_krylov_orbit(m, z0, tol=1e-8, max_periods=60, extrema_tol=EXTREMA_TOL, multipliers=False)
    scale = float(np.max(np.abs(orb.state)))
    y = np.concatenate([orb.state / scale, [1.0]])
    V0 = np.linalg.qr(np.random.default_rng(0).standard_normal((len(z0), N_DOMINANT)))[0]
    t0 = time.perf_counter()
    one = m(orb.state)
    t_period = time.perf_counter() - t0
    pool.warm_up(m.spec(), orb.state)

    def lin(runner):
        pb = MapOrbitProblem(FemMapInFrequency(*p.replace(v_ac_v=1.0).parts, F, n, 600, scale, runner=runner),
                             V0, central=True, fd_step=1e-4, lam_step=1e-8)
        return pb.linearise(y), pb.evaluations

    (ls, ns), ws = _best(lambda: lin(None), repeat)
    (lp, npar), wp = _best(lambda: lin(pool), repeat)
    same = all(np.array_equal(getattr(ls, k), getattr(lp, k)) for k in ("S", "Jp", "MQJp", "V_next"))
    print(f"linearisation (p = {N_DOMINANT}, central, {ns} periods; one period {t_period:.3f} s, in-map "
          f"{one.wall_s:.3f} s): serial {ws:.2f} s, pool of {pool.workers} {wp:.2f} s: ratio {ws / wp:.2f} "
          f"(ideal {ns / (1 + math.ceil((ns - 3) / pool.workers) + math.ceil(2 / pool.workers)):.2f}); "
          f"bit-identical: {same}; {_load()}")


class _Log:
    """Wraps FemMapInFrequency: logs the batch size of every call."""

    def __init__(self, pmap: FemMapInFrequency, sizes: list):
        self.pmap, self.sizes = pmap, sizes

    def __call__(self, x, lam):
        self.sizes.append(1)
        return self.pmap(x, lam)

    def map_many(self, items):
        self.sizes.append(len(items))
        return self.pmap.map_many(items)


def fold(p: DeviceParams, n: int, pool: PeriodPool) -> None:
    import gyroval.fem.frc as frc

    rom = GyroscopeROM(p)
    st = max(rom_fold_starts(rom, 1.0), key=lambda s: s["rom_fold_hz"])   # the upper fold
    start = rom_state_of(rom, st["x_rom"])
    sizes: list = []
    orig = frc.FemMapInFrequency

    def logged(*a, **k):
        return _Log(orig(*a, **k), sizes)

    runs = {}
    for name, runner in (("serial", None), (f"pool of {pool.workers}", pool)):
        sizes.clear()
        frc.FemMapInFrequency = logged
        try:
            t0 = time.perf_counter()
            out = fem_fold(*p.replace(v_ac_v=1.0).parts, st["rom_start_hz"], start, int(st["band_side"]),
                           n_elements=n, runner=runner)
            wall = time.perf_counter() - t0
        finally:
            frc.FemMapInFrequency = orig
        runs[name] = (out, wall, list(sizes))
        print(f"fold ({name}): {out['outcome']} at {out['freq_hz']:.5f} Hz, {out['periods']} periods, "
              f"{wall:.1f} s; {_load()}")
    (o1, w1, s1), (o2, w2, _) = runs.values()
    print(f"  ratio serial / pool: {w1 / w2:.2f}; the same fold: {o1['freq_hz'] == o2['freq_hz']}")
    cont = sum(s1)
    start_periods = o1["periods"] - cont
    t = w1 / o1["periods"]
    hist = {k: s1.count(k) for k in sorted(set(s1))}
    print(f"  continuation map calls by batch size {hist} ({cont} periods; + {start_periods} sequential for the "
          f"start orbit); {t:.3f} s per period serial")
    for w in (1, 2, 4, 8, 16):
        rounds = start_periods + sum(math.ceil(s / w) for s in s1)
        print(f"  model, {w:2d} workers: {rounds} sequential rounds, {rounds * t:.1f} s "
              f"(speed-up {o1['periods'] / rounds:.2f}, task overhead not included)")


def _cpu(pool: PeriodPool) -> float:
    """CPU seconds (user + sys) of this process and the pool's worker processes so far."""
    tick = os.sysconf("SC_CLK_TCK")
    total = time.process_time()
    for pid in (pool.pids if pool is not None else ()):
        try:
            with open(f"/proc/{pid}/stat") as fh:
                fields = fh.read().rsplit(")", 1)[1].split()
            total += (int(fields[11]) + int(fields[12])) / tick
        except OSError:
            pass
    return total


class _PeriodClock:
    """Sums the wall time of this process's one-period integrations (FemPeriodMap.__call__)."""

    def __enter__(self):
        self.total, self.count, self._orig = 0.0, 0, FemPeriodMap.__call__
        clock = self

        def timed(m, z):
            t0 = time.perf_counter()
            try:
                return clock._orig(m, z)
            finally:
                clock.total += time.perf_counter() - t0
                clock.count += 1

        FemPeriodMap.__call__ = timed
        return self

    def __exit__(self, *exc):
        FemPeriodMap.__call__ = self._orig


def _pair_walls(fn) -> tuple[float, float]:
    """Walls (s) of fn() run in this process and in a forked child at the same time (a barrier
    starts both): what two independent serial solves cost each other on this machine's cores."""
    import multiprocessing as mp

    ctx = mp.get_context("fork")
    bar, q = ctx.Barrier(2), ctx.Queue()

    def child():
        bar.wait()
        t0 = time.perf_counter()
        fn()
        q.put(time.perf_counter() - t0)

    proc = ctx.Process(target=child)
    proc.start()
    bar.wait()
    t0 = time.perf_counter()
    fn()
    mine = time.perf_counter() - t0
    other = q.get()
    proc.join()
    return mine, other


def orbit(p: DeviceParams, n: int, pool: PeriodPool, repeat: int, others: tuple = (), skip_blocks: bool = False) -> None:
    from gyroval.fem.orbit import periodic_orbit
    from gyroval.rom.orbit import RomOrbitFinder, start_state

    device, op = p.replace(v_ac_v=1.0).parts
    finder = RomOrbitFinder(GyroscopeROM(p))
    for f, start in ((34669.114, "rom-unstable"), (34681.439, "rom-lower")):
        runners = [("serial", None), (f"pool of {pool.workers}" + (" (inline)" if pool.inline else ""), pool)]
        runners += [(f"pool of {q.workers} ({'inline' if q.inline else f'{q.workers} processes'})", q) for q in others]
        for _, q in runners[1:]:
            periodic_orbit(device, op, f, n, start, rom_orbits=finder, runner=q)   # warm: imports, builds
        c0, t0 = time.process_time(), time.perf_counter()
        initial = rom_state_of(finder.rom, start_state(finder, f, 1.0, start))
        rom_wall, rom_cpu = time.perf_counter() - t0, time.process_time() - c0
        best, whole, pair = {}, {}, math.inf
        for _ in range(repeat):   # alternating, so all see the same load
            pair = min(pair, max(_pair_walls(lambda: periodic_orbit(device, op, f, n, start, initial=initial))))
            for name, runner in runners:
                with _PeriodClock() as clock:
                    c0, t0 = _cpu(runner), time.perf_counter()
                    o = periodic_orbit(device, op, f, n, start, initial=initial, runner=runner)
                    wall, cpu = time.perf_counter() - t0, _cpu(runner) - c0
                if name not in best or wall < best[name][1]:
                    best[name] = (o, wall, cpu, clock.total, clock.count)
                t0 = time.perf_counter()   # the whole call, the ROM start included
                periodic_orbit(device, op, f, n, start, rom_orbits=finder, runner=runner)
                whole[name] = min(whole.get(name, math.inf), time.perf_counter() - t0)
        (o1, w1, c1, s1, k1), (o2, w2, c2, _, _) = list(best.values())[:2]
        print(f"{f:.3f} Hz {start}: the ROM start (one shooting solve of the ROM orbit at {f:.3f} Hz) "
              f"{rom_wall:.2f} s wall, {rom_cpu:.2f} s CPU, serial in every run; the FEM orbit from it:")
        for name, (o, w, c, _, _) in best.items():
            print(f"  {name}: {o.outcome}, residual {o.residual:.2e}, {o.periods_integrated} "
                  f"periods ({o.newton_periods} Newton + {o.multiplier_periods} multipliers + {o.other_periods} "
                  f"other) in {o.period_rounds} rounds; wall {w:.2f} s, CPU {c:.2f} s; |mu| "
                  + ", ".join(f"{abs(m):.6f}" for m in o.multipliers[:4]) + f" (converged {o.multipliers_converged})")
        dq = max(abs(o1.q_max - o2.q_max), abs(o1.q_min - o2.q_min), abs(o1.p_max - o2.p_max))
        dmu = float(np.max(np.abs(np.abs(o1.multipliers[:4]) - np.abs(o2.multipliers[:4]))))
        t, fixed = s1 / k1, w1 - s1
        over = (w2 - fixed - o2.period_rounds * t) / o2.period_rounds
        ideal = w1 / (fixed + o2.period_rounds * t)
        (_, ws), (_, wp) = list(whole.items())[:2]
        print(f"  wall ratio serial / pool: {w1 / w2:.2f} (rounds {o1.period_rounds} / {o2.period_rounds} = "
              f"{o1.period_rounds / o2.period_rounds:.2f}; {ideal:.2f} with the serial run's {fixed:.2f} s outside "
              f"its periods and no pool overhead); with the ROM start: {ws:.2f} / {wp:.2f} s = {ws / wp:.2f}; "
              f"CPU ratio {c2 / c1:.2f}; extrema differ by {dq:.1e} g, leading |mu| by {dmu:.1e}; one serial period "
              f"{t:.3f} s, the pool's rounds {over * 1e3:+.1f} ms each beyond one; {_load()}")
        c = pair / w1
        print(f"  two serial orbits at once (two processes, the same solve): {pair:.2f} s against {w1:.2f} s alone, "
              f"so two busy cores run a period {c:.2f}x as long as one; the pool's ceiling at its rounds is then "
              f"{o1.period_rounds / o2.period_rounds / c:.2f}")
        for name, (o3, w3, c3, _, _) in list(best.items())[2:]:
            print(f"  {name}: wall ratio serial / it {w1 / w3:.2f} (rounds {o3.period_rounds}), CPU ratio {c3 / c1:.2f}, "
                  f"rounds {(w3 - fixed - o3.period_rounds * t) / o3.period_rounds * 1e3:+.1f} ms each beyond one; "
                  f"with the ROM start {ws / whole[name]:.2f}")
        if skip_blocks:
            continue
        m = FemPeriodMap(device, op, f, n_elements=n)
        z0 = m.vector_from_state(rom_state_of(finder.rom, rom_orbits_at(finder.rom, f, 1.0)[start]))
        for w in (4, 8, 16):
            r = newton_krylov_orbit(m, z0, tol=1e-8, max_periods=20 * w, extrema_tol=EXTREMA_TOL, n_multipliers=6,
                                    block_size=w)
            print(f"  block size {w:2d} (serial map): {r.outcome}, residual {r.residual:.1e}, {r.periods_integrated} "
                  f"periods ({r.newton_periods} Newton), {r.period_rounds} rounds: on {w} workers "
                  f"~{fixed + r.period_rounds * (t + max(over, 0.0)):.1f} s against {w1:.1f} s serial "
                  f"(speed-up {w1 / (fixed + r.period_rounds * (t + max(over, 0.0))):.2f})")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("what", nargs="?", default="linearise", choices=("linearise", "orbit", "fold", "all"))
    ap.add_argument("--elements", type=int, default=8)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--processes", action="store_true",
                    help="all periods on --workers processes, the caller waiting (PeriodPool(inline=False); "
                         "default: the caller integrates its share of each round)")
    ap.add_argument("--compare-processes", action="store_true",
                    help="orbit: also time the other pool kind (inline against --workers processes)")
    ap.add_argument("--skip-blocks", action="store_true", help="orbit: skip the block-size 4/8/16 runs")
    a = ap.parse_args()
    p = DeviceParams()
    print(f"{a.elements} elements, 600 steps per period, v_ac = 1 V; {os.cpu_count()} cores, {_load()}")
    with PeriodPool(a.workers, inline=not a.processes) as pool:
        if a.what in ("linearise", "all"):
            linearise(p, a.elements, pool, a.repeat)
        if a.what in ("orbit", "all"):
            if a.compare_processes:
                with PeriodPool(a.workers, inline=a.processes) as classic:
                    orbit(p, a.elements, pool, a.repeat, (classic,), a.skip_blocks)
            else:
                orbit(p, a.elements, pool, a.repeat, skip_blocks=a.skip_blocks)
        if a.what in ("fold", "all"):
            fold(p, a.elements, pool)


if __name__ == "__main__":
    main()
