"""The solid model's convergence study (docs/solid-model.md, "The convergence study"): the beam
elements' study (gyroval.fem.convergence) carried to the continuum.

Three sequences of reduced-solid settings (the solid model of validation.models.model_for, the basis
from the disk cache fem.solid.basis_cache), each measured at the same operating points:

* ``p``: orders ``orders`` at one graded mesh (``mesh_size_m``, ``grading_levels``);
* ``h``: Netgen mesh sizes ``mesh_sizes_m`` at one order ``h_order``. Netgen's meshes are not
  nested (a finer maxh is a new mesh, and the grading layers shrink with it), so the length scale
  of a setting is the measured h = DOFs^(-1/3) (m^0: a count), not maxh;
* ``modes``: ``mode_counts`` clamped modes of the reduced basis on one mesh and order.

Per setting: the first sense / drive frequencies at rest (V = 0, Omega = 0; Hz); the static CoM
deflections at ``v_dc_v`` (Omega = 0; m); the common-bias static pull-in (V); the 1 V check-point
orbits' extrema (Newton-Krylov from the ROM's upper and lower orbits at ``check_freq_hz`` and
equal detuning, op = (v_dc_v, v_ac_v, omega_rad_s)); optionally (``folds``) the two folds of the
solid's FRC at v_ac (fem.solid.folds via SolidProtocolModel.fold, each started from the ROM's
fold orbit at equal detuning, f_ROM x f_drive,solid / f_drive,ROM at op). Orbits and folds at
``steps_per_period`` for every setting, so the integrator's period error is common to them.
Each quantity of each sequence gets both rate fits of validation.studies.rate_fit.

Resumable: every finished setting is one JSON file in ``rows_dir`` holding its request (device,
solid settings, operating points, steps per period, what was measured); a rerun reads a file
whose request equals its own and measures only the settings without one.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

from gyroval.fem.solid.settings import SolidSettings
from gyroval.fem.states import RomState
from gyroval.rom.device import Device, OperatingPoint
from gyroval.rom.frc import FrcOptions
from gyroval.rom.interface import RomModel
from gyroval.rom.model import GyroscopeROM
from gyroval.validation.files import atomic_write_json
from gyroval.validation.models import model_for

from .rate_fit import fit_rates

#: the quantities of every row (units in the names), in table order
QUANTITIES = ("sense_hz", "drive_hz", "sense_deflection_m", "drive_deflection_m", "pullin_v",
              "upper_p_max", "upper_q_max", "lower_p_max", "lower_q_max", "lower_fold_hz",
              "upper_fold_hz")


@dataclass(frozen=True)
class StudySettings:
    """The three sequences and the operating points (SI). ``solid_modes``: clamped modes of the
    p and h sequences; ``mode_mesh_size_m`` / ``mode_order``: the mesh of the mode sequence."""

    orders: tuple[int, ...] = (2, 3, 4, 5)
    mesh_size_m: float = 5e-6
    mesh_sizes_m: tuple[float, ...] = (10e-6, 7.0710678118654755e-6, 5e-6, 3.5355339059327378e-6, 2.5e-6)
    h_order: int = 2
    grading_levels: int = 3
    solid_modes: int = 2
    mode_counts: tuple[int, ...] = (1, 2, 4, 8)
    mode_mesh_size_m: float = 5e-6
    mode_order: int = 3
    v_dc_v: float = 10.0
    v_ac_v: float = 1.0
    omega_rad_s: float = 100.0
    check_freq_hz: float = 34669.114
    steps_per_period: int = 600
    orbits: bool = True
    folds: bool = False
    sequences: tuple[str, ...] = ("p", "h", "modes")

    def solid(self, sequence: str) -> list[tuple[str, SolidSettings]]:
        """(label, SolidSettings) of each setting of ``sequence``, coarsest first."""
        base = SolidSettings(grading_levels=self.grading_levels, solid_modes=self.solid_modes)
        if sequence == "p":
            return [(f"p{p}", base.replace(mesh_size_m=self.mesh_size_m, order=p)) for p in self.orders]
        if sequence == "h":
            return [(f"h{h * 1e6:.4g}um", base.replace(mesh_size_m=h, order=self.h_order))
                    for h in sorted(self.mesh_sizes_m, reverse=True)]
        return [(f"m{k}", base.replace(mesh_size_m=self.mode_mesh_size_m, order=self.mode_order, solid_modes=k))
                for k in self.mode_counts]

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass
class Row:
    """One setting's measured quantities (QUANTITIES; None where not measured or no result)."""

    sequence: str
    label: str
    settings: dict
    ndof: int
    mesh_elements: int
    h: float                      # DOFs^(-1/3)
    values: dict = field(default_factory=dict)
    notes: dict = field(default_factory=dict)
    basis_source: str = ""
    basis_wall_s: float = 0.0
    cpu_s: float = 0.0
    wall_s: float = 0.0


