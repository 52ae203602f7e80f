"""`gyroval report --rate`: the rate response against FEM periodic orbits in the report
(validation.report_rate, one code path with `gyroval rate --fem-check`: validation.rate_check)."""

import dataclasses
import json
import math

import pytest

from gyroval.rom.params import DeviceParams
from gyroval.validation.tasks import fem as fem_tasks
from gyroval.validation.report.run import Report
from gyroval.validation.report.settings import ReportSettings

# 2 elements, 120 steps per period, one drive level: seconds (the miniature of tests/test_report.py);
# no model-form section (the 3D solid's: tests/test_solid_report.py), which does not read the rate's
MINI = ReportSettings(vacs=(0.1,), points=3, elements=2, steps_per_period=120, steady_rtol=1e-3, max_periods=40,
                      static_vdcs=(10.0,), modes_vdcs=(0.0, 10.0), convergence_elements=(2, 4), ringdown=False,
                      quick=True, rate=True, solid=False)
#: d ln|H_s| / df of the sense response at the drive resonance on the default device, per Hz
#: (sense mode 33 Hz below the drive, half-bandwidth 87 Hz; docs/validation.md "Rate response")
SENSE_SLOPE_PER_HZ = 3.8e-3


@pytest.fixture(scope="module")
def rate_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("report_rate")
    return out, Report(DeviceParams(), MINI, out, workers=1, progress=False).run()


def test_rate_metrics_exist_and_the_difference_is_the_mesh(rate_run):
    out, metrics = rate_run
    m = metrics["metrics"]
    sf = m["rate.scale_factor_rel_diff.vac0p1"]
    assert sf["kind"] == "error" and sf["definition"] and math.isfinite(sf["value"])
    assert m["rate.fem_orbits_converged.vac0p1"]["value"] == 3
    # the FEM orbits stop at the report's tolerance (quick: 5e-8)
    assert m["rate.max_fem_residual.vac0p1"]["value"] <= MINI.orbit_tol
    # Mesh-error bound: 2 elements put both first frequencies e = 2.3e-5 high (mesh.residual_rel_error),
    # i.e. e f = 0.80 Hz at the 34 855 Hz drive, which detunes the sense mode against the fixed drive
    # frequency: predicted FEM/ROM - 1 = 3.8e-3/Hz x 0.80 Hz = +3.1e-3 (measured +3.6e-3 at 120 steps per
    # period, +3.2e-3 at 600). The difference must have that sign and lie within 0.5x .. 1.5x of it
    # (the rest: the 120-step integrator and the slope's linearisation)
    f = metrics["reference"]["rate"]["levels"][0]["freq_hz"]
    predicted = SENSE_SLOPE_PER_HZ * m["mesh.residual_rel_error"]["value"] * f
    assert 0.5 * predicted < sf["value"] < 1.5 * predicted
    # every rate: sense within the same bound; drive (flat at resonance) well below it (measured <= 1.2e-3)
    assert m["rate.max_sense_rel_diff.vac0p1"]["value"] < 1.5 * predicted
    assert m["rate.max_drive_rel_diff.vac0p1"]["value"] < 0.6 * predicted
    # the ROM's scale factor here is the rate command's (same rate response, beam end half p-p ~1.18e-10
    # m/(rad/s) at 0.1 V: the 3 rates' sense amplitudes 3.66, 7.87, 11.73 nm at 30.4, 66.0, 100 rad/s)
    assert m["rate.rom_scale_factor_m_per_rad_s.vac0p1"]["value"] == pytest.approx(1.18e-10, rel=1e-2)
    md = (out / "report.md").read_text()
    assert "### Rate response" in md and "| 0.1 | 34855.028 | 100 | converged |" in md
    assert (out / "rate_checks.csv").read_text().count("\n") == 4   # header + 3 rates


