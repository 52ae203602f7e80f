"""The audit of bad inputs and faults, as a table: every case ends in its outcome class —
a result (exit 0), a one-line usage error (exit 2), a numerical failure or a failed write
(exit 1, one line) or an interrupt (exit 130, one line) — never a traceback, never a hang.

Each case runs `gyroval` in a subprocess with a timeout (a hang fails the test), four at a time. Write faults:
a full disk is the kernel's file-size limit (RLIMIT_FSIZE with SIGXFSZ ignored: writes fail with
EFBIG, as on a full disk with ENOSPC), and ENOSPC, EACCES and EROFS are injected in process at
the one write every output goes through (validation.files.atomic_write_bytes: a root user
writes into read-only directories, and mounting a small tmpfs needs root privileges CI lacks).
"""

from __future__ import annotations

import copy
import errno
import http.server
import json
import os
import resource
import signal
import socket
import subprocess
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from gyroval.validation.cli import main

REPO = Path(__file__).resolve().parents[1]
BASELINES = REPO / "validation" / "baselines"
QUICK = json.loads((BASELINES / "quick.json").read_text())
ENVELOPE = json.loads((BASELINES / "envelope_small.json").read_text())
LONG = "a" * 300   # a path component longer than NAME_MAX (255 bytes)

RESULT, USAGE, FAILURE, INTERRUPTED = 0, 2, 1, 130
REGRESSED = "regressed"   # exit 1, the verdict on stdout (gyroval regress)


def _gyroval(argv: list[str], cwd: Path, timeout: float = 90, preexec=None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "gyroval.validation.cli", *argv], cwd=cwd, capture_output=True,
                          text=True, timeout=timeout, preexec_fn=preexec, env={**os.environ, "MPLBACKEND": "Agg"})


def _assert_class(r: subprocess.CompletedProcess, code: int, says: str = "") -> None:
    err = r.stderr.strip().splitlines()
    assert r.returncode is not None, f"hung: {r.args}"
    assert "Traceback" not in r.stderr, r.stderr[-2000:]
    if code == REGRESSED:
        assert r.returncode == FAILURE and err == [] and says in r.stdout, (r.returncode, r.stdout, r.stderr)
        return
    assert r.returncode == code, (r.returncode, r.stderr[-1000:])
    if code != RESULT:
        assert len(err) >= 1 and err[-1].startswith("gyroval "), err
        line = err[-1]
        assert says in line, line
        # the one line: usage errors and failures print nothing else but progress notes
        assert all(e.endswith("...") or e == line for e in err), err


def _write(tmp: Path, name: str, doc) -> str:
    p = tmp / name
    p.write_text(doc if isinstance(doc, str) else json.dumps(doc))
    return str(p)


def _metric_key(doc: dict) -> str:
    return next(k for k, m in doc["metrics"].items() if "tolerance" in m)


def _broken_envelope(how: str) -> dict:
    d = copy.deepcopy(ENVELOPE)
    k = _metric_key(d)
    if how == "kind":
        del d["metrics"][k]["kind"]
    elif how == "value":
        del d["metrics"][k]["value"]
    elif how == "number":
        d["metrics"][k] = 1.0
    elif how == "tolerance":
        d["metrics"][k]["tolerance"] = "5%"
    return d


def _fifo(tmp: Path) -> str:
    p = tmp / "fifo"
    if not p.exists():
        os.mkfifo(p)
    return str(p)


def _value_only(doc: dict) -> dict:
    d = copy.deepcopy(doc)
    d["metrics"] = {k: m for k, m in d["metrics"].items() if m["kind"] == "value"}
    return d


def _no_tolerances(doc: dict) -> dict:
    d = copy.deepcopy(doc)
    for m in d["metrics"].values():
        m.pop("tolerance", None)
    return d


