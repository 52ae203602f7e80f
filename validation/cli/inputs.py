"""Checks of the CLI's inputs before any computation: output directories and physical ranges.

Every failure is a :class:`~gyroval.rom.errors.UsageError` naming the CLI option (or the TOML
key and file), the value and the allowed range (README "Errors"). The ranges and their constants
are the table of validation.ranges. Nothing here
creates a file or a directory: :func:`check_out_dir` only proves that one can be made.
"""

from __future__ import annotations

import hashlib
import math
import os
import tempfile
from pathlib import Path

from gyroval.rom.errors import UsageError
from gyroval.rom.params import DeviceParams
from gyroval.validation.ranges import (  # the physical ranges (simulate reads MAX_PERIODS_LIMIT here)
    FREQ_LIMIT_FACTOR, MAX_PERIODS_LIMIT, MIN_QUALITY_FACTOR, VOLTAGE_LIMIT_PULLINS)



class CliError(UsageError):
    """A user-facing error: printed as one line, exit code 2."""


def check_out_dir(path: str, option: str = "--out") -> Path:
    """``path`` is a directory or can be created as one; nothing is created here.

    Walks up to the nearest existing ancestor and proves it writable by creating and removing
    a temporary file there (``os.access`` says yes to root on a read-only file system)."""
    if not path or not path.strip():
        raise CliError(f"{option} {path!r}: give a directory name")
    out = Path(path)
    check_name_lengths(out, option)
    if out.exists() and not out.is_dir():
        raise CliError(f"{option} {path}: exists and is not a directory")
    probe = out
    while not probe.exists():
        if probe.parent == probe:
            break
        probe = probe.parent
    if not probe.is_dir():
        raise CliError(f"{option} {path}: cannot create a directory under '{probe}' (not a directory)")
    try:
        with tempfile.TemporaryFile(dir=probe):
            pass
    except OSError as exc:
        raise CliError(f"{option} {path}: cannot write under '{probe}' ({exc.strerror})") from None
    return out


def check_name_lengths(path: Path, option: str) -> None:
    """Every component of ``path`` within the file system's NAME_MAX, the whole within PATH_MAX."""
    try:
        name_max, path_max = os.pathconf("/", "PC_NAME_MAX"), os.pathconf("/", "PC_PATH_MAX")
    except (OSError, ValueError):
        name_max, path_max = 255, 4096
    for part in path.parts:
        if len(os.fsencode(part)) > name_max:
            raise CliError(f"{option} {str(path)[:80]}...: the name {part[:40]}... is {len(os.fsencode(part))} bytes "
                           f"long, allowed at most {name_max}")
    if len(os.fsencode(str(path.absolute()))) >= path_max:
        raise CliError(f"{option} {str(path)[:80]}...: the path is longer than {path_max - 1} bytes")


def make_out_dir(out: Path, option: str = "--out") -> Path:
    """Create a directory checked by :func:`check_out_dir` (after the inputs were validated)."""
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise CliError(f"{option} {out}: cannot create directory ({exc.strerror})") from None
    return out


def check_input_file(path: str, option: str) -> str:
    """A readable regular file (a FIFO would block, a directory cannot be read)."""
    p = Path(path)
    if not p.exists():
        raise CliError(f"{option} {path}: no such file")
    if not p.is_file():
        raise CliError(f"{option} {path}: not a regular file")
    if not os.access(p, os.R_OK):
        raise CliError(f"{option} {path}: not readable")
    return path


def _source(option: str, given: bool, field: str, params_file: str | None) -> str:
    """How an error names a value: the CLI option, or the TOML key and its file."""
    if given:
        return option
    return f"{field} in '{params_file}'" if params_file else f"{field} (default)"


