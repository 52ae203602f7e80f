"""The trust map v2's logic on known inputs (no FEM, no ROM): the adaptive contour refinement
(validation.envelope.refine) against a known tolerance boundary, its budget and its
determinism; the FRC capture's peak classes (validation.envelope.capture) on synthetic
curves; the --resolution and --budget checks. The real ROM cases are under -m slow."""

import math

import pytest

from gyroval.rom.errors import UsageError
from gyroval.rom.frc import FrcCurve, FrcPoint
from gyroval.validation.envelope import refine as rf
from gyroval.validation.envelope.capture import classify, spans_up_to
from gyroval.validation.envelope.settings import EnvelopeSettings, parse_resolution

VDCS = (0.0, 7.118, 14.237, 21.355, 28.474, 35.592)
VACS = (0.05, 0.105, 0.219, 0.457, 0.956, 2.0)


def _refine(inside, budget, res_v=1.0, res_vac=0.10, modes=(1,)):
    """Run the rounds as run._refine does, the verdict of each point from ``inside(v, a, n)``."""
    within = {(v, a, 100.0): {n: inside(v, a, n) for n in modes} for v in VDCS for a in VACS}
    cells, left, rounds = rf.coarse_cells(VDCS, VACS, (100.0,)), budget, 0
    while True:
        keep, split, new, unres = rf.plan_round(cells, within, modes, res_v, res_vac, left)
        if not split:
            return cells, within, unres, budget - left, rounds
        for p in new:
            within[p] = {n: inside(p[0], p[1], n) for n in modes}
        left -= len(new)
        cells = keep + unres + [c for _, subs in split for c in subs]
        rounds += 1


def test_contour_bracketed_to_the_resolution():
    # boundary: within below the line v_ac = 0.3 V * (1 + V_DC / 20 V) (a slanted contour crossing
    # cells in both directions). After refinement every cell edge that the boundary crosses is at most
    # 1 V (constant v_ac) or a ratio 1.1 (constant V_DC) long, and the boundary's crossing on it lies
    # between its ends
    def inside(v, a, n):
        return a < 0.3 * (1 + v / 20.0)

    cells, within, unres, used, rounds = _refine(inside, budget=10_000)
    assert not unres and rounds >= 3
    contour = rf.leaf_summary(cells, within, (1,), 1.0, 0.10)["N1"]
    assert contour and all(c["resolved"] for c in contour)
    for c in contour:
        (v0, v1), (a0, a1) = c["v_dc_v"], c["v_ac_v"]
        for (p, q) in rf._edges((v0, v1, a0, a1, 100.0)):
            if within[p][1] != within[q][1]:
                if p[1] == q[1]:          # edge of constant v_ac: V_DC length
                    assert q[0] - p[0] <= 1.0 + 1e-9
                    v_star = 20.0 * (p[1] / 0.3 - 1)   # the boundary's V_DC at this v_ac
                    assert p[0] <= v_star <= q[0]
                else:                     # edge of constant V_DC: v_ac ratio
                    assert q[1] / p[1] <= 1.1 * (1 + 1e-9)
                    assert p[1] <= 0.3 * (1 + p[0] / 20.0) <= q[1]
    # a vertical boundary is refined in V_DC only: no cell is split in v_ac (no edge of constant V_DC
    # disagrees), 3 bisections of 7.118 V on each of the 6 rows: 18 new points
    cells, within, unres, used, _ = _refine(lambda v, a, n: v < 0.5, budget=10_000)
    assert used == 18 and not unres
    assert all(a1 / a0 > 1.5 for (_, _, a0, a1, _) in cells)


