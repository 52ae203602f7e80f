"""The envelope's scoring of the points its fixed-frequency FEM probes cannot score
(validation.envelope.fem_points): flat folds (the FEM's fold continuation), the stability-loss
class (labels on both sides of the ROM's period doubling), small orbits (the map's noise
floor). The fast tests use the shipped default map's FEM reference
(validation/baselines/envelope_default.json); the FEM runs are under -m slow."""

import json
from pathlib import Path

import numpy as np
import pytest

from gyroval.rom.params import default_params
from gyroval.validation.envelope import fem_points as fp
from gyroval.validation.envelope import points as ep

BASELINE = Path(__file__).resolve().parents[1] / "validation" / "baselines" / "envelope_default.json"


@pytest.fixture(scope="module")
def reference():
    return json.loads(BASELINE.read_text())["reference"]


def _outer_pair(rom_ref: dict, role: str):
    """The ROM's stable and unstable orbits at a fold's outermost probe."""
    fold = rom_ref["folds"][int(role[4:]) - 1]
    ps = [p for p in rom_ref["probes"] if p["role"] == role]
    far = max(abs(p["freq_hz"] - fold["freq_hz"]) for p in ps)
    out = [p for p in ps if abs(abs(p["freq_hz"] - fold["freq_hz"]) - far) < 1e-9]
    return (next((p for p in out if p["rom_stable"]), None), next((p for p in out if not p["rom_stable"]), None))


def test_flat_folds_run_no_fem_orbits_and_every_other_folds_orbits_converge(reference):
    """On the default grid the one flat fold (ROM branches < 1 % apart in q_pp at the outermost
    probe) is 35.6 V / 0.05 V's lower fold: its probes run no FEM orbit, and the FEM's fold
    continuation locates it (the stored fold: |mu| at it 1 to 1e-4, its q_pp beside the ROM
    branches' 0.258 g). Every other fold's FEM orbits at its 12 probes converged, so the 1 %
    threshold leaves no fold whose fixed-frequency probes lose orbits."""
    flat, lost = set(), set()
    for rp in reference["points"]:
        ref = rp["rom_ref"]
        if not ref.get("bistable"):
            continue
        run = list(zip(fp.fem_probes(ref), rp["orbits"]))
        for j in range(len(ref["folds"])):
            role = f"fold{j + 1}"
            if ep.is_flat_fold(*_outer_pair(ref, role)):
                flat.add((rp["v_dc_v"], rp["v_ac_v"], role))
                assert not any(pr["role"] == role for pr, _ in run)
                fold = rp["fem_folds"][role]
                assert fold["outcome"] == "fold" and fold["mu_max"] == pytest.approx(1.0, abs=1e-4)
                assert fold["q_pp"] == pytest.approx(0.258, abs=1e-3)
            if any(pr["role"] == role and o["outcome"] != "converged" for pr, o in run):
                lost.add((rp["v_dc_v"], rp["v_ac_v"], role))
    assert flat == {(35.592, 0.05, "fold1")} and lost == set()


def test_one_orbit_from_both_starts_is_one_branch():
    """envelope_small's 30 V / 0.1 V lower fold (4 elements): at the innermost probe (0.2 Hz into
    the band) only the unstable-side start converged (the stable-side one stalled: the FEM's
    stable branch there is not where the ROM's is), so the fit has 5 distinct orbits, defined, no
    fallback. Were both starts converged onto that one orbit (q_pp equal, below SAME_ORBIT_RTOL),
    the fit would see it once; were only that pair converged, the fold would have one distinct
    orbit: the fixed-frequency fit is undefined and the FEM continuation is started from the
    stable-side probe farthest into the band whose orbit converged; its fold then scores the fold,
    and without one the fold stays missing."""
    small = json.loads((BASELINE.parent / "envelope_small.json").read_text())["reference"]
    rp = next(p for p in small["points"] if (p["v_dc_v"], p["v_ac_v"]) == (30.0, 0.1))
    ref, orbits = rp["rom_ref"], rp["orbits"]
    run = list(zip(fp.fem_probes(ref), orbits))
    fold = ref["folds"][0]
    conv = [(pr, o) for pr, o in run if pr["role"] == "fold1" and o["outcome"] == "converged"]
    assert len(conv) == 5 and len(fp._distinct(conv)) == 5
    assert fp.fold_fallbacks(ref, orbits) == []
    inner = [(pr, o) for pr, o in run
             if pr["role"] == "fold1" and abs(pr["freq_hz"] - fold["freq_hz"]) == pytest.approx(0.2, abs=1e-6)]
    assert [(pr["rom_stable"], o["outcome"]) for pr, o in inner] == [(True, "not-converged"), (False, "converged")]
    # both starts on the one orbit: counted once
    one = inner[1][1]
    orbits_2 = [dict(one) if o is inner[0][1] else o for _, o in run]
    conv_2 = [(pr, o) for pr, o in zip(fp.fem_probes(ref), orbits_2) if pr["role"] == "fold1" and o["outcome"] == "converged"]
    assert len(conv_2) == 6 and len(fp._distinct(conv_2)) == 5
    # only the collapsed pair converged: one distinct orbit, the continuation's start
    kept = {id(orbits_2[k]) for k, (pr, o) in enumerate(run) if o is inner[0][1] or o is inner[1][1]}
    orbits_1 = [o if id(o) in kept or pr["role"] != "fold1" else {**o, "outcome": "not-converged"}
                for (pr, _), o in zip(run, orbits_2)]
    fb = fp.fold_fallbacks(ref, orbits_1)
    assert [r for r, _, _ in fb] == ["fold1"]
    _, probe, _ = fb[0]
    assert probe["rom_stable"] and abs(probe["freq_hz"] - fold["freq_hz"]) == pytest.approx(0.2, abs=1e-6)
    cont = {"outcome": "fold", "freq_hz": 30256.79, "q_pp": 0.3056, "p_pp": 0.004, "mu_max": 1.0}
    fem = fp._fem_peak_and_folds(ref, orbits_1, {"fold1": cont})
    assert fem["folds"]["fold1"]["source"] == "continuation" and fem["folds"]["fold1"]["freq_hz"] == 30256.79
    assert fem["folds"]["fold2"]["source"] == "orbits"
    none = fp._fem_peak_and_folds(ref, orbits_1, {"fold1": {"outcome": "no-fold", "message": "x"}})
    assert none["folds"]["fold1"]["freq_hz"] is None


