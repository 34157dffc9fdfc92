"""The course asks before it tells: no graded function's code and no exercise's answer appears in a
chapter before the student has been asked for it, and the stubs hint without giving the formula.

- A *graded function* is one of the homework's (``homework.tasks.TASKS``); its code is the source of
  the package's implementation (``homework.reference.REFERENCE``, with the private helpers it calls),
  read with ``inspect``. The course is read in order: the notes, then chapters 01 … 10, cell by cell.
  A function is *asked for* at the first cell that calls ``yours_or_package("NAME")`` or a markdown
  cell saying "Your turn" with `` `NAME` ``; before that, none of its non-trivial lines may appear
  (whitespace normalised; ``return x``, ``n = x.shape[0]`` and the like are trivial).
- The stubs (``homework/templates``): no non-trivial line of the function they stand for, and a
  ``NotImplementedError`` message that starts with the function's name and holds no formula (no "=").
- The exercises: every exercise with a check links to its solution in ``notebooks/solutions/``, the
  anchor exists there, and no line of the solution's code appears in any chapter; no chapter has a
  "Solutions" section; every open question links to its answers.
"""
from __future__ import annotations

import ast
import difflib
import functools
import inspect
import json
import re
import textwrap
from pathlib import Path

import pytest

from wdail_np.teaching.exercise_checks import EXERCISES
from wdail_np.teaching.homework import templates
from wdail_np.teaching.homework.reference import REFERENCE
from wdail_np.teaching.homework.tasks import TASKS
from wdail_np.teaching.homework.workspace import CHAPTERS

ROOT = Path(__file__).resolve().parents[2]
NOTEBOOKS = ROOT / "notebooks"
SOLUTIONS = NOTEBOOKS / "solutions"
TEMPLATES = Path(templates.__file__).parent

_TRIVIAL = [re.compile(p) for p in (
    r"^return( [\w.]+(, [\w.]+)*)?$",                      # return x, y
    r"^[\w.]+(, [\w.]+)* = [\w.]+(\.shape\[-?\d\]|\[-?\d\])?$",  # n = x.shape[0], a, b = c
    r"^(else|try|finally):$", r"^(import|from) ", r"^(def|class) ", r"^@", r"^#", r"^assert ", r"^raise ",
    r"^[\w.]+\s*=\s*(\[\]|\{\}|0\.0|0|None|\(\))$",         # out = [], last = 0.0
)]


def normalise(line: str) -> str:
    """A line without comments, with single spaces (and none inside brackets)."""
    line = re.sub(r"\s+#.*$", "", line.strip())
    line = re.sub(r"\s+", " ", line)
    return re.sub(r"([(\[{]) | ([)\]}])", lambda m: (m.group(1) or "") + (m.group(2) or ""), line)


def nontrivial(line: str) -> bool:
    return len(line) >= 16 and not any(p.search(line) for p in _TRIVIAL)


def _code_lines(fn) -> list[str]:
    """The normalised non-trivial lines of ``fn``'s body, its docstring left out."""
    src = textwrap.dedent(inspect.getsource(fn))
    tree = ast.parse(src)
    node = tree.body[0]
    body = node.body[1:] if (node.body and isinstance(node.body[0], ast.Expr)
                             and isinstance(node.body[0].value, ast.Constant)) else node.body
    lines = src.splitlines()
    out = []
    for stmt in body:
        for raw in lines[stmt.lineno - 1:stmt.end_lineno]:
            n = normalise(raw)
            if nontrivial(n):
                out.append(n)
    return out


def _helpers(fn) -> list:
    """The package's private functions that ``fn`` calls by name (``_sigmoid`` for ``sigmoid``)."""
    tree = ast.parse(textwrap.dedent(inspect.getsource(fn)))
    names = {n.func.id for n in ast.walk(tree) if isinstance(n, ast.Call) and isinstance(n.func, ast.Name)}
    g = getattr(fn, "__globals__", {})
    return [g[n] for n in sorted(names) if n.startswith("_") and inspect.isfunction(g.get(n))
            and g[n].__module__.startswith("wdail_np")]


