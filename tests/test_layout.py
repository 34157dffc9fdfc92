"""The package's layers, read from the source with ``ast``: imports point one way, no cycles, and
imports inside functions only for the optional heavy libraries.

    io  <-  nn  <-  rl  <-  imitation  <-  checks  <-  experiments  <-  cli  <-  __main__
                                  teaching (may use every layer but cli)

``nn`` knows nothing of environments (no gymnasium, no mujoco); nothing imports ``cli``.
"""
from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PKG = ROOT / "wdail_np"

# rank of each layer: a module may import modules of its own rank or lower
RANK = {"io": 0, "nn": 1, "rl": 2, "imitation": 3, "checks": 4, "experiments": 5, "teaching": 6, "cli": 7,
        "__main__": 8}
# imports allowed inside functions: optional or heavy, loaded only when a figure or a frame is made
LAZY_OK = ("matplotlib", "mujoco", "PIL", "gymnasium", "wdail_np.experiments.render",
           "nbformat", "nbclient", "jupyter_client")  # the notebook machinery: only the chapter timer runs kernels


def package_modules() -> dict[str, Path]:
    """Dotted module name -> file, for every module of the package (data and results excluded)."""
    out = {}
    for p in sorted(PKG.rglob("*.py")):
        rel = p.relative_to(ROOT).with_suffix("")
        if rel.parts[1] in ("results", "data") or "__pycache__" in rel.parts:
            continue  # data, not code
        parts = list(rel.parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = p
    return out


def imports_of(name: str, path: Path) -> list[tuple[str, bool, int]]:
    """(imported module, inside a function?, line) for every import statement of a module. A name
    imported from a package (``from . import results``) counts as that submodule when it is one."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    is_pkg = path.name == "__init__.py"
    base = name.split(".") if is_pkg else name.split(".")[:-1]
    modules = package_modules()
    found = []

    def visit(node, in_func):
        for child in ast.iter_child_nodes(node):
            inner = in_func or isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda))
            if isinstance(child, ast.Import):
                found.extend((a.name, in_func, child.lineno) for a in child.names)
            elif isinstance(child, ast.ImportFrom):
                if child.level:
                    pkg = base[:len(base) - child.level + 1]
                    mod = ".".join(pkg + ([child.module] if child.module else []))
                else:
                    mod = child.module
                for a in child.names:
                    sub = f"{mod}.{a.name}"
                    found.append((sub if sub in modules else mod, in_func, child.lineno))
            visit(child, inner)

    visit(tree, False)
    return found


def layer(module: str) -> str | None:
    parts = module.split(".")
    if parts[0] != "wdail_np" or len(parts) == 1:
        return None  # outside the package, or the package root (__version__ only)
    return parts[1]


def test_every_module_belongs_to_a_layer():
    stray = [m for m in package_modules() if m != "wdail_np" and layer(m) not in RANK]
    assert not stray, f"modules outside the layers {sorted(RANK)}: {stray}"


def test_imports_point_one_way():
    wrong = []
    for name, path in package_modules().items():
        mine = layer(name)
        for mod, _, line in imports_of(name, path):
            theirs = layer(mod)
            if mine is None or theirs is None:
                continue
            if theirs == "cli" and mine != "__main__":
                wrong.append(f"{name}:{line} imports {mod} (nothing imports cli)")
            elif RANK[theirs] > RANK[mine]:
                wrong.append(f"{name}:{line} ({mine}) imports {mod} ({theirs}), against the layers")
    assert not wrong, "\n".join(wrong)


def test_nn_never_imports_an_environment():
    bad = [f"{name}:{line} imports {mod}" for name, path in package_modules().items() if layer(name) == "nn"
           for mod, _, line in imports_of(name, path) if mod.split(".")[0] in ("gymnasium", "mujoco")]
    assert not bad, bad


def test_no_import_inside_functions_but_the_heavy_optional_ones():
    bad = [f"{name}:{line} imports {mod} inside a function" for name, path in package_modules().items()
           for mod, in_func, line in imports_of(name, path)
           if in_func and not any(mod == ok or mod.startswith(ok + ".") for ok in LAZY_OK)]
    assert not bad, "\n".join(bad)


def test_no_import_cycle():
    modules = package_modules()
    graph = {name: sorted({m for m, _, _ in imports_of(name, path) if m in modules and m != name})
             for name, path in modules.items()}
    state: dict[str, int] = {}
    cycles = []

    def dfs(node, stack):
        state[node] = 1
        for nxt in graph[node]:
            if nxt == "wdail_np" or (node.startswith(nxt + ".") and nxt != "wdail_np"):
                continue  # a module's own parent packages (their __init__ imports nothing)
            if state.get(nxt) == 1:
                cycles.append(stack[stack.index(nxt):] + [nxt])
            elif nxt not in state:
                dfs(nxt, stack + [nxt])
        state[node] = 2

    for name in graph:
        if name not in state:
            dfs(name, [name])
    assert not cycles, cycles


def test_subpackage_inits_import_nothing_from_the_package():
    """No import-time registries or side effects: a subpackage's __init__ is a docstring."""
    for sub in ("nn", "rl", "imitation", "experiments", "teaching"):
        path = PKG / sub / "__init__.py"
        tree = ast.parse(path.read_text(encoding="utf-8"))
        assert all(isinstance(n, ast.Expr) for n in tree.body), f"{path} should hold only its docstring"


def test_no_registry_filled_at_import_time():
    """Lists of components are written out (``CHECKS = [...]``), never filled by decorators or by
    importing modules by name."""
    bad = []
    for name, path in package_modules().items():
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            if isinstance(node, (ast.Import, ast.ImportFrom)) and any(a.name == "importlib" or
                                                                       getattr(node, "module", None) == "importlib"
                                                                       for a in node.names):
                bad.append(f"{name}: importlib")
            if isinstance(node, (ast.FunctionDef, ast.ClassDef)):
                for d in node.decorator_list:
                    f = d.func if isinstance(d, ast.Call) else d
                    if isinstance(f, ast.Name) and f.id == "register":
                        bad.append(f"{name}: @register on {node.name}")
    assert not bad, bad


def test_the_test_can_fail(tmp_path):
    """The direction check sees a wrong import (a test that cannot fail is a defect)."""
    src = tmp_path / "m.py"
    src.write_text("from ..experiments.train import ALGOS\n\ndef f():\n    import json\n")
    found = imports_of("wdail_np.nn.m", src)
    assert ("wdail_np.experiments.train", False, 1) in found and ("json", True, 4) in found
    assert RANK[layer("wdail_np.experiments.train")] > RANK[layer("wdail_np.nn.m")]


# ---------------------------------------------------------------------------------------------
# The package table (wdail_np/docs/package.md, linked from the README's layout)
# ---------------------------------------------------------------------------------------------
LINE_TOLERANCE = 0.15  # a listed line count may be off by 15 % (or 10 lines) before the table is stale
PACKAGE_DOC = PKG / "docs" / "package.md"


def readme_table() -> dict[str, int]:
    import re
    text = PACKAGE_DOC.read_text(encoding="utf-8")
    return {m: int(n) for m, n in re.findall(r"^\| `(wdail_np/[\w/]+\.py)` \| (\d+) \|", text, flags=re.M)}


def test_readme_package_table_lists_every_module_once():
    listed = readme_table()
    present = {str(p.relative_to(ROOT)) for p in package_modules().values()
               if p.name not in ("__init__.py", "__main__.py")}
    assert set(listed) == present, (f"missing from {PACKAGE_DOC.name}: {sorted(present - set(listed))}; "
                                    f"gone: {sorted(set(listed) - present)}")


def test_readme_package_table_line_counts_are_current():
    stale = []
    for path, n in readme_table().items():
        actual = len((ROOT / path).read_text(encoding="utf-8").splitlines())
        if abs(actual - n) > max(10, LINE_TOLERANCE * actual):
            stale.append(f"{path}: {PACKAGE_DOC.name} says {n}, the file has {actual}")
    assert not stale, "\n".join(stale)


def _packaged(pyproject: str, package: str) -> bool:
    """Whether pyproject.toml's setuptools section installs ``package`` as a package: listed in
    ``packages``, or matched by an ``include`` pattern of ``packages.find`` and no ``exclude``."""
    import fnmatch
    import tomllib
    tool = tomllib.loads(pyproject).get("tool", {}).get("setuptools", {})
    packages = tool.get("packages", [])
    if isinstance(packages, list):
        return package in packages
    find = packages.get("find", {})
    return (any(fnmatch.fnmatchcase(package, p) for p in find.get("include", ["*"]))
            and not any(fnmatch.fnmatchcase(package, p) for p in find.get("exclude", [])))


def test_pyproject_installs_every_subpackage():
    """A plain ``pip install .`` (not only the editable one) must install every subpackage as a
    package; a list naming only ``wdail_np`` left the rest to setuptools' deprecated data copying."""
    pyproject = (ROOT / "pyproject.toml").read_text(encoding="utf-8")
    subpackages = [".".join(p.parent.relative_to(ROOT).parts) for p in sorted(PKG.rglob("__init__.py"))
                   if "results" not in p.parts]
    assert "wdail_np.nn" in subpackages and "wdail_np.teaching.homework.templates" in subpackages
    missing = [s for s in subpackages if not _packaged(pyproject, s)]
    assert not missing, f"pyproject.toml does not install these packages: {missing}"
    # the check fails on the old configuration
    old = '[tool.setuptools]\npackages = ["wdail_np"]\n'
    assert [s for s in subpackages if not _packaged(old, s)] == subpackages[1:]


def test_the_learning_core_is_small_enough_to_read():
    """The learning core (``nn``, ``rl``, ``imitation``) is at most 4,000 lines and no module of it
    over 300: what does not learn (files, gradient checks, renders, the experts' recorder, the
    commands) lives in the layers around it."""
    sizes = {str(p.relative_to(ROOT)): len(p.read_text(encoding="utf-8").splitlines())
             for layer in ("nn", "rl", "imitation") for p in (PKG / layer).glob("*.py")}
    assert sum(sizes.values()) <= 4000, f"the learning core has {sum(sizes.values())} lines"
    big = {k: v for k, v in sizes.items() if v > 300}
    assert not big, f"modules of the learning core over 300 lines: {big}"
