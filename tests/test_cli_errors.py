"""The CLI reports instead of crashing : one test per class.

Exit codes: 0 result (pull-in included), 1 numerical failure, 2 usage error, 130 interrupted;
a usage error or a numerical failure is one line on stderr, a bug keeps its traceback; inputs
and output paths are checked before any computation; stdout holds only the result.
"""

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from gyroval.validation.cli import main


def run(*args, timeout=120):
    return subprocess.run([sys.executable, "-m", "gyroval.validation.cli", *args], capture_output=True, text=True,
                          timeout=timeout)


def one_line(stderr: str) -> bool:
    return "Traceback" not in stderr and len(stderr.strip().splitlines()) == 1


# --- exit codes ------------------------------------------------------------------------------
def test_numerical_failure_is_exit_1_one_line(monkeypatch, capsys):
    # a singular linear solve inside the ROM: a numerical failure, not a usage error. The modules
    # that bind linear_frequencies by name are imported first: imported during the patch they
    # would keep the singular stand-in for the rest of the session
    import gyroval.rom.frc  # noqa: F401
    import gyroval.rom.frequencies as freq
    import gyroval.rom.rate  # noqa: F401
    import gyroval.rom.tune  # noqa: F401

    def singular(*a, **k):
        np.linalg.solve(np.zeros((2, 2)), np.ones(2))

    monkeypatch.setattr(freq, "linear_frequencies", singular)
    assert main(["modes"]) == 1
    err = capsys.readouterr().err
    assert one_line(err) and "numerical failure in" in err and "LinAlgError: Singular matrix" in err


def test_integrator_failure_is_exit_1_with_the_result_on_stdout(monkeypatch, capsys):
    # solve_ivp fails (step size collapses): the result (outcome "failed") is still printed,
    # the exit code says it is a failure. (This ran v_ac = 30 V at resonance, which failed only
    # because the linear start lay beyond the gap, 6.2 g; that start is now replaced by rest and
    # the run pulls in: tests/test_outcomes.py. The failure is injected here instead.)
    import types

    import gyroval.rom.simulate as sim

    def failing(*a, **k):
        return types.SimpleNamespace(status=-1, message="Required step size is less than spacing between numbers.",
                                     y=np.full((4, 1), np.nan))

    monkeypatch.setattr(sim, "solve_ivp", failing)
    returncode = main(["simulate", "--freq-hz", "34700", "--json"])
    r = types.SimpleNamespace(returncode=returncode, **dict(zip(("stdout", "stderr"), capsys.readouterr())))
    assert r.returncode == 1
    assert json.loads(r.stdout)["outcome"] == "failed"
    assert "numerical failure" in r.stderr and "solve_ivp" in r.stderr and "Traceback" not in r.stderr


def test_vac_30_at_resonance_is_pullin_not_a_failure():
    # the former failure case: the linear start (6.2 g) is replaced by rest, the 30 V drive
    # pulls the CoM to the electrode within a few periods (a result, exit 0), and it is said
    r = run("simulate", "--freq-hz", "34700", "--vac", "30", "--json")
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    assert d["outcome"] == "pull-in" and d["start_replaced"] == "rest"
    assert "replaced by rest" in d["message"]


def test_pullin_is_a_result_exit_0():
    # V_DC = 45 V > the static pull-in 39.55 V: the transient pulls in, a result
    r = run("simulate", "--freq-hz", "34700", "--vdc", "45", "--max-periods", "10", "--json")
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["outcome"] == "pull-in"


def test_a_bug_keeps_its_traceback(monkeypatch):
    import gyroval.rom.frequencies as freq

    def bug(*a, **k):
        return {}["sense_hz"]

    monkeypatch.setattr(freq, "linear_frequencies", bug)
    with pytest.raises(KeyError):
        main(["modes"])


