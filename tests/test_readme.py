"""README stays true: its commands run, its test command is CI's, its numbers are the code's."""

import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()


def _sh_blocks():
    return re.findall(r"```sh\n(.*?)```", README, flags=re.S)


def test_ci_runs_the_readme_test_command():
    test_cmd = _sh_blocks()[1].strip()
    assert test_cmd == "pip install '.[test]' && pytest -n 2"
    assert test_cmd in (ROOT / ".ci" / "run").read_text()


def _main_job(tmp_path, extra=()):
    cmd = _sh_blocks()[0].strip()
    assert cmd.startswith("pip install . && gyroval report --out ")
    args = shlex.split(cmd.split(" && ")[1])[1:]
    args[args.index("--out") + 1] = str(tmp_path / "report")
    r = subprocess.run([sys.executable, "-m", "gyroval.validation.cli", *args, *extra], capture_output=True, text=True,
                       timeout=1800)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "report" / "report.html").exists()
    return r


def test_quick_start_main_job_runs_quick(quick_report):
    """README's report command runs as written with --quick (exit 0, the HTML report written):
    the session's one quick report (tests/conftest.py), whose metrics tests/test_report.py
    also regresses against the shipped quick baseline."""
    args, r, out = quick_report
    assert args[:3] == ["report", "--out", str(out)] and args[3:] == ["--quick"]
    assert r.returncode == 0, r.stderr[-3000:]
    assert (out / "report.html").stat().st_size > 0


@pytest.mark.slow
def test_quick_start_main_job_runs_as_written(tmp_path):
    _main_job(tmp_path)


def test_readme_numbers_are_the_codes():
    from gyroval.rom.frequencies import linear_frequencies
    from gyroval.rom.params import default_params
    from gyroval.rom.model import GyroscopeROM
    from gyroval.rom.statics import static_equilibrium

    p = default_params()
    f = linear_frequencies(p)
    for value in (f["sense_mechanical_hz"], f["drive_mechanical_hz"], f["sense_hz"], f["drive_hz"]):
        text = f"{value:,.2f}".replace(",", " ")
        assert text in README, text
    assert f"{static_equilibrium(GyroscopeROM(p)).pullin_voltage_v:.3f} V" in README


@pytest.mark.parametrize("key", ["sense_hz", "drive_hz", "pullin_voltage_v", "sense_deflection_m",
                                 "p_max", "q_min", "outcome"])
def test_cli_reference_documents_json_keys(key):
    # the JSON keys are the CLI reference's (README points to it)
    assert f"`{key}`" in (ROOT / "docs" / "cli.md").read_text()


def test_readme_findings_are_the_shipped_default_report():
    # README's findings quote the default report's metrics as shipped in validation/baselines/default.json
    import json

    m = json.loads((ROOT / "validation" / "baselines" / "default.json").read_text())["metrics"]
    v = {k: e["value"] for k, e in m.items()}

    def e1(x):
        return f"{x:.1e}".replace("e-0", "e-")

    quoted = {
        e1(v['linear.sense_rel_diff.omega0_vdc10']): "1.0e-6",
        e1(v['mesh.residual_rel_error']): "1.0e-7",
        e1(v['frc.max_rel_err.abs_freq.vac0.1']): "4.4e-4",
        f"{v['frc.max_rel_err.abs_freq.vac1']:.3g}": "0.00105",
        f"{100 * v['static.pullin_rel_diff']:.2f} %": "0.11 %",
        f"{v['static.fem_pullin_v']:.3f} V": "39.503 V",
        f"{v['frc.fem_fold1_continuation_minus_rom_fold_hz.vac1']:.3f} Hz": "-0.147 Hz",
        f"{v['frc.fem_fold2_continuation_minus_rom_fold_hz.vac1']:.3f} Hz": "-0.041 Hz",
    }
    for code, text in quoted.items():
        assert code == text, (code, text)
    for text in ("1.0e-6 at 10 V", "1.0e-7", "4.4e-4 (0.1 V)", "1.05e-3 (1 V", "pull-in 0.11 %", "39.503 V",
                 "−0.147 Hz and −0.041 Hz"):
        assert text in README, text
    converged = v["frc.fem_orbits_converged.vac0.1"] + v["frc.fem_orbits_converged.vac1"]
    agree = v["frc.stability_agreement.vac0.1"] + v["frc.stability_agreement.vac1"]
    checked = v["frc.points_checked.vac0.1"] + v["frc.points_checked.vac1"]
    assert converged == agree == 24 and checked == 25 and "25 check points" in README and "all 24" in README


