"""The house: one subpackage per layer, each importing only the layers below it, and no import cycles.

Every ``import`` and ``from ... import`` of every module under ``src/gaitopt`` is read with :mod:`ast`
(imports inside functions included) and resolved to the gaitopt module it names.
"""
from __future__ import annotations

import ast
import re
import subprocess
import sys
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "gaitopt"

#: Layer of each top-level part of the package, from the ground floor up. Two parts of one rank
#: (``optimize`` and ``simulate``) may not import each other.
LAYERS = {
    "conventions": 0, "errors": 0, "version": 0,
    "machine": 1,
    "mechanics": 2,
    "gait": 3,
    "results": 4,
    "optimize": 5, "simulate": 5,
    "sweeps": 6,
    "cli": 7,
    "__main__": 8, "": 8,  # "" is gaitopt/__init__.py
}


def _module_name(path: Path) -> str:
    rel = path.relative_to(SRC).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _is_package(path: Path) -> bool:
    return path.name == "__init__.py"


def _type_checking_only(tree) -> set:
    """The import nodes under ``if TYPE_CHECKING:`` (annotations only: never run)."""
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and ast.unparse(node.test) in ("TYPE_CHECKING", "typing.TYPE_CHECKING"):
            out |= {id(n) for stmt in node.body for n in ast.walk(stmt) if isinstance(n, (ast.Import, ast.ImportFrom))}
    return out


def _imports(path: Path, annotations: bool = True) -> set:
    """gaitopt modules (dotted, relative to gaitopt) that ``path`` imports; with ``annotations`` False, only
    those it imports at run time (not under ``if TYPE_CHECKING:``)."""
    mod = _module_name(path)
    pkg = mod.split(".") if _is_package(path) else mod.split(".")[:-1]
    pkg = [p for p in pkg if p]
    out = set()
    tree = ast.parse(path.read_text(), str(path))
    skip = set() if annotations else _type_checking_only(tree)
    for node in ast.walk(tree):
        if id(node) in skip:
            continue
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg[:len(pkg) - (node.level - 1)] if node.level > 1 else list(pkg)
                target = base + (node.module.split(".") if node.module else [])
            elif node.module and node.module.split(".")[0] == "gaitopt":
                target = node.module.split(".")[1:]
            else:
                continue
            names = [a.name for a in node.names]
            for n in names:  # "from . import x" names a submodule when one exists
                sub = target + [n]
                if (SRC.joinpath(*sub).with_suffix(".py")).is_file() or (SRC.joinpath(*sub) / "__init__.py").is_file():
                    out.add(".".join(sub))
                else:
                    out.add(".".join(target))
        elif isinstance(node, ast.Import):
            for a in node.names:
                if a.name.split(".")[0] == "gaitopt":
                    out.add(".".join(a.name.split(".")[1:]))
    out.discard(mod)
    return out


MODULES = {(_module_name(p)): p for p in sorted(SRC.rglob("*.py"))}
#: Every import, type-only ones included (the layers hold for annotations too) ...
GRAPH = {m: {t for t in _imports(p)} for m, p in MODULES.items()}
#: ... and those run: an import under ``if TYPE_CHECKING:`` makes no cycle.
RUN_GRAPH = {m: {t for t in _imports(p, annotations=False)} for m, p in MODULES.items()}


def _part(mod: str) -> str:
    return mod.split(".")[0] if mod else ""


def test_every_part_has_a_layer():
    parts = {_part(m) for m in MODULES}
    assert parts <= set(LAYERS), f"modules outside the layers: {sorted(parts - set(LAYERS))}"
    assert {"machine", "mechanics", "gait", "optimize", "results", "sweeps", "cli"} <= parts


def test_imports_resolve_to_modules():
    for m, targets in GRAPH.items():
        for t in targets:
            assert t in MODULES, f"{m} imports gaitopt.{t}, which is not a module"


@pytest.mark.parametrize("mod", sorted(MODULES))
def test_no_import_from_a_layer_above(mod):
    here = _part(mod)
    for t in GRAPH[mod]:
        there = _part(t)
        if there == here:
            continue
        assert LAYERS[there] < LAYERS[here], \
            f"gaitopt.{mod} (layer {here or 'gaitopt'}, {LAYERS[here]}) imports gaitopt.{t} " \
            f"(layer {there}, {LAYERS[there]})"


