"""The gyroscope FRC in AUTO-07p (bifpy) against our engine: folds <= 1e-7, extrema along the curve,
for the single-mode ROM and the two-mode ROM (state size 8; AUTO's equations generated from the
ROM's matrices by validation.adapters.gyroscope_auto)."""

import numpy as np
import pytest

from gyroval.validation.adapters.auto07p import auto_available, frequency_response as auto_frc
from gyroval.rom.frc import FrcOptions, frequency_response
from gyroval.validation.adapters.gyroscope_auto import auto_system
from gyroval.rom.model import GyroscopeROM
from gyroval.rom.params import DeviceParams

pytestmark = pytest.mark.skipif(not auto_available(), reason="AUTO-07p cross-check needs the extra 'auto' and gfortran")

ROMS = {n: GyroscopeROM(DeviceParams(), n_modes=n) for n in (1, 2)}
F_LO, F_HI = 34_550.0, 34_760.0


@pytest.fixture(scope="module", params=[1, 2], ids=["1 mode", "2 modes"])
def both(request):
    ROM = ROMS[request.param]
    ours = frequency_response(ROM, 1.0, FrcOptions(freq_min_hz=F_LO, freq_max_hz=F_HI))
    system = auto_system(ROM, 1.0)
    theirs = auto_frc(system, (float(ROM.om_from_hz(F_LO)), float(ROM.om_from_hz(F_HI))),
                      amplitude="v_ac", amplitude_target=1.0)
    return ours, theirs, ROM


def test_fold_frequencies_agree_with_auto(both):
    ours, theirs, ROM = both
    f_ours = sorted(sp["freq_hz"] for sp in ours.folds())
    f_auto = sorted(float(ROM.hz_from_om(sp.parameters["om_e"])) for sp in theirs.special("LP"))
    assert len(f_ours) == len(f_auto) == 2
    # <= 1e-7 relative (AUTO prints 11 digits; measured agreement ~1e-11)
    np.testing.assert_allclose(f_ours, f_auto, rtol=1e-7)
    assert not theirs.unlabelled  # AUTO labelled every stability change on this curve


def test_extrema_along_the_curve_agree_with_auto(both):
    """At 15 of AUTO's points spread along the curve (stable and unstable), our orbit at AUTO's
    frequency (Newton from our nearest branch point) has AUTO's extrema to 1e-8 (AUTO's collocation
    NTST=60, NCOL=4 and output digits give ~1e-11; our shooting ~1e-12)."""
    from gyroval.rom.continuation import periodic_orbit
    from gyroval.rom.frc import gyroscope_problem
    from gyroval.rom.simulate import orbit_extrema

    ours, theirs, ROM = both
    br = ours.branch
    problem = gyroscope_problem(ROM)
    pts = [pt for pt in theirs.points if pt.x_max is not None]
    picks = [pts[i] for i in np.linspace(0, len(pts) - 1, 15).astype(int)]
    seen_unstable = False
    for pt in picks:
        om = pt.parameters["om_e"]
        d = np.hypot((br.par - om) / np.ptp(br.par), (br.xmax[:, 1] - pt.x_max[1]) / np.ptp(br.xmax[:, 1]))
        k = int(np.argmin(d))
        par = ROM.par(float(ROM.hz_from_om(om)), 1.0)
        x = periodic_orbit(problem, par, x_guess=br.x0[k])
        ext = orbit_extrema(ROM, x, par)
        for i, key in enumerate(("p", "q")):
            assert ext[f"{key}_max"] == pytest.approx(pt.x_max[i], abs=1e-8)
            assert ext[f"{key}_min"] == pytest.approx(pt.x_min[i], abs=1e-8)
        seen_unstable |= pt.stable is False
    assert seen_unstable  # the picks include the unstable middle branch
