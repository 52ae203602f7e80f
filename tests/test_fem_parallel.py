"""Parallel periods (fem.parallel.PeriodPool behind rom.continuation.batch): the pool's values are
the serial ones bit for bit (a period depends only on its start vector and the map's inputs), for
single periods, a Newton-Picard linearisation (its p products and dP/dlam in one batch) and the
central-difference multipliers; batches of mixed maps and of more tasks than workers, in order; a
task's exception and an interrupted batch leave the pool usable. 2 elements, 300 steps per
period; 2 worker processes, or the caller and 1 (inline)."""

import numpy as np
import pytest

from gyroval.fem.frc import FemMapInFrequency
from gyroval.fem.orbit import rom_orbits_at, rom_state_of
from gyroval.fem.parallel import PeriodPool, serial_values
from gyroval.fem.period_map import FemPeriodMap
from gyroval.rom.continuation.newton_krylov import floquet_multipliers_arnoldi
from gyroval.rom.continuation.newton_picard import MapOrbitProblem
from gyroval.rom.model import GyroscopeROM
from gyroval.rom.params import DeviceParams

F = 34681.439


@pytest.fixture(scope="module")
def pool():
    with PeriodPool(2, inline=False) as p:
        yield p


@pytest.fixture(scope="module")
def start():
    p = DeviceParams()
    rom = GyroscopeROM(p)
    m = FemPeriodMap(*p.replace(v_ac_v=1.0).parts, F, n_elements=2, steps_per_period=300)
    return p, m.vector_from_state(rom_state_of(rom, rom_orbits_at(rom, F, 1.0)["rom-lower"]))


def test_pool_periods_equal_serial_ones(pool, start):
    p, z0 = start
    rng = np.random.default_rng(1)
    zs = [z0 + 1e-4 * np.linalg.norm(z0) * rng.standard_normal(len(z0)) / np.sqrt(len(z0)) for _ in range(4)]
    serial = FemPeriodMap(*p.replace(v_ac_v=1.0).parts, F, n_elements=2, steps_per_period=300)
    par = FemPeriodMap(*p.replace(v_ac_v=1.0).parts, F, n_elements=2, steps_per_period=300, runner=pool)
    a, b = [serial(z) for z in zs], par.map_many([(z,) for z in zs])
    assert par.evaluations == 4
    for u, v in zip(a, b):
        assert u.outcome == v.outcome == "ok"
        assert np.array_equal(u.state, v.state) and np.array_equal(u.extrema, v.extrema)
        assert u.fem_state == v.fem_state


def test_inline_pool_periods_equal_serial_ones(start):
    """PeriodPool(inline=True): the caller integrates the first period of each batch on its own
    map, 1 worker process the rest; the values equal the serial ones bit for bit, in order, and
    the map counts each period once."""
    p, z0 = start
    rng = np.random.default_rng(3)
    zs = [z0 + 1e-4 * np.linalg.norm(z0) * rng.standard_normal(len(z0)) / np.sqrt(len(z0)) for _ in range(3)]
    serial = FemPeriodMap(*p.replace(v_ac_v=1.0).parts, F, n_elements=2, steps_per_period=300)
    with PeriodPool(2, inline=True) as inline:
        par = FemPeriodMap(*p.replace(v_ac_v=1.0).parts, F, n_elements=2, steps_per_period=300, runner=inline)
        b = par.map_many([(z,) for z in zs])
    assert par.evaluations == 3 and par.batch_width == 2
    for u, v in zip([serial(z) for z in zs], b):
        assert u.outcome == v.outcome == "ok"
        assert np.array_equal(u.state, v.state) and np.array_equal(u.extrema, v.extrema)


def test_newton_picard_linearisation_and_multipliers_equal_serial(pool, start):
    p, z0 = start
    scale = float(np.max(np.abs(z0)))
    V0 = np.linalg.qr(np.random.default_rng(2).standard_normal((len(z0), 4)))[0]
    lins = []
    for runner in (None, pool):
        pmap = FemMapInFrequency(*p.replace(v_ac_v=1.0).parts, F, 2, 300, scale, runner=runner)
        pb = MapOrbitProblem(pmap, V0, central=True, fd_step=1e-4, lam_step=1e-8)
        lins.append((pb.linearise(np.concatenate([z0 / scale, [1.0]])), pb.evaluations))
    (s, ns), (q, nq) = lins
    assert ns == nq == 2 * 4 + 4    # P, 2 p central products and dP/dlam, M Q Jp (2)
    for name in ("F", "S", "Jp", "MQJp", "V_next", "QMV"):
        assert np.array_equal(getattr(s, name), getattr(q, name)), name
    mus = [floquet_multipliers_arnoldi(FemPeriodMap(*p.replace(v_ac_v=1.0).parts, F, n_elements=2, steps_per_period=300,
                                                    runner=runner), z0, n_arnoldi=4, n_multipliers=2)
           for runner in (None, pool)]
    assert np.array_equal(mus[0][0], mus[1][0]) and mus[0][1] == mus[1][1] == 2 * 4 + 1


