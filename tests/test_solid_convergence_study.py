"""`gyroval converge --model solid` (validation/studies/solid_convergence.py, rate_fit.py;
docs/solid-model.md, "The convergence study"): the two rate fits on sequences with a known
limit; bad input is one line before any file; a cheap p sequence (10 um, ungraded, p = 2..4,
no orbits) whose extrapolated limits land closer to the converged solid than its finest setting,
and that resumes from its rows; (slow) the default p sequence meets the issue's targets."""

from __future__ import annotations

import json

import numpy as np
import pytest

from gyroval.validation.studies.rate_fit import fit_rates

#: the converged solid (graded 5 um, p = 2..5 extrapolated; docs/solid-model.md)
F_SENSE, F_DRIVE, V_PULLIN = 35185.0869, 35192.2756, 39.46816


def test_fits_recover_known_geometric_and_algebraic_sequences():
    """A geometric sequence (q = 0.135 per order, 4 settings) is fitted geometric with its q and
    limit to rounding; an algebraic one (h^2 on non-uniform h, 5 settings) algebraic with rate 2;
    a sequence that does not move has no fit (not a NaN)."""
    p = np.array([2.0, 3.0, 4.0, 5.0])
    x = 35185.0869 + 3.08 * 0.135 ** (p - 2)
    f = fit_rates(x, p**-1.0, p)
    assert f["best"] == "geometric" and f["geometric"]["contraction"] == pytest.approx(0.135, rel=1e-6)
    assert f["limit"] == pytest.approx(35185.0869, rel=1e-13) and f["geometric"]["residual"] < 1e-6
    h = np.array([10.0, 7.3, 5.1, 3.4, 2.5])
    f = fit_rates(1.0 + 0.3 * h**2, h, 1 / h)
    assert f["best"] == "algebraic" and f["algebraic"]["rate"] == pytest.approx(2.0, rel=1e-6)
    assert f["errors"][-1] == pytest.approx(0.3 * 2.5**2, rel=1e-6)
    assert fit_rates([1.0, 1.0, 1.0], [3, 2, 1], [1, 2, 3])["best"] is None
    assert fit_rates([1.0, 2.0], [2, 1], [1, 2])["best"] is None


def test_mode_counts_are_differences_against_the_largest_count_not_a_fit():
    """Mode truncation is not an asymptotic sequence: the mode sequence gives the relative
    differences against the largest count (None where a count has no value), no rate."""
    from gyroval.validation.studies.solid_convergence import mode_differences

    d = mode_differences([2.0, None, 1.001, 1.0], [1, 2, 4, 8])
    assert d["best"] is None and d["reference_modes"] == 8 and d["errors"][1] is None
    assert d["errors"][0] == pytest.approx(1.0) and d["max_from_2"] == pytest.approx(1e-3)


@pytest.mark.parametrize("argv, needle", [
    (["--orders", "2", "3"], "--orders = 2 3: give at least 3 different values"),
    (["--orders", "2", "3", "9"], "--orders = 9: out of range"),
    (["--mesh-sizes", "1e-5", "5e-6", "1e-9"], "--mesh-sizes = 1e-09: out of range"),
    (["--mode-counts", "1", "2", "2", "4"], "--mode-counts = 1 2 2 4: give at least 3 different"),
    (["--elements", "2", "4"], "--elements: an option of the beam study"),
    (["--q", "50"], "--q: not used by converge --model solid"),
    (["--folds", "--no-orbits"], "--folds with --no-orbits"),
])
def test_bad_solid_study_input_is_one_line_before_any_file(tmp_path, capsys, argv, needle):
    from gyroval.validation.cli import main

    out = tmp_path / "never"
    assert main(["converge", "--model", "solid", *argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert needle in err and len(err.splitlines()) == 1 and not out.exists()


def test_solid_options_are_refused_by_the_beam_study(tmp_path, capsys):
    from gyroval.validation.cli import main

    assert main(["converge", "--orders", "2", "3", "4", "--out", str(tmp_path / "x")]) == 2
    assert "--orders: an option of --model solid" in capsys.readouterr().err


def test_cheap_p_sequence_extrapolates_towards_the_converged_solid_and_resumes(tmp_path, capsys):
    """10 um, ungraded, p = 2, 3, 4 (2 577 ... 14 802 dofs; the singular edges unresolved, so the
    order sequence converges algebraically): every quantity falls monotonically onto its limit
    (Galerkin: the frequencies from above), the fitted rate in h = DOFs^(-1/3) is between 3 and 7,
    and each extrapolated limit of frequency and pull-in is closer to the converged solid
    (another mesh, graded) than the finest setting is, by at least a factor 1.5: the
    extrapolation removes most of the p-error. A second run reads every row back (resumed) and
    gives the same numbers."""
    pytest.importorskip("ngsolve")
    from gyroval.validation.cli import main

    argv = ["converge", "--model", "solid", "--orders", "2", "3", "4", "--mesh-size", "1e-5", "--grading-levels", "0",
            "--sequences", "p", "--no-orbits", "--cache-dir", "none", "--out", str(tmp_path), "--json"]
    assert main(argv) == 0, capsys.readouterr().err
    data = json.loads(capsys.readouterr().out)
    seq = data["sequences"]["p"]
    fits = seq["fits"]
    for q, ref in (("sense_hz", F_SENSE), ("drive_hz", F_DRIVE), ("pullin_v", V_PULLIN)):
        vals = [r["values"][q] for r in seq["rows"]]
        assert vals[0] > vals[1] > vals[2] > ref, (q, vals)
        fit = fits[q]
        assert fit["monotone"] and 3.0 < fit["algebraic"]["rate"] < 7.0, fit
        assert 1.5 * abs(fit["limit"] - ref) < abs(vals[-1] - ref), (q, fit["limit"], vals[-1])
    text = (tmp_path / "solid_convergence.json").read_text()
    assert "NaN" not in text and (tmp_path / "solid_convergence.csv").exists()
    assert (tmp_path / "solid_convergence.png").stat().st_size > 1000
    assert main(argv[:-1]) == 0
    out = capsys.readouterr().out
    assert out.count("resumed") == 3 and "settings: orders=2 3 4" in out
    again = json.loads((tmp_path / "solid_convergence.json").read_text())
    assert again["sequences"]["p"]["rows"] == json.loads(text)["sequences"]["p"]["rows"]


@pytest.mark.slow
def test_default_p_sequence_meets_the_targets(tmp_path, capsys):
    """Graded 5 um (3 layers), p = 2..5, 2 + 2 modes: the frequencies and pull-in converge
    geometrically (contraction < 0.3 per order), the p = 5 setting within 1e-6 (frequencies) and
    1e-5 (pull-in) of the extrapolated limit, and the limits within 1e-6 of the docs' values."""
    pytest.importorskip("ngsolve")
    from gyroval.validation.cli import main

    assert main(["converge", "--model", "solid", "--sequences", "p", "--no-orbits", "--out", str(tmp_path),
                 "--json"]) == 0, capsys.readouterr().err
    fits = json.loads(capsys.readouterr().out)["sequences"]["p"]["fits"]
    for q, ref, target in (("sense_hz", F_SENSE, 1e-6), ("drive_hz", F_DRIVE, 1e-6), ("pullin_v", V_PULLIN, 1e-5)):
        f = fits[q]
        assert f["best"] == "geometric" and f["geometric"]["contraction"] < 0.3, f
        assert abs(f["errors"][-1]) <= target and f["limit"] == pytest.approx(ref, rel=1e-6)