def test_budget_is_respected_and_largest_cells_go_first():
    def inside(v, a, n):
        return a < 0.3 * (1 + v / 20.0)

    full = _refine(inside, budget=10_000)[3]
    for budget in (0, 7, full // 2):
        cells, within, unres, used, _ = _refine(inside, budget=budget)
        assert used <= budget
        assert (used < full) == bool(unres)   # short of the full refinement: cells left unresolved
    # deterministic: the same verdicts give the same cells (the local pool and Dask differ only in
    # where the points run)
    assert _refine(inside, budget=40)[0] == _refine(inside, budget=40)[0]
    # one cell's corners are 5 points of a both-way split; budget 4 leaves the largest cell unsplit
    cells, within, unres, used, _ = _refine(inside, budget=4)
    assert used <= 4


def test_modes_disagreeing_on_different_contours_are_both_refined():
    # N = 1 within only at V_DC = 0 (the static deflection error at every bias), N = 3 below 0.5 V
    def inside(v, a, n):
        return v == 0.0 if n == 1 else a < 0.5

    cells, within, unres, used, _ = _refine(inside, budget=10_000, modes=(1, 3))
    summary = rf.leaf_summary(cells, within, (1, 3), 1.0, 0.10)
    assert summary["N1"] and summary["N3"] and all(c["resolved"] for k in summary for c in summary[k])
    assert max(c["v_dc_v"][1] for c in summary["N1"]) <= 1.0   # N = 1's contour hugs V_DC = 0


def _curve(freqs, amps, stable, folds=(), extra=(), stop="parameter bound reached"):
    pts = [FrcPoint(f, 0.0, 0.0, a / 2, -a / 2, s, []) for f, a, s in zip(freqs, amps, stable)]
    sps = [{"type": "fold", "freq_hz": f, "q_max": a / 2, "q_min": -a / 2, "p_max": 0.0, "p_min": 0.0}
           for f, a in folds] + [{"type": t, "freq_hz": f, "q_max": 0, "q_min": 0} for t, f in extra]
    return FrcCurve(0.1, pts, sps, stop, "collocation", 0.0)


def test_peak_classes_on_known_curves():
    f = [float(x) for x in range(90, 111)]
    lor = [1 / (1 + (x - 100.0) ** 2 / 4) for x in f]
    assert classify([_curve(f, lor, [True] * 21)], (90.0, 110.0))["at"] == "vertex"
    # still growing at the lower end: an edge on the lower side
    grow = [1 / (1 + (x - 80.0) ** 2 / 4) for x in f]
    c = classify([_curve(f, grow, [True] * 21)], (90.0, 110.0))
    assert (c["at"], c["side"]) == ("edge", -1)
    # the largest stable amplitude at a fold
    c = classify([_curve(f, lor, [True] * 21, folds=[(100.0, 1.0)])], (90.0, 110.0))
    assert c["at"] == "fold"
    # the stable branch grows toward low frequency and loses stability (period doubling) inside the
    # window before any fold: no resonance peak (the 35.6 V, 0.219 V case of the default grid)
    stable = [x >= 95 for x in f]
    c = classify([_curve(f, grow, stable, extra=[("period-doubling", 94.5)])], (90.0, 110.0))
    assert c["at"] == "stability-loss" and "period-doubling at 94.5" in c["reason"] and "95.0" in c["reason"]
    # ... or runs into the gap limit
    down = _curve(f[5:][::-1], grow[5:][::-1], [True] * 16, stop="pull-in: the orbit's CoM deflection reached 0.9 g")
    c = classify([down], (90.0, 110.0))
    assert c["at"] == "gap-limit"


def test_spans_and_option_checks():
    assert spans_up_to(0.36) == (0.03, 0.12, 0.36) and spans_up_to(0.03) == (0.03,)
    assert spans_up_to(0.2) == (0.03, 0.12, 0.2)
    assert parse_resolution("1V,10%") == (1.0, 0.10) and parse_resolution("0.5V, 5%") == (0.5, 0.05)
    for bad in ("1,10", "1V", "xV,10%"):
        with pytest.raises(UsageError, match="--resolution"):
            parse_resolution(bad)
    base = dict(vdcs=(10.0,), vacs=(0.1,), omegas=(100.0,))
    for kw, opt in (({"refine_budget": -1}, "--budget"), ({"resolution_v": 0.0}, "--resolution"),
                    ({"resolution_vac": 2.0}, "--resolution"), ({"frc_max_span": 0.6}, "--frc-max-span")):
        with pytest.raises(UsageError, match=opt):
            EnvelopeSettings(**base, **kw)
    # the FEM's step and orbit tolerance follow the mesh (the report's quick and default settings)
    assert (EnvelopeSettings(**base).steps_per_period, EnvelopeSettings(**base).orbit_tol) == (600, 1e-8)
    s4 = EnvelopeSettings(**base, elements=4)
    assert (s4.elements, s4.steps_per_period, s4.orbit_tol) == (4, 300, 5e-8)
    assert math.isclose(EnvelopeSettings(**base).resolution_vac, 0.10)


def test_a_point_whose_fem_orbits_fail_is_named_and_counted():
    """A bistable point whose FEM fold orbits did not converge cannot be scored: its fold and
    peak errors are missing, the message names the orbits' outcome, and envelope.json's
    ``scoring`` counts it with that reason (the statics are still scored)."""
    from gyroval.validation.envelope.run import score_point, scoring_summary, unscored_reason

    statics = {"sense_hz": 34000.0, "drive_hz": 34100.0, "sense_deflection_m": 1e-7, "pullin_v": 39.5,
               "drive_hz_at_omega": 34100.0}
    probes = [{"freq_hz": 34000.0 + i, "q_pp": 0.3, "role": "fold1", "rom_stable": i % 2 == 0, "check_label": True}
              for i in range(6)]
    rom = {"outcome": "ok", "statics": statics, "bistable": True, "folds": [{"freq_hz": 34003.0, "q_pp": 0.3}],
           "peak": {"q_pp": 0.3, "p_pp": 0.01, "at": "fold", "reason": None}, "probes": probes, "message": None,
           "frc": {"peak_at": "fold"}}
    orbits = [{"outcome": "not-converged", "freq_hz": 34000.0 + i, "q_max": None, "q_min": None, "p_max": None,
               "p_min": None, "mu_max": None} for i in range(6)]
    fem_modes = {"outcome": "ok", "sense_hz": 34000.0, "drive_hz": 34100.0}
    p = score_point(rom, rom, fem_modes, {"outcome": "ok", "sense_deflection_m": 1e-7}, 39.5, orbits,
                    (20.0, 0.5, 100.0, 3), 1e-3)
    assert p["outcome"] == "ok" and not p["within_tolerance"]
    assert {"fold1_freq", "peak_drive_amplitude", "stability"} <= set(p["missing"])
    assert p["errors"]["sense_freq"] == 0.0 and p["errors"]["static_deflection"] == 0.0
    assert "6 of 6 FEM orbits did not converge (not-converged)" in p["message"]
    sc = scoring_summary([p], [], (3,))["N3"]
    assert (sc["points"], sc["scored"], sc["unscored"]) == (1, 0, 1)
    assert sc["unscored_points"][0]["reason"] == unscored_reason(p) and "did not converge" in unscored_reason(p)