def check_voltage(value: float, name: str, v_pullin: float) -> None:
    """|value| <= VOLTAGE_LIMIT_PULLINS static pull-in voltages (``name`` is how to call it)."""
    limit = VOLTAGE_LIMIT_PULLINS * v_pullin
    if not (math.isfinite(value) and abs(value) <= limit):
        raise CliError(f"{name} = {value!r}: out of range, allowed [-{limit:.6g}, {limit:.6g}] V "
                       f"({VOLTAGE_LIMIT_PULLINS:g} static pull-in voltages of {v_pullin:.6g} V)")


def spin_limit_rad_s(params: DeviceParams) -> float:
    """|Omega| at which spin softening cancels the lower mechanical stiffness (k - Omega^2 s = 0)."""
    from gyroval.rom.model import GyroscopeROM

    rom = GyroscopeROM(params.replace(omega_rad_s=0.0))   # the limit does not depend on Omega (no overflow at 1e308)
    c = rom.coeffs
    ratios = [k / s for k, s in ((c.k_p, c.s_p), (c.k_q, c.s_q)) if s > 0]
    return math.sqrt(min(ratios)) / rom.kappa_s if ratios else math.inf


def check_operating_point(params: DeviceParams, given: dict[str, bool], params_file: str | None,
                          vac: bool = True) -> None:
    """V_DC, v_ac and Omega of ``params`` in their physical ranges; ``given`` says which came from
    the options (``{"vdc": True, ...}``) so that the error names the option or the TOML key."""
    from gyroval.validation.models import rom_pullin_voltage_v

    if params.quality_factor < MIN_QUALITY_FACTOR:
        name = _source("--q", given.get("q", False), "quality_factor", params_file)
        raise CliError(f"{name} = {params.quality_factor!r}: out of range, allowed [{MIN_QUALITY_FACTOR:g}, inf) "
                       f"(underdamped first modes)")
    lim = spin_limit_rad_s(params)
    if not abs(params.omega_rad_s) < lim:
        name = _source("--omega", given.get("omega", False), "omega_rad_s", params_file)
        raise CliError(f"{name} = {params.omega_rad_s!r}: out of range, allowed (-{lim:.6g}, {lim:.6g}) rad/s "
                       f"(spin softening cancels the mechanical stiffness at {lim:.6g} rad/s)")
    v_pi = rom_pullin_voltage_v(params)
    check_voltage(params.v_dc_v, _source("--vdc", given.get("vdc", False), "v_dc_v", params_file), v_pi)
    if not params.equal_biases:
        check_voltage(params.v_dc_drive_v, _source("--vdc-drive", given.get("vdc_drive", False), "v_dc_drive_v",
                                                   params_file), v_pi)
    if vac:
        check_voltage(params.v_ac_v, _source("--vac", given.get("vac", False), "v_ac_v", params_file), v_pi)


def mechanical_frequency_hz(params: DeviceParams) -> float:
    """The lower first mechanical frequency (Omega = 0, V = 0) of the ROM, Hz."""
    from gyroval.rom.model import GyroscopeROM

    rom = GyroscopeROM(params)
    c = rom.coeffs
    return float(rom.hz_from_om(min(math.sqrt(c.k_p / c.m_p), math.sqrt(c.k_q / c.m_q))))


def check_frequency(value: float | None, option: str, params: DeviceParams) -> float:
    """An excitation frequency within FREQ_LIMIT_FACTOR of the first mechanical frequency."""
    if value is None or not math.isfinite(value) or value <= 0:
        raise CliError(f"{option} = {value}: must be a positive excitation frequency in Hz")
    f0 = mechanical_frequency_hz(params)
    lo, hi = f0 / FREQ_LIMIT_FACTOR, f0 * FREQ_LIMIT_FACTOR
    if not lo <= value <= hi:
        raise CliError(f"{option} = {value!r}: out of range, allowed [{lo:.6g}, {hi:.6g}] Hz (within a factor "
                       f"{FREQ_LIMIT_FACTOR:g} of the first mechanical frequency {f0:.6g} Hz)")
    return value


def check_count(value: int, option: str, lo: int, hi: int) -> int:
    """An integer option in [lo, hi]."""
    if not lo <= value <= hi:
        raise CliError(f"{option} = {value}: out of range, allowed [{lo}, {hi}]")
    return value


