import sys
from pathlib import Path

# tests/reference holds independent reference implementations used only by tests.
sys.path.insert(0, str(Path(__file__).parent))

import os

import pytest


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