def _request(device: Device, study: StudySettings, solid: SolidSettings) -> dict:
    return {"device": device.to_dict(), "solid": solid.to_dict(), "v_dc_v": study.v_dc_v, "v_ac_v": study.v_ac_v,
            "omega_rad_s": study.omega_rad_s, "check_freq_hz": study.check_freq_hz,
            "steps_per_period": study.steps_per_period, "orbits": study.orbits, "folds": study.folds}


def rom_folds(device: Device, op: OperatingPoint) -> list[tuple[float, RomState]]:
    """(frequency Hz, ROM state) of each fold of the ROM's FRC at op, lowest first (the starts of
    the solid's fold searches)."""
    rom = GyroscopeROM.of(device, op)
    curve = RomModel(device).frequency_response(op, FrcOptions())
    points = sorted((sp for sp in curve.branch.special_points if sp.type == "fold"), key=lambda sp: sp.par)
    freqs = sorted(d["freq_hz"] for d in curve.folds())   # the same folds in Hz (par: a scaled frequency)
    if len(points) != 2 or len(freqs) != 2:
        raise RuntimeError(f"the ROM's FRC at v_ac = {op.v_ac_v:g} V has {len(freqs)} folds, not the two of a "
                           "bistable band")
    out = []
    for f, sp in zip(freqs, points):
        rs = RomState.from_rom(sp.x0, rom.kappa_s)
        out.append((float(f), RomState(rs.p, rs.q, rs.dp_dt, rs.dq_dt)))
    return out


def measure(device: Device, study: StudySettings, sequence: str, label: str, solid: SolidSettings,
            cache_dir, folds: list | None) -> Row:
    """One setting's Row (module docstring); the basis from ``cache_dir`` (None: built in memory)."""
    t0, c0 = time.perf_counter(), time.process_time()
    model = model_for("solid", device, **asdict(solid), steps_per_period=study.steps_per_period, cache_dir=cache_dir)
    basis = model.basis
    info = basis.info
    rest = OperatingPoint(0.0, v_ac_v=0.0, omega_rad_s=0.0)
    fr = model.frequencies(rest)
    st = model.statics(OperatingPoint(study.v_dc_v, v_ac_v=0.0, omega_rad_s=0.0))
    vals = {"sense_hz": fr.sense_hz, "drive_hz": fr.drive_hz, "sense_deflection_m": st.sense_deflection_m,
            "drive_deflection_m": st.drive_deflection_m, "pullin_v": st.pullin_voltage_v}
    notes = {"pullin": st.details.get("pullin_message", "")}
    op = OperatingPoint(study.v_dc_v, v_ac_v=study.v_ac_v, omega_rad_s=study.omega_rad_s)
    # a ROM orbit starts on the solid's first sense and drive clamped modes: with one clamped
    # mode the drive plane has only its static mode, so no orbit or fold is started
    dynamic = study.orbits and solid.solid_modes >= 2
    if study.orbits and not dynamic:
        notes["orbits"] = "not started: solid_modes = 1 has no clamped drive mode to start a ROM orbit on"
    for branch in ("upper", "lower") if dynamic else ():
        o = model.periodic_orbit(op, study.check_freq_hz, f"rom-{branch}", end_state=False)
        ok = o.outcome.value == "converged"
        vals[f"{branch}_p_max"] = o.p_max if ok else None
        vals[f"{branch}_q_max"] = o.q_max if ok else None
        notes[f"{branch}_orbit"] = f"{o.outcome.value}, residual {o.residual:.3g}, {o.periods_integrated} periods"
    if study.folds and dynamic and folds:
        ratio = RomModel(device).frequencies(op).drive_hz / model.frequencies(op).drive_hz
        for name, (f_rom, start) in zip(("lower", "upper"), folds):
            fold = model.fold(op, f_rom / ratio, start)
            vals[f"{name}_fold_hz"] = fold.freq_hz if fold.outcome == "fold" else None
            notes[f"{name}_fold"] = (f"{fold.outcome}, mu {fold.mu}, vertex change {fold.vertex_change_hz} Hz, "
                                     f"{fold.periods} periods {fold.message}").strip()
    vals = {k: (float(v) if v is not None and math.isfinite(v) else None) for k, v in vals.items()}
    ndof = int(info.get("free_dofs", info.get("ndof", 0)))
    return Row(sequence, label, solid.to_dict(), ndof, int(info.get("mesh_elements", 0)), ndof ** (-1.0 / 3.0),
               vals, notes, getattr(model.basis_outcome, "source", ""), float(getattr(model.basis_outcome, "wall_s", 0.0)),
               time.process_time() - c0, time.perf_counter() - t0)


