"""The disk cache of the reduced basis (fem.solid.basis_cache): a second request reads the entry
(bit-identical arrays, the same physics), a changed device or setting is another entry, a
corrupt, truncated or foreign entry is rebuilt and said on stderr, and the write is atomic
(no temporary file is left behind, a failing write leaves the old entry)."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest

pytest.importorskip("ngsolve")

from gyroval.fem.solid import basis_cache as bc  # noqa: E402
from gyroval.fem.solid.settings import SolidSettings  # noqa: E402
from gyroval.rom.device import Device  # noqa: E402

DEVICE = Device()
SETTINGS = SolidSettings(mesh_size_m=5e-6, order=2, grading_levels=0, solid_modes=2)


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """(cache dir, the basis built once, its outcome)."""
    d = tmp_path_factory.mktemp("basis")
    basis, out = bc.cached_basis(DEVICE, SETTINGS, d, note=lambda s: None)
    return d, basis, out


def test_a_second_request_reads_the_same_basis(built):
    d, basis, out = built
    assert out.source == "built" and out.path.exists() and out.path.parent == d
    assert [p.name for p in d.iterdir()] == [out.path.name]          # no temporary file left
    notes = []
    again, hit = bc.cached_basis(DEVICE, SETTINGS, d, build=lambda: pytest.fail("rebuilt"), note=notes.append)
    assert hit.source == "cache" and len(notes) == 1 and "read from the cache" in notes[0]
    for name in ("psi", "stiffness", "mass", "clamped_hz"):
        assert np.array_equal(getattr(basis, name), getattr(again, name)), name
    for group in ("patch_shapes", "points", "invariants"):
        a, b = getattr(basis, group), getattr(again, group)
        assert a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a), group
    assert isinstance(again.invariants["mass"], float) and again.static_dropped == basis.static_dropped
    assert np.array_equal(again.frequencies_hz(), basis.frequencies_hz())
    assert again.patches["sense_patch"].weights_m2.sum() == pytest.approx(DEVICE.eccentricity_m
                                                                           * DEVICE.electrode_height_m, rel=1e-13)


def test_every_setting_and_the_device_are_in_the_key():
    base = bc.cache_key(bc.key_payload(DEVICE, SETTINGS))
    keys = {bc.cache_key(bc.key_payload(DEVICE, SETTINGS.replace(**{f: v})))
            for f, v in (("mesh_size_m", 4e-6), ("order", 3), ("solid_modes", 3), ("grading_levels", 1),
                         ("grading_factor", 0.2), ("material", "cubic"), ("electrode_patch", "face"),
                         ("c44_pa", 80e9), ("crystal_direction", "100"))}
    keys.add(bc.cache_key(bc.key_payload(DEVICE.replace(poissons_ratio=0.3), SETTINGS)))
    assert base not in keys and len(keys) == 10
    payload = bc.key_payload(DEVICE, SETTINGS)
    assert payload["format"] == bc.FORMAT_VERSION and payload["ngsolve"]


@pytest.mark.parametrize("damage", ["flip", "truncate", "tamper", "foreign"])
def test_a_bad_entry_is_rebuilt_and_said(built, tmp_path, damage):
    d, basis, out = built
    entry = tmp_path / out.path.name
    entry.write_bytes(out.path.read_bytes())
    if damage == "flip":       # one byte in the middle of the psi array's data
        raw = bytearray(entry.read_bytes())
        raw[len(raw) // 2] ^= 0xFF
        entry.write_bytes(bytes(raw))
    elif damage == "truncate":
        entry.write_bytes(entry.read_bytes()[:1000])
    elif damage == "tamper":   # a readable zip whose arrays no longer match the header's checksum
        with np.load(entry) as z:
            arrays = {k: z[k] for k in z.files}
        arrays["a1"] = arrays["a1"] * (1 + 1e-15)
        with open(entry, "wb") as f:
            np.savez(f, **arrays)
    else:                      # another device's entry under this key's name
        other = bc.key_payload(DEVICE.replace(poissons_ratio=0.3), SETTINGS)
        bc.write_entry(entry, basis, other)
    with pytest.raises(bc.BadEntry, match={"flip": "unreadable|corrupt", "truncate": "unreadable",
                                           "tamper": "corrupt", "foreign": "foreign"}[damage]):
        bc.read_entry(entry, bc.key_payload(DEVICE, SETTINGS))
    calls, notes = [], []
    again, res = bc.cached_basis(DEVICE, SETTINGS, tmp_path, build=lambda: calls.append(1) or basis,
                                 note=notes.append)
    assert res.source == "rebuilt" and calls == [1]
    assert any("rebuilding" in n for n in notes), notes
    bc.read_entry(entry, bc.key_payload(DEVICE, SETTINGS))       # the rebuilt entry reads back


def test_a_failed_write_leaves_the_old_entry_and_no_temporary(built, tmp_path, monkeypatch):
    d, basis, out = built
    entry = tmp_path / "basis-x.npz"
    bc.write_entry(entry, basis, {"a": 1})
    before = entry.read_bytes()

    def boom(*a, **k):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(bc.os, "replace", boom)
    with pytest.raises(OSError):
        bc.write_entry(entry, basis, {"a": 2})
    assert entry.read_bytes() == before and [p.name for p in tmp_path.iterdir()] == ["basis-x.npz"]
    header = json.loads(bytes(np.load(entry)["header"]).decode())
    assert header["payload"] == {"a": 1}


def test_an_unwritable_cache_dir_is_said_and_the_basis_still_returned(built, tmp_path):
    d, basis, out = built
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    notes = []
    got, res = bc.cached_basis(DEVICE, SETTINGS, blocker / "sub", build=lambda: basis, note=notes.append)
    assert got is basis and res.source == "uncached" and any("not cached" in n for n in notes)


def test_default_dir_follows_xdg(monkeypatch, tmp_path):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert bc.default_cache_dir() == tmp_path / "gyroval" / "solid"
    monkeypatch.delenv("XDG_CACHE_HOME")
    assert bc.default_cache_dir() == type(tmp_path)(os.path.expanduser("~")) / ".cache" / "gyroval" / "solid"
