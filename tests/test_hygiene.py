"""Project rules that code review alone would miss.

- nothing that differentiates for us: no torch, jax, autograd or tensorflow anywhere;
- randomness only through an explicit ``np.random.Generator``: the package never touches
  numpy's global random state (``np.random.seed``, ``np.random.randn``, ...);
- notebooks are committed without outputs.

The source scan uses the AST (imports and attribute chains), so comments and strings that
mention these names do not count, while aliases (``import numpy.random as npr``,
``from numpy.random import randn``) do.
"""
from __future__ import annotations

import ast
import json
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "wdail_np"
FORBIDDEN_MODULES = {"torch", "jax", "jaxlib", "autograd", "tensorflow"}
# what may be used from numpy.random: constructors of explicit generators and bit generators
ALLOWED_NP_RANDOM = {"default_rng", "Generator", "SeedSequence", "BitGenerator", "PCG64", "PCG64DXSM",
                     "Philox", "SFC64", "MT19937"}


def _python_files(*dirs: Path) -> list[Path]:
    return sorted(p for d in dirs for p in d.rglob("*.py") if "__pycache__" not in p.parts)


def _notebook_sources() -> list[tuple[str, str]]:
    """(label, code) per notebook; IPython magics and shell lines are blanked out."""
    out = []
    for nb_path in sorted((ROOT / "notebooks").glob("*.ipynb")):
        nb = json.loads(nb_path.read_text(encoding="utf-8"))
        cells = [c for c in nb["cells"] if c["cell_type"] == "code"]
        code = "\n".join("".join(c["source"]) for c in cells)
        code = "\n".join("" if ln.lstrip().startswith(("%", "!")) else ln for ln in code.splitlines())
        out.append((str(nb_path.relative_to(ROOT)), code))
    return out


def forbidden_imports(source: str) -> list[str]:
    """Modules from FORBIDDEN_MODULES that ``source`` imports (any form of import)."""
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names = [node.module]
        elif (isinstance(node, ast.Call) and isinstance(node.func, (ast.Name, ast.Attribute))
              and getattr(node.func, "id", getattr(node.func, "attr", None)) in ("__import__", "import_module")
              and node.args and isinstance(node.args[0], ast.Constant) and isinstance(node.args[0].value, str)):
            names = [node.args[0].value]
        else:
            continue
        found += [n for n in names if n.split(".")[0] in FORBIDDEN_MODULES]
    return found


def global_numpy_random_uses(source: str) -> list[str]:
    """Uses of numpy's global random functions in ``source``, e.g. ``np.random.randn``.

    Tracks the names bound to ``numpy`` and ``numpy.random`` by imports, then reports every
    ``<numpy>.random.<name>`` / ``<numpy.random>.<name>`` attribute and every
    ``from numpy.random import <name>`` whose name is not a Generator constructor.
    """
    tree = ast.parse(source)
    np_names, npr_names, found = {"np", "numpy"}, set(), []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                if a.name == "numpy":
                    np_names.add(a.asname or "numpy")
                elif a.name == "numpy.random":
                    if a.asname:
                        npr_names.add(a.asname)
                    else:
                        np_names.add("numpy")
        elif isinstance(node, ast.ImportFrom) and node.module == "numpy":
            npr_names.update(a.asname or a.name for a in node.names if a.name == "random")
        elif isinstance(node, ast.ImportFrom) and node.module == "numpy.random":
            found += [f"from numpy.random import {a.name}" for a in node.names if a.name not in ALLOWED_NP_RANDOM]
    for node in ast.walk(tree):
        if not isinstance(node, ast.Attribute) or node.attr in ALLOWED_NP_RANDOM:
            continue
        v = node.value
        via_np = (isinstance(v, ast.Attribute) and v.attr == "random" and isinstance(v.value, ast.Name)
                  and v.value.id in np_names)
        via_npr = isinstance(v, ast.Name) and v.id in npr_names
        if via_np or via_npr:
            found.append(f"line {node.lineno}: {ast.unparse(node)}")
    return found