def run_study(device: Device, study: StudySettings, rows_dir: Path, cache_dir=None, progress=None) -> dict:
    """Every sequence's rows (measured, or read back from ``rows_dir``) and fits:
    {"settings", "sequences": {name: {"rows": [...], "fits": {quantity: fit_rates(...)}}}}.
    ``progress``: callable(Row, resumed: bool) after each setting."""
    rows_dir = Path(rows_dir)
    rows_dir.mkdir(parents=True, exist_ok=True)
    folds = None
    if study.folds:
        folds = rom_folds(device, OperatingPoint(study.v_dc_v, v_ac_v=study.v_ac_v, omega_rad_s=study.omega_rad_s))
    out = {"settings": study.to_dict(), "rom_folds_hz": [f for f, _ in folds] if folds else None, "sequences": {}}
    for seq in study.sequences:
        rows = []
        for label, solid in study.solid(seq):
            path = rows_dir / f"{seq}-{label}.json"
            req = _request(device, study, solid)
            row = _read_row(path, req)
            resumed = row is not None
            if row is None:
                row = measure(device, study, seq, label, solid, cache_dir, folds)
                atomic_write_json(path, {"request": req, "row": asdict(row)}, indent=1)
            rows.append(row)
            if progress is not None:
                progress(row, resumed)
        out["sequences"][seq] = {"rows": [asdict(r) for r in rows], "fits": fits_of(seq, rows)}
    p_fits = out["sequences"].get("p", {}).get("fits", {})
    for q, fit in out["sequences"].get("h", {}).get("fits", {}).items():
        ref = p_fits.get(q, {}).get("limit") if p_fits.get(q, {}).get("best") else None
        if ref:   # the h settings against the p sequence's limit (a second, converged reference)
            fit["errors_vs_p_limit"] = [None if r["values"].get(q) is None else (r["values"][q] - ref) / abs(ref)
                                        for r in out["sequences"]["h"]["rows"]]
    return out


def fits_of(sequence: str, rows: list[Row]) -> dict:
    """Per quantity: for the p and h sequences fit_rates over the rows (h = DOFs^(-1/3); the
    geometric variable the order p, or DOFs^(1/3)); for the mode sequence the relative
    differences against the largest count (a truncation, not an asymptotic sequence in a
    smooth parameter: no rate is fitted)."""
    out = {}
    for q in QUANTITIES:
        vals = [r.values.get(q) for r in rows]
        if all(v is None for v in vals):
            continue
        if sequence == "modes":
            out[q] = mode_differences(vals, [r.settings["solid_modes"] for r in rows])
            continue
        h = [r.h for r in rows]
        s = [r.settings["order"] for r in rows] if sequence == "p" else [1.0 / r.h for r in rows]
        out[q] = fit_rates([math.nan if v is None else v for v in vals], h, s)
    return out


def mode_differences(values, counts) -> dict:
    """{"best": None, "reference_modes", "reference", "errors" (relative to the largest count's
    value, None where not measured), "max_from_2" (largest |error| of the counts >= 2 below the
    reference; None with fewer than one)}."""
    ref = values[-1]
    if ref is None or ref == 0:
        return {"best": None, "reason": "no value at the largest mode count", "errors": None}
    errs = [None if v is None else float((v - ref) / abs(ref)) for v in values]
    tail = [abs(e) for e, n in zip(errs[:-1], counts[:-1]) if e is not None and n >= 2]
    return {"best": None, "reason": f"differences against {counts[-1]} clamped modes (no rate: a truncation)",
            "reference_modes": int(counts[-1]), "reference": float(ref), "errors": errs,
            "max_from_2": max(tail) if tail else None}


def _read_row(path: Path, request: dict) -> Row | None:
    """The row stored at ``path`` if its request equals ``request`` (else None: measured again)."""
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    if json.dumps(data.get("request"), sort_keys=True) != json.dumps(json.loads(json.dumps(request)), sort_keys=True):
        return None
    try:
        return Row(**data["row"])
    except TypeError:
        return None