# (argv builder from the case's tmp dir, outcome class, what the last stderr line says)
CASES = {
    # --- regress refuses to pass blind
    "regress: empty metrics table": (lambda t: ["regress", "--baseline", _write(t, "b.json", {**QUICK, "metrics": {}})],
                                     USAGE, "metrics: the table is empty"),
    "regress: baseline without tolerances": (
        lambda t: ["regress", "--baseline", _write(t, "b.json", _no_tolerances(QUICK)),
                   "--metrics", str(BASELINES / "quick.json")], USAGE, "without a tolerance"),
    "regress: nothing checked": (lambda t: ["regress", "--baseline", _write(t, "b.json", _value_only(QUICK)),
                                            "--metrics", str(BASELINES / "quick.json")], REGRESSED,
                                 "FAILED: no metric was checked"),
    "regress: --vdc it would ignore": (lambda t: ["regress", "--baseline", str(BASELINES / "quick.json"),
                                                  "--vdc", "20"], USAGE, "--vdc = 20.0"),
    **{f"regress: envelope metric without {how}": (
        lambda t, how=how: ["regress", "--baseline", _write(t, "b.json", _broken_envelope(how)),
                            "--metrics", str(BASELINES / "envelope_small.json")], USAGE, _metric_key(ENVELOPE))
       for how in ("kind", "value")},
    "regress: envelope metric a number": (
        lambda t: ["regress", "--baseline", _write(t, "b.json", _broken_envelope("number")),
                   "--metrics", str(BASELINES / "envelope_small.json")], USAGE, "expected object, got a number"),
    "regress: envelope tolerance a string": (
        lambda t: ["regress", "--baseline", _write(t, "b.json", _broken_envelope("tolerance")),
                   "--metrics", str(BASELINES / "envelope_small.json")], USAGE, "tolerance: expected object"),
    "regress: against itself": (lambda t: ["regress", "--baseline", str(BASELINES / "quick.json"), "--metrics",
                                           str(BASELINES / "quick.json")], RESULT, ""),
    # --- FIFOs and devices as inputs
    "regress --baseline FIFO": (lambda t: ["regress", "--baseline", _fifo(t)], USAGE, "not a regular file"),
    "regress --metrics FIFO": (lambda t: ["regress", "--baseline", str(BASELINES / "quick.json"), "--metrics",
                                          _fifo(t)], USAGE, "not a regular file"),
    "regress --baseline /dev/zero": (lambda t: ["regress", "--baseline", "/dev/zero"], USAGE, "not a regular file"),
    "frc --params FIFO": (lambda t: ["frc", "--params", _fifo(t), "--out", str(t / "o")], USAGE, "not a regular file"),
    "report --envelope DIR holding a FIFO": (
        lambda t: (os.mkfifo(t / "envelope.json"), ["report", "--quick", "--envelope", str(t), "--out",
                                                     str(t / "o")])[1], USAGE, "not a regular file"),
    # --- schedulers that are not there
    "report --scheduler ''": (lambda t: ["report", "--quick", "--scheduler", "", "--out", str(t / "o")], USAGE,
                              "--scheduler ''"),
    "envelope --scheduler ''": (lambda t: ["envelope", "--scheduler", "", "--out", str(t / "o")], USAGE,
                                "--scheduler ''"),
    # --- names that would collide
    "frc --vac 0.1 --vac 0.1000001": (lambda t: ["frc", "--vac", "0.1", "--vac", "0.1000001", "--out", str(t / "o")],
                                      USAGE, "share the name"),
    "report --vac 0.1 --vac 0.1000001": (lambda t: ["report", "--vac", "0.1", "--vac", "0.1000001", "--out",
                                                    str(t / "o")], USAGE, "share the name"),
    "envelope --vdc 10 10.000001": (lambda t: ["envelope", "--vdc", "10", "10.000001", "--out", str(t / "o")], USAGE,
                                    "share the name"),
    # --- output paths the file system refuses (checked before any computation)
    **{f"{cmd[0]} --out too long": (lambda t, cmd=cmd: [*cmd, "--out", str(t / LONG / "x")], USAGE, "allowed at most")
       for cmd in (["frc"], ["folds"], ["report", "--quick"], ["rate"], ["tune"], ["converge"], ["envelope"],
                   ["modes-study", "--no-fem"])},
    "regress --create --baseline too long": (
        lambda t: ["regress", "--create", "--metrics", str(BASELINES / "quick.json"), "--baseline",
                   str(t / LONG)], USAGE, "allowed at most"),
    # --- ranges and devices
    "envelope --q 0.4": (lambda t: ["envelope", "--q", "0.4", "--out", str(t / "o")], USAGE, "--q"),
    "simulate --omega 1e308": (lambda t: ["simulate", "--omega", "1e308", "--freq-hz", "34000"], USAGE,
                               "--omega = 1e+308"),
    "rate --omega-max 1e9": (lambda t: ["rate", "--omega-max", "1e9", "--out", str(t / "o")], USAGE, "--omega-max"),
    "TOML beam_length_m = 1e300": (lambda t: ["modes", "--params", _write(t, "d.toml", "[device]\nbeam_length_m = "
                                                                                       "1e300\n")], USAGE,
                                   "beam_length_m"),
    "TOML eccentricity_m = 0": (lambda t: ["modes", "--params", _write(t, "d.toml", "[device]\neccentricity_m = 0\n")],
                                USAGE, "eccentricity_m"),
    # --- solver failures
    "orbit failed at the start": (lambda t: ["orbit", "--vac", "100", "--start", "rest", "--freq-hz", "34000"],
                                  FAILURE, "failed: map failed at the start"),
}