def test_readme_model_form_paragraph_is_the_shipped_default_report():
    # README's "Model form" paragraph quotes the default report's solid.* metrics as shipped in
    # validation/baselines/default.json (validation/report/solid.py)
    import json

    m = json.loads((ROOT / "validation" / "baselines" / "default.json").read_text())["metrics"]
    if "solid.pullin.model_form" not in m:
        pytest.skip("validation/baselines/default.json predates the model-form section: regenerate it")
    v = {k: e["value"] for k, e in m.items()}

    def e1(x):
        return f"{abs(x):.1e}".replace("e-0", "e-")

    quoted = {
        "solid.mesh_freq_rel_error": "1.2e-5",
        "solid.sense_hz.omega0_vdc0.model_form": "1.8e-4",
        "solid.drive_hz.omega0_vdc0.model_form": "1.4e-4",
        "solid.pullin.model_form": "8.7e-4",
        "solid.frc.max_rel_err.rom_vs_solid.vac1": "6.2e-2",
        "solid.frc.max_multiplier_diff.rom_vs_solid.vac1": "5.7e-3",
        "solid.frc.max_rel_err.calibrated_vs_solid.vac1": "2.0e-3",
        "solid.frc.max_multiplier_diff.calibrated_vs_solid.vac1": "5.6e-4",
        "solid.pullin.calibrated_vs_solid": "1.5e-3",
    }
    for key, text in quoted.items():
        assert e1(v[key]) == text, (key, v[key], text)
        assert text in README, text
    # signs as the paragraph words them: the beam low in frequency, high in pull-in
    assert v["solid.sense_hz.omega0_vdc0.model_form"] < 0 < v["solid.pullin.model_form"]
    assert v["solid.pullin.calibrated_vs_solid"] > 0
    ratio = abs(v["solid.sense_hz.omega0_vdc0.model_form"] / v["solid.sense_hz.omega0_vdc0.truncation"])
    assert ratio > 1e3 and "over 10³ times" in README


def test_readme_model_form_folds_and_detuning_are_the_shipped_default_report():
    # the same paragraph's equal-detuning and fold numbers (validation/report/solid.py,
    # validation/report/solid_folds.py) as shipped in validation/baselines/default.json
    import json

    m = json.loads((ROOT / "validation" / "baselines" / "default.json").read_text())["metrics"]
    if "solid.fold1.model_form.detuning.vac1" not in m:
        pytest.skip("validation/baselines/default.json predates the model-form folds: regenerate it")
    v = {k: e["value"] for k, e in m.items()}
    assert f"{v['solid.frc.max_rel_err.detuning.model_form.vac1']:.1e}".replace("e-0", "e-") == "2.0e-2"
    assert "within 2.0e-2 of the solid's" in README
    # beam - solid > 0 at equal detuning: the solid's folds lie lower
    lower = [f"{v[f'solid.fold{i}.model_form.detuning.vac1']:.1f}" for i in (1, 2)]
    assert lower == ["3.8", "1.2"] and "folds lie 3.8 and 1.2 Hz lower than the beam's" in README
    assert f"{v['solid.fold1.calibrated_vs_solid.equal_freq.vac1']:.1f}" == "2.1"
    assert 0 < v["solid.fold2.calibrated_vs_solid.equal_freq.vac1"] < 0.5 and "2.1 and under 0.5 Hz above" in README
    # wider: the lower fold moves down more than the upper one
    assert v["solid.fold1.model_form.detuning.vac1"] > v["solid.fold2.model_form.detuning.vac1"] > 0