def test_small_orbit_tolerance_is_the_maps_noise_floor():
    """The orbit tolerance rises above 1e-8 only below q_pp = 0.02 g (ORBIT_NOISE_G / q_pp):
    at 0.89 V / 0.05 V (q_pp 2.9e-3 g) 6.9e-8, above the full-Newton stalls 1.5-3.3e-8 seen
    there; at 4.2e-3 g (0.072 V, converged to 6-9e-9) 4.8e-8."""
    assert fp.orbit_tol_for(1e-8, 0.1) == 1e-8
    assert fp.orbit_tol_for(1e-8, 0.02) == pytest.approx(1e-8)
    assert fp.orbit_tol_for(1e-8, 2.899e-3) == pytest.approx(6.9e-8, rel=1e-3)
    assert fp.orbit_tol_for(5e-8, 0.1) == 5e-8


@pytest.mark.slow
def test_stability_loss_point_is_scored_by_labels_either_side():
    """35.592 V / 2 V with the default map's reference (N = 3) and FEM (8 elements, 600 steps):
    the widened FRC's stable branch ends in a period doubling (no resonance peak). Its probes are
    the curve points one step before and at the last stable point and two past it, labelled by
    the ROM (stable, stable, unstable, unstable). On the beam the orbits at the last stable point
    and the next carry the same labels (the multiplier nearest -1: the pair -0.968 -/+ 0.133i,
    |mu| 0.9775, and -1.1761 real, ROM -1.1765): the FEM's multiplier too leaves through -1 between them, so
    the stability error is 0. (With N = 1 and 2 elements the FEM orbit at the ROM's last stable
    point is already unstable, |mu| 1.23: the labels then disagree, a model difference.)"""
    from gyroval.rom.model import GyroscopeROM
    from gyroval.validation.tasks.fem import beam_initial, fem_modes, fem_orbit

    p = default_params().replace(v_dc_v=35.592, v_ac_v=2.0)
    r = ep.rom_point(p.to_dict(), 3, True)
    assert r["peak"]["at"] == "stability-loss" and "period-doubling" in r["peak"]["reason"]
    probes = r["probes"]
    assert [pr["role"] for pr in probes] == ["loss"] * 4
    assert [pr["rom_stable"] for pr in probes] == [True, True, False, False]
    assert all(pr["check_label"] for pr in probes)
    ratio = fp.freq_ratio(r["statics"], fem_modes(p.replace(v_ac_v=0.0, omega_rad_s=0.0).to_dict(), 8))
    k = GyroscopeROM(p).kappa_s
    for pr in probes[1:3]:
        o = fem_orbit(p.to_dict(), pr["freq_hz"] / ratio, 2.0, 8, beam_initial(pr["x"], k), 600, 1e-8, 60)
        assert o["outcome"] == "converged"
        assert (o["mu_max"] < 1.0) == pr["rom_stable"]
        mu = np.array([complex(*m) for m in o["multipliers"]])
        neg = mu[np.argmin(mu.real)]   # the multiplier nearest -1 (another pair has |mu| 0.9776 too)
        if pr["rom_stable"]:
            assert neg.real == pytest.approx(-0.9684, abs=2e-3) and abs(neg) == pytest.approx(0.9775, abs=2e-3)
        else:
            assert abs(neg.imag) < 1e-6 and neg.real == pytest.approx(-1.1763, abs=2e-3)


@pytest.mark.slow
def test_flat_fold_is_located_by_the_fem_continuation(tmp_path):
    """The default grid's corner 35.592 V / 0.05 V through the CLI (N = 3, 8 elements, as the
    default map): its lower fold is flat, runs no probe orbits and is located by the FEM's fold
    continuation, 0.58 Hz into the band from the ROM's at equal detuning: fold detuning error
    5.22e-4 (three runs: full-Newton map at 3e-8, modified at 3e-8 and at 1e-7, within 1e-7
    of each other; tolerance 5e-6 for the corrector's 1e-7); the upper fold from the probes'
    orbits, 1.40e-4 (the continuation from its stable side: 1.4003e-4). The point is scored and
    within 1e-3."""
    from gyroval.validation.cli import main

    out = tmp_path / "env"
    assert main(["envelope", "--vdc", "35.592", "--vac", "0.05", "--modes", "3", "--elements", "8", "--budget", "0",
                 "--workers", "1", "--out", str(out)]) == 0
    doc = json.loads((out / "envelope.json").read_text())
    (p,) = doc["points"]
    assert p["fem_fold_source"] == {"fold1": "continuation", "fold2": "orbits"}
    assert p["errors"]["fold1_freq"] == pytest.approx(5.22e-4, abs=5e-6)
    assert p["errors"]["fold2_freq"] == pytest.approx(1.40e-4, abs=5e-6)
    assert p["errors"]["stability"] == 0.0 and p["within_tolerance"]
    assert doc["scoring"]["N3"]["unscored"] == 0
