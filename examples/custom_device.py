"""A custom device from a TOML file, validated at its operating point: ROM against FEM.

Reads examples/custom_device.toml (a longer beam and wider gap than the seed's device, V_DC = 8 V,
Omega = 0: the FEM's frequencies are then an eigen solve, no ring-down), builds the single-mode
and the 3-mode ROM and the FEM at 2 and 4 elements, and prints each error with its source:

* mesh: FEM at 2 elements against its Richardson extrapolation from 2 and 4 (cubic ANCF beam
  elements: frequency error ~ h^4, docs/fem-model.md);
* truncation: the single-mode ROM against the 3-mode ROM (docs/rom-derivation.md, section 10);
* model form: what is left, the 3-mode ROM against the extrapolated FEM.

Checked: the ROM's frequency at V_DC = 0 is the exact beam's (exact modes), the FEM converges
to it, and the truncation and model-form errors are within the stated bounds.

    python examples/custom_device.py [--out DIR]
"""

import argparse
import json
from pathlib import Path

from gyroval.fem.protocol_model import FemProtocolModel
from gyroval.rom.interface import RomModel
from gyroval.rom.modes import first_frequencies_hz
from gyroval.rom.params import DeviceParams, load_device

HERE = Path(__file__).resolve().parent


def rel(a: float, b: float) -> float:
    return a / b - 1.0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("examples-out"), help="output folder (default: examples-out)")
    args = ap.parse_args()

    device, op = load_device(HERE / "custom_device.toml")
    rom1, rom3 = RomModel(device, n_modes=1), RomModel(device, n_modes=3)
    fem2, fem4 = FemProtocolModel(device, elements=2), FemProtocolModel(device, elements=4)

    # Frequencies at V_DC = 0: the exact beam (closed form, eq. M1-M4) is the reference of both models
    op0 = op.replace(v_dc_v=0.0)
    exact_hz = float(first_frequencies_hz(DeviceParams.from_parts(device, op0))["sense"][0])
    rom0_hz, fem0_hz = rom1.frequencies(op0).sense_hz, fem4.frequencies(op0).sense_hz
    print(f"V_DC = 0: exact beam {exact_hz:.4f} Hz, ROM {rom0_hz:.4f} Hz, FEM (4 el) {fem0_hz:.4f} Hz")
    # the single-mode ROM uses the exact first mode: its first frequency is the exact one to round-off
    assert abs(rel(rom0_hz, exact_hz)) < 1e-12, rel(rom0_hz, exact_hz)
    # the FEM's mesh error at 4 elements on this beam: 2e-6 (h^4 convergence; 5e-6 bound)
    assert abs(rel(fem0_hz, exact_hz)) < 5e-6, rel(fem0_hz, exact_hz)

    # At the operating point (V_DC = 8 V): frequencies, CoM deflection, static pull-in
    f = {m: model.frequencies(op) for m, model in (("rom1", rom1), ("rom3", rom3), ("fem2", fem2), ("fem4", fem4))}
    s = {m: model.statics(op) for m, model in (("rom1", rom1), ("rom3", rom3), ("fem2", fem2), ("fem4", fem4))}
    rows = {}
    for name, get, order in (("sense frequency (Hz)", lambda m: f[m].sense_hz, 4),
                             ("drive frequency (Hz)", lambda m: f[m].drive_hz, 4),
                             ("sense CoM deflection (m)", lambda m: s[m].sense_deflection_m, 4),
                             ("static pull-in (V)", lambda m: s[m].pullin_voltage_v, 4)):
        r1, r3, e2, e4 = (get(m) for m in ("rom1", "rom3", "fem2", "fem4"))
        fem_ext = e4 + (e4 - e2) / (2**order - 1)          # Richardson, error ~ h^order
        rows[name] = {"rom_n1": r1, "rom_n3": r3, "fem_2el": e2, "fem_4el": e4, "fem_extrapolated": fem_ext,
                      "rom_n1_error": rel(r1, fem_ext),
                      "sources": {"mesh (FEM 2 el)": rel(e2, fem_ext), "truncation (ROM N=1 vs N=3)": rel(r1, r3),
                                  "model form (ROM N=3 vs FEM)": rel(r3, fem_ext)}}
    print(f"{'quantity':26s} {'ROM N=1':>14s} {'FEM (extrap.)':>14s} {'ROM error':>10s}   error by source")
    for name, r in rows.items():
        src = ", ".join(f"{k} {v:+.1e}" for k, v in r["sources"].items())
        print(f"{name:26s} {r['rom_n1']:14.7g} {r['fem_extrapolated']:14.7g} {r['rom_n1_error']:+10.2e}   {src}")

    freq = rows["sense frequency (Hz)"]["sources"]
    defl = rows["sense CoM deflection (m)"]["sources"]
    pull = rows["static pull-in (V)"]["sources"]
    # mesh: 2.8e-5 at 2 elements (h^4: 15x smaller at 4); the statics converge faster than the frequency
    assert 1e-6 < abs(freq["mesh (FEM 2 el)"]) < 1e-4, freq
    # truncation of the CoM flexibility: the single-mode ROM's deflection is 2-4e-3 low on the seed's
    # device (docs/validation.md, mode count) and 2.7e-3 here; its pull-in correspondingly high
    assert -5e-3 < defl["truncation (ROM N=1 vs N=3)"] < -1e-3, defl
    assert 5e-4 < pull["truncation (ROM N=1 vs N=3)"] < 3e-3, pull
    # model form with 3 modes: deflection and frequency within 1e-5, pull-in within 5e-5 (the FEM's
    # bisection tolerance 1e-5 and the extrapolation of a bracket midpoint)
    assert abs(defl["model form (ROM N=3 vs FEM)"]) < 1e-5, defl
    assert abs(freq["model form (ROM N=3 vs FEM)"]) < 1e-5, freq
    assert abs(pull["model form (ROM N=3 vs FEM)"]) < 5e-5, pull

    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "custom_device.json"
    path.write_text(json.dumps({"device": device.to_dict(), "operating": op.to_dict(), "exact_beam_hz": exact_hz,
                                "rows": rows}, indent=1))
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
