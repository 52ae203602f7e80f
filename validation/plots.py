"""Figures (matplotlib, Agg): FRC in the seed's Fig. 2 layout, fold map, overlays."""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from gyroval.validation.files import save_figure  # noqa: E402

SPECIAL_STYLE = {"fold": ("D", "tab:red"), "period-doubling": ("s", "tab:purple"),
                 "neimark-sacker": ("^", "tab:green"), "branch-point": ("P", "tab:orange")}


def _save(fig, path: str | Path, dpi: int = 120) -> Path:
    fig.tight_layout()
    path = Path(path)
    save_figure(fig, path, dpi=dpi)
    plt.close(fig)
    return path


def _finish(fig, ax, path: str | Path, xlabel: str, ylabel: str) -> Path:
    """Axis labels, a light grid, the legend; save (120 dpi)."""
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
    return _save(fig, path, 120)


def _panel(ax, curve: dict, coord: str, title: str) -> None:
    pts = curve["points"]
    f = np.array([p["freq_hz"] for p in pts]) / 1e3
    st = np.array([p["stable"] for p in pts], dtype=bool)  # bool even for a curve without points
    if not pts:
        title = f"{title}: no orbit reachable"
    for ext, marker_size in (("max", 9), ("min", 9)):
        y = np.array([p[f"{coord}_{ext}"] for p in pts])
        ax.plot(f, y, "-", color="0.75", lw=0.6, zorder=1)
        ax.scatter(f[st], y[st], s=marker_size, color="k", zorder=2,
                   label="stable" if ext == "max" else None)
        ax.scatter(f[~st], y[~st], s=marker_size + 6, facecolors="none", edgecolors="tab:blue",
                   zorder=3, label="unstable" if ext == "max" and (~st).any() else None)
    for sp in curve.get("special_points", []):
        if sp["type"] in SPECIAL_STYLE:
            m, c = SPECIAL_STYLE[sp["type"]]
            for ext in ("max", "min"):
                ax.plot(sp["freq_hz"] / 1e3, sp[f"{coord}_{ext}"], m, color=c, ms=6, zorder=4,
                        label=sp["type"] if ext == "max" else None)
    ax.set_title(title, fontsize=9)
    ax.set_xlabel("excitation frequency (kHz)")
    ax.set_ylabel(f"{coord} (max, min) / g")
    handles, labels = ax.get_legend_handles_labels()
    uniq = dict(zip(labels, handles))
    ax.legend(uniq.values(), uniq.keys(), fontsize=7, loc="best")


def plot_frc(curves: Sequence[dict], path: str | Path) -> Path:
    """One row per v_ac, columns p and q (the seed's Fig. 2 (a)-(d) for v_ac = 0.1, 1 V)."""
    n = len(curves)
    fig, axes = plt.subplots(n, 2, figsize=(10, 3.4 * n), squeeze=False)
    letters = "abcdefghijklmnopqrstuvwxyz"
    for i, curve in enumerate(curves):
        for j, coord in enumerate(("p", "q")):
            axis = "sense" if coord == "p" else "drive"
            _panel(axes[i, j], curve, coord,
                   f"({letters[2 * i + j]}) {coord} ({axis}), v_ac = {curve['vac_v']:g} V")
    return _save(fig, path, 130)


def plot_frc_models(fem_curves: Sequence[dict], rom_curves: Sequence[dict], path: str | Path) -> Path:
    """FEM FRC (stable filled, unstable open, special points) with the ROM curve at the same
    v_ac overlaid as a line (``gyroval frc --model fem``)."""
    n = len(fem_curves)
    fig, axes = plt.subplots(n, 2, figsize=(10, 3.4 * n), squeeze=False)
    for i, (curve, rom) in enumerate(zip(fem_curves, rom_curves)):
        f_rom = np.array([p["freq_hz"] for p in rom["points"]]) / 1e3
        for j, coord in enumerate(("p", "q")):
            ax = axes[i, j]
            for ext in ("max", "min"):
                ax.plot(f_rom, [p[f"{coord}_{ext}"] for p in rom["points"]], "-", color="tab:orange", lw=1.0,
                        zorder=0, label="ROM" if ext == "max" else None)
            _panel(ax, curve, coord, f"{coord}, v_ac = {curve['vac_v']:g} V: FEM ({curve['discretisation']}) and ROM")
    return _save(fig, path, 130)


def plot_fold_map(fold_curves: Sequence[dict], path: str | Path, xlabel: str, ylabel: str,
                  title: str = "") -> Path:
    """Fold curves in a parameter plane: the bistable region lies between them."""
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    for fc in fold_curves:
        ax.plot(np.asarray(fc["x"]) / 1e3, fc["y"], "-", lw=1.5, label=fc.get("label"))
        for sp in fc.get("special_points", []):
            if sp["type"] == "cusp":
                ax.plot(sp["x"] / 1e3, sp["y"], "k*", ms=10, label="cusp")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title, fontsize=9)
    handles, labels = ax.get_legend_handles_labels()
    uniq = dict(zip(labels, handles))
    if uniq:
        ax.legend(uniq.values(), uniq.keys(), fontsize=8)
    return _save(fig, path, 130)


BRANCH_COLOR = {"lower": "tab:green", "upper": "tab:red", "single": "tab:orange", "unstable": "tab:purple",
                "none": "0.5"}


