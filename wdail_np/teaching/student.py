"""The student's function where it passes its grade, the package's otherwise: what drives a chapter.

A chapter asks for a homework function (``linear_backward``, ``input_gradient_backward``, ...) and
from then on computes with whichever version is right::

    lin = yours_or_package("linear_backward")      # prints which one, and why
    dx, grads = lin.fn(dz, cache)
    plt.title(f"... ({lin.label})")                # "your linear_backward" or "the package's linear_backward"

The workspace is the folder made by ``python -m wdail_np homework init`` (``notebooks/homework``,
which a chapter, running in ``notebooks/``, sees as ``homework``; the ``WDAIL_HOMEWORK``
environment variable names another). It is graded afresh on every call, through
``homework.workspace.load_workspace`` (the same grading as ``python -m wdail_np grade`` and
``train --homework``): a function that passes is the student's; one not written yet (still
raising NotImplementedError), one that fails its grade, one that is the package's own (imported,
assigned, copied or called: ``package_copy``), or a missing workspace gives the package's
implementation, and the printed line says which and why.
"""
from __future__ import annotations

import ast
import dis
import functools
import inspect
import os
import textwrap
from dataclasses import dataclass
from typing import Callable

from ..imitation import rewards
from .homework.flags import ROUTE_ATTRIBUTES
from .homework.reference import REFERENCE
from .homework.tasks import TASKS
from .homework.workspace import CHAPTERS, HomeworkError, load_workspace

CHAPTER_WORKSPACE = "homework"
"""The workspace as a chapter sees it: chapters run in notebooks/, the workspace is notebooks/homework."""


@dataclass(frozen=True)
class Chosen:
    """The function a chapter computes with: ``fn``; ``mine`` is True when it is the student's;
    ``label`` ("your NAME" or "the package's NAME") is what figure titles say; ``why`` one line."""

    name: str
    fn: Callable
    mine: bool
    why: str

    @property
    def label(self) -> str:
        return f"your {self.name}" if self.mine else f"the package's {self.name}"


def workspace_dir(workspace: str | None = None) -> str:
    """``workspace``, else $WDAIL_HOMEWORK, else ``homework`` (notebooks/homework seen from notebooks/)."""
    return workspace or os.environ.get("WDAIL_HOMEWORK") or CHAPTER_WORKSPACE


def yours_or_package(name: str, workspace: str | None = None, log: Callable | None = print) -> Chosen:
    """The workspace's ``name`` if it is implemented and passes its grade, else the package's.

    ``log`` gets one line: which function the chapter uses and why."""
    if name not in TASKS:
        raise KeyError(f"no homework function {name!r}; known: {', '.join(TASKS)}")
    ws = workspace_dir(workspace)
    stem = CHAPTERS[TASKS[name].chapter]
    if not os.path.isdir(ws):
        why = (f"no workspace at {ws!r} (python -m wdail_np homework init --dir notebooks/homework makes one; "
               f"write {name} in {stem}.py)")
        chosen = Chosen(name, REFERENCE[name], False, why)
    else:
        try:
            found = load_workspace(ws, [name])
        except HomeworkError as e:  # implemented but failing: say so, and compute with the package's
            chosen = Chosen(name, REFERENCE[name], False, f"yours fails its grade: {e}")
        else:
            copied = package_copy(name, found[name]) if name in found else None
            if copied:
                chosen = Chosen(name, REFERENCE[name], False, f"{ws}/{stem}.py: {copied}")
            elif name in found:
                chosen = Chosen(name, found[name], True, f"yours passes its grade ({ws}/{stem}.py)")
            else:
                chosen = Chosen(name, REFERENCE[name], False, f"not written yet in {stem}.py")
    if log:
        log(f"{name}: using {chosen.label} ({chosen.why})")
    return chosen


def _unwrap(fn):
    """The plain function behind a bound method, a ``functools.partial`` or a ``functools.wraps`` wrapper."""
    for _ in range(10):
        if isinstance(fn, functools.partial):
            fn = fn.func
        elif inspect.ismethod(fn):
            fn = fn.__func__
        elif hasattr(fn, "__wrapped__"):
            fn = fn.__wrapped__
        else:
            break
    return fn


COPY_MIN_STATEMENTS = 2
"""A body shorter than this (one ``return`` line) is not compared: two people can write the same line."""


def _body(fn) -> str | None:
    """The AST of ``fn``'s body without its docstring, its name and its comments (None if unreadable,
    or shorter than ``COPY_MIN_STATEMENTS`` statements)."""
    try:
        tree = ast.parse(textwrap.dedent(inspect.getsource(fn)))
    except (OSError, TypeError, SyntaxError, IndentationError):
        return None
    node = tree.body[0] if tree.body else None
    if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
        body = node.body
        if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant) \
                and isinstance(body[0].value.value, str):
            body = body[1:]
        if len(body) < COPY_MIN_STATEMENTS:
            return None
        return ast.dump(ast.Module(body=body, type_ignores=[]))
    return None


def _codes(code):
    yield code
    for c in code.co_consts:
        if inspect.iscode(c):
            yield from _codes(c)


def _referenced(fn) -> set:
    """The ids of the objects that ``fn``'s code (nested functions and lambdas included) reads by a
    global name, from its closure, by an import inside the function (``from wdail_np.nn.layers import
    linear_backward``) or as an attribute of one of the package's modules (``layers.linear_backward``)."""
    fn = _unwrap(fn)
    code = getattr(fn, "__code__", None)
    if code is None:
        return set()
    g = getattr(fn, "__globals__", {})
    found = {id(g[n]) for c in _codes(code) for n in c.co_names if n in g}
    for cell in getattr(fn, "__closure__", None) or ():
        try:
            found.add(id(cell.cell_contents))
        except ValueError:  # an empty cell
            pass
    for c in _codes(code):
        found |= {id(o) for o in _package_reads(c, g)}
    return found


