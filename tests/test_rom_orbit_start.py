"""The ROM start of an orbit (rom.orbit.start_state): one shooting solve for the crossing the
start names, the same state as correcting every crossing (RomOrbitFinder.at)."""

import numpy as np
import pytest

from gyroval.rom.model import GyroscopeROM
from gyroval.rom.orbit import RomOrbitFinder, start_state
from gyroval.rom.params import DeviceParams

FREQ_HZ = 34669.114   # 1 V: three ROM orbits (lower, unstable, upper)


@pytest.fixture(scope="module")
def finder():
    f = RomOrbitFinder(GyroscopeROM(DeviceParams()))
    f.curve(1.0)
    return f


def test_each_start_is_the_state_of_its_label_bit_for_bit(finder, monkeypatch):
    """Same guess, same solver: equality is exact; and exactly one shooting solve per start."""
    orbits = finder.at(FREQ_HZ, 1.0)
    assert sorted(orbits) == ["rom-lower", "rom-unstable", "rom-upper"]
    shoot, calls = finder._shoot, []
    monkeypatch.setattr(finder, "_shoot", lambda *a: calls.append(a) or shoot(*a))
    for label, x in orbits.items():
        calls.clear()
        assert np.array_equal(start_state(finder, FREQ_HZ, 1.0, label), x)
        assert len(calls) == 1


def test_a_failed_correction_leaves_only_its_own_label_out(finder, monkeypatch):
    """Labels follow the curve's crossings: if the lowest crossing's shooting fails, 'rom-lower'
    is missing (an error naming the available starts), and the others keep their states."""
    full = finder.at(FREQ_HZ, 1.0)
    lowest = finder._crossings(FREQ_HZ, 1.0)[0][1]
    shoot = finder._shoot
    monkeypatch.setattr(finder, "_shoot",
                        lambda f, v, g: None if np.array_equal(g, lowest) else shoot(f, v, g))
    orbits = finder.at(FREQ_HZ, 1.0)
    assert sorted(orbits) == ["rom-unstable", "rom-upper"]
    for label in orbits:
        assert np.array_equal(orbits[label], full[label])
        assert np.array_equal(start_state(finder, FREQ_HZ, 1.0, label), full[label])
    with pytest.raises(Exception, match="no such orbit.*available: rom-unstable, rom-upper"):
        start_state(finder, FREQ_HZ, 1.0, "rom-lower")