def graded_lines(name: str) -> list[str]:
    fn = REFERENCE[name]
    return sorted({line for f in [fn, *_helpers(fn)] for line in _code_lines(f)})


@functools.lru_cache(maxsize=None)
def course(nb_dir: Path = NOTEBOOKS) -> list[tuple[str, str, str]]:
    """(where, cell type, text) of the notes and every chapter's cells, in reading order."""
    out = []
    notes = nb_dir / "00_notes_on_the_paper.md"
    if notes.exists():
        out.append((notes.name, "markdown", notes.read_text(encoding="utf-8")))
    for p in sorted(nb_dir.glob("[0-9][0-9]_*.ipynb")):
        for i, c in enumerate(json.loads(p.read_text(encoding="utf-8"))["cells"]):
            out.append((f"{p.name} cell {i}", c["cell_type"], "".join(c["source"])))
    return out


def asked_at(cells, name: str) -> int:
    """Index of the cell that asks for ``name`` (len(cells) if none does)."""
    for k, (_, kind, text) in enumerate(cells):
        if f'yours_or_package("{name}")' in text or (kind == "markdown" and "Your turn" in text and f"`{name}`" in text):
            return k
    return len(cells)


def _alike(line: str, text: str) -> bool:
    """The same line, or one that differs only in a name or two (``/ n`` for ``/ ratio.shape[0]``)."""
    if line == text:
        return True
    if len(line) < 25 or len(text) < 16 or text[:6] != line[:6]:  # the same start: the same variable assigned
        return False
    m = difflib.SequenceMatcher(None, line, text)
    return m.real_quick_ratio() >= SIMILAR and m.quick_ratio() >= SIMILAR and m.ratio() >= SIMILAR


SIMILAR = 0.8
"""How alike two normalised lines must be to count as the same code."""


def told_before_asked(cells, name: str) -> list[str]:
    """Where a line of ``name``'s code appears before the cell that asks for it."""
    lines = graded_lines(name)
    fn = REFERENCE[name]
    spelled = {name, fn.__name__, fn.__qualname__}
    end = asked_at(cells, name)
    hits = []
    for where, kind, text in cells[:end]:
        norm = {normalise(t) for t in text.splitlines()}
        if kind == "markdown":  # quoted code: `...`
            norm |= {normalise(q) for q in re.findall(r"`([^`\n]{16,})`", text)}
        flat = normalise(" ".join(text.split()))
        hits += [f"{where}: {line}" for line in lines if line in flat or any(_alike(line, t) for t in norm)]
        if kind == "code":  # a chapter committed without outputs prints the source when it runs
            hits += [f"{where}: getsource({e})" for e in re.findall(r"getsource\(([\w.]+)\)", text)
                     if e in spelled or e.split(".")[-1] in spelled]
    return hits


@pytest.mark.parametrize("name", list(TASKS))
def test_no_graded_code_before_its_attempt(name):
    assert graded_lines(name), f"{name}: no line of its reference was read"
    hits = told_before_asked(course(), name)
    assert not hits, f"{name}'s code is shown before the student is asked for it:\n" + "\n".join(hits[:5])


def test_every_homework_function_is_asked_for_in_its_chapter():
    cells = course()
    for name, task in TASKS.items():
        k = asked_at(cells, name)
        assert k < len(cells), f"no chapter asks for {name}"
        assert cells[k][0].startswith(task.chapter[2:] + "_"), (name, cells[k][0])


def test_no_chapter_prints_the_source_of_a_graded_function():
    for where, kind, text in course():
        if kind == "code":
            for name in [*TASKS, "MLP.backward", "Critic.loss_and_grads", "suspect", "wasserstein1_1d"]:
                assert f"getsource({name}" not in text, (where, name)