def test_block_gmres_orbit_on_the_pool_is_the_serial_orbit(pool, start):
    """One FEM orbit (2 elements, 300 steps, 1 V, next to the upper fold) by block GMRES on the
    pool (2 products per round, ``block_size=None``: the map's 2 workers) is the same run bit for
    bit as block size 2 on the serial map (the pool's periods are the serial ones), and the same
    orbit as the serial GMRES one to the solver's resolution: both converge to residual <= 1e-8,
    the extrema agree to 1e-6 g (1e-8 amplified by 1 / |1 - mu| ~ 300 at the fold, on values
    ~0.1 g) and the leading |multiplier| to 3e-5 (each within MULTIPLIER_CHECK_TOL of its central
    check); the pool's run takes fewer rounds than the serial run's periods."""
    from gyroval.fem.orbit import EXTREMA_TOL
    from gyroval.rom.continuation.newton_krylov import newton_krylov_orbit

    p, z0 = start

    def run(runner, block_size):
        fmap = FemPeriodMap(*p.replace(v_ac_v=1.0).parts, F, n_elements=2, steps_per_period=300, runner=runner)
        return newton_krylov_orbit(fmap, z0, tol=1e-8, max_periods=60, extrema_tol=EXTREMA_TOL,
                                   block_size=block_size)

    serial, block, par = run(None, 1), run(None, 2), run(pool, None)
    assert serial.outcome == block.outcome == par.outcome == "converged"
    assert np.array_equal(block.state, par.state) and np.array_equal(block.multipliers, par.multipliers)
    assert block.period_rounds == par.period_rounds and block.periods_integrated == par.periods_integrated
    assert max(serial.residual, par.residual) <= 1e-8
    assert np.max(np.abs(serial.extrema[:4] - par.extrema[:4])) < 1e-6
    assert len(par.multipliers) >= 4 and abs(abs(serial.multipliers[0]) - abs(par.multipliers[0])) < 3e-5
    assert serial.period_rounds == serial.periods_integrated
    assert par.period_rounds < serial.periods_integrated


def _tasks(p, z0, n, seed):
    """n tasks alternating between the maps at F and F + 5 Hz, from perturbed starts."""
    rng = np.random.default_rng(seed)
    specs = [FemPeriodMap(*p.replace(v_ac_v=1.0).parts, f, n_elements=2, steps_per_period=300).spec()
             for f in (F, F + 5.0)]
    return [(specs[k % 2], z0 + 1e-4 * np.linalg.norm(z0) * rng.standard_normal(len(z0)) / np.sqrt(len(z0)))
            for k in range(n)]


def _same(a, b):
    return len(a) == len(b) and all(u.outcome == v.outcome == "ok" and np.array_equal(u.state, v.state)
                                    and np.array_equal(u.extrema, v.extrema) for u, v in zip(a, b))


def test_batches_of_mixed_maps_and_more_tasks_than_workers_keep_their_order(pool, start):
    """5 and 7 tasks of two maps (two frequencies) on 2 processes and on the inline pool (the
    caller and 1 process, its share taken in turn): each value is the serial one of its own
    task, in order."""
    p, z0 = start
    tasks = _tasks(p, z0, 7, 4)
    ref = serial_values(tasks)
    assert not np.array_equal(ref[0].state, ref[1].state)
    assert _same(pool.run(tasks[:5]), ref[:5])
    with PeriodPool(2, inline=True) as inline:
        assert len(inline.pids) == 1
        assert _same(inline.run(tasks), ref)


def test_a_failed_task_or_an_interrupted_batch_leaves_the_pool_usable(start):
    """A worker's task that raises raises the serial call's exception type in the caller; a
    batch interrupted in the caller's own period (its answers from the worker still in the pipe)
    is discarded by the next batch, whose values are the serial ones; close() ends the workers."""
    p, z0 = start
    tasks = _tasks(p, z0, 4, 5)
    ref = serial_values(tasks)
    with PeriodPool(2, inline=True) as inline:
        procs = list(inline._procs)
        with pytest.raises(ValueError, match="period-map vector"):
            inline.run([tasks[0], (tasks[1][0], z0[:-1])])      # the worker's task: a wrong length

        def broken(z):
            raise KeyboardInterrupt

        with pytest.raises(KeyboardInterrupt):
            inline.run([tasks[0], tasks[1]], local=broken)      # the worker's answer left unread
        assert _same(inline.run(tasks), ref)
    assert not any(proc.is_alive() for proc in procs)


def test_an_external_executor_runs_every_task(start):
    """PeriodPool(executor=...) (e.g. a Dask client's executor; here a thread pool) runs every
    task of a batch on the executor, none inline and no process of its own, with the serial
    values in order; close() leaves the executor running. (One thread: the maps of a process
    are not shared between threads.)"""
    from concurrent.futures import ThreadPoolExecutor

    p, z0 = start
    tasks = _tasks(p, z0, 3, 6)
    with ThreadPoolExecutor(1) as ex:
        with PeriodPool(2, executor=ex) as ext:
            assert not ext.inline and ext.pids == ()
            assert _same(ext.run(tasks), serial_values(tasks))
        assert ex.submit(len, "ab").result() == 2
