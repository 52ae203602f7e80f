"""The envelope's widened ROM FRC (validation.envelope.capture) at the default grid's point
35.592 V, 0.219 V (N = 1), whose ±3 % FRC has no peak: widened below to 36 % and swept from
both ends, it shows the lower branch's fold (the jump up, 3.7 % below the linear resonance) and
a stable upper branch that grows toward low frequency until it loses stability by a period
doubling near -28 %, with no fold or maximum before it: no resonance peak, a named class, the
peak errors undefined. Checked on the curve's own Floquet multipliers (a real multiplier
through -1 between the last stable point and the next)."""

import numpy as np
import pytest

from gyroval.rom.model import GyroscopeROM
from gyroval.rom.params import default_params
from gyroval.validation.envelope.capture import captured_frc


@pytest.mark.slow
def test_softened_frc_ends_in_a_period_doubling():
    p = default_params().replace(v_dc_v=35.592, v_ac_v=0.219)
    rom = GyroscopeROM(p, n_modes=1)
    frc = captured_frc(rom, 0.219)
    lo, hi = frc["window_hz"]
    f_lin = 0.5 * (lo + hi) / (1 + 0.5 * (frc["spans"][1] - frc["spans"][0]))
    assert frc["spans"] == (0.36, 0.03) and len(frc["curves"]) == 2
    pk = frc["peak"]
    assert pk["at"] == "stability-loss" and "period-doubling" in pk["reason"]
    c = frc["curves"][pk["curve"]]
    k = pk["index"]
    assert -0.30 < c.points[k].freq_hz / f_lin - 1 < -0.25
    mu_k = np.array([complex(*m) for m in c.points[k].multipliers])
    nxt = k + 1 if k + 1 < len(c.points) and not c.points[k + 1].stable else k - 1
    mu_n = np.array([complex(*m) for m in c.points[nxt].multipliers])
    assert np.all(np.abs(mu_k) < 1)
    real_n = mu_n[np.abs(mu_n.imag) < 1e-9].real
    assert real_n.size and real_n.min() < -1          # the multiplier left through -1: period doubling
    # the one fold: the lower branch's turning point, 3.7 % below the resonance
    assert len(frc["folds"]) == 1
    assert frc["folds"][0]["freq_hz"] / f_lin - 1 == pytest.approx(-0.0369, abs=5e-4)


def test_envelope_collocation_mesh_is_converged(monkeypatch):
    """The envelope's FRCs use 20 collocation intervals per period (capture.NTST), rom.frc's
    default 40 elsewhere: at 10 V / 1 V (N = 1, two folds: the point of the envelope test's
    miniature) the fold frequencies and amplitudes and the probe orbits (the FEM's starts) agree
    with 40's to 1e-9 relative, far below the scores' noise (fold detunings reproduce to 6e-8
    between runs)."""
    from gyroval.validation.envelope import capture
    from gyroval.validation.envelope.points import rom_point

    dev = default_params().replace(v_dc_v=10.0, v_ac_v=1.0).to_dict()
    assert capture.NTST == 20
    r = rom_point(dev, 1, True)
    monkeypatch.setattr(capture, "NTST", 40)
    fine = rom_point(dev, 1, True)
    assert r["bistable"] and len(r["folds"]) == 2 == len(fine["folds"])
    for a, b in zip(r["folds"], fine["folds"]):
        assert a["freq_hz"] == pytest.approx(b["freq_hz"], rel=1e-12)   # 1e-12 of 34 kHz: 3e-8 Hz
        assert a["q_pp"] == pytest.approx(b["q_pp"], rel=1e-9)
    assert [p["role"] for p in r["probes"]] == [p["role"] for p in fine["probes"]]
    for a, b in zip(r["probes"], fine["probes"]):
        assert a["freq_hz"] == pytest.approx(b["freq_hz"], rel=1e-12)
        assert a["q_pp"] == pytest.approx(b["q_pp"], rel=1e-9)