def test_the_check_fails_on_a_chapter_that_shows_the_code(tmp_path):
    """The test of this file can fail: a chapter that prints a function's source before asking for it."""
    src = inspect.getsource(REFERENCE["gae"])
    nb = {"cells": [{"cell_type": "code", "source": src.splitlines(True)},
                    {"cell_type": "markdown", "source": ["**Your turn: `gae`**"]}]}
    (tmp_path / "04_x.ipynb").write_text(json.dumps(nb), encoding="utf-8")
    assert told_before_asked(course(tmp_path), "gae")
    nb["cells"].reverse()
    (tmp_path / "b").mkdir()
    (tmp_path / "b" / "04_x.ipynb").write_text(json.dumps(nb), encoding="utf-8")
    assert not told_before_asked(course(tmp_path / "b"), "gae")
    quoted = {"cells": [{"cell_type": "markdown", "source": ["that is the line `dratio = -adv * (surr1 <= surr2) / n`"]}]}
    (tmp_path / "c").mkdir()
    (tmp_path / "c" / "04_x.ipynb").write_text(json.dumps(quoted), encoding="utf-8")
    assert told_before_asked(course(tmp_path / "c"), "clipped_surrogate")


def _stubs():
    out = []
    for chapter, stem in CHAPTERS.items():
        path = TEMPLATES / f"{stem}.py"
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in tree.body:
            if isinstance(node, ast.FunctionDef) and node.name in TASKS:
                out.append((path, node))
    return out


@pytest.mark.parametrize("path,node", _stubs(), ids=lambda v: getattr(v, "name", getattr(v, "stem", "")))
def test_a_stub_hints_without_the_answer(path, node):
    text = ast.get_source_segment(path.read_text(encoding="utf-8"), node)
    norm = {normalise(t) for t in text.splitlines()}
    shown = [line for line in graded_lines(node.name) if line in norm]
    assert not shown, f"{path.name}:{node.name} holds its answer's code: {shown}"
    raises = [n for n in ast.walk(node) if isinstance(n, ast.Raise)]
    assert len(raises) == 1, node.name
    msg = "".join(c.value for c in ast.walk(raises[0]) if isinstance(c, ast.Constant) and isinstance(c.value, str))
    assert msg.startswith(f"{node.name}: "), msg  # the grader reads an untouched stub as "not attempted"
    assert "=" not in msg, f"{node.name}'s NotImplementedError gives a formula: {msg!r}"


def _solution_blocks(path: Path, every_line: bool = False) -> dict[str, list[str]]:
    """anchor -> the normalised non-trivial code lines under it (``every_line``: all of them), in a
    solutions file."""
    blocks, current = {}, None
    in_code = False
    for line in path.read_text(encoding="utf-8").splitlines():
        m = re.search(r'<a id="([\w-]+)"></a>', line)
        if m:
            current = m.group(1)
            blocks.setdefault(current, [])
        elif line.startswith("```"):
            in_code = not in_code
        elif in_code and current:
            n = normalise(line)
            if n and (every_line or nontrivial(n)):
                blocks[current].append(n)
    return blocks


def _chapter(number: str) -> Path:
    (path,) = NOTEBOOKS.glob(f"{int(number):02d}_*.ipynb")
    return path


