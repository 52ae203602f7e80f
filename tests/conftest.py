import sys
from pathlib import Path

# tests/reference holds independent reference implementations used only by tests.
sys.path.insert(0, str(Path(__file__).parent))

import os

import pytest

TESTS = Path(__file__).resolve().parent

#: the longest work of the default run (docs/testing.md, "The slowest tests"), longest first:
#: the workers start these first and fill the rest of the time with the short tests, so the
#: two finish together. A prefix of a node id (a module is the work of its shared fixture).
LONGEST_FIRST = (
    "tests/test_report.py::test_quick_report",
    "tests/test_report.py::test_shipped_baseline",
    "tests/test_envelope.py::",
    "tests/test_audit.py::test_case",
    "tests/test_newton_picard.py::test_duffing_folds",
    "tests/test_examples.py::",
    "tests/test_frc.py::",
    "tests/test_orbit_cli.py::test_fem_orbit_warm_start",
    "tests/test_report.py::test_sigkill",
    "tests/test_report.py::",
    "tests/test_audit.py::",
    "tests/test_fem_period_map.py::",
    "tests/test_solid_",
    "tests/test_report_",
    "tests/test_orbit_cli.py::",
    "tests/test_fem_",
)


def pytest_sessionstart(session):
    """In CI every optional test dependency must be there: a missing one fails the run, never
    turns the tests that need it into skips."""
    if os.environ.get("CI") == "true":
        for module in ("ngsolve",):
            try:
                __import__(module)
            except ImportError as exc:
                raise pytest.UsageError(f"CI=true but {module} is not installed ({exc}); "
                                        "pip install '.[test]' brings it") from exc


def _shared_fixture_group(item) -> str | None:
    """The xdist group of a test that uses a fixture of the test suite wider than one test: the
    fixture's module for a module (or class) fixture, the fixture's name for a session fixture,
    so that with ``--dist loadgroup`` (pyproject.toml) one worker runs all its users and computes
    it once. None for a test without one."""
    info = getattr(item, "_fixtureinfo", None)
    if info is None:
        return None
    groups = set()
    for defs in info.name2fixturedefs.values():
        fd = defs[-1]
        code = getattr(fd.func, "__code__", None)
        if fd.scope == "function" or code is None or TESTS not in Path(code.co_filename).resolve().parents:
            continue
        groups.add(fd.argname if fd.scope == "session" else item.path.stem)
    return "+".join(sorted(groups)) or None


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(config, items):
    """Group the users of each shared fixture (one worker computes it once) and put the longest
    work first (LONGEST_FIRST), the rest in collection order."""
    first_rank = {}
    for item in items:
        group = _shared_fixture_group(item)
        if group is not None:
            item.add_marker(pytest.mark.xdist_group(group))
        rank = next((i for i, p in enumerate(LONGEST_FIRST) if item.nodeid.startswith(p)), len(LONGEST_FIRST))
        key = group or item.nodeid
        first_rank[key] = min(first_rank.get(key, rank), rank)
    ranks = {item.nodeid: first_rank[_shared_fixture_group(item) or item.nodeid] for item in items}
    items.sort(key=lambda it: ranks[it.nodeid])


@pytest.fixture(scope="session")
def quick_report(tmp_path_factory):
    """README's report command (its first ``sh`` block) with ``--quick``, run once per test run:
    README's quick start (tests/test_readme.py), the quick baseline's regression
    (tests/test_report.py) and the browser's rendering (tests/test_report_browser.py) read it
    (one xdist group, one worker). Returns (argv, completed process, output folder)."""
    import re
    import shlex
    import subprocess

    block = re.findall(r"```sh\n(.*?)```", (TESTS.parent / "README.md").read_text(), flags=re.S)[0].strip()
    assert block.startswith("pip install . && gyroval report --out "), block
    out = tmp_path_factory.mktemp("quick") / "report"
    args = shlex.split(block.split(" && ")[1])[1:] + ["--quick"]
    args[args.index("--out") + 1] = str(out)
    r = subprocess.run([sys.executable, "-m", "gyroval.validation.cli", *args], capture_output=True, text=True,
                       timeout=1800)
    return args, r, out
