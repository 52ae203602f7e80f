"""docs/api.md is true of the code: its `python` blocks run (in order, one namespace: every
import in them resolves, the first-session example's values hold), every signature line
(``- `name(arguments)` ...``) names exactly the parameters of that function, in order, with its
defaults (a trailing ``...``: the rest left out) and return type, every field table lists
existing fields and all of a dataclass's (or an enum's) fields, and every `gyroval.…` name
imports. So the page cannot drift from the API it documents."""

import ast
import dataclasses
import enum
import importlib
import inspect
import math
import re
from pathlib import Path

import pytest

DOC = Path(__file__).resolve().parent.parent / "docs" / "api.md"
TEXT = DOC.read_text()
SIGNATURE = re.compile(r"^- `([A-Za-z_][\w.]*)\(([^`]*)\)(?:\s*->\s*([\w.]+))?`", re.M)
HEADING = re.compile(r"^#### `(\w+)`\s*$", re.M)


@pytest.fixture(scope="module")
def namespace():
    ns: dict = {}
    blocks = re.findall(r"^```python\n(.*?)^```", TEXT, re.M | re.S)
    assert len(blocks) >= 8, "the page's import blocks"
    for block in blocks:
        exec(compile(block, str(DOC), "exec"), ns)
    return ns


def test_the_solid_example_runs(namespace):
    # the ```python ngsolve block: the coarse solid's frequencies against the ROM's (a few seconds of
    # CPU); without NGSolve skipped with that reason, except in CI (CI=true), which installs it
    import os

    blocks = re.findall(r"^```python ngsolve\n(.*?)^```", TEXT, re.M | re.S)
    assert len(blocks) == 1, "the solid example"
    try:
        import ngsolve  # noqa: F401
    except ImportError:
        if os.environ.get("CI", "").lower() == "true":
            pytest.fail("CI: NGSolve is not installed (the 'solid' extra)")
        pytest.skip("NGSolve not installed (the 'solid' extra)")
    ns = dict(namespace)
    for block in blocks:
        exec(compile(block, str(DOC), "exec"), ns)
    assert ns["f_solid"].sense_hz > ns["f_rom"].sense_hz


def _resolve(ns: dict, dotted: str):
    head, *rest = dotted.split(".")
    obj = ns[head]
    for part in rest:
        obj = getattr(obj, part)
    return obj


def _signature_lines():
    return [m.groups() for m in SIGNATURE.finditer(TEXT)]


def test_the_page_documents_the_public_names():
    names = {name for name, _, _ in _signature_lines()}
    for required in ("Device", "OperatingPoint", "load_device", "RomModel", "RomModel.statics", "RomModel.frequencies",
                     "RomModel.transient", "RomModel.periodic_orbit", "RomModel.frequency_response", "FemProtocolModel",
                     "FemProtocolModel.periodic_orbit", "frequency_response", "FrcOptions", "rate_response", "run",
                     "continuation", "fold_continuation", "OrbitProblem", "FoldCurveProblem", "PeriodicForcedProblem",
                     "model_for", "run_envelope", "EnvelopeSettings", "run_tasks", "Task", "TaskCache"):
        assert required in names, required
    tables = set(HEADING.findall(TEXT))
    assert {"Statics", "Frequencies", "Transient", "Orbit", "Outcome", "FrcCurve", "Branch"} <= tables


def _documented_parameters(args: str):
    """[(name, kind, default source or None)] of an argument list; partial: ends in '...'."""
    args = args.strip()
    partial = args.endswith("...")
    if partial:
        args = args[:-3].rstrip().rstrip(",")
    fn = ast.parse(f"def _({args}): pass").body[0].args
    out = []
    pos = fn.posonlyargs + fn.args
    pos_defaults = [None] * (len(pos) - len(fn.defaults)) + fn.defaults
    kinds = inspect.Parameter
    out += [(a.arg, kinds.POSITIONAL_OR_KEYWORD, d) for a, d in zip(pos, pos_defaults)]
    if fn.vararg:
        out.append((fn.vararg.arg, kinds.VAR_POSITIONAL, None))
    out += [(a.arg, kinds.KEYWORD_ONLY, d) for a, d in zip(fn.kwonlyargs, fn.kw_defaults)]
    if fn.kwarg:
        out.append((fn.kwarg.arg, kinds.VAR_KEYWORD, None))
    return out, partial