def test_every_exercise_links_to_its_solution_and_no_chapter_holds_one():
    for path in sorted(NOTEBOOKS.glob("[0-9][0-9]_*.ipynb")):
        cells = [(c["cell_type"], "".join(c["source"])) for c in json.loads(path.read_text(encoding="utf-8"))["cells"]]
        text = "\n".join(t for _, t in cells)
        assert not re.search(r"^## Solutions", text, re.M), f"{path.name} still holds its solutions"
        assert "in the last section, before the chapter check" not in text, path.name
        solutions = SOLUTIONS / (path.stem + ".md")
        assert solutions.exists(), solutions
        blocks = _solution_blocks(solutions)
        links = set(re.findall(rf"\(solutions/{re.escape(path.stem)}\.md#([\w-]+)\)", text))
        chapter = str(int(path.name[:2]))
        wanted = {f"ex-{n.replace('.', '-')}" for n in EXERCISES if n.split(".")[0] == chapter}
        wanted.add(f"ex-{chapter}-{1 + max(int(n.split('.')[1]) for n in EXERCISES if n.split('.')[0] == chapter)}")
        assert wanted <= links, (path.name, sorted(wanted - links))  # each exercise and the open questions
        assert links <= set(blocks), (path.name, sorted(links - set(blocks)))
        code = {normalise(t) for kind, t in cells if kind == "code" for t in t.splitlines()}
        for anchor, lines in blocks.items():
            shown = [line for line in lines if line in code]
            assert not shown, f"{path.name} shows the solution of {anchor}: {shown}"


def test_every_checked_exercise_has_a_written_solution():
    for number in EXERCISES:
        blocks = _solution_blocks(SOLUTIONS / (_chapter(number.split(".")[0]).stem + ".md"), every_line=True)
        assert blocks.get(f"ex-{number.replace('.', '-')}"), f"no solution code for exercise {number}"


# ---------------------------------------------------------------------------------------------
# Derive, then check: no graded function's formula or reference before its attempt
# ---------------------------------------------------------------------------------------------
FORMULAS: dict[str, tuple[str, ...]] = {
    "linear_backward": (r"x^\top dz", r"dz\, W^\top", r"dz W^\top", "xᵀ dz", "dz Wᵀ"),
    "tanh_backward": ("1 - y^2", "1 − y²", r"1 - \tanh^2", "1 − tanh²", "1 - tanh²"),
    "mlp_backward": (r"dz_\ell = dh", "dz_ℓ = dh", r"dh_\ell = dz_\ell", "dh_ℓ = dz_ℓ"),
    "input_gradient": (r"s_\ell = u_{\ell+1} \odot", "s_ℓ = u_ℓ₊₁ ⊙", r"u_\ell = s_\ell W", "u_ℓ = s_ℓ W"),
    "input_gradient_backward": (r"\bar s_\ell = \bar u_\ell", "s̄_ℓ = ū_ℓ", r"\bar z_\ell = \bar s", "z̄_ℓ = s̄_ℓ",
                                r"\bar W_\ell \mathrel{+}=", "W̄_ℓ +="),
    "gradient_penalty": ("g_n / ‖g_n‖", r"\frac{g_n}{\lVert g_n", "max(‖g", r"\max(\lVert g", "(2λ/N)", r"\frac{2\lambda}{N}"),
    "wgan_gp_loss": ("−1/N_E", "-1/N_E", "+1/N_π", r"+1/N_\pi"),
    "gae": (r"(1 - \text{done}_t)\, \hat A", "(1 − done_t) Â", r"\gamma\lambda\, (1 - \text{done}", "γλ (1 − done"),
    "gaussian_log_prob_backward": (r"(a - \mu) / \sigma^2", "(a − μ)/σ²", "(a − μ)²/σ² − 1", r"\frac{a_{ij} - \mu_{ij}}{\sigma_j^2}"),
    "clipped_surrogate": (r"\mathbb{1}\big[r_t", "−Â/n", r"-\frac{1}{n}\,\hat A"),
    "bc_loss_and_grads": ("−1/N per sample", "-1/N per sample", r"-\frac{1}{N}\,\frac{a_{ij}"),
    "sigmoid": ("e^{−|x|}", "e^(−|x|)", "e^{-|x|}", r"e^{-\lvert x"),
    "exp": ("min(x, EXP_CAP)", "min(x, 50)", "e^{min(x", "e^(min(x"),
    "softplus": ("max(x, 0) + log1p", "max(x,0)+log1p"),
    "neg_exp": ("min(−x", "min(-x"),
    "log_sigmoid": ("min(x, 0) − log1p", "min(x, 0) - log1p"),
}
"""name -> spellings of the result a student is to derive (its backward formula, its stable form)."""


