"""One range per option (validation.ranges): every command that takes FEM beam elements refuses
65 with a one-line usage error naming [1, 64] before any computation, and every --modes refuses
MAX_MODES + 1 naming [1, MAX_MODES]; the table's bounds are rom.model's MAX_MODES and 64."""

import pytest

from gyroval.rom.model import MAX_MODES
from gyroval.validation.cli import main
from gyroval.validation.ranges import ELEMENTS, MODES, RANGES

ELEMENT_COMMANDS = [
    ["modes", "--model", "fem"], ["static", "--model", "fem"], ["simulate", "--model", "fem", "--freq-hz", "34700"],
    ["orbit", "--model", "fem", "--freq-hz", "34700"], ["frc", "--model", "fem", "--out", "{out}"],
    ["rate", "--fem-check", "1", "--out", "{out}"], ["tune", "--out", "{out}"], ["modes-study", "--out", "{out}"],
    ["envelope", "--out", "{out}"], ["report", "--out", "{out}"],
]


def test_the_table_holds_one_range_per_quantity():
    assert (ELEMENTS.lo, ELEMENTS.hi) == (1, 64) and (MODES.lo, MODES.hi) == (1, MAX_MODES)
    assert RANGES["--elements"] is RANGES["--frc-elements"] is RANGES["--sweep-elements"] is ELEMENTS


@pytest.mark.parametrize("argv", ELEMENT_COMMANDS, ids=[a[0] for a in ELEMENT_COMMANDS])
def test_every_elements_option_is_1_to_64(argv, tmp_path, capsys):
    argv = [a.replace("{out}", str(tmp_path / "o")) for a in argv]
    assert main([*argv, "--elements", "65"]) == 2
    err = capsys.readouterr().err.strip()
    assert "65" in err and "[1, 64]" in err and len(err.splitlines()) == 1, err


def test_converge_and_modes_study_meshes_use_the_same_range(tmp_path, capsys):
    assert main(["converge", "--elements", "2", "65", "--formulations", "cable", "--out", str(tmp_path)]) == 2
    assert main(["modes-study", "--frc", "--frc-elements", "65", "--out", str(tmp_path)]) == 2
    errs = capsys.readouterr().err.strip().splitlines()
    assert len(errs) == 2 and all("[1, 64]" in e for e in errs), errs


@pytest.mark.parametrize("argv", [["modes"], ["static"], ["rate", "--out", "{out}"], ["folds", "--out", "{out}"],
                                  ["report", "--out", "{out}"], ["envelope", "--out", "{out}"]])
def test_every_modes_option_is_1_to_max_modes(argv, tmp_path, capsys):
    argv = [a.replace("{out}", str(tmp_path / "o")) for a in argv]
    assert main([*argv, "--modes", str(MAX_MODES + 1)]) == 2
    err = capsys.readouterr().err.strip()
    assert f"[1, {MAX_MODES}]" in err and len(err.splitlines()) == 1, err
