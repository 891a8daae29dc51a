"""Imports point down the layers of ARCHITECTURE.md, never up.

Every ``import`` and ``from … import`` in the package is read from its source (function-level
ones included) and the subpackage it reaches is compared with the one it sits in. Two
subpackages of the same layer may not import each other either.
"""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "femurbook"

#: lowest first; a module may import from its own layer's subpackage and from any lower layer
LAYERS = [
    {"errors", "__version__"},
    {"io", "hashing"},
    {"fe"},
    {"method"},
    {"femur"},
    {"results", "plane"},
    {"pipeline"},
    {"cli", "__init__", "__main__"},
]
RANK = {name: i for i, layer in enumerate(LAYERS) for name in layer}


def _subpackage(path: Path, root: Path = PACKAGE) -> str:
    rel = path.relative_to(root)
    return rel.parts[0] if len(rel.parts) > 1 else rel.stem


def _targets(path: Path, root: Path = PACKAGE):
    """(line, subpackage) of every femurbook import in ``path``."""
    package = ["femurbook", *path.relative_to(root).parts[:-1]]
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[:len(package) - node.level + 1]
                mod = base + (node.module.split(".") if node.module else [])
            else:
                mod = node.module.split(".") if node.module else []
            if mod[:1] != ["femurbook"]:
                continue
            if len(mod) > 1:
                yield node.lineno, mod[1]
            else:
                for alias in node.names:          # from femurbook import fe, errors
                    yield node.lineno, alias.name
        elif isinstance(node, ast.Import):
            for alias in node.names:
                mod = alias.name.split(".")
                if mod[0] == "femurbook" and len(mod) > 1:
                    yield node.lineno, mod[1]


def _imports(root: Path = PACKAGE):
    for path in sorted(root.rglob("*.py")):
        here = _subpackage(path, root)
        for line, there in _targets(path, root):
            if there != here:
                yield path, line, here, there


def test_every_subpackage_has_a_layer():
    subpackages = {_subpackage(p) for p in PACKAGE.rglob("*.py")}
    assert subpackages <= set(RANK), f"not in LAYERS: {sorted(subpackages - set(RANK))}"


def test_no_import_points_up_or_sideways():
    bad = [f"{p.relative_to(PACKAGE.parent)}:{line}: {here} imports {there}"
           for p, line, here, there in _imports()
           if there in RANK and RANK[there] >= RANK[here] and here not in LAYERS[-1]]
    assert not bad, "imports against the layers:\n" + "\n".join(bad)


def test_the_reader_sees_function_level_and_relative_imports(tmp_path):
    """The check itself, on a package written here: imports inside functions, relative ones
    of every depth and absolute ones are all found."""
    root = tmp_path / "femurbook"
    (root / "method").mkdir(parents=True)
    (root / "method" / "probe.py").write_text(
        "import numpy\nfrom . import sections\n\ndef f():\n    from ..femur import loads\n"
        "    import femurbook.results.plots\n    from femurbook import pipeline\n", encoding="utf-8")
    found = sorted((here, there) for _, _, here, there in _imports(root))
    assert found == [("method", "femur"), ("method", "pipeline"), ("method", "results")]


def test_the_architecture_page_states_these_layers():
    text = (PACKAGE.parent / "ARCHITECTURE.md").read_text(encoding="utf-8")
    line = next(ln for ln in text.splitlines() if ln.startswith("Layers, lowest first:"))
    stated = [set(part.replace("`", "").replace(" and ", ",").replace(" ", "").split(",")) - {""}
              for part in line.split(":", 1)[1].rstrip(".").split(";")]
    assert stated == [layer - {"__version__", "__init__", "__main__"} for layer in LAYERS]


# ------------------------------------------------------------------ no module-level mutable state
_CONTAINERS = (ast.Dict, ast.List, ast.Set, ast.DictComp, ast.ListComp, ast.SetComp)
_MUTATORS = {"append", "extend", "update", "pop", "setdefault", "clear", "add", "remove", "insert", "popitem",
             "discard", "sort", "reverse"}


def _module_containers(tree: ast.Module) -> set[str]:
    """Names a module binds, at its top level, to a dict, list or set it builds."""
    names = set()
    for node in tree.body:
        if isinstance(node, (ast.Assign, ast.AnnAssign)) and node.value is not None:
            v = node.value
            if isinstance(v, _CONTAINERS) or (isinstance(v, ast.Call) and isinstance(v.func, ast.Name)
                                              and v.func.id in ("dict", "list", "set")):
                targets = node.targets if isinstance(node, ast.Assign) else [node.target]
                names |= {t.id for t in targets if isinstance(t, ast.Name)}
    return names


def _mutations(path: Path):
    """(line, name) of every change, inside a function, to a container the module binds at its top
    level: item assignment or deletion, augmented assignment, or a mutating method."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    names = _module_containers(tree)
    for fn in ast.walk(tree):
        if not isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
            continue
        for node in ast.walk(fn):
            if isinstance(node, (ast.Assign, ast.AugAssign, ast.Delete)):
                targets = node.targets if isinstance(node, (ast.Assign, ast.Delete)) else [node.target]
                for t in targets:
                    if isinstance(t, ast.Subscript) and isinstance(t.value, ast.Name) and t.value.id in names:
                        yield node.lineno, t.value.id
            elif (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr in _MUTATORS
                  and isinstance(node.func.value, ast.Name) and node.func.value.id in names):
                yield node.lineno, node.func.value.id


def test_no_function_changes_a_module_level_container():
    """A module-level dict, list or set is a constant: no function of its module changes it (state
    belongs to an object the caller holds)."""
    bad = [f"{p.relative_to(PACKAGE.parent)}:{line}: {name}"
           for p in sorted(PACKAGE.rglob("*.py")) for line, name in _mutations(p)]
    assert not bad, "module-level state changed by a function:\n" + "\n".join(bad)


def test_the_state_reader_finds_each_kind_of_change(tmp_path):
    probe = tmp_path / "probe.py"
    probe.write_text("A = {}\nB = []\nC = set()\nD = (1,)\nA['x'] = 1\n\n"
                     "def f(a):\n    A['k'] = 1\n    B.append(a)\n    C.add(a)\n    del A['k']\n    a.append(1)\n",
                     encoding="utf-8")
    assert sorted(name for _, name in _mutations(probe)) == ["A", "A", "B", "C"]


#: the one module global a function may rebind, and why
REBOUND = {("results/opengl.py", "_ANSWER"): "whether this machine renders: a string or None, found once"}


def test_no_function_rebinds_a_module_global_but_the_documented_one():
    found = set()
    for p in sorted(PACKAGE.rglob("*.py")):
        for node in ast.walk(ast.parse(p.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Global):
                found |= {(p.relative_to(PACKAGE).as_posix(), name) for name in node.names}
    assert found == set(REBOUND), f"module globals rebound by functions: {sorted(found - set(REBOUND))}"