def _squeeze(text: str) -> str:
    return re.sub(r"\s+", "", text)


def asked_in_prose(cells, name: str) -> int:
    """Index of the markdown cell that asks for ``name`` ("Your turn" and `name`), len(cells) if none."""
    for k, (_, kind, text) in enumerate(cells):
        if kind == "markdown" and "Your turn" in text and f"`{name}`" in text:
            return k
    return len(cells)


def formulas_before_asked(cells, name: str) -> list[str]:
    end = asked_in_prose(cells, name)
    wanted = [(f, _squeeze(f)) for f in FORMULAS[name]]
    return [f"{where}: {f}" for where, _, text in cells[:end] for f, sq in wanted if sq in _squeeze(text)]


def imports_before_asked(cells, name: str) -> list[str]:
    """Code cells before the ask that import the package's ``name`` (by its name or the reference's) or
    pick it with ``yours_or_package``."""
    ref = REFERENCE[name]
    spelled = {name, ref.__name__} if "." not in ref.__qualname__ else {name}
    hits = []
    for where, kind, text in cells[:asked_in_prose(cells, name)]:
        if kind != "code":
            continue
        if f'yours_or_package("{name}")' in text:
            hits.append(f"{where}: yours_or_package({name!r})")
        try:
            tree = ast.parse(text)
        except SyntaxError:
            continue
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("wdail_np"):
                hits += [f"{where}: from {node.module} import {a.name}" for a in node.names if a.name in spelled]
    return hits


@pytest.mark.parametrize("name", list(TASKS))
def test_no_chapter_imports_or_picks_a_graded_function_before_asking_for_it(name):
    assert asked_in_prose(course(), name) < len(course()), f"no chapter asks for {name} in its prose"
    hits = imports_before_asked(course(), name)
    assert not hits, f"the package's {name} is one call away before the student is asked for it:\n" + "\n".join(hits)


@pytest.mark.parametrize("name", list(TASKS))
def test_no_formula_of_a_graded_function_before_its_attempt(name):
    assert set(FORMULAS) == set(TASKS)
    hits = formulas_before_asked(course(), name)
    assert not hits, f"{name}'s result is spelled out before the student derives it:\n" + "\n".join(hits[:5])


@pytest.mark.parametrize("path,node", _stubs(), ids=lambda v: getattr(v, "name", getattr(v, "stem", "")))
def test_a_stub_says_what_to_return_not_how(path, node):
    text = _squeeze(ast.get_source_segment(path.read_text(encoding="utf-8"), node))
    shown = [f for name in TASKS for f in FORMULAS[name] if _squeeze(f) in text]
    assert not shown, f"{path.name}:{node.name} spells a result the student is to derive: {shown}"
    module = _squeeze(ast.get_docstring(ast.parse(path.read_text(encoding="utf-8"))) or "")
    assert any("notebooks/solutions/" in t and "#hints-" in t for t in (text, module)), f"{node.name} links no hints"


def test_every_hint_link_has_its_anchor_and_three_steps():
    links = set()
    for where, _, text in course():
        links |= set(re.findall(r"\(solutions/([\w-]+\.md)#(hints-[\w-]+)\)", text))
    for path, node in _stubs():
        links |= set(re.findall(r"notebooks/solutions/([\w-]+\.md)#(hints-[\w-]+)", ast.get_source_segment(
            path.read_text(encoding="utf-8"), node)))
    assert len(links) >= 12, sorted(links)
    for file, anchor in sorted(links):
        text = (SOLUTIONS / file).read_text(encoding="utf-8")
        assert f'<a id="{anchor}"></a>' in text, (file, anchor)
        section = text.split(f'<a id="{anchor}"></a>')[1].split("<a id=")[0]
        assert section.count("<details>") >= 3, (file, anchor, "a nudge, a second one, then the derivation")


