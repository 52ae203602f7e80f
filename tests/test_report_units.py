"""The raw-metrics table's units: every ratio metric ("1" in metrics.json) of the shipped report
baselines is shown with what it is relative to, never "1", and docs/validation.md's table
("Units of the metrics") is the code's table, row for row."""

import json
import re
from pathlib import Path

import pytest

from gyroval.validation.report.units import RATIO_UNITS, display_unit

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("baseline", ["default", "quick", "modes"])
def test_every_ratio_metric_has_a_shown_unit(baseline):
    metrics = json.loads((ROOT / "validation" / "baselines" / f"{baseline}.json").read_text())["metrics"]
    ratios = [k for k, v in metrics.items() if v["unit"] == "1"]
    assert len(ratios) > 20
    assert [k for k in ratios if display_unit(k, "1") == "1"] == []
    # a unit that is not "1" is shown as it is
    assert display_unit("static.fem_pullin_v", "V") == "V" and display_unit("frc.points_checked.vac1", "count") == "count"


def test_the_units_are_the_ratios_the_definitions_name():
    # spot checks against each metric's own definition text
    assert display_unit("linear.sense_rel_diff.omega0_vdc0", "1") == "ROM/FEM - 1"
    assert display_unit("linear.fem_vs_exact_sense.omega0_vdc0", "1") == "FEM/exact - 1"
    assert display_unit("frc.fem_fold1_continuation_q_pp_rel_diff.vac1", "1") == "FEM/ROM - 1"
    assert display_unit("modes.N3.frc.max_rel_err.detuning.vac1", "1") == "of the orbit scale"


def test_docs_table_is_the_codes():
    text = (ROOT / "docs" / "validation.md").read_text()
    section = re.search(r"^## Units of the metrics\n(.*?)(?=^## )", text, flags=re.S | re.M).group(1)
    rows = re.findall(r"^\| `([^`]+)` \| (.+) \|$", section, flags=re.M)
    assert [(p, u.replace("\\|", "|")) for p, u in rows] == list(RATIO_UNITS)