# --------------------------------------------------------------------------------------------
# The scanners must be able to fail
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("src", [
    "import torch", "import torch.nn as nn", "from jax import numpy as jnp", "import autograd.numpy as anp",
    "from tensorflow.keras import layers", "import os, jax", "m = __import__('torch')",
    "import importlib\nimportlib.import_module('jax.numpy')",
])
def test_import_scanner_catches(src):
    assert forbidden_imports(src)


@pytest.mark.parametrize("src", ["import numpy as np", "x = 'torch'  # import torch", "import torchvision_like_name_no"])
def test_import_scanner_allows(src):
    assert not forbidden_imports(src)


@pytest.mark.parametrize("src", [
    "import numpy as np\nnp.random.seed(0)", "import numpy as np\nx = np.random.randn(3)",
    "import numpy as np\nnp.random.shuffle(x)", "import numpy\nnumpy.random.uniform(0, 1)",
    "import numpy as onp\nonp.random.normal()", "from numpy import random\nrandom.rand(2)",
    "from numpy import random as r\nr.choice(5)", "import numpy.random as npr\nnpr.permutation(4)",
    "from numpy.random import randint", "import numpy as np\nf = np.random.standard_normal",
    "import numpy as np\nnp.random.random((2,))", "import numpy as np\nnp.random.get_state()",
])
def test_random_scanner_catches(src):
    assert global_numpy_random_uses(src), src


@pytest.mark.parametrize("src", [
    "import numpy as np\nrng = np.random.default_rng(0)\nrng.normal()",
    "import numpy as np\ndef f(rng: np.random.Generator): return rng.random()",
    "import numpy as np\nss = np.random.SeedSequence(1)\nbg = np.random.PCG64(ss)",
    "from numpy.random import default_rng, Generator",
    "# np.random.randn(3) in a comment\ns = 'np.random.seed(0)'",
])
def test_random_scanner_allows(src):
    assert not global_numpy_random_uses(src), src


# --------------------------------------------------------------------------------------------
# The rules, applied to the repository
# --------------------------------------------------------------------------------------------
@pytest.mark.slow
def test_no_autodiff_frameworks_imported():
    sources = [(str(p.relative_to(ROOT)), p.read_text(encoding="utf-8")) for p in _python_files(PACKAGE, ROOT / "tests")]
    sources += _notebook_sources()
    assert len(sources) > 5
    bad = {label: found for label, src in sources if (found := forbidden_imports(src))}
    assert not bad, f"autodiff frameworks imported: {bad}"


def test_package_never_uses_numpy_global_random_state():
    files = _python_files(PACKAGE)
    assert any(p.name == "mlp.py" for p in files)
    bad = {str(p.relative_to(ROOT)): found for p in files
           if (found := global_numpy_random_uses(p.read_text(encoding="utf-8")))}
    assert not bad, f"use an explicit np.random.Generator instead of numpy's global state: {bad}"


def test_notebooks_never_use_numpy_global_random_state():
    bad = {label: found for label, src in _notebook_sources() if (found := global_numpy_random_uses(src))}
    assert not bad, bad


def _same_global_state(a, b) -> bool:
    return a[0] == b[0] and np.array_equal(a[1], b[1]) and tuple(a[2:]) == tuple(b[2:])


def test_runtime_code_leaves_global_random_state_untouched():
    from wdail_np.nn import distributions as dist
    from wdail_np.teaching.datasets import noisy_sine
    from wdail_np.nn.losses import mse_loss
    from wdail_np.nn.mlp import MLP
    from wdail_np.nn.optim import Adam

    before = np.random.get_state()
    rng = np.random.default_rng(0)
    net = MLP((3, 16, 16, 2))
    for init in ("orthogonal", "uniform"):
        params = net.init(rng, init=init)
        x = rng.standard_normal((8, 3))
        y, cache = net.forward(params, x)
        loss, dy = mse_loss(y, np.zeros_like(y))
        _, grads = net.backward(dy, cache)
        Adam(params).step(params, grads)
        dist.gaussian_sample(y, np.zeros(2), rng)
    noisy_sine(10, rng)
    assert _same_global_state(before, np.random.get_state())
    # the comparison itself can fail:
    np.random.random()  # deliberately advances the global state, restored below
    changed = np.random.get_state()
    np.random.set_state(before)
    assert not _same_global_state(before, changed)


