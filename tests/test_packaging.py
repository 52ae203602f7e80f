"""Packaging: `pip install .` adds one top-level import name, ``gyroval``."""
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.skipif(not (ROOT / "pyproject.toml").exists(), reason="needs the source tree")
def test_install_adds_only_gyroval(tmp_path):
    src, target = tmp_path / "src", tmp_path / "site"
    # build from a copy: setuptools writes build/ and *.egg-info next to the sources
    shutil.copytree(ROOT, src, ignore=shutil.ignore_patterns(".git", ".ci-venv", "build", "*.egg-info",
                                                             "__pycache__", "gyroval-report*"))
    r = subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--target", str(target),
                        str(src)], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    top = sorted(p.name for p in target.iterdir() if p.name not in ("bin", "__pycache__")
                 and not p.name.endswith(".dist-info"))
    assert top == ["gyroval"], top
    env = {"PYTHONPATH": str(target), "PATH": "/usr/bin:/bin"}
    ok = subprocess.run([sys.executable, "-c", "import gyroval.rom, gyroval.fem, gyroval.validation.cli, "
                         "gyroval.rom.continuation; from gyroval.rom.params import default_params; default_params(); "
                         "print(gyroval.rom.__file__)"],
                        cwd=tmp_path, env=env, capture_output=True, text=True)
    assert ok.returncode == 0, ok.stderr[-2000:]
    assert Path(ok.stdout.strip()).is_relative_to(target), ok.stdout  # the installed copy, not the tree
    for name in ("rom", "fem", "validation"):
        bad = subprocess.run([sys.executable, "-c", f"import {name}"], cwd=tmp_path, env=env,
                             capture_output=True, text=True)
        assert bad.returncode != 0 and "ModuleNotFoundError" in bad.stderr, name
