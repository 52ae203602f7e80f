"""The ROM's frequency-response curve (FRC) overlaid on FEM periodic orbits, plotted.

The default device at V_DC = 10 V, Omega = 100 rad/s, v_ac = 0.1 V (below the cusp: one
stable branch). The ROM's FRC over +-1 % of the drive resonance by pseudo-arclength
continuation (RomModel.frequency_response); three FEM periodic orbits (2 elements, 120 steps per
period, period-corrected) below, at and above the resonance, each compared with the ROM orbit at
equal detuning: the FEM at f / r, r = f_ROM / f_FEM the ratio of their linear drive frequencies at
Omega = 0 (the FEM's 2-element mesh puts its resonance 2e-5 higher; at equal frequency that
shift, amplified by Q = 200 on the flanks, would dominate the comparison).

Checked: every FEM orbit converges, its drive peak-to-peak amplitude is within 1e-3 of the ROM's
(the envelope's tolerance; the rest is the mesh, the 120 steps and the model form), the stability
labels agree, and the FRC passes through the ROM orbits.

    python examples/frc_overlay.py [--out DIR]
"""

import argparse
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from gyroval.fem.protocol_model import FemProtocolModel  # noqa: E402
from gyroval.rom.device import Device, OperatingPoint  # noqa: E402
from gyroval.rom.frc import FrcOptions  # noqa: E402
from gyroval.rom.interface import RomModel  # noqa: E402

TOLERANCE = 1e-3


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("examples-out"), help="output folder (default: examples-out)")
    args = ap.parse_args()

    device, op = Device(), OperatingPoint(10.0, v_ac_v=0.1, omega_rad_s=100.0)
    rom, fem = RomModel(device), FemProtocolModel(device, elements=2, steps_per_period=120)
    curve = rom.frequency_response(op, FrcOptions(span=0.01))
    f_curve = curve.array("freq_hz")
    qpp_curve = curve.array("q_max") - curve.array("q_min")
    stable = curve.array("stable")
    op0 = op.replace(omega_rad_s=0.0)
    ratio = rom.frequencies(op0).drive_hz / fem.frequencies(op0).drive_hz
    f_res = rom.frequencies(op).drive_hz
    print(f"ROM FRC: {len(curve.points)} orbits, {f_curve.min():.1f}..{f_curve.max():.1f} Hz ({curve.stop_reason}); "
          f"f_ROM / f_FEM = 1 {ratio - 1:+.2e}")
    assert np.all(np.diff(f_curve) > 0), "below the cusp the FRC is single-valued in frequency"

    rows = []
    for f in (f_res - 150.0, f_res, f_res + 150.0):
        r = rom.periodic_orbit(op, f)
        o = fem.periodic_orbit(op, f / ratio, tol=5e-8, max_periods=60, end_state=False)
        rows.append({"freq_hz": f, "fem_freq_hz": f / ratio, "fem_outcome": o.outcome.value,
                     "fem_q_pp": o.q_max - o.q_min, "rom_q_pp": r.q_max - r.q_min, "fem_stable": o.stable,
                     "rom_stable": r.stable, "fem_residual": o.residual,
                     "frc_q_pp": float(np.interp(f, f_curve, qpp_curve))})
        row = rows[-1]
        row["rel_error"] = row["rom_q_pp"] / row["fem_q_pp"] - 1
        print(f"f = {f:.2f} Hz: FEM q_pp {row['fem_q_pp']:.6f} g ({row['fem_outcome']}, residual "
              f"{row['fem_residual']:.1e}), ROM {row['rom_q_pp']:.6f} g, ROM error {row['rel_error']:+.1e} "
              "(mesh, integrator, model form)")
        assert o.outcome.reached and o.residual < 5e-8, row
        assert abs(row["rel_error"]) < TOLERANCE, row
        assert o.stable == r.stable, row
        # the FRC's collocation orbits and the shooting orbit agree; linear interpolation between
        # FRC points (~4.6 Hz apart) adds at most 1e-3 at the peak's curvature
        assert abs(row["frc_q_pp"] / row["rom_q_pp"] - 1) < 1e-3, row

    args.out.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(6, 3.8))
    ax.plot(f_curve, np.where(stable, qpp_curve, np.nan), "-", color="C0", label="ROM FRC (stable)")
    if not stable.all():
        ax.plot(f_curve, np.where(stable, np.nan, qpp_curve), "--", color="C0", label="ROM FRC (unstable)")
    ax.plot([r["freq_hz"] for r in rows], [r["fem_q_pp"] for r in rows], "o", color="C3",
            label="FEM orbit, 2 elements (equal detuning)")
    ax.set(xlabel="drive frequency (Hz)", ylabel="drive peak-to-peak q (gap units)",
           title="V_DC = 10 V, Omega = 100 rad/s, v_ac = 0.1 V")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(args.out / "frc_overlay.png", dpi=100)
    plt.close(fig)
    (args.out / "frc_overlay.json").write_text(json.dumps({"freq_ratio_rom_over_fem": ratio, "orbits": rows},
                                                          indent=1))
    print(f"wrote {args.out / 'frc_overlay.png'}, {args.out / 'frc_overlay.json'}")


if __name__ == "__main__":
    main()
