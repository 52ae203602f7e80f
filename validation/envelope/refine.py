"""The tolerance contour refined adaptively (docs/validation.md, "Envelope", "Refinement").

Cells are rectangles in (V_DC, v_ac) at one Omega whose four corners are scored points; the
coarse grid's cells come first. A cell edge *disagrees* when, for some mode count N, one end is
within tolerance and the other is not (a point not scored, e.g. dynamic pull-in, counts as not
within, as in the map's contour). A cell is split in V_DC (at the arithmetic midpoint) when one
of its two edges of constant v_ac disagrees and is longer than the V_DC resolution, and in v_ac
(at the geometric midpoint) when one of its edges of constant V_DC disagrees and spans a ratio
above 1 + the v_ac resolution; the new corners are new points, scored like the grid's. Rounds
repeat until no cell needs a split, or until the budget (new points) is spent: a round's cells
are taken largest first (then by V_DC, v_ac) while their new points fit; the rest stay
``unresolved``. Everything depends on the points' verdicts only, so a local pool and a Dask
cluster refine the same cells.
"""

from __future__ import annotations

import math


def _key(v: float) -> float:
    return float(f"{v:.6g}")


def coarse_cells(vdcs, vacs, omegas) -> list[tuple]:
    """The grid's cells (v0, v1, a0, a1, omega), V_DC and v_ac sorted."""
    vd, va = sorted(vdcs), sorted(vacs)
    return [(vd[i], vd[i + 1], va[j], va[j + 1], om) for om in omegas
            for i in range(len(vd) - 1) for j in range(len(va) - 1)]


def _disagree(within: dict, a: tuple, b: tuple, modes) -> bool:
    return any(within[a][n] != within[b][n] for n in modes)


def split_of(cell: tuple, within: dict, modes, res_v: float, res_vac: float) -> tuple[bool, bool]:
    """(split in V_DC, split in v_ac) of ``cell`` given ``within[(vdc, vac, omega)][n]``."""
    v0, v1, a0, a1, om = cell
    c = {(i, j): (v, a, om) for i, v in ((0, v0), (1, v1)) for j, a in ((0, a0), (1, a1))}
    in_v = (v1 - v0) > res_v * (1 + 1e-9) and (
        _disagree(within, c[0, 0], c[1, 0], modes) or _disagree(within, c[0, 1], c[1, 1], modes))
    in_a = a1 / a0 > (1 + res_vac) * (1 + 1e-9) and (
        _disagree(within, c[0, 0], c[0, 1], modes) or _disagree(within, c[1, 0], c[1, 1], modes))
    return in_v, in_a


def children(cell: tuple, in_v: bool, in_a: bool) -> tuple[list[tuple], list[tuple]]:
    """(sub-cells, their corner points (vdc, vac, omega)) of a split."""
    v0, v1, a0, a1, om = cell
    vs = [v0, _key(0.5 * (v0 + v1)), v1] if in_v else [v0, v1]
    as_ = [a0, _key(math.sqrt(a0 * a1)), a1] if in_a else [a0, a1]
    cells = [(vs[i], vs[i + 1], as_[j], as_[j + 1], om) for i in range(len(vs) - 1) for j in range(len(as_) - 1)]
    return cells, [(v, a, om) for v in vs for a in as_]


def plan_round(cells: list[tuple], within: dict, modes, res_v: float, res_vac: float,
               budget: int) -> tuple[list[tuple], list[tuple], list[tuple], list[tuple]]:
    """One round: (cells kept, cells split, new points within ``budget``, cells left unresolved
    for the budget). Cells are taken largest first (V_DC width x log v_ac span), then by position."""
    need = []
    keep = []
    for cell in cells:
        in_v, in_a = split_of(cell, within, modes, res_v, res_vac)
        (need if in_v or in_a else keep).append((cell, in_v, in_a))
    need.sort(key=lambda t: (-(t[0][1] - t[0][0]) * math.log(t[0][3] / t[0][2]), t[0]))
    split, unresolved, new = [], [], []
    seen = set(within)
    for cell, in_v, in_a in need:
        subs, corners = children(cell, in_v, in_a)
        fresh = [p for p in corners if p not in seen and p not in new]
        if len(new) + len(fresh) > budget:
            unresolved.append(cell)
            continue
        new += fresh
        split.append((cell, subs))
    return [c for c, _, _ in keep], split, new, unresolved


def leaf_summary(cells: list[tuple], within: dict, modes, res_v: float, res_vac: float) -> dict:
    """Per N the contour's cells (an edge disagrees for that N), each with ``resolved``: no split
    is needed for it at the resolution."""
    out = {}
    for n in modes:
        rows = []
        for cell in sorted(cells):
            if any(_disagree(within, p, q, (n,)) for p, q in _edges(cell)):
                in_v, in_a = split_of(cell, within, (n,), res_v, res_vac)
                rows.append({"v_dc_v": [cell[0], cell[1]], "v_ac_v": [cell[2], cell[3]], "omega_rad_s": cell[4],
                             "resolved": not (in_v or in_a)})
        out[f"N{n}"] = rows
    return out


def _edges(cell: tuple):
    v0, v1, a0, a1, om = cell
    p = {(i, j): (v, a, om) for i, v in ((0, v0), (1, v1)) for j, a in ((0, a0), (1, a1))}
    return ((p[0, 0], p[1, 0]), (p[0, 1], p[1, 1]), (p[0, 0], p[0, 1]), (p[1, 0], p[1, 1]))
