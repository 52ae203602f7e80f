"""Figures of `gyroval envelope` (from envelope.json alone): per N the worst relative error as a
colour map over (V_DC, v_ac) with a log v_ac axis, the tolerance contour, the static pull-in
line, the bistable region above the fold map's cusp, the dynamic pull-in (and no-equilibrium)
cells, "?" on cells with a missing error, the refinement's points and contour cells, and the
default operating point; the same side by side; the smallest N within tolerance."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from gyroval.validation.files import save_figure

HATCH = {"dynamic-pull-in": ("////", "tab:red"), "no-equilibrium": ("xx", "0.4"), "failed": ("..", "k")}


def _edges(v: np.ndarray, log: bool) -> np.ndarray:
    """Cell edges around sorted centres ``v`` (geometric midpoints when ``log``)."""
    w = np.log(v) if log else v
    if w.size == 1:
        e = np.array([w[0] - 0.5, w[0] + 0.5]) if log else np.array([w[0] - 1.0, w[0] + 1.0])
    else:
        mid = 0.5 * (w[1:] + w[:-1])
        e = np.concatenate([[2 * w[0] - mid[0]], mid, [2 * w[-1] - mid[-1]]])
    return np.exp(e) if log else e


def _grid(doc: dict, n: int, omega: float):
    s = doc["settings"]
    vdc, vac = np.array(sorted(s["vdcs"])), np.array(sorted(s["vacs"]))
    worst = np.full((vac.size, vdc.size), np.nan)
    outcome = np.full((vac.size, vdc.size), "", dtype=object)
    for p in doc["points"]:
        if p["modes"] == n and p["omega_rad_s"] == omega:
            i, j = int(np.searchsorted(vac, p["v_ac_v"])), int(np.searchsorted(vdc, p["v_dc_v"]))
            outcome[i, j] = "missing" if p["outcome"] == "ok" and p.get("missing") else p["outcome"]
            if p["worst_rel_error"] is not None:
                worst[i, j] = max(p["worst_rel_error"], 1e-12)
    return vdc, vac, worst, outcome


def draw_map(ax, doc: dict, n: int, omega: float):
    """One panel: worst error of N modes at ``omega``; returns the colour mesh."""
    from matplotlib.colors import LogNorm
    from matplotlib.patches import Rectangle

    vdc, vac, worst, outcome = _grid(doc, n, omega)
    xe, ye = _edges(vdc, False), _edges(vac, True)
    mesh = ax.pcolormesh(xe, ye, np.ma.masked_invalid(worst), norm=LogNorm(1e-6, 1e-1), cmap="viridis",
                         shading="flat")
    tol = doc["tolerance"]
    if vdc.size > 1 and vac.size > 1 and np.isfinite(worst).sum() >= 4:
        # unscored cells and cells with a missing error count as outside the tolerance
        inside = np.where(np.isfinite(worst) & (outcome != "missing"), worst, 1.0)
        ax.contour(vdc, vac, np.log10(inside), levels=[np.log10(tol)], colors="w", linewidths=1.8)
    for (i, j), o in np.ndenumerate(outcome):
        if o == "missing":  # scored, but an error that should exist is missing: not within tolerance
            ax.text(vdc[j], vac[i], "?", ha="center", va="center", color="w", fontsize=12, weight="bold")
        elif o in HATCH:
            hatch, colour = HATCH[o]
            ax.add_patch(Rectangle((xe[j], ye[i]), xe[j + 1] - xe[j], ye[i + 1] - ye[i], fill=False,
                                   hatch=hatch, edgecolor=colour, lw=0))
    for key, ls, label in ((f"rom_N{n}", "--", f"static pull-in ROM N={n}"), ("fem", ":", "static pull-in FEM")):
        v = doc["static_pullin_v"].get(key)
        if v:
            ax.axvline(v, color="tab:red", ls=ls, lw=1.2, label=label)
    cusp = sorted((c["v_dc_v"], c["cusp_v_ac_v"]) for c in doc["cusps"]
                  if c["modes"] == n and c["omega_rad_s"] == omega and c["cusp_v_ac_v"] is not None)
    if cusp:
        cx, cy = np.array(cusp).T
        ax.plot(cx, cy, "w-.", lw=1.5, label="cusp (bistable above)")
        ax.fill_between(cx, cy, ye[-1], facecolor="none", hatch="\\\\", edgecolor="w", lw=0, alpha=0.5)
    _draw_refined(ax, doc, n, omega, mesh)
    d = doc["default_point"]
    ax.plot(d["v_dc_v"], d["v_ac_v"], marker="*", ms=14, color="tab:orange", mec="k", ls="", label="default point")
    ax.set_yscale("log")
    ax.set_xlim(xe[0], max(xe[-1], 1.02 * (doc["static_pullin_v"].get(f"rom_N{n}") or 0.0)))
    ax.set_ylim(ye[0], ye[-1])
    ax.set_xlabel("V_DC (V)")
    ax.set_ylabel("v_ac (V)")
    ax.set_title(f"N = {n}, Omega = {omega:g} rad/s (white: tolerance {tol:g})", fontsize=9)
    return mesh


def _draw_refined(ax, doc: dict, n: int, omega: float, mesh) -> None:
    """The refinement's points (filled by worst error: circle within tolerance, cross not) and
    its contour cells for N (thin white outlines; dashed: left at the budget, not resolved)."""
    from matplotlib.patches import Rectangle

    rf = doc.get("refinement") or {}
    for c in (rf.get("contour") or {}).get(f"N{n}", []):
        if c["omega_rad_s"] == omega:
            (v0, v1), (a0, a1) = c["v_dc_v"], c["v_ac_v"]
            ax.add_patch(Rectangle((v0, a0), v1 - v0, a1 - a0, fill=False, edgecolor="w", lw=0.5,
                                   ls="-" if c["resolved"] else "--"))
    pts = [p for p in doc.get("refined_points") or [] if p["modes"] == n and p["omega_rad_s"] == omega]
    for within, marker in ((True, "o"), (False, "X")):
        sel = [p for p in pts if p["within_tolerance"] == within]
        if sel:
            w = [max(p["worst_rel_error"], 1e-12) if p["worst_rel_error"] is not None else 1.0 for p in sel]
            ax.scatter([p["v_dc_v"] for p in sel], [p["v_ac_v"] for p in sel], c=w, cmap=mesh.cmap, norm=mesh.norm,
                       marker=marker, s=18, edgecolors="w", linewidths=0.5, zorder=4,
                       label="refined: within" if within else "refined: not within")


def _suffix(doc: dict, omega: float) -> str:
    return "" if len(doc["settings"]["omegas"]) == 1 else f"_omega{omega:g}"


def plot_all(doc: dict, out: Path) -> dict[str, Path]:
    """envelope_<N>.png per N, envelope_modes.png side by side, envelope_smallest_n.png."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    files: dict[str, Path] = {}
    modes = doc["settings"]["modes"]
    for om in doc["settings"]["omegas"]:
        sfx = _suffix(doc, om)
        for n in modes:
            fig, ax = plt.subplots(figsize=(6.4, 4.8))
            fig.colorbar(draw_map(ax, doc, n, om), ax=ax, label="worst |relative error|")
            ax.legend(fontsize=7, loc="lower left")
            files[f"png_N{n}{sfx}"] = _save(fig, out / f"envelope_{n}{sfx}.png")
        fig, axes = plt.subplots(1, len(modes), figsize=(5.2 * len(modes), 4.4), squeeze=False, sharey=True)
        for ax, n in zip(axes[0], modes):
            mesh = draw_map(ax, doc, n, om)
        fig.colorbar(mesh, ax=list(axes[0]), label="worst |relative error|")
        files[f"png_modes{sfx}"] = _save(fig, out / f"envelope_modes{sfx}.png")
        files[f"png_smallest_n{sfx}"] = _plot_smallest(doc, om, out / f"envelope_smallest_n{sfx}.png")
    return files


