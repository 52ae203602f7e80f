"""The suite's scheduling names real tests: tests/conftest.py's LONGEST_FIRST and the tests in
docs/testing.md's table of the slowest ones exist (a renamed test would silently drop out of the
order, or leave the table naming nothing)."""

import re
from pathlib import Path

from conftest import LONGEST_FIRST

ROOT = Path(__file__).resolve().parents[1]


def _exists(prefix: str) -> bool:
    """A node-id prefix ``tests/test_x.py::name...`` (or a file-name prefix) names a test."""
    path, _, name = prefix.partition("::")
    files = sorted(ROOT.glob(path + ("" if name or path.endswith(".py") else "*")))
    if not name:
        return bool(files)
    return any(re.search(rf"^def {re.escape(name)}", f.read_text(), flags=re.M) for f in files)


def test_longest_first_names_existing_tests():
    missing = [p for p in LONGEST_FIRST if not _exists(p)]
    assert not missing, missing


def test_testing_doc_table_names_existing_tests():
    doc = (ROOT / "docs" / "testing.md").read_text()
    table = doc[doc.index("## The slowest tests of the default run"):].split("\n\n")[2]
    names = re.findall(r"`(test_\w+\.py)::(test_\w+)", table)
    assert len(names) >= 5
    for module, test in names:
        assert _exists(f"tests/{module}::{test}"), (module, test)