# --------------------------------------------------------------------------------------------
# Notebooks are committed clean
# --------------------------------------------------------------------------------------------
NOTEBOOKS = sorted((ROOT / "notebooks").glob("*.ipynb"))


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.name for p in NOTEBOOKS])
def test_notebook_committed_without_outputs(path):
    nb = json.loads(path.read_text(encoding="utf-8"))
    dirty = [i for i, c in enumerate(nb["cells"]) if c["cell_type"] == "code"
             and (c.get("outputs") or c.get("execution_count") is not None)]
    assert not dirty, f"{path.name}: code cells {dirty} have outputs or execution counts; clear them before committing"


# --------------------------------------------------------------------------------------------
# Comments and docstrings say what is, never when it changed
# --------------------------------------------------------------------------------------------
import io
import re
import tokenize

MONTHS = "January|February|March|April|May|June|July|August|September|October|November|December"
DATE = re.compile(rf"\b(?:19|20)\d\d-(?:0[1-9]|1[0-2])-(?:0[1-9]|[12]\d|3[01])\b"  # 2026-12-21
                  rf"|\b(?:until|since|before|after|as of) (?:(?:{MONTHS}) )?(?:19|20)\d\d\b"  # until 2026, since May 2026
                  rf"|\b(?:{MONTHS}) (?:19|20)\d\d\b", re.I)  # December 2026


def comments_and_docstrings(source: str) -> list[tuple[int, str]]:
    """(line, text) of every comment and every string statement (module, class, function and
    attribute docstrings) of ``source``."""
    out = [(tok.start[0], tok.string) for tok in tokenize.generate_tokens(io.StringIO(source).readline)
           if tok.type == tokenize.COMMENT]
    out += [(node.lineno, node.value.value) for node in ast.walk(ast.parse(source))
            if isinstance(node, ast.Expr) and isinstance(node.value, ast.Constant) and isinstance(node.value.value, str)]
    return out


def dated_lines(source: str) -> list[str]:
    return [f"line {n}: {m.group(0)!r}" for n, text in comments_and_docstrings(source) for m in DATE.finditer(text)]


@pytest.mark.parametrize("src", [
    "x = 1  # the default until 2026-12-21", '"""Made on 2026-12-18."""', "def f():\n    '''since December 2026'''",
    "A = 2\n\"\"\"frozen (until 2027)\"\"\"", "# as of 2026 the default", "class C:\n    'changed on 2025-01-31'",
])
def test_date_scanner_catches(src):
    assert dated_lines(src), src


@pytest.mark.parametrize("src", [
    "'''Adam (Kingma & Ba 2015).'''", "s = 'the default until 2026-12-21'  # a string, not a comment",
    "t = time.strftime('%Y-%m-%d')", "# 2048 steps, 20480 states; iterate until done", "'''Eq. 12 (DDCLS 2020)'''",
])
def test_date_scanner_allows(src):
    assert not dated_lines(src), src


def test_no_date_in_a_comment_or_docstring_of_the_package():
    """History (what the default was, when it changed) belongs in the results book's changes
    section (wdail_np/results/README.md), not in the code."""
    files = _python_files(PACKAGE)
    assert any(p.name == "config.py" for p in files)
    bad = {str(p.relative_to(ROOT)): found for p in files if (found := dated_lines(p.read_text(encoding="utf-8")))}
    assert not bad, f"dates in comments or docstrings (say what is, not when it changed): {bad}"