def _package_reads(code, g: dict) -> list:
    """The package objects that one code object reads by an import inside it (``from wdail_np.x import
    y``; ``import wdail_np.x as m`` then ``m.y``) or as an attribute of a package module held in a
    global (``layers.linear_backward``)."""
    out, local_modules, module, prev = [], {}, None, None
    for ins in dis.get_instructions(code):
        if ins.opname == "IMPORT_NAME":
            module = None
            if str(ins.argval).startswith("wdail_np"):
                try:
                    module = __import__(ins.argval, fromlist=["_"])  # the module the import names
                except ImportError:
                    module = None
        elif ins.opname == "IMPORT_FROM" and module is not None:
            obj = getattr(module, ins.argval, None)
            if obj is not None and not inspect.ismodule(obj):
                out.append(obj)
        elif ins.opname in ("STORE_FAST", "STORE_NAME", "STORE_DEREF") and module is not None \
                and prev is not None and prev.opname in ("IMPORT_NAME", "IMPORT_FROM"):
            local_modules[ins.argval] = module   # import wdail_np.x as m: m is the module x
        elif ins.opname in ("LOAD_ATTR", "LOAD_METHOD") and prev is not None:
            holder = (local_modules.get(prev.argval) if prev.opname in ("LOAD_FAST", "LOAD_DEREF")
                      else g.get(prev.argval) if prev.opname in ("LOAD_GLOBAL", "LOAD_NAME") else None)
            if inspect.ismodule(holder) and holder.__name__.startswith("wdail_np") and hasattr(holder, ins.argval):
                out.append(getattr(holder, ins.argval))
        if ins.opname not in ("IMPORT_NAME", "IMPORT_FROM", "SWAP", "POP_TOP", "STORE_FAST", "STORE_NAME",
                              "STORE_DEREF", "LOAD_CONST"):
            module = None
        prev = ins
    return out


def _attributes(fn) -> set:
    """The attribute names that ``fn``'s code reads (``net.backward`` gives "backward")."""
    code = getattr(_unwrap(fn), "__code__", None)
    if code is None:
        return set()
    return {str(ins.argval) for c in _codes(code) for ins in dis.get_instructions(c)
            if ins.opname in ("LOAD_ATTR", "LOAD_METHOD")}




def _route_objects(name: str) -> list:
    """Package objects that hand out the reference's answer without naming it (``compute_reward("sigmoid", x)``)."""
    if name in ("sigmoid", "exp", "softplus", "neg_exp", "log_sigmoid"):
        return [rewards.compute_reward, rewards.SHAPES, rewards.SHAPES[name]]
    return []


def _private_helpers(fn) -> list:
    """The package's private functions that ``fn`` reads by a global name (``_sigmoid`` for ``sigmoid``)."""
    code, g = getattr(fn, "__code__", None), getattr(fn, "__globals__", {})
    if code is None:
        return []
    return [g[n] for c in _codes(code) for n in c.co_names if n.startswith("_") and inspect.isfunction(g.get(n))
            and g[n].__module__.startswith("wdail_np")]


def package_copy(name: str, fn) -> str | None:
    """Why ``fn`` is the package's own ``name`` rather than the student's, or None when it is not.

    It is when it is the package's function (imported or assigned, a bound method, a partial), has
    its code (the same statements, whatever the function's name, docstring or comments; bodies of
    one statement are not compared), calls it or its private helpers (by a global name, from a
    closure, by an import inside the function or as an attribute of a package module), or reaches
    the package's answer by another road (``ROUTE_ATTRIBUTES``: ``net.backward`` for
    ``mlp_backward``, ``act.df`` for ``tanh_backward``; ``compute_reward`` for a reward shape)."""
    ref = REFERENCE[name]
    f, r = _unwrap(fn), _unwrap(ref)
    if f is r or getattr(f, "__code__", None) is getattr(r, "__code__", False):
        return f"that is the package's own {name}: write your own"
    body = _body(f)
    if body is not None and body == _body(r):
        return f"that is a copy of the package's {name}: write your own"
    if {id(r), id(ref), *map(id, _private_helpers(r))} & _referenced(f):
        return f"that calls the package's {name}: write your own"
    routes = set(ROUTE_ATTRIBUTES.get(name, ())) & _attributes(f)
    if routes:
        return f"that calls .{sorted(routes)[0]}, the package's answer to {name}: write your own"
    if {id(o) for o in _route_objects(name)} & _referenced(f):
        return f"that asks the package for {name} (compute_reward / SHAPES): write your own"
    return None


def overrides(*chosen: Chosen) -> dict:
    """name -> function of the chosen functions that are the student's: what ``Critic``, ``PPO`` and
    ``train_bc`` take as ``overrides`` (empty when none is: the package's code throughout)."""
    return {c.name: c.fn for c in chosen if c.mine}


def passing_workspace(workspace: str | None = None) -> str | None:
    """The workspace if it exists and every function written in it passes its grade (what
    ``train --homework`` needs), else None."""
    ws = workspace_dir(workspace)
    if not os.path.isdir(ws):
        return None
    try:
        load_workspace(ws)
    except HomeworkError:
        return None
    return ws
