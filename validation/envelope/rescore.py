"""The envelope's ROM side recomputed (in this process) against the FEM reference stored in an
envelope baseline: what `gyroval regress --baseline envelope_*.json` compares with it."""

from __future__ import annotations

from gyroval.rom.params import DeviceParams
from gyroval.validation.envelope.metrics import metrics_of
from gyroval.validation.envelope.run import score_point
from gyroval.validation.envelope.settings import EnvelopeSettings
from gyroval.validation.tasks.executors import execute


def rom_against_reference(baseline: dict, params: DeviceParams | None = None) -> dict:
    """The envelope's metrics with the ROM recomputed (in this process) against the stored FEM."""

    params = params or DeviceParams.from_dict(baseline["device"])
    s = EnvelopeSettings(**{k: tuple(v) if isinstance(v, list) else v for k, v in baseline["settings"].items()})
    ref = baseline["reference"]
    points = []
    for rp in ref["points"]:
        dev = params.replace(v_dc_v=rp["v_dc_v"], v_ac_v=rp["v_ac_v"], omega_rad_s=rp["omega_rad_s"]).to_dict()
        fem = ref["fem_by_vdc"][f"{rp['v_dc_v']:g}"]
        for n in s.modes:
            inp = {"device": dev, "n_modes": n, "probes": False}
            if s.frc_max_span != EnvelopeSettings.frc_max_span:
                inp["frc_max_span"] = s.frc_max_span
            rom = execute("gyroval.validation.envelope.points:rom_point", inp)
            points.append(score_point(rom, rp["rom_ref"], fem["modes"], fem["static"], ref["fem_pullin_v"], rp["orbits"],
                                      (rp["v_dc_v"], rp["v_ac_v"], rp["omega_rad_s"], n), s.tolerance,
                                      rp.get("fem_folds")))
    return {"metrics": metrics_of(points, s.modes)}
