"""`gyroval rate`: the ROM's rate response (rom.rate) written as rate.json, rate.csv and rate.png,
optionally checked against FEM periodic orbits (validation.checks.rate)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from gyroval.rom.params import DeviceParams
from gyroval.validation.cli import inputs as checks
from gyroval.validation.cli.inputs import CliError
from gyroval.validation.cli.common import (
    add_device_options, add_fem_check_options, add_json_option, check_int_options, device_params, emit)
from gyroval.validation.jsonutil import jsonable
from gyroval.validation.files import atomic_write_text, save_figure

NAME = 'rate'
HELP = ("sense response against the rotation rate (continuation in Omega): scale factor, nonlinearity, "
        "quadrature; rate.json/csv/png")

CSV_KEYS = ("omega_rad_s", "sense_amplitude_m", "sense_end_amplitude_m", "sense_phase_rad", "sense_rate_part_m",
            "sense_quadrature_part_m", "drive_amplitude_m", "p_max", "p_min", "q_max", "q_min", "stable")


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_device_options(p)
    add_json_option(p)
    p.add_argument("--omega-max", type=float, default=100.0, metavar="R", help="largest rate, rad/s (default 100)")
    p.add_argument("--fit-max", type=float, metavar="R", help="scale-factor fit over 0..R rad/s (default --omega-max)")
    p.add_argument("--freq-hz", type=float, metavar="F", help="drive frequency, Hz (default: the drive resonance)")
    p.add_argument("--modes", type=int, default=1, metavar="N", help="ROM modes per bending plane, 1..8 (default 1)")
    add_fem_check_options(p, 4, "FEM beam elements of the check", type=int, default=0, metavar="N",
                          help="check N rates against FEM periodic orbits (default 0: none)")


def run(args: argparse.Namespace) -> None:
    emit(args, *_run(args, device_params(args)))


def _run(args: argparse.Namespace, params: DeviceParams) -> tuple[dict, str]:
    """(JSON data, text) of one rate response; files written to --out."""
    from gyroval.rom.model import GyroscopeROM
    from gyroval.rom.rate import RateOptions, rate_response

    out = checks.check_out_dir(args.out)
    check_int_options(args, "--modes", "--fem-check", "--elements")
    if args.freq_hz is not None:
        checks.check_frequency(args.freq_hz, "--freq-hz", params)
    lim = checks.spin_limit_rad_s(params)
    for value, option in ((args.omega_max, "--omega-max"), (args.fit_max, "--fit-max")):
        if value is not None and not (value >= sys.float_info.min and value < lim):
            raise CliError(f"{option} = {value!r}: out of range, allowed (0, {lim:.6g}) rad/s (a positive rate below "
                           f"the spin-softening limit {lim:.6g} rad/s)")
    options = RateOptions(omega_max_rad_s=args.omega_max, fit_max_rad_s=args.fit_max, freq_hz=args.freq_hz,
                          v_ac_v=params.v_ac_v)
    checks.make_out_dir(out)
    res = rate_response(GyroscopeROM(params, n_modes=args.modes), options)
    data = {"device": params.to_dict(), "modes": args.modes, **res.to_dict()}
    if args.fem_check:
        from gyroval.validation.checks.rate import fem_rate_checks  # exudyn loads only for the FEM check

        data["fem_check"] = fem_rate_checks(params, res, args.fem_check, args.elements)
    rows = [",".join(CSV_KEYS)] + [",".join(repr(float(getattr(p, k))) if k != "stable" else str(int(p.stable))
                                            for k in CSV_KEYS) for p in res.points]
    atomic_write_text(out / "rate.csv", "\n".join(rows) + "\n")
    atomic_write_text(out / "rate.json", json.dumps(jsonable(data), indent=1))
    plot_rate(res, out / "rate.png", data.get("fem_check"))
    return data, _text(res, data.get("fem_check"), out)


def _text(res, fem: dict | None, out: Path) -> str:
    lines = [f"rate response at {res.freq_hz:.6f} Hz, v_ac = {res.v_ac_v:g} V: {len(res.points)} orbits, "
             f"end: {res.stop_reason}",
             f"scale factor {res.scale_factor_m_per_rad_s:.6g} m/(rad/s) = {res.scale_factor_per_rad_s:.6g} g/(rad/s) "
             f"(CoM, fit 0..{res.fit_max_rad_s:g} rad/s), nonlinearity {res.nonlinearity_ppm:.4g} ppm of full scale",
             f"rate part {res.rate_part_m_per_rad_s:.6g}, quadrature part {res.quadrature_m_per_rad_s:.6g} m/(rad/s)"]
    if fem:
        for r in fem["rates"]:
            lines.append(f"  FEM at {r['omega_rad_s']:.4g} rad/s: {r['outcome']}, sense {_g(r['sense_rel_diff'], '+.2e')}, "
                         f"drive {_g(r['drive_rel_diff'], '+.2e')} vs ROM (residual {_g(r['residual'], '.2g')})")
        if "scale_factor_rel_diff" in fem:
            lines.append(f"  FEM scale factor {fem['fem_scale_factor_m_per_rad_s']:.6g} m/(rad/s) "
                         f"({fem['scale_factor_rel_diff']:+.2e} vs the ROM's, beam end, half peak-to-peak)")
    lines.append(f"wrote {out / 'rate.json'}, {out / 'rate.csv'}, {out / 'rate.png'}")
    return "\n".join(lines)


def _g(v, spec: str) -> str:
    return "-" if v is None else format(v, spec)


def plot_rate(res, path: Path, fem: dict | None = None) -> Path:
    """Sense CoM amplitude of a rom.rate.RateResponse (with the fit line) and phase against
    Omega; FEM checks as markers."""
    import matplotlib  # the figure backend loads only when a figure is drawn

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax, axp) = plt.subplots(2, 1, figsize=(6.4, 6.0), sharex=True)
    om = res.array("omega_rad_s")
    if len(om):
        st = res.array("stable").astype(bool)
        amp = res.array("sense_amplitude_m") * 1e9
        ax.plot(om, np.where(st, amp, np.nan), "-", color="tab:blue", label="ROM, stable")
        ax.plot(om, np.where(st, np.nan, amp), "--", color="tab:blue", label="ROM, unstable")
        ax.plot(om, res.scale_factor_m_per_rad_s * om * 1e9, ":", color="k",
                label=f"fit through 0 (0..{res.fit_max_rad_s:g} rad/s)")
        axp.plot(om[1:], res.array("sense_phase_rad")[1:], "-", color="tab:blue")
    if fem:
        ok = [r for r in fem["rates"] if r["outcome"] == "converged"]
        ax.plot([r["omega_rad_s"] for r in ok], [r["fem_sense_half_pp_m"] * 1e9 for r in ok], "o", mfc="none",
                color="tab:red", label=f"FEM orbit, {fem['elements']} elements (beam end, half p-p)")
    ax.set_ylabel("sense amplitude, nm (CoM, first harmonic)")
    ax.set_title(f"rate response at {res.freq_hz:.3f} Hz, v_ac = {res.v_ac_v:g} V", fontsize=9)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    axp.set_xlabel("rotation rate Omega, rad/s")
    axp.set_ylabel("sense phase vs drive displacement, rad")
    axp.grid(True, alpha=0.3)
    fig.tight_layout()
    save_figure(fig, path, dpi=120)
    plt.close(fig)
    return path
