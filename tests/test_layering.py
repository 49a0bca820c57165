"""The package's import graph is acyclic and runs only downward between its layers,
function-level imports counted (STYLE items 13, 15, 17: every shared piece has one home below
its users; a sub-package imports only the ones below it)."""

from __future__ import annotations

import ast
from pathlib import Path

import crusher_pin

ROOT = Path(crusher_pin.__file__).resolve().parent


def _module(path: Path) -> str:
    parts = list(path.relative_to(ROOT.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imports(path: Path, name: str, modules: set[str]) -> set[str]:
    """The package modules ``path`` imports anywhere in its body."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    out = set()
    for node in _runtime_nodes(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join(anchor + ([base] if base else []))
            # `from pkg import mod` imports the submodule; `from mod import name` the module
            targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in modules else base
                       for a in node.names]
        else:
            continue
        out |= {t for t in targets if t in modules}
    return out - {name}


def _runtime_nodes(tree):
    """Every node but those under ``if TYPE_CHECKING:`` (imports for annotations only)."""
    todo = [tree]
    while todo:
        node = todo.pop()
        yield node
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.If) and "TYPE_CHECKING" in ast.unparse(child.test):
                todo.extend(child.orelse)
                continue
            todo.append(child)


def graph() -> dict[str, set[str]]:
    paths = {_module(p): p for p in ROOT.rglob("*.py") if "__pycache__" not in p.parts}
    # compiled extension modules import nothing of the package
    compiled = {".".join(p.relative_to(ROOT.parent).parts[:-1] + (p.name.split(".")[0],))
                for p in ROOT.rglob("*") if p.suffix in (".so", ".pyd")}
    modules = set(paths) | compiled | {"crusher_pin._compiled"}
    return {m: _imports(p, m, modules) for m, p in paths.items()}


def _cycles(g: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on, out, counter = {}, {}, [], set(), [], [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in g.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(g):
        if v not in index:
            visit(v)
    return out


#: the layers, bottom up, and what each may import besides itself ("base": errors, io, the
#: version and the compiled twins; "face": crusher_pin/__init__.py; "cli": the commands)
BELOW = {
    "base": set(),
    "machine": {"base"},
    "control": {"base", "machine"},
    "loads": {"base", "machine"},
    "drives": {"base", "machine"},
    "calibration": {"base", "machine", "control"},
    "fmu": {"base", "machine", "control", "loads"},
    "sim": {"base", "machine", "control", "loads", "drives", "fmu"},
    "study": {"base", "machine", "control", "loads", "drives", "calibration", "fmu", "sim"},
    "view": {"base", "machine", "control", "loads", "drives", "fmu", "sim"},
    "reports": {"base", "machine", "control", "loads", "drives", "calibration", "fmu", "sim",
                "study"},
    "face": {"base", "machine", "control", "loads", "drives", "calibration", "fmu", "sim",
             "study", "view"},
    "cli": {"base", "machine", "control", "loads", "drives", "calibration", "fmu", "sim",
            "study", "view", "reports", "face"},
}
BASE = {"errors", "io", "_version", "_compiled"}
COMMANDS = {"cli", "urdf", "__main__"}


def layer(module: str) -> str:
    """The layer of a package module (its sub-package, or base / face / cli at the top)."""
    parts = module.split(".")
    if len(parts) == 1:
        return "face"
    top = parts[1]
    if top in BASE:
        return "base"
    if top in COMMANDS:
        return "cli"
    if top not in BELOW:
        raise AssertionError(f"{module}: sub-package {top!r} has no place in the layer table")
    return top


def violations(g: dict[str, set[str]]) -> list[str]:
    """Every import that climbs: "a -> b (layer x may not import layer y)"."""
    out = []
    for a, targets in sorted(g.items()):
        for b in sorted(targets):
            la, lb = layer(a), layer(b)
            if la != lb and lb not in BELOW[la]:
                out.append(f"{a} -> {b} (layer {la} may not import layer {lb})")
    return out


def test_imports_run_only_downward_between_the_layers():
    assert violations(graph()) == []


def test_the_check_sees_an_upward_import_inside_a_function(tmp_path):
    """A machine module reaching up to the simulation inside a function is caught."""
    mod = tmp_path / "crusher_pin" / "machine" / "x.py"
    mod.parent.mkdir(parents=True)
    mod.write_text("def f():\n    from ..sim import simulation\n    return simulation\n")
    found = _imports(mod, "crusher_pin.machine.x", {"crusher_pin.sim.simulation"})
    assert violations({"crusher_pin.machine.x": found}) == [
        "crusher_pin.machine.x -> crusher_pin.sim.simulation (layer machine may not import "
        "layer sim)"]
    assert violations({"crusher_pin.sim.y": {"crusher_pin.machine.model"}}) == []


def test_the_package_has_no_import_cycle():
    assert _cycles(graph()) == []


def test_the_check_sees_a_cycle_and_function_level_imports(tmp_path):
    assert _cycles({"a": {"b"}, "b": {"a"}, "c": set()}) == [["a", "b"]]
    # a function-level import counts: the study engine would see the paper's report
    source = "def f():\n    from ..reports import paper_report\n"
    path = tmp_path / "crusher_pin" / "study" / "x.py"
    path.parent.mkdir(parents=True)
    path.write_text(source)
    global ROOT
    saved, ROOT = ROOT, tmp_path / "crusher_pin"
    try:
        assert _imports(path, "crusher_pin.study.x", {"crusher_pin.reports"}) == {
            "crusher_pin.reports"}
    finally:
        ROOT = saved