def test_no_import_cycles():
    """Depth-first search for a cycle in the graph of the imports run (package __init__ files included)."""
    state, stack = {}, []

    def visit(m):
        state[m] = "open"
        stack.append(m)
        for t in sorted(RUN_GRAPH.get(m, ())):
            # importing gaitopt.a.b runs gaitopt/a/__init__.py first, which is not a cycle of b's making
            if state.get(t) == "open":
                cycle = stack[stack.index(t):] + [t]
                pytest.fail("import cycle: " + " -> ".join("gaitopt." + c if c else "gaitopt" for c in cycle))
            if t not in state:
                visit(t)
        stack.pop()
        state[m] = "done"

    for m in sorted(MODULES):
        if m not in state:
            visit(m)


def test_no_private_names_shared_across_modules():
    """A name with a leading underscore is private to its module: no other module imports it."""
    bad = []
    for m, p in MODULES.items():
        for node in ast.walk(ast.parse(p.read_text())):
            if isinstance(node, ast.ImportFrom) and (node.level or (node.module or "").startswith("gaitopt")):
                for a in node.names:
                    if a.name.startswith("_") and not a.name.startswith("__"):
                        bad.append(f"gaitopt.{m} imports {a.name} from {'.' * node.level}{node.module or ''}")
    assert not bad, "\n".join(bad)


# ----------------------------------------------------------------------------- the README's layout

def _layout_entries() -> dict:
    """The README's layout block as ``{entry: text}``: an entry (``machine/``, ``version.py``, the ground
    floor's ``conventions.py, errors.py``) and the words of its description, continuation lines included."""
    text = (SRC.parents[1] / "README.md").read_text()
    section = text.split("\n## Layout\n", 1)[1].split("\n## ", 1)[0]
    block = section.split("```\n", 1)[1].split("```", 1)[0]
    lines = block.splitlines()
    assert lines[0] == "src/gaitopt/", lines[0]
    entries, key = {}, None
    for line in lines[1:]:
        if line.startswith("  ") and not line.startswith("   "):  # a new entry: its names, then its words
            head = line.strip().split("  ", 1)
            key = head[0].strip()
            entries[key] = head[1] if len(head) > 1 else ""
        else:
            entries[key] += " " + line.strip()
    return entries


def _module_files() -> list:
    return sorted(p.relative_to(SRC).as_posix() for p in SRC.rglob("*.py") if p.name != "__init__.py")


def test_the_readme_layout_names_every_module():
    """Every module of src/gaitopt is named in the README's layout: a top-level one as an entry of its own, a
    module of a subpackage in that subpackage's entry (a nested one with its folder, ``blocks/point.py``)."""
    entries = _layout_entries()
    tops = {n.strip() for key in entries for n in key.split(",")}
    missing = []
    for rel in _module_files():
        part, _, rest = rel.partition("/")
        if not rest:
            if rel not in tops:
                missing.append(rel)
        elif not re.search(rf"(?<![\w/.]){re.escape(rest)}\b", entries.get(f"{part}/", "")):
            missing.append(rel)
    assert not missing, f"modules missing from the README's layout section: {missing}"


def test_the_readme_layout_names_no_module_that_is_gone():
    entries = _layout_entries()
    files = set(_module_files())
    gone = [f"{key}{name}" for key, words in entries.items() if key.endswith("/")
            for name in re.findall(r"(?<![\w/.])((?:\w+/)*\w+\.py)\b", words) if f"{key}{name}" not in files]
    gone += [n.strip() for key in entries if not key.endswith("/") for n in key.split(",") if n.strip() not in files]
    assert not gone, f"the README's layout names modules that do not exist: {gone}"


def test_the_tests_import_this_checkout(tmp_path):
    """The tests, and the processes they start, import the gaitopt of this checkout's src (pyproject's
    ``pythonpath``, tests/conftest.py's ``PYTHONPATH``), whatever gaitopt the environment has installed."""
    import gaitopt

    assert Path(gaitopt.__file__).resolve().parent == SRC
    out = subprocess.run([sys.executable, "-c", "import gaitopt; print(gaitopt.__file__)"], cwd=tmp_path,
                         capture_output=True, text=True, check=True)
    assert Path(out.stdout.strip()).resolve().parent == SRC
