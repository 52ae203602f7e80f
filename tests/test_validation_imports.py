"""The import graph of gyroval.validation: no cycle (imports inside functions included), every
import at module top except the documented ones that keep exudyn (and matplotlib) unloaded until
a command needs them, no module over 400 lines, and the layers in their documented order
(docs/layout.md). An AST scan of the sources; the checks are shown to fail on planted graphs."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import gyroval.validation

ROOT = Path(gyroval.validation.__path__[0])
PKG = "gyroval.validation"
MAX_LINES = 400

#: third-party modules a function may import: what loads them costs seconds and the commands that
#: do not need them (ROM commands, --help, the parser) must not pay it
LAZY_LIBRARIES = {
    "exudyn": "the FEM solver: loads only where a FEM analysis runs",
    "matplotlib": "the figure backend: loads only when a figure is drawn",
    "dask": "optional extra 'dask' (the Dask executor)",
    "distributed": "optional extra 'dask' (the Dask executor)",
    "bifpy": "optional extra 'auto' (the AUTO-07p adapter)",
    "sympy": "optional extra 'auto' (bifpy's dependency: the AUTO adapter's symbolic equations)",
}
#: gyroval packages that load exudyn when imported (every module of gyroval.fem does)
EXUDYN_PACKAGES = ("gyroval.fem",)
#: the command modules import the analysis a command runs in its run(): building the parser
#: (every command's start, `gyroval --help`) loads no numerics (test_cli_start_loads_no_numerics)
CLI = f"{PKG}.cli"

#: the layers of validation/, top to bottom: a module imports only from its own layer or below
LAYERS = (("cli", "baselines"), ("studies",), ("report",), ("envelope",), ("baseline",), ("checks",), ("scoring",),
          ("tasks",), ("models", "ranges"), ("jsonutil", "plots", "files"), ("adapters",))


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join([PKG, *parts])


def sources() -> dict[str, Path]:
    return {module_name(p): p for p in sorted(ROOT.rglob("*.py"))}


def imports_of(name: str, source: str, is_package: bool, modules) -> list[tuple[str, bool, int]]:
    """(imported module, inside a function?, line) of every import in ``source`` of module ``name``.
    ``from P import x`` imports the module P.x where that is a module, else P."""
    tree = ast.parse(source)
    parent = {child: node for node in ast.walk(tree) for child in ast.iter_child_nodes(node)}
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = name.split(".") if is_package else name.split(".")[:-1]
                base = base[:len(base) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module
            targets = [f"{mod}.{a.name}" if f"{mod}.{a.name}" in modules else mod for a in node.names]
        else:
            continue
        p, inside = parent.get(node), False
        while p is not None:
            if isinstance(p, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
                inside = True
                break
            p = parent.get(p)
        out += [(t, inside, node.lineno) for t in dict.fromkeys(targets)]
    return out


def graph(srcs: dict[str, str], packages: set[str]) -> dict[str, list[tuple[str, bool, int]]]:
    """Module -> its imports (all of them, gyroval's and third-party)."""
    return {n: imports_of(n, s, n in packages, srcs) for n, s in srcs.items()}


def find_cycle(edges: dict[str, set[str]]) -> list[str] | None:
    """One cycle of the directed graph ``edges`` (a list of modules, first = last), or None."""
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(n: str) -> list[str] | None:
        state[n] = 1
        stack.append(n)
        for m in sorted(edges.get(n, ())):
            if state.get(m) == 1:
                return stack[stack.index(m):] + [m]
            if m not in state:
                found = visit(m)
                if found:
                    return found
        stack.pop()
        state[n] = 2
        return None

    for n in sorted(edges):
        if n not in state:
            found = visit(n)
            if found:
                return found
    return None


def loads_lazily_needed(imports: dict[str, list[tuple[str, bool, int]]]) -> set[str]:
    """Internal modules whose import (module-top imports, transitively) loads exudyn or matplotlib."""
    heavy = set()
    changed = True
    while changed:
        changed = False
        for n, imps in imports.items():
            if n in heavy:
                continue
            for t, inside, _ in imps:
                if inside:
                    continue
                if (t.split(".")[0] in ("exudyn", "matplotlib") or t.startswith(EXUDYN_PACKAGES) or t in heavy):
                    heavy.add(n)
                    changed = True
                    break
    return heavy


def unexplained_function_imports(imports) -> list[str]:
    """Function-level imports whose target is neither a LAZY_LIBRARIES module, nor gyroval.fem,
    nor a validation module that loads one of them at import."""
    heavy = loads_lazily_needed(imports)
    bad = []
    for n, imps in imports.items():
        for t, inside, line in imps:
            if n.startswith(CLI + ".") and t.startswith(("gyroval.rom", PKG)) and not t.startswith(CLI):
                continue
            if inside and not (t.split(".")[0] in LAZY_LIBRARIES or t.startswith(EXUDYN_PACKAGES) or t in heavy):
                bad.append(f"{n}:{line} imports {t} inside a function")
    return bad


def internal_edges(imports) -> dict[str, set[str]]:
    return {n: {t for t, _, _ in imps if t in imports and t != n} for n, imps in imports.items()}


def layer_of(name: str) -> int | None:
    rel = name[len(PKG) + 1:].split(".")[0] if name != PKG else ""
    return next((i for i, layer in enumerate(LAYERS) if rel in layer), None)


def upward_imports(edges: dict[str, set[str]]) -> list[str]:
    """Imports of a module from a layer above its own."""
    return [f"{n} -> {t}" for n, ts in edges.items() for t in ts
            if layer_of(n) is not None and layer_of(t) is not None and layer_of(t) < layer_of(n)]


@pytest.fixture(scope="module")
def scanned():
    srcs = {n: p.read_text() for n, p in sources().items()}
    packages = {n for n, p in sources().items() if p.name == "__init__.py"}
    return srcs, graph(srcs, packages)


def test_no_import_cycle_in_validation(scanned):
    _, imports = scanned
    cycle = find_cycle(internal_edges(imports))
    assert cycle is None, "import cycle: " + " -> ".join(cycle)


def test_function_level_imports_only_keep_exudyn_and_matplotlib_unloaded(scanned):
    _, imports = scanned
    bad = unexplained_function_imports(imports)
    assert not bad, "\n".join(bad)


def test_layers_import_downwards(scanned):
    _, imports = scanned
    assert all(layer_of(n) is not None for n in imports if n != PKG), \
        [n for n in imports if n != PKG and layer_of(n) is None]
    up = upward_imports(internal_edges(imports))
    assert not up, "\n".join(up)


START = r"""
import sys
from gyroval.validation.cli import build_parser, main
build_parser()
print("LOADED:" + ",".join(sorted(m for m in ("exudyn", "matplotlib", "scipy", "jsonschema", "tqdm")
                                  if m in sys.modules)), file=sys.stderr)
assert main(["modes", "--json"]) == 0
print("LOADED:" + ",".join(sorted(m for m in ("exudyn", "matplotlib") if m in sys.modules)), file=sys.stderr)
"""


def test_cli_start_loads_no_numerics_and_a_rom_command_no_exudyn():
    """The parser loads none of exudyn, matplotlib, scipy, jsonschema, tqdm; `gyroval modes`
    (the ROM) runs without exudyn or matplotlib."""
    import subprocess
    import sys

    out = subprocess.run([sys.executable, "-c", START], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    loaded = [line[len("LOADED:"):] for line in out.stderr.splitlines() if line.startswith("LOADED:")]
    assert loaded == ["", ""], loaded


def test_no_module_over_400_lines():
    long = {n: len(p.read_text().splitlines()) for n, p in sources().items()}
    assert max(long.values()) <= MAX_LINES, {n: k for n, k in long.items() if k > MAX_LINES}


# --- the checks can fail ------------------------------------------------------------------------
def _scan(files: dict[str, str]):
    srcs = {f"{PKG}.{k}": v for k, v in files.items()}
    return graph(srcs, set())


def test_a_planted_cycle_is_found_even_through_a_function_level_import():
    imports = _scan({"a": "from gyroval.validation import b\n",
                     "b": "def f():\n    from gyroval.validation.c import x\n",
                     "c": "import gyroval.validation.a\nx = 1\n"})
    cycle = find_cycle(internal_edges(imports))
    assert cycle is not None and set(cycle) == {f"{PKG}.a", f"{PKG}.b", f"{PKG}.c"}
    assert find_cycle(internal_edges(_scan({"a": "from gyroval.validation import b\n", "b": "x = 1\n"}))) is None


def test_a_planted_function_level_import_is_reported_unless_it_keeps_exudyn_unloaded():
    imports = _scan({"light": "import json\n",
                     "cli.cmd": "def run(args):\n    from gyroval.validation.light import x\n",
                     "fem_user": "from gyroval.fem.orbit import periodic_orbit\n",
                     "user": ("def f():\n    from gyroval.validation.light import x\n"
                              "def g():\n    from gyroval.validation.fem_user import y\n"
                              "def h():\n    import matplotlib.pyplot\n"
                              "def k():\n    from gyroval.fem.states import RomState\n")})
    bad = unexplained_function_imports(imports)
    assert bad == [f"{PKG}.user:2 imports {PKG}.light inside a function"]


def test_a_planted_upward_import_is_reported():
    edges = {f"{PKG}.tasks.fem": {f"{PKG}.report.run"}, f"{PKG}.report.run": {f"{PKG}.tasks.fem"}}
    assert upward_imports(edges) == [f"{PKG}.tasks.fem -> {PKG}.report.run"]
