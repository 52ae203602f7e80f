"""`gyroval envelope --model solid`: the trust map's reference model as the reduced 3D solid
(fem.solid) instead of the beam FEM. Its tasks (validation.tasks.solid.solid_analyses,
each building the solid's basis once): per V_DC the frequencies at Omega = 0, the static CoM
deflection and the pull-in; per grid point the periodic orbits at the reference ROM's probes
(equal detuning, as the beam's: validation.envelope.fem_points.fem_orbit_tasks). The results are
handed to the envelope's scoring in the beam tasks' shapes (validation.tasks.fem)."""

from __future__ import annotations

from gyroval.rom.model import GyroscopeROM
from gyroval.rom.params import DeviceParams
from gyroval.validation.envelope.fem_points import fem_probes
from gyroval.validation.models import EXTREMA
from gyroval.validation.tasks.solid import SOLID_TASKS
from gyroval.validation.tasks.fem import beam_initial
from gyroval.validation.tasks.task import Task


def _solid(settings) -> dict:
    return {"mesh_size_m": settings.solid_mesh_size_m, "order": settings.solid_order,
            "solid_modes": settings.solid_modes, "grading_levels": settings.solid_grading_levels}


def static_task(device: dict, settings) -> Task:
    """The solid at V_DC = device's, Omega = 0: first frequencies, static CoM deflections, pull-in."""
    dev0 = DeviceParams.from_dict(device).replace(omega_rad_s=0.0, v_ac_v=0.0)
    return Task(f"{SOLID_TASKS}:solid_analyses",
                {"device": dev0.to_dict(), "solid": _solid(settings), "steps_per_period": settings.steps_per_period,
                 "modes_vdcs": [dev0.v_dc_v], "static_vdcs": [dev0.v_dc_v], "orbits": [],
                 "orbit_tol": settings.orbit_tol, "orbit_max_periods": settings.orbit_max_periods, "linear": True},
                f"solid statics V_DC={dev0.v_dc_v:g}")


def orbit_task(device: dict, rom_ref: dict, ratio: float, settings) -> Task | None:
    """The solid's periodic orbits at the probes of ``rom_ref`` at equal detuning (f_ROM / ratio),
    each from its ROM orbit mapped onto the solid's first modes, with Floquet multipliers only
    where a label is compared (``check_label``), not at a flat fold's (points.fem_probes: the
    solid has no fold continuation here, such a fold is missing); None without probes."""
    params = DeviceParams.from_dict(device)
    k = GyroscopeROM(params).kappa_s
    orbits = [{"freq_hz": pr["freq_hz"] / ratio, "v_ac_v": params.v_ac_v, "initial": beam_initial(pr["x"], k),
               **({} if pr.get("check_label", True) else {"multipliers": False})}
              for pr in fem_probes(rom_ref)]
    if not orbits:
        return None
    return Task(f"{SOLID_TASKS}:solid_analyses",
                {"device": device, "solid": _solid(settings), "steps_per_period": settings.steps_per_period,
                 "modes_vdcs": [], "static_vdcs": [], "orbits": orbits, "orbit_tol": settings.orbit_tol,
                 "orbit_max_periods": settings.orbit_max_periods, "linear": False},
                f"solid orbits V_DC={params.v_dc_v:g} v_ac={params.v_ac_v:g}")


def static_results(res: dict) -> tuple[dict, dict, float | None]:
    """(modes, static, pull-in voltage) of a static_task result in the beam tasks' shapes
    (fem_modes, fem_static, fem_pullin's voltage); a failed task: both "failed" with its error."""
    if res.get("outcome") != "ok":
        fail = {"outcome": "failed", "error": res.get("error") or res.get("outcome")}
        return fail, fail, None
    lin, st = res["linear"][0], res["static"][0]
    modes = {"outcome": lin["outcome"], "sense_hz": lin["sense_hz"], "drive_hz": lin["drive_hz"]}
    static = {"outcome": "ok" if st["outcome"] == "converged" else st["outcome"],
              "sense_deflection_m": st["sense_deflection_m"], "drive_deflection_m": st["drive_deflection_m"]}
    return modes, static, res["pullin_v"]


def orbit_results(res: dict | None, n: int) -> list[dict]:
    """The ``n`` orbits of an orbit_task result as fem_orbit results (outcome, extrema, mu_max,
    residual, periods); a failed task: n failed orbits."""
    if res is None:
        return []
    if res.get("outcome") != "ok":
        return [{"outcome": "failed", "error": res.get("error"), **{k: None for k in EXTREMA}, "mu_max": None}
                for _ in range(n)]
    return res["orbits"]