def plot_frc_overlay(curves: Sequence[dict], checks: Sequence[dict], path: str | Path) -> Path:
    """ROM FRC (stable filled, unstable open) with the FEM periodic orbits on top."""
    n = len(curves)
    fig, axes = plt.subplots(n, 2, figsize=(11, 3.6 * n), squeeze=False)
    for i, curve in enumerate(curves):
        for j, coord in enumerate(("p", "q")):
            ax = axes[i, j]
            _panel(ax, curve, coord, f"{coord}, v_ac = {curve['vac_v']:g} V: ROM (black/blue) and FEM")
            for r in checks:
                if r["vac_v"] != curve["vac_v"] or r.get(f"fem_{coord}_max") is None:
                    continue
                c = BRANCH_COLOR.get(r["fem_branch"], "tab:gray")
                for ext in ("max", "min"):
                    ax.plot(r["freq_hz"] / 1e3, r[f"fem_{coord}_{ext}"], "x", color=c, ms=8, mew=1.8,
                            label=f"FEM ({r['fem_branch']} branch)" if ext == "max" else None)
            handles, labels = ax.get_legend_handles_labels()
            uniq = dict(zip(labels, handles))
            ax.legend(uniq.values(), uniq.keys(), fontsize=7, loc="best")
            folds = [sp["freq_hz"] for sp in curve["special_points"] if sp["type"] == "fold"]
            if folds:  # zoom on the multivalued band, where the comparison matters most
                lo, hi = min(folds), max(folds)
                w = max(hi - lo, 1.0)
                ax.set_xlim((lo - 4 * w) / 1e3, (hi + 4 * w) / 1e3)
    return _save(fig, path, 120)


def plot_check_errors(checks: Sequence[dict], path: str | Path) -> Path:
    """Largest relative extremum error per checked point, at equal frequency and equal detuning."""
    fig, ax = plt.subplots(figsize=(8, 4))
    for mode, marker in (("abs_freq", "o"), ("detuning", "s")):
        for vac in sorted({r["vac_v"] for r in checks}):
            pts = [(r["freq_hz"], r[mode]["max_rel"]) for r in checks if r["vac_v"] == vac and isinstance(r.get(mode), dict)
                   and r[mode].get("max_rel") is not None]
            if pts:
                f, e = np.array(pts).T
                ax.semilogy(f / 1e3, np.maximum(e, 1e-12), marker, mfc="none" if mode == "detuning" else None,
                            label=f"v_ac = {vac:g} V, {'same frequency' if mode == 'abs_freq' else 'same detuning'}")
    return _finish(fig, ax, path, "excitation frequency (kHz)", "max |FEM - ROM| / orbit scale")


def plot_convergence(rows: Sequence[dict], path: str | Path) -> Path:
    """FEM first-frequency error vs exact against element length (log-log)."""
    fig, ax = plt.subplots(figsize=(6, 4))
    for form in sorted({r["formulation"] for r in rows}):
        rs = [r for r in rows if r["formulation"] == form]
        for key, ls in (("sense_rel_error", "o-"), ("drive_rel_error", "s--")):
            ax.loglog([r["h_m"] * 1e6 for r in rs], [max(abs(r[key]), 1e-16) for r in rs], ls,
                      label=f"{form}, {key.split('_')[0]}")
    return _finish(fig, ax, path, "element length h (um)", "|f_FEM / f_exact - 1|")


def plot_sweeps(curve: dict, sweeps: dict, path: str | Path) -> Path:
    """q peak-to-peak amplitude: the ROM FRC (stable solid, unstable dashed) with the stepwise
    FEM and ROM sweeps up and down and their jump frequencies."""
    fig, ax = plt.subplots(figsize=(8, 4.5))
    pts = curve["points"]
    f = np.array([p["freq_hz"] for p in pts])
    a = np.array([p["q_max"] - p["q_min"] for p in pts])
    st = np.array([p["stable"] for p in pts])
    for k in range(len(pts) - 1):
        ax.plot(f[k:k + 2], a[k:k + 2], "-" if st[k] and st[k + 1] else "--", color="k", lw=1.0,
                label="ROM FRC (stable solid, unstable dashed)" if k == 0 else None)
    style = {("fem", "up"): ("^", "tab:red"), ("fem", "down"): ("v", "tab:blue"),
             ("rom", "up"): (".", "tab:orange"), ("rom", "down"): (".", "tab:cyan")}
    for (model, d), (m, c) in style.items():
        steps = sorted((s for s in sweeps[model][d]["steps"] if s["amplitude"] is not None), key=lambda s: s["freq_hz"])
        settled = [s for s in steps if s["outcome"] == "steady"]
        moving = [s for s in steps if s["outcome"] != "steady"]
        ax.plot([s["freq_hz"] for s in settled], [s["amplitude"] for s in settled], m, color=c,
                ms=7 if model == "fem" else 4, mfc="none" if model == "fem" else None,
                label=f"{model.upper()} sweep {d}")
        if moving:
            ax.plot([s["freq_hz"] for s in moving], [s["amplitude"] for s in moving], "x", color=c,
                    ms=6 if model == "fem" else 3, label=f"{model.upper()} sweep {d}: not settled (last period)")
        j = sweeps[model][f"{d}_jump_hz"]
        if j is not None:
            ax.axvline(j, color=c, lw=0.8, ls=":" if model == "rom" else "-")
    for sp in curve["special_points"]:
        if sp["type"] == "fold":
            ax.plot(sp["freq_hz"], sp["q_max"] - sp["q_min"], "D", color="tab:red", ms=5)
    lo, hi = sweeps["plan"]["f_start_hz"], sweeps["plan"]["f_stop_hz"]
    ax.set_xlim(min(lo, hi), max(lo, hi))
    ax.set_title(f"stepwise sweeps, v_ac = {sweeps['vac_v']:g} V (vertical lines: jumps)", fontsize=9)
    return _finish(fig, ax, path, "excitation frequency (Hz)", "q peak-to-peak / g")
