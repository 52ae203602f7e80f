"""One point of the trust map: the envelope's scoring of (V_DC, v_ac) = (10 V, 0.1 V).

The envelope (`gyroval envelope`, docs/validation.md, "Envelope") scores each grid point and
mode count N by the ROM's relative errors against the FEM (frequencies, static deflection,
pull-in margin, resonance peak amplitudes, stability labels) and calls it within tolerance
when the worst of them is at most the tolerance (1e-3). Here its grid is one point, N = 1 and
3, the FEM at 2 elements (and the envelope's 300 steps per period); its cached tasks and
outputs go to --out.

Checked: the envelope's frequency and static-deflection errors equal the ones computed here
directly through the two models (RomModel, FemProtocolModel), the single-mode ROM is outside
the tolerance by its static deflection (the truncation of the CoM flexibility, 2.3e-3), and
the 3-mode ROM is within it.

    python examples/trust_map_point.py [--out DIR]
"""

import argparse
import json
from pathlib import Path

from gyroval.fem.protocol_model import FemProtocolModel
from gyroval.rom.device import OperatingPoint
from gyroval.rom.interface import RomModel
from gyroval.rom.params import DeviceParams
# the envelope's public entry point (the one import of validation/ in this script)
from gyroval.validation.envelope.run import run_envelope
from gyroval.validation.envelope.settings import EnvelopeSettings

V_DC, V_AC, OMEGA = 10.0, 0.1, 100.0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("examples-out"), help="output folder (default: examples-out)")
    args = ap.parse_args()

    params = DeviceParams()                                  # the built-in device
    settings = EnvelopeSettings(vdcs=(V_DC,), vacs=(V_AC,), omegas=(OMEGA,), modes=(1, 3), elements=2)
    doc = run_envelope(params, settings, args.out / "envelope", progress=False)
    points = {p["modes"]: p for p in doc["points"]}
    for n, p in points.items():
        errs = ", ".join(f"{k} {v:+.1e}" for k, v in p["errors"].items() if v is not None)
        print(f"N = {n}: {p['outcome']}, worst {p['worst_rel_error']:.2e}, "
              f"{'within' if p['within_tolerance'] else 'outside'} tolerance {doc['tolerance']:g} ({errs})")

    # the same errors directly through the model protocol (FEM statics and frequencies at Omega = 0)
    device, op = params.device, OperatingPoint(V_DC, v_ac_v=V_AC, omega_rad_s=OMEGA)
    op0 = op.replace(omega_rad_s=0.0)
    fem = FemProtocolModel(device, elements=settings.elements)
    fem_defl, fem_f = fem.statics(op0, pullin=False).sense_deflection_m, fem.frequencies(op0)
    for n, p in points.items():
        rom = RomModel(device, n_modes=n)
        direct = {"static_deflection": rom.statics(op).sense_deflection_m / fem_defl - 1,
                  "sense_freq": rom.frequencies(op0).sense_hz / fem_f.sense_hz - 1,
                  "drive_freq": rom.frequencies(op0).drive_hz / fem_f.drive_hz - 1}
        for k, v in direct.items():
            assert abs(p["errors"][k] - v) <= 1e-9 * abs(v) + 1e-15, (n, k, p["errors"][k], v)
        assert p["outcome"] == "ok" and not p["missing"] and p["fem_orbits_converged"] == p["fem_orbits"] > 0, p
    one, three = points[1], points[3]
    # N = 1: the static deflection (truncation, -2.27e-3 on this device) is its worst error, above 1e-3
    assert -2.5e-3 < one["errors"]["static_deflection"] < -2.0e-3 and not one["within_tolerance"], one
    assert one["worst_rel_error"] == abs(one["errors"]["static_deflection"]), one
    # N = 3: truncation gone; what is left (mesh, model form, FEM orbit noise) is within 1e-3
    assert abs(three["errors"]["static_deflection"]) < 1e-4 and three["within_tolerance"], three
    assert doc["smallest_modes"] == [{"v_dc_v": V_DC, "v_ac_v": V_AC, "omega_rad_s": OMEGA, "modes": 3}]

    path = args.out / "trust_map_point.json"
    path.write_text(json.dumps({"tolerance": doc["tolerance"], "points": doc["points"]}, indent=1, default=str))
    print(f"wrote {path} (the envelope's files: {args.out / 'envelope'})")


if __name__ == "__main__":
    main()