def test_resumed_report_reuses_every_rate_orbit_and_without_rate_has_no_rate_metrics(rate_run, monkeypatch):
    out, first = rate_run

    def must_not_run(**_):
        raise RuntimeError("a FEM orbit was recomputed")
    # every FEM orbit (rate and FRC) must come from the cache: a recomputed one would be "failed"
    monkeypatch.setattr(fem_tasks, "fem_orbit", must_not_run)
    again = Report(DeviceParams(), MINI, out, workers=1, progress=False).run()
    rate_keys = sorted(k for k in first["metrics"] if k.startswith("rate."))
    assert len(rate_keys) == 8
    assert {k: again["metrics"][k]["value"] for k in rate_keys} == {k: first["metrics"][k]["value"] for k in rate_keys}
    # without --rate (the default): no rate.* metric, every other metric as before, and the section says how
    plain = Report(DeviceParams(), dataclasses.replace(MINI, rate=False), out, workers=1, progress=False).run()
    assert not any(k.startswith("rate.") for k in plain["metrics"])
    same = {k: v["value"] for k, v in first["metrics"].items() if not k.startswith(("rate.", "cost."))}
    assert {k: v["value"] for k, v in plain["metrics"].items() if not k.startswith("cost.")} == same
    assert "rate" not in plain["reference"]
    assert "Not run (`gyroval report --rate` runs it)." in (out / "report.md").read_text()


def test_report_cli_passes_rate_to_the_settings(tmp_path, monkeypatch, capsys):
    from gyroval.validation.cli import main
    from gyroval.validation.report import run as report

    seen = []

    def fake_run(self):   # a report writes verdict.json, which the CLI prints
        seen.append(self.settings)
        self.out.mkdir(parents=True, exist_ok=True)
        (self.out / "verdict.json").write_text('{"tolerance": 0.001, "rows": [], "limit": ""}')
        return {"metrics": {"cost.total_s": {"value": 0.0}}}
    monkeypatch.setattr(report.Report, "run", fake_run)
    assert main(["report", "--quick", "--rate", "--out", str(tmp_path / "a"), "--json"]) == 0
    assert main(["report", "--quick", "--out", str(tmp_path / "b"), "--json"]) == 0
    capsys.readouterr()
    # --quick keeps its coarse FEM settings for the rate orbits too (4 elements, 300 steps, tol 5e-8)
    assert [s.rate for s in seen] == [True, False]
    assert (seen[0].elements, seen[0].steps_per_period, seen[0].orbit_tol) == (4, 300, 5e-8)


def test_rate_settings_are_checked():
    from gyroval.rom.errors import UsageError

    with pytest.raises(UsageError, match="rate_points = 0: must be in"):
        ReportSettings(rate_points=0)
    with pytest.raises(UsageError, match="rate_omega_max_rad_s"):
        ReportSettings(rate_omega_max_rad_s=-1.0)


def test_regress_guards_the_rate_metrics(rate_run):
    import copy

    from gyroval.validation.baseline import compare_to_baseline, make_baseline
    from gyroval.validation.report.rescore import rom_metrics_against_baseline

    _, metrics = rate_run
    base = make_baseline(json.loads(json.dumps(metrics)))
    assert "tolerance" in base["metrics"]["rate.scale_factor_rel_diff.vac0p1"]
    # the ROM-only recompute keeps the stored rate section: nothing missing, nothing worse
    res = compare_to_baseline(rom_metrics_against_baseline(base), base)
    assert "rate.scale_factor_rel_diff.vac0p1" in res["checked"] and not res["missing"] and not res["worse"]
    # a run whose scale factor differs 10 % more than the baseline's (tolerance 5 %) regresses
    worse = copy.deepcopy(metrics)
    worse["metrics"]["rate.scale_factor_rel_diff.vac0p1"]["value"] *= 1.1
    assert [w["metric"] for w in compare_to_baseline(worse, base)["worse"]] == ["rate.scale_factor_rel_diff.vac0p1"]