def need_equilibrium(params: DeviceParams, what: str) -> None:
    """Linear frequencies exist only about a static equilibrium: V_DC below pull-in, a usage range."""
    from gyroval.validation.models import model_for

    st = model_for("rom", params.device).statics(params.operating)
    if not st.has_equilibrium:
        biases = f"--vdc = {params.v_dc_v:g}" + ("" if params.equal_biases else
                                                 f", --vdc-drive = {params.v_dc_drive_v:g}")
        raise CliError(f"{biases}: {st.message}; {what} need V_DC below the static pull-in "
                       f"voltage {st.pullin_voltage_v:.6g} V")


def check_vac_list(values: list[float] | None, params: DeviceParams) -> list[float]:
    """Repeated ``--vac`` values, each checked like --vac (finite, <= 10 pull-in voltages)."""
    from gyroval.validation.models import rom_pullin_voltage_v

    v_pi = rom_pullin_voltage_v(params)
    for v in values or []:
        check_voltage(v, "--vac", v_pi)
    return check_distinct_names(list(values or []), "--vac")


def check_distinct_names(values: list[float], option: str) -> list[float]:
    """Repeated values of ``option`` that name files and metrics (``vac{v:g}``, 6 significant
    digits) must give distinct names: two that share one would overwrite each other."""
    seen: dict[str, float] = {}
    for v in values:
        name = f"{v:g}"
        if name in seen:
            raise CliError(f"{option} = {' '.join(repr(x) for x in values)}: {seen[name]!r} and {v!r} share the name "
                           f"'{name}' of their files and metrics; give values that differ in 6 significant digits, "
                           f"each value at most once")
        seen[name] = v
    return values


def check_frc_range(freq_min_hz: float | None, freq_max_hz: float | None, params: DeviceParams) -> None:
    """--freq-min-hz / --freq-max-hz: each a valid excitation frequency, the range (with the
    defaults of rom.frc for the one not given) not empty."""
    from gyroval.rom.frc import FrcOptions, default_range_hz
    from gyroval.rom.model import GyroscopeROM

    if freq_min_hz is None and freq_max_hz is None:
        return
    for value, option in ((freq_min_hz, "--freq-min-hz"), (freq_max_hz, "--freq-max-hz")):
        if value is not None:
            check_frequency(value, option, params)
    lo, hi = default_range_hz(GyroscopeROM(params), FrcOptions.span)
    f_lo = freq_min_hz if freq_min_hz is not None else lo
    f_hi = freq_max_hz if freq_max_hz is not None else hi
    if f_lo >= f_hi:
        raise CliError(f"--freq-min-hz = {f_lo!r}: must be below --freq-max-hz = {f_hi!r} (defaults: "
                       f"{lo:.6g} and {hi:.6g} Hz, +-{FrcOptions.span:.0%} of the drive resonance)")


def device_source(params_file: str | None) -> str:
    """How the report names its device: "built-in Table 1", or the TOML's path and the first
    12 hex digits of its content's SHA-256."""
    if not params_file:
        return "built-in Table 1"
    return f"{params_file} (sha256 {hashlib.sha256(Path(params_file).read_bytes()).hexdigest()[:12]})"


def scheduler_executor(address: str, dask_executor):
    """The Dask executor at ``--scheduler``; a missing extra or an unreachable address is a usage
    error (one line), not a numerical failure or a traceback; so is an empty address."""
    if not address.strip():
        raise CliError(f"--scheduler {address!r}: give a Dask scheduler address tcp://host:port (or drop the option "
                       f"for the local pool)")
    try:
        return dask_executor(address)
    except UsageError:  # already one line naming --scheduler (gyroval.validation.tasks.dask_executor)
        raise
    except (RuntimeError, OSError, ValueError, TypeError) as exc:  # dask: OSError / TimeoutError on connect
        raise CliError(f"--scheduler {address}: {' '.join(str(exc).split()) or type(exc).__name__}") from None