def test_ctrl_c_is_one_line_and_130():
    # a ROM transient (3.6 kHz from rest: steady after 130 periods, several seconds of solve_ivp),
    # interrupted 1 s after its progress line says the computation started (a fixed sleep raced
    # the imports under load). The child gets the default SIGINT disposition: a test run started
    # in the background of a shell without job control inherits SIGINT ignored, which Python keeps
    # (no KeyboardInterrupt at all: the transient runs to its end and exits 0)
    proc = subprocess.Popen([sys.executable, "-m", "gyroval.validation.cli", "simulate", "--freq-hz", "3600",
                             "--max-periods", "100000", "--start", "rest"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    first = proc.stderr.readline()
    assert first.startswith("gyroval simulate: ROM transient"), first
    time.sleep(1.0)
    assert proc.poll() is None, "finished before the interrupt"
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    err = first + err
    assert proc.returncode == 130
    assert "Traceback" not in err and err.strip().splitlines()[-1] == "gyroval simulate: interrupted"


# --- output paths and input files, before any computation -------------------------------------
@pytest.mark.parametrize("kind", ["empty", "file", "under_a_file"])
def test_bad_out_is_one_line(tmp_path, kind):
    f = tmp_path / "f"
    f.write_text("x")
    out = {"empty": "", "file": str(f), "under_a_file": str(f / "sub")}[kind]
    r = run("frc", "--vac", "0.1", "--out", out)
    assert r.returncode == 2 and one_line(r.stderr) and "--out" in r.stderr


def test_out_not_created_before_inputs_are_valid(tmp_path):
    out = tmp_path / "never"
    for args in (["frc", "--vac", "nan"], ["report", "--vac", "nan"], ["folds", "--vac-max", "-1"],
                 ["converge", "--elements", "2", "2"]):
        r = run(*args, "--out", str(out))
        assert r.returncode == 2 and one_line(r.stderr), r.stderr
        assert not out.exists(), args


def test_report_vac_nan_rejected_before_any_fem_work(tmp_path):
    t0 = time.perf_counter()
    r = run("report", "--vac", "nan", "--out", str(tmp_path / "r"))
    assert r.returncode == 2 and "--vac = nan" in r.stderr
    assert time.perf_counter() - t0 < 30  # the FEM modes alone take longer; measured ~2 s


def test_params_fifo_and_directory_are_one_line(tmp_path):
    fifo = tmp_path / "dev.toml"
    os.mkfifo(fifo)
    r = run("modes", "--params", str(fifo), timeout=30)  # read, it would block forever
    assert r.returncode == 2 and one_line(r.stderr) and "not a regular file" in r.stderr
    r = run("modes", "--params", str(tmp_path))
    assert r.returncode == 2 and one_line(r.stderr) and "a directory" in r.stderr


# --- physical ranges, naming the option -------------------------------------------------------
@pytest.mark.parametrize("args,fragment", [
    (["simulate", "--freq-hz", "1"], "--freq-hz = 1.0: out of range"),
    (["simulate", "--freq-hz", "1e-308"], "--freq-hz = 1e-308: out of range"),
    (["simulate", "--freq-hz", "30000", "--vac", "1e308"], "--vac = 1e+308: out of range"),
    (["static", "--vdc", "1e308"], "--vdc = 1e+308: out of range"),
    (["modes", "--omega", "1e9"], "--omega = 1000000000.0: out of range"),
    (["simulate", "--freq-hz", "34700", "--q", "1e-300"], "--q = 1e-300: out of range, allowed [0.5, inf)"),
    (["simulate", "--freq-hz", "30000", "--max-periods", "1"], "--max-periods = 1: out of range, allowed [10,"),
    (["simulate", "--freq-hz", "30000", "--model", "fem", "--max-periods", "0"], "--max-periods = 0: out of range"),
    (["frc", "--freq-min-hz", "40000", "--out", "x"], "--freq-min-hz = 40000.0: must be below --freq-max-hz"),
    (["converge", "--vdc", "5", "--out", "x"], "--vdc = 5.0: not used by converge"),
    (["converge", "--q", "5", "--out", "x"], "--q = 5.0: not used by converge"),
    (["converge", "--elements", "4", "4", "8", "--out", "x"], "two different meshes, each once"),
    (["folds", "--vac-max", "0.5", "--out", "x"], "--vac-max = 0.5: the FRC at v_ac = 0.5 V has no fold"),
])
def test_ranges_name_the_option(tmp_path, args, fragment):
    r = subprocess.run([sys.executable, "-m", "gyroval.validation.cli", *args], capture_output=True, text=True,
                       timeout=300, cwd=tmp_path)
    assert r.returncode == 2, r.stderr
    assert fragment in r.stderr and "Traceback" not in r.stderr
    assert r.stderr.strip().splitlines()[-1].startswith(f"gyroval {args[0]}: error: ")
    assert "Warning" not in r.stderr


@pytest.mark.parametrize("line,fragment", [
    ("gap_m = 1e-12", "gap_m = 1e-12 in"),
    ("beam_length_m = 1e-300", "beam_length_m = 1e-300 in"),
    ("eccentricity_m = 60e-6", "eccentricity_m = 6e-05: out of range, allowed [0, tip_length_m = 5e-05]"),
    ("beam_length_m = 1e300", "beam_length_m = 1e+300 in"),          # was an OverflowError traceback
    ("eccentricity_m = 0.0", "the electrode area is e*h"),           # was exit 0 with null pull-in
])
def test_toml_geometry_ranges(tmp_path, line, fragment):
    f = tmp_path / "dev.toml"
    f.write_text(f"[device]\n{line}\n")
    r = run("modes", "--params", str(f))
    assert r.returncode == 2 and one_line(r.stderr) and fragment in r.stderr


def test_extreme_valid_inputs_are_results_without_warnings():
    # the edges of the accepted ranges: 10 pull-in voltages, 10 x the first resonance. Both
    # pull in within the first period (a result); no RuntimeWarning reaches stderr
    for args in (["simulate", "--freq-hz", "351790", "--vac", "395"],
                 ["simulate", "--freq-hz", "3518", "--vdc", "-395", "--max-periods", "10"],
                 ["static", "--vdc", "395"]):
        r = run(*args, "--json")
        assert r.returncode == 0, r.stderr
        assert "Warning" not in r.stderr
        d = json.loads(r.stdout)
        assert d.get("outcome", "pull-in") == "pull-in" and d.get("has_equilibrium") in (None, False)


def test_folds_honours_vac(monkeypatch, tmp_path):
    # the (f, V_DC) fold map is computed at the given --vac (it was 1 V whatever --vac said);
    # the continuation itself is tests/test_cli.py::test_folds_map's, stopped here before it runs
    from gyroval.validation.cli import folds as commands_continuation

    class Stop(Exception):
        pass

    seen = {}

    def record(fold_map, what, rom, second, **kw):
        seen[second] = rom.params.v_ac_v  # the v_dc map's drive level: its ROM's v_ac
        if second == "v_dc":
            raise Stop

    monkeypatch.setattr(commands_continuation, "_fold_map", record)
    for vac, expected in ((None, 1.0), ("1.25", 1.25)):
        argv = ["folds", "--vac-max", "1.5", "--out", str(tmp_path / "f")] + (["--vac", vac] if vac else [])
        with pytest.raises(Stop):
            main(argv)
        assert seen["v_dc"] == expected


def test_a_runtime_error_outside_the_models_is_a_bug(monkeypatch):
    # the models' solvers raise NumericalFailure for "did not converge" (exit 1); a plain
    # RuntimeError is a bug and keeps its traceback
    from gyroval.validation.cli import inputs as cli_checks

    def bug(*a, **k):
        raise RuntimeError("dictionary changed size during iteration")

    monkeypatch.setattr(cli_checks, "need_equilibrium", bug)
    with pytest.raises(RuntimeError):
        main(["modes"])


def test_a_model_solver_failure_is_exit_1(monkeypatch, capsys):
    # rom.modes raises NumericalFailure when its frequency equation has no root: exit 1 (the
    # type says so; a plain RuntimeError is a bug, test_a_runtime_error_outside_the_models_is_a_bug)
    import gyroval.rom.modes as modes
    from gyroval.rom.errors import NumericalFailure

    def no_root(*a, **k):
        raise NumericalFailure("frequency equation: roots not found below lam = 1000")

    no_root.__code__ = no_root.__code__.replace(co_filename=modes.__file__)  # raised "in" rom/modes.py
    monkeypatch.setattr(modes.PlaneBeam, "eigenvalues", no_root)
    assert main(["modes", "--omega", "0"]) == 1
    err = capsys.readouterr().err
    assert one_line(err) and "numerical failure in modes.no_root" in err and "roots not found" in err
