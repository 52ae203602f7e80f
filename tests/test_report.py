"""`gyroval report` end to end on a miniature run; kill-and-resume; regression baseline."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from gyroval.rom.params import DeviceParams
from gyroval.validation.report.run import Report
from gyroval.validation.report.settings import ReportSettings

CLI_MINI = ["report", "--quick", "--vac", "0.1", "--vac", "1.0", "--points", "3", "--elements", "2",
            "--steps-per-period", "120", "--max-periods", "40", "--workers", "1"]


@pytest.fixture(scope="module")
def killed_and_resumed(tmp_path_factory):
    """A miniature `gyroval report` of a device from a TOML file (Table 1 with Q = 150; 2
    elements, mesh error 2e-5; 120 steps per period, 40 periods; no model-form section:
    tests/test_solid_report.py) killed with SIGKILL once a few FEM transients are done, then run
    again with --json: the report the tests of this module read. At Q = 150 the 1 V curve has
    no bistable band (no folds, no unstable orbits: a few FEM tasks, seconds); the report's fold
    and unstable-orbit path runs on the built-in device in README's quick report
    (test_quick_report_passes_the_shipped_quick_baseline). Returns (output folder, device file,
    kill facts, cache mtimes before the resume, after it, the resumed run)."""
    tmp = tmp_path_factory.mktemp("report")
    dev, out = tmp / "dev.toml", tmp / "r"
    dev.write_text(DeviceParams(quality_factor=150.0).to_toml())
    cmd = [sys.executable, "-m", "gyroval.validation.cli", *CLI_MINI, "--no-solid", "--params", str(dev),
           "--out", str(out)]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    cache = out / "cache"
    deadline = time.time() + 240
    # kill once a few FEM transients are done (the cheap static/modal tasks come first)
    while time.time() < deadline and len(list(cache.glob("*.json"))) < 9 and proc.poll() is None:
        time.sleep(0.05)
    finished_early = proc.poll() is not None
    if not finished_early:
        os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    before = {p.name: p.stat().st_mtime_ns for p in cache.glob("*.json")}
    killed = {"finished_early": finished_early, "metrics_before": (out / "metrics.json").exists()}
    r = subprocess.run(cmd + ["--json"], capture_output=True, text=True, timeout=1800)
    after = {p.name: p.stat().st_mtime_ns for p in cache.glob("*.json")}
    return out, dev, killed, before, after, r


@pytest.fixture(scope="module")
def mini(killed_and_resumed):
    out, _, _, _, _, r = killed_and_resumed
    assert r.returncode == 0, r.stderr[-3000:]
    return out, json.loads((out / "metrics.json").read_text())


def test_outputs_exist_and_html_is_self_contained(mini):
    out, metrics = mini
    for name in ("metrics.json", "report.md", "report.html", "linear.csv", "static.csv", "frc_checks.csv",
                 "frc_overlay.png", "frc_errors.png", "convergence.png"):
        assert (out / name).stat().st_size > 0, name
    html = (out / "report.html").read_text()
    assert html.count("data:image/png;base64,") == 3 and "<table>" in html and 'src="frc' not in html


def test_html_is_rendered_markdown(mini):
    # report.html comes from report.md through the markdown library: bold is <strong>, every
    # Markdown table is an HTML table with a header row, no Markdown syntax is left over
    out, _ = mini
    md, html = (out / "report.md").read_text(), (out / "report.html").read_text()
    assert "**" not in html and "<strong>Quick run</strong>" in html
    n_tables = sum(line.startswith("|---") for line in md.splitlines())
    assert n_tables >= 5 and html.count("<table>") == n_tables and html.count("<thead>") == n_tables
    assert "<td>" in html and not any(line.lstrip().startswith("|") for line in html.splitlines())
    assert "<h1>gyroval report</h1>" in html and "<li>" in html


def test_report_names_the_builtin_device(quick_report):
    # README's quick report (tests/conftest.py) runs the built-in device
    _, _, out = quick_report
    assert "Device: built-in Table 1, V_DC = 10 V" in (out / "report.md").read_text()


def test_report_cli_json_names_its_device(killed_and_resumed):
    # a device from a TOML file (Q = 150): the report names the file and its content hash, never
    # "Table 1"; `report --json` prints one JSON document on stdout
    import hashlib

    out, dev, _, _, _, r = killed_and_resumed
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["device"]["quality_factor"] == 150.0
    md = (out / "report.md").read_text()
    digest = hashlib.sha256(dev.read_bytes()).hexdigest()[:12]
    assert f"Device: {dev} (sha256 {digest})" in md and "Table 1" not in md


def test_metrics_have_units_definitions_and_physical_values(mini):
    _, metrics = mini
    m = metrics["metrics"]
    for v in m.values():
        assert {"value", "unit", "definition", "kind"} <= v.keys()
    # ROM vs FEM first frequency at Omega = 0, V_DC = 0: both exact-mode based; 2-element FEM error 2.3e-5
    assert abs(m["linear.sense_rel_diff.omega0_vdc0"]["value"]) < 5e-5
    # ROM static CoM deflection is 0.23 % low (single mode vs exact statics; docs/rom-derivation.md sec. 6)
    assert m["static.sense_deflection_rel_diff.vdc10"]["value"] == pytest.approx(-2.3e-3, abs=3e-4)
    assert m["frc.points_checked.vac0.1"]["value"] == 3
    assert metrics["reference"]["frc_checks"][0]["rom_x0"]


def test_report_rejects_bad_settings():
    with pytest.raises(ValueError, match="points = 1"):
        ReportSettings(points=1)
    with pytest.raises(ValueError, match="max_periods = 5"):
        ReportSettings(max_periods=5)


def test_sigkill_then_resume_reuses_every_finished_task(killed_and_resumed):
    out, _, killed, before, after, r = killed_and_resumed
    assert not killed["finished_early"], "the run finished before it could be killed"
    assert before and not killed["metrics_before"]
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["metrics"]  # stdout is the JSON alone (exudyn's prints go to stderr)
    assert all(after[k] == v for k, v in before.items())  # finished tasks were reused, not rerun
    assert len(after) > len(before)
    assert json.loads((out / "metrics.json").read_text())["metrics"]["frc.points_checked.vac1"]["value"] >= 3


BASELINES = Path(__file__).resolve().parents[1] / "validation" / "baselines"
BASELINE = BASELINES / "default.json"
QUICK_BASELINE = BASELINES / "quick.json"


@pytest.mark.parametrize("baseline", [pytest.param(BASELINE, id="default"),
                                      pytest.param(QUICK_BASELINE, id="quick", marks=pytest.mark.slow)])
def test_shipped_baseline_passes_and_perturbed_rom_fails(baseline, capsys):
    """`gyroval regress --baseline FILE` (the ROM re-scored on the baseline's stored FEM
    numbers) passes each shipped baseline, and a 0.1 % stiffer ROM fails it. The quick one is
    slow: the same code as the default one's, and the quick baseline is also checked in the
    default run against a fresh quick report (test_quick_report_passes_the_shipped_quick_baseline)."""
    import copy

    from gyroval.rom.model import GyroscopeROM
    from gyroval.validation.baseline import compare_to_baseline
    from gyroval.validation.cli import main
    from gyroval.validation.report.metrics_file import load_json
    from gyroval.validation.report.rescore import rom_metrics_against_baseline

    assert main(["regress", "--baseline", str(baseline), "--json"]) == 0
    ok = json.loads(capsys.readouterr().out)
    assert not ok["worse"] and not ok["missing"] and len(ok["checked"]) > 20
    base = load_json(str(baseline), "--baseline")
    rom = GyroscopeROM(DeviceParams.from_dict(base["device"]))
    # drive stiffness +0.1 %: the drive frequency moves 0.05 % (17 Hz, half the bistable band).
    # The stiffer ROM is re-scored on the beam's reference only (the stored model-form section left
    # out: its ROM orbits and folds are 70 % of a re-scoring's CPU time, and no solid.* metric is
    # asserted below; the run above re-scored it with the true ROM)
    beam_only = copy.deepcopy(base)
    beam_only["reference"].pop("solid", None)
    # and on its 0.1 V rows only: the 1 V rows in and next to the bistable band are where the
    # shifted ROM's orbit must be re-found from far (up to ~13 s a row, three quarters of the
    # stiffer ROM's re-scoring), and the assertions below need one FRC error, which the 0.1 V
    # curve gives (the 17 Hz shift moves its equal-frequency errors)
    beam_only["reference"]["frc_checks"] = [r for r in beam_only["reference"]["frc_checks"] if r["vac_v"] == 0.1]
    bumped = rom.with_coefficients(k_q=rom.coeffs.k_q * 1.001)
    bad = compare_to_baseline(rom_metrics_against_baseline(beam_only, rom=bumped), base)
    names = {w["metric"] for w in bad["worse"]}
    assert any(n.startswith("linear.drive_rel_diff") for n in names)
    assert any(n.startswith("frc.max_rel_err") for n in names)


@pytest.mark.skipif(not BASELINE.exists(), reason="no shipped baseline")
def test_regress_cli_exit_codes(tmp_path):
    # the process's exit codes: 0 for metrics within the baseline (its own), 1 for a worse one
    # (the re-scoring path, `regress --baseline` alone: test_shipped_baseline_passes_... above)
    r = subprocess.run([sys.executable, "-m", "gyroval.validation.cli", "regress", "--baseline", str(BASELINE),
                        "--metrics", str(BASELINE)], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    base = json.loads(BASELINE.read_text())
    worse = json.loads(json.dumps(base))
    key = next(k for k, v in worse["metrics"].items() if k.startswith("linear.drive_rel_diff") and v["value"])
    worse["metrics"][key]["value"] *= 3.0
    f = tmp_path / "run.json"
    f.write_text(json.dumps(worse))
    r = subprocess.run([sys.executable, "-m", "gyroval.validation.cli", "regress", "--baseline", str(BASELINE),
                        "--metrics", str(f)], capture_output=True, text=True, timeout=600)
    assert r.returncode == 1 and f"WORSE {key}" in r.stdout


@pytest.mark.slow
def test_mini_report_with_sweeps(tmp_path):
    """Slow (stepwise FEM and ROM sweeps; --sweep is off by default): the report's --sweep glue
    end to end, its jumps bounded by the ROM folds."""
    # the --sweep glue end to end on a miniature (2 elements, 100 steps per period, 10 Hz grid,
    # bisection to 5 Hz, <= 3 x 150 periods per step): files, metrics and one physical bound.
    # A stepwise sweep cannot jump before the branch it rides ends: the ROM's up jump lies at
    # or beyond its upper fold and the down jump at or below the lower fold (to the 5 Hz
    # bisection); the FEM sweeps run on the same grid (their jumps are too coarse here to assert).
    s = ReportSettings(vacs=(1.0,), points=2, elements=2, steps_per_period=120, steady_rtol=1e-3, max_periods=40,
                       unstable_max_periods=40, static_vdcs=(10.0,), modes_vdcs=(10.0,), convergence_elements=(2,),
                       ringdown=False, quick=True, sweep=True, sweep_step_hz=10.0, sweep_refine_hz=5.0,
                       sweep_margin_hz=10.0, sweep_elements=2, sweep_steps_per_period=100, sweep_max_periods=150,
                       sweep_rtol=1e-3, solid=False)
    metrics = Report(DeviceParams(), s, tmp_path, workers=2, progress=False).run()
    m = metrics["metrics"]
    for name in ("sweeps.csv", "sweeps.png"):
        assert (tmp_path / name).stat().st_size > 0
    sw = metrics["reference"]["sweeps"]
    f_lo, f_hi = sw["rom_folds_hz"]
    assert f_hi - f_lo == pytest.approx(35.88, abs=0.01)  # the ROM's 1 V band (tests/test_frc.py)
    up, down = m["sweep.rom_up_jump_hz.vac1"]["value"], m["sweep.rom_down_jump_hz.vac1"]["value"]
    assert up is not None and down is not None
    assert up >= f_hi - 2.5 and down <= f_lo + 2.5
    assert m["sweep.rom_width_hz.vac1"]["value"] == pytest.approx(up - down)
    assert m["sweep.fem_steps.vac1"]["value"] >= 2 * 8  # both grids (34630 .. 34700) at least
    assert "### Frequency sweeps, v_ac = 1 V" in (tmp_path / "report.md").read_text()


def test_quick_report_passes_the_shipped_quick_baseline(quick_report):
    # CI's ROM-accuracy regression with FEM-side metrics: a fresh `gyroval report --quick`
    # (README's command with --quick, run once for the session: tests/conftest.py) compared with
    # the shipped quick baseline. Its tolerances catch a ROM stiffness off by 0.1 % (test above:
    # the linear, FRC-error and orbit-count metrics all fail). Regenerate it when metrics change
    # on purpose: docs/validation.md, "Regression".
    _, r, out = quick_report
    assert r.returncode == 0, r.stderr[-3000:]
    r = subprocess.run([sys.executable, "-m", "gyroval.validation.cli", "regress", "--baseline", str(QUICK_BASELINE),
                        "--metrics", str(out / "metrics.json"), "--json"], capture_output=True, text=True, timeout=600)
    result = json.loads(r.stdout)
    assert r.returncode == 0 and result["worse"] == [] and result["missing"] == [], r.stdout
    assert len(result["checked"]) >= 20


def test_report_near_static_pullin_is_a_result(tmp_path):
    """at V_DC = 39.3 V (0.5 % below the FEM's static pull-in, 39.503 V) the 1 V FRC has
    no orbit inside the gap: the report is still a result (exit 0), that curve is named as having
    no orbit reachable and its error metrics are missing (null), never a traceback or a quiet 0."""
    out = tmp_path / "r"
    r = subprocess.run([sys.executable, "-m", "gyroval.validation.cli", *CLI_MINI, "--vdc", "39.3",
                        "--out", str(out), "--json"], capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stderr[-3000:]
    m = json.loads(r.stdout)["metrics"]
    assert m["frc.max_rel_err.abs_freq.vac1"]["value"] is None
    assert "* v_ac = 1 V: 0 ROM points" in (out / "report.md").read_text()
    assert "no orbit reachable" in (out / "report.md").read_text()


@pytest.mark.slow
def test_fem_folds_lie_in_the_fem_sweeps_jump_intervals(tmp_path):
    # independent check of the FEM folds: a stepwise FEM sweep (transients, each step
    # from the previous state) cannot leave a branch before the branch ends, so its jump interval
    # [from_hz, to_hz] going up ends at or beyond the upper fold, and going down at or below the
    # lower fold; the fold continuation (fem.frc.fem_fold, the report's default) and the sweeps
    # run on the same mesh and steps (4 elements, 300 steps per period: --quick's). The sweep can
    # also jump late: a step just past the fold lingers near its ghost for ~1/sqrt(detuning)
    # periods, more than its 600-period budget within ~LATE_HZ of the fold (measured: the jump
    # interval starts 0.32 Hz past the upper fold and 0.89 Hz past the lower one).
    LATE_HZ = 1.5
    s = ReportSettings.quick_settings(vacs=(1.0,), points=2, sweep=True, sweep_elements=4, sweep_steps_per_period=300,
                                      sweep_step_hz=5.0, sweep_refine_hz=0.5, sweep_margin_hz=10.0,
                                      sweep_max_periods=600)
    metrics = Report(DeviceParams(), s, tmp_path, workers=2, progress=False).run()
    m, sw = metrics["metrics"], metrics["reference"]["sweeps"]["fem"]
    lower, upper = (m[f"frc.fem_fold{i}_continuation_hz.vac1"]["value"] for i in (1, 2))
    # the first jump of each sweep leaves the fold's branch; a later one is the same transit still
    # under way after a 600-step budget (down: 0.82 -> 0.50 at the fold, then 0.50 -> 0.33 g, the
    # lower branch), never a jump back
    up, down = sw["up"]["jumps"][0], sw["down"]["jumps"][0]
    for j in sw["down"]["jumps"][1:]:
        assert j["amplitude_after"] < j["amplitude_before"] <= down["amplitude_after"] * (1 + 1e-9)
    for j in sw["up"]["jumps"][1:]:
        assert j["amplitude_after"] > j["amplitude_before"] >= up["amplitude_after"] * (1 - 1e-9)
    assert up["to_hz"] - up["from_hz"] <= 0.5 and abs(down["to_hz"] - down["from_hz"]) <= 0.5
    assert up["from_hz"] - LATE_HZ <= upper <= up["to_hz"]
    assert down["to_hz"] <= lower <= down["from_hz"] + LATE_HZ