@pytest.fixture(scope="module")
def ran(tmp_path_factory) -> dict[str, subprocess.CompletedProcess]:
    """Every case of CASES run once, four at a time (each waits mostly on its imports)."""
    tmps = {name: tmp_path_factory.mktemp("case") for name in CASES}   # mktemp is not thread-safe

    def one(name: str) -> subprocess.CompletedProcess:
        tmp = tmps[name]
        argv = CASES[name][0](tmp)
        try:
            return _gyroval(argv, tmp)
        except subprocess.TimeoutExpired:
            return subprocess.CompletedProcess(argv, None, "", "(hung: killed after the timeout)")

    with ThreadPoolExecutor(max_workers=4) as pool:
        return dict(zip(CASES, pool.map(one, CASES)))


@pytest.mark.parametrize("name", list(CASES))
def test_case_ends_in_its_outcome_class(ran, name):
    _, code, says = CASES[name]
    _assert_class(ran[name], code, says)


def _no_half_written(out: Path) -> None:
    left = [p.name for p in out.rglob("*") if p.is_file()] if out.exists() else []
    assert not [n for n in left if n.endswith(".tmp")], left


@pytest.mark.parametrize("argv", [["modes-study", "--no-fem"], ["frc"]])
def test_full_disk_is_one_line_exit_1_and_nothing_half_written(tmp_path, argv):
    """The file-size limit (2000 bytes) refuses the first large write; nothing partial is left."""
    limit = 2000

    def small_disk():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    out = tmp_path / "o"
    r = _gyroval([*argv, "--out", str(out)], tmp_path, preexec=small_disk)
    _assert_class(r, FAILURE, "File too large (EFBIG)")
    assert str(out) in r.stderr.strip().splitlines()[-1]
    _no_half_written(out)
    assert all(p.stat().st_size < limit for p in out.rglob("*") if p.is_file())


#: `python -c` program: gyroval with every write of validation.files on a full disk: the
#: temporary file takes half of the bytes, then the write fails with ENOSPC (as the kernel's
#: write does when the disk fills up mid-file)
_FULL_DISK = """
import errno, os, sys
from gyroval.validation import files
from gyroval.validation.cli.main import main


class FullDiskFile:
    def __init__(self, fh):
        self.fh = fh

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.fh.close()

    def write(self, data):
        self.fh.write(data[:len(data) // 2])
        self.fh.flush()
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    def __getattr__(self, name):
        return getattr(self.fh, name)


class FullDiskOs:
    def __getattr__(self, name):
        return getattr(os, name)

    def fdopen(self, fd, *args, **kw):
        return FullDiskFile(os.fdopen(fd, *args, **kw))


files.os = FullDiskOs()
sys.exit(main(sys.argv[1:]))
"""

#: every command that writes files, at its cheapest setting: (argv before --out / --baseline, where it
#: writes); report and envelope with --json, which turns their progress bars off
WRITERS = {
    "report": (["report", "--quick", "--elements", "2", "--workers", "1", "--no-solid", "--json"], "--out"),
    "rate": (["rate", "--omega-max", "10"], "--out"),
    "tune": (["tune", "--points", "5"], "--out"),
    "converge": (["converge", "--elements", "2", "4", "--formulations", "cable"], "--out"),
    "envelope": (["envelope", "--vdc", "10", "--vac", "0.1", "--modes", "1", "--elements", "2", "--workers", "1",
                  "--json"], "--out"),
    "regress --create": (["regress", "--create", "--metrics", str(BASELINES / "quick.json")], "--baseline"),
    "frc": (["frc"], "--out"),
    "modes-study": (["modes-study", "--no-fem"], "--out"),
}


@pytest.fixture(scope="module")
def full_disk_runs(tmp_path_factory) -> dict[str, tuple[Path, subprocess.CompletedProcess]]:
    """Every command of WRITERS on a full disk (_FULL_DISK), four at a time: (its --out, the run)."""
    tmps = {name: tmp_path_factory.mktemp("full") for name in WRITERS}

    def one(name: str):
        argv, option = WRITERS[name]
        out = tmps[name] / "o"
        target = out / "baseline.json" if option == "--baseline" else out
        argv = [*argv, option, str(target)]
        try:
            r = subprocess.run([sys.executable, "-c", _FULL_DISK, *argv], cwd=tmps[name], capture_output=True,
                               text=True, timeout=150, env={**os.environ, "MPLBACKEND": "Agg"})
        except subprocess.TimeoutExpired:
            r = subprocess.CompletedProcess(argv, None, "", "(hung: killed after the timeout)")
        return out, r

    with ThreadPoolExecutor(max_workers=4) as pool:
        return dict(zip(WRITERS, pool.map(one, WRITERS)))