def _actual_default(obj, name: str, param: inspect.Parameter):
    if dataclasses.is_dataclass(obj) and param.default is not inspect.Parameter.empty:
        f = {f.name: f for f in dataclasses.fields(obj)}.get(name)
        if f is not None and f.default_factory is not dataclasses.MISSING:
            return f.default_factory()
    return param.default


@pytest.mark.parametrize("name,args,ret", _signature_lines(), ids=lambda v: v if isinstance(v, str) else "")
def test_signature_line_is_the_code(namespace, name, args, ret):
    obj = _resolve(namespace, name)
    params = list(inspect.signature(obj).parameters.values())
    if params and params[0].name == "self":
        params = params[1:]
    documented, partial = _documented_parameters(args)
    shown = [(p.name, p.kind) for p in params]
    want = [(n, k) for n, k, _ in documented]
    if partial:
        assert shown[:len(want)] == want, f"{name}: documented {want}, code {shown}"
    else:
        assert shown == want, f"{name}: documented {want}, code {shown}"
    env = {**namespace, "inf": math.inf}
    for (pname, _, default), param in zip(documented, params):
        actual = _actual_default(obj, pname, param)
        if default is None:
            assert actual is inspect.Parameter.empty, f"{name}: {pname} has the default {actual!r}"
        else:
            assert eval(ast.unparse(default), env) == actual, f"{name}: {pname} = {ast.unparse(default)}, code {actual!r}"
    if ret:
        _resolve(namespace, ret)                      # the return type is a documented, imported name
        ann = inspect.signature(obj).return_annotation
        if isinstance(ann, str) and re.fullmatch(r"'?\w+'?", ann):
            assert ann.strip("'") == ret, f"{name}: returns {ann}, documented {ret}"


def _tables():
    """(type name, [field names]) of every field table under a '#### `Name`' heading."""
    out = []
    for m in HEADING.finditer(TEXT):
        rest = TEXT[m.end():]
        section = rest[:min([i for i in (rest.find("\n#"),) if i >= 0] or [len(rest)])]
        rows = [line for line in section.splitlines() if line.startswith("|")]
        assert rows and rows[0].startswith("| field |"), m.group(1)
        names = [n for row in rows[2:] for n in re.findall(r"`(\w+)`", row.split("|")[1])]
        out.append((m.group(1), names))
    return out


@pytest.mark.parametrize("type_name,fields", _tables(), ids=lambda v: v if isinstance(v, str) else "")
def test_field_table_is_the_type(namespace, type_name, fields):
    cls = namespace[type_name]
    for f in fields:
        assert hasattr(cls, f) or (dataclasses.is_dataclass(cls) and f in {x.name for x in dataclasses.fields(cls)}), \
            f"{type_name}.{f}"
    if dataclasses.is_dataclass(cls):
        missing = {x.name for x in dataclasses.fields(cls)} - set(fields)
        assert not missing, f"{type_name}: fields not in the table: {sorted(missing)}"
    if isinstance(cls, type) and issubclass(cls, enum.Enum):
        assert {m.name for m in cls} <= set(fields), type_name


def test_every_dotted_gyroval_name_imports():
    names = sorted(set(re.findall(r"`(gyroval(?:\.\w+)+)`", TEXT)))
    assert len(names) >= 5
    for dotted in names:
        parts = dotted.split(".")
        for i in range(len(parts), 0, -1):
            try:
                obj = importlib.import_module(".".join(parts[:i]))
                break
            except ModuleNotFoundError:
                continue
        for attr in parts[i:]:
            obj = getattr(obj, attr)