def _plot_smallest(doc: dict, omega: float, path: Path) -> Path:
    import matplotlib.pyplot as plt

    s = doc["settings"]
    vdc, vac = np.array(sorted(s["vdcs"])), np.array(sorted(s["vacs"]))
    z = np.full((vac.size, vdc.size), np.nan)
    for r in doc["smallest_modes"]:
        if r["omega_rad_s"] == omega and r["modes"] is not None:
            z[int(np.searchsorted(vac, r["v_ac_v"])), int(np.searchsorted(vdc, r["v_dc_v"]))] = r["modes"]
    fig, ax = plt.subplots(figsize=(6.4, 4.8))
    xe, ye = _edges(vdc, False), _edges(vac, True)
    m = ax.pcolormesh(xe, ye, np.ma.masked_invalid(z), cmap="Blues", vmin=0.5, vmax=max(s["modes"]) + 0.5)
    for (i, j), v in np.ndenumerate(z):
        ax.text(vdc[j], vac[i], "none" if np.isnan(v) else f"{int(v)}", ha="center", va="center", fontsize=8)
    ax.set_yscale("log")
    ax.set_xlabel("V_DC (V)")
    ax.set_ylabel("v_ac (V)")
    ax.set_title(f"smallest N within {doc['tolerance']:g} (Omega = {omega:g} rad/s; none: no N checked is)",
                 fontsize=9)
    fig.colorbar(m, ax=ax, ticks=s["modes"], label="N")
    return _save(fig, path)


def _save(fig, path: Path) -> Path:
    import matplotlib.pyplot as plt

    save_figure(fig, path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path