def test_the_scans_can_fail(tmp_path):
    """A chapter that imports gae and spells its recursion before asking for it is caught; after, not."""
    nb = {"cells": [{"cell_type": "code", "source": ["from wdail_np.rl.rollout import Streams, gae\n"]},
                    {"cell_type": "markdown", "source": ["$$ \\hat A_t = \\delta_t + \\gamma\\lambda\\, (1 - \\text{done}_t)\\, \\hat A_{t+1} $$"]},
                    {"cell_type": "markdown", "source": ["**Your turn: `gae`**"]}]}
    (tmp_path / "04_x.ipynb").write_text(json.dumps(nb), encoding="utf-8")
    cells = course(tmp_path)
    assert imports_before_asked(cells, "gae") and formulas_before_asked(cells, "gae")
    nb["cells"] = nb["cells"][2:] + nb["cells"][:2]
    (tmp_path / "b").mkdir()
    (tmp_path / "b" / "04_x.ipynb").write_text(json.dumps(nb), encoding="utf-8")
    cells = course(tmp_path / "b")
    assert not imports_before_asked(cells, "gae") and not formulas_before_asked(cells, "gae")


_OTHER_ROADS = {  # a walkthrough found each of these accepted as "yours"
    "linear_backward": ["def f(dz, cache):\n    from wdail_np.nn.layers import linear_backward as lb\n    return lb(dz, cache)\n",
                        "def f(dz, cache):\n    import wdail_np.nn.layers as L\n    return L.linear_backward(dz, cache)\n",
                        "from wdail_np.nn import layers\ndef f(dz, cache):\n    return layers.linear_backward(dz, cache)\n"],
    "tanh_backward": ["def f(dy, cache):\n    z, y, act = cache\n    return dy * act.df(z), {}\n"],
    "mlp_backward": ["def f(net, dy, cache, need_dx=True):\n    return net.backward(dy, cache, need_dx=need_dx)\n"],
    "sigmoid": ["from wdail_np.imitation.rewards import compute_reward\ndef f(x):\n    return compute_reward('sigmoid', x)\n"],
}


@pytest.mark.parametrize("name,source", [(n, s) for n, ss in _OTHER_ROADS.items() for s in ss])
def test_the_packages_answer_by_another_road_is_not_the_students(name, source):
    """An import inside the function, a module attribute, ``net.backward``, ``act.df`` or ``compute_reward``
    reaches the package's answer without its name: ``package_copy`` refuses each (so do the chapters and
    ``grade_fix``)."""
    from wdail_np.teaching.student import package_copy

    scope: dict = {}
    exec(source, scope)
    assert package_copy(name, scope["f"]) is not None, source


def test_the_students_own_answers_are_not_refused():
    """What a student writes from the chapter (their own helpers, np.exp next to an imported EXP_CAP, an
    activation's df inside mlp_backward) stays theirs."""
    from wdail_np.teaching.student import package_copy

    scope: dict = {}
    exec("import numpy as np\n"
         "def exp(x):\n    from wdail_np.imitation.rewards import EXP_CAP\n    return np.exp(np.minimum(x, EXP_CAP))\n"
         "def linear_backward(dz, cache):\n    x, W = cache\n    return dz @ W.T, {'W': x.T @ dz, 'b': dz.sum(0)}\n"
         "def mlp_backward(net, dy, cache, need_dx=True):\n    grads, dh = {}, dy\n"
         "    for l in reversed(range(net.num_layers)):\n        (lin, (z, y, act)) = cache.layers[l]\n"
         "        dh, g = linear_backward(dh * act.df(z), lin)\n        grads[f'W{l}'], grads[f'b{l}'] = g['W'], g['b']\n"
         "    return dh, grads\n", scope)
    for name in ("exp", "linear_backward", "mlp_backward"):
        assert package_copy(name, scope[name]) is None, name