@pytest.mark.parametrize("name", list(WRITERS))
def test_every_writing_command_on_a_full_disk_is_one_line_exit_1_and_leaves_nothing(full_disk_runs, name):
    """ENOSPC at the first write a command makes (its first cache entry or output file, half of
    it on disk): exit 1, one line naming ENOSPC and the file in --out, and no file left in --out
    (no temporary, no partial output a later run would trust)."""
    out, r = full_disk_runs[name]
    _assert_class(r, FAILURE, "ENOSPC")
    assert str(out) in r.stderr.strip().splitlines()[-1], r.stderr
    left = [str(p) for p in out.rglob("*") if p.is_file()] if out.exists() else []
    assert left == [], left


@pytest.mark.parametrize("err, code", [(errno.ENOSPC, FAILURE), (errno.EDQUOT, FAILURE), (errno.EACCES, USAGE),
                                       (errno.EROFS, USAGE)])
def test_write_faults_are_one_line_with_the_documented_code(tmp_path, capsys, monkeypatch, err, code):
    """The fault at the one write of every output (after the temporary file is made): the command
    exits with docs/cli.md's code, names the file, and leaves no temporary file."""
    from gyroval.validation import files

    def fail(fd):
        raise OSError(err, os.strerror(err))
    monkeypatch.setattr(files.os, "fsync", fail)
    out = tmp_path / "o"
    capsys.readouterr()
    assert main(["modes-study", "--no-fem", "--out", str(out)]) == code
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and errno.errorcode[err] in lines[0] and str(out / "mode_study.json") in lines[0], lines
    assert list(out.iterdir()) == []


def test_no_nan_in_json_outputs(tmp_path):
    """modes-study --no-fem has undefined FEM columns: null in its JSON, never the constant NaN."""
    r = _gyroval(["modes-study", "--no-fem", "--out", str(tmp_path / "o")], tmp_path)
    _assert_class(r, RESULT)

    def refuse(name):
        raise AssertionError(f"non-standard JSON constant {name}")
    for f in (tmp_path / "o").glob("*.json"):
        json.loads(f.read_text(), parse_constant=refuse)


def _closed_port() -> int:
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def test_scheduler_that_is_not_there_or_not_dask_is_an_error_within_10_s(tmp_path):
    """Nothing listening, an HTTP server and a server that accepts and never answers: each a
    usage error from the probe within 10 s (the probe's own bound: 5 s in all)."""
    pytest.importorskip("distributed")
    from gyroval.rom.errors import UsageError
    from gyroval.validation.tasks.executors import dask_executor

    httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), http.server.SimpleHTTPRequestHandler)
    threading.Thread(target=httpd.serve_forever, daemon=True).start()
    silent = socket.socket()
    silent.bind(("127.0.0.1", 0))
    silent.listen(4)
    try:
        for port in (_closed_port(), httpd.server_address[1], silent.getsockname()[1]):
            t0 = time.monotonic()
            with pytest.raises(UsageError, match="--scheduler tcp://127.0.0.1"):
                dask_executor(f"tcp://127.0.0.1:{port}")
            assert time.monotonic() - t0 < 10.0
        # and through the CLI: one line, exit 2, no hang
        r = _gyroval(["envelope", "--vdc", "10", "--vac", "0.1", "--scheduler",
                      f"tcp://127.0.0.1:{httpd.server_address[1]}", "--out", str(tmp_path / "o")], tmp_path, timeout=60)
        _assert_class(r, USAGE, "--scheduler")
    finally:
        httpd.shutdown()
        silent.close()


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
@pytest.mark.parametrize("model", ["rom", "fem"])
def test_sigterm_and_sigint_end_the_command_with_130(sig, model):
    """A ROM transient (scipy) or an exudyn transient, signalled 1 s after its progress line:
    one line, exit 130, within 5 s of the signal (2 s on an idle machine)."""
    argv = ["simulate", "--freq-hz", "3600", "--max-periods", "100000", "--start", "rest"]
    if model == "fem":
        argv = ["simulate", "--model", "fem", "--elements", "2", "--freq-hz", "34650", "--max-periods", "100000"]
    proc = subprocess.Popen([sys.executable, "-m", "gyroval.validation.cli", *argv], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: [signal.signal(s, signal.SIG_DFL) for s in (signal.SIGINT, signal.SIGTERM)])
    try:
        first = proc.stderr.readline()
        assert first.startswith("gyroval simulate:"), first
        time.sleep(1.0)
        assert proc.poll() is None, "finished before the signal"
        t0 = time.monotonic()
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=60)
        waited = time.monotonic() - t0
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == INTERRUPTED, err
    assert "Traceback" not in err and err.strip().splitlines()[-1] == "gyroval simulate: interrupted"
    assert waited < 5.0
