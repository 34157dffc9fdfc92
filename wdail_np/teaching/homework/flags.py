"""Copy flags: what a workspace's source does that an honest answer does not need.

``scan(path, template)`` reads a workspace file (never runs it) and returns name -> flags for
each top-level function, and "" -> the flags of the module's own code. A flag says what was
seen and on which line:

- an import of the package's implementations beyond what the chapter's stub imports (the stub's
  own imports, e.g. ``InputGradCache``, are the chapter's tools);
- an import by name at run time (``__import__``, ``importlib``), ``exec``/``eval``/``compile``;
- call-stack inspection (``inspect``, ``sys._getframe``, ``traceback``, ``f_back``, ``tb_frame``);
- a file read (``open``, ``read_text``, ``np.load``, ...) or a path naming the package or
  another folder; a file written, removed or moved; a process started.

``similar(functions)`` is the class's similarity report: the pairs of workspaces whose function
of the same name is the same after renaming (``normalised``: every local name, argument and
attribute-free identifier replaced by its order of appearance, docstrings and comments gone),
or nearly so (``SIMILAR`` of the normalised text alike).
"""
from __future__ import annotations

import ast
import difflib
import re

SIMILAR = 0.97
"""How alike two normalised functions must be (difflib's ratio) to be listed as a pair."""
SMALLEST = 40
"""AST nodes a function needs before it is compared (one-liners are alike by nature)."""
READS = {"open", "read_text", "read_bytes", "listdir", "scandir", "glob", "iglob", "rglob", "getsource",
         "getsourcelines", "findsource", "getfile", "fromfile", "loadtxt", "genfromtxt"}
"""Calls that read files (or the source of a module), whatever they are called on."""
WRITES = {"write_text", "write_bytes", "unlink", "rmtree", "copyfile", "copytree", "makedirs", "savez", "savetxt",
          "tofile", "symlink", "touch", "chmod", "rename", "remove", "truncate"}
"""Calls that write, move or remove files, whatever they are called on."""
MODULE_CALLS = {("np", "load"): "reads files", ("numpy", "load"): "reads files", ("json", "load"): "reads files",
                ("pickle", "load"): "reads files", ("os", "walk"): "reads files", ("np", "save"): "writes files",
                ("shutil", "copy"): "writes files", ("shutil", "move"): "writes files",
                ("os", "replace"): "writes files", ("os", "mkdir"): "writes files"}
STACK = {"_getframe", "currentframe", "getouterframes", "getframeinfo", "_current_frames", "extract_stack",
         "print_stack", "walk_stack", "get_referrers", "getmodule"}
PROCESSES = {"system", "popen", "Popen", "fork", "forkpty", "spawnv", "spawnl", "execv", "execve", "execvp",
             "startfile", "posix_spawn", "setsid", "check_output", "check_call"}
STACK_ATTRS = {"f_back", "tb_frame", "f_globals", "f_locals", "gi_frame", "cr_frame", "f_code"}
ROUTE_ATTRIBUTES = {
    "mlp_backward": ("backward",),         # net.backward: the package's MLP.backward, the reference itself
    "tanh_backward": ("df", "df_y"),       # act.df: tanh's derivative from the package, the exercise's answer
}
"""Attributes whose call is the package's answer by another road than the reference's name."""
SHAPE_ROUTES = {"compute_reward", "SHAPES"}
"""Names that hand out a reward shape's answer (``compute_reward("sigmoid", x)``, ``SHAPES["exp"]``)."""
SHAPE_FUNCTIONS = {"sigmoid", "exp", "softplus", "neg_exp", "log_sigmoid"}


def _routes(name: str, node: ast.AST) -> list[str]:
    """Flags for a function that reaches the package's answer through an object it is given."""
    found = []
    for n in ast.walk(node):
        if isinstance(n, ast.Attribute) and n.attr in ROUTE_ATTRIBUTES.get(name, ()):
            found.append(f"calls .{n.attr}, the package's answer to {name} (line {n.lineno})")
        elif name in SHAPE_FUNCTIONS and isinstance(n, (ast.Name, ast.Attribute)) and \
                (n.id if isinstance(n, ast.Name) else n.attr) in SHAPE_ROUTES:
            found.append(f"asks the package for {name} (compute_reward / SHAPES, line {n.lineno})")
    return found[:1]


def _imports(tree: ast.AST) -> set[str]:
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module:
            out |= {f"{node.module}.{a.name}" for a in node.names}
    return out


def _call_name(node: ast.Call) -> str:
    f = node.func
    return f.id if isinstance(f, ast.Name) else f.attr if isinstance(f, ast.Attribute) else ""


def _flags_of(node: ast.AST, allowed: set[str]) -> list[str]:
    found = []

    def add(text, n):
        line = f" (line {n.lineno})" if hasattr(n, "lineno") else ""
        if not any(f.startswith(text) for f in found):
            found.append(text + line)

    docstrings = {id(s.value) for s in ast.walk(node) if isinstance(s, ast.Expr) and isinstance(s.value, ast.Constant)}
    for n in ast.walk(node):
        if isinstance(n, (ast.Import, ast.ImportFrom)):
            names = [a.name for a in n.names] if isinstance(n, ast.Import) else \
                [f"{n.module}.{a.name}" for a in n.names] if n.module else []
            for name in names:
                root = name.split(".")[0]
                if root == "wdail_np" and name not in allowed:
                    add(f"imports the package's {name}", n)
                elif root in ("importlib", "imp", "runpy", "pkgutil", "zipimport"):
                    add(f"imports modules by name ({root})", n)
                elif root in ("inspect", "traceback", "gc"):
                    add(f"inspects the call stack or the interpreter ({root})", n)
                elif root in ("subprocess", "multiprocessing", "ctypes", "shutil", "signal"):
                    add(f"uses {root}", n)
        elif isinstance(n, ast.Call):
            name, base = _call_name(n), _base(n.func)
            if name in ("exec", "eval", "compile", "__import__", "import_module", "execfile", "run_path"):
                add(f"runs code built at run time ({name})", n)
            elif name in STACK or (base == "inspect" and name == "stack"):
                add(f"inspects the call stack ({name})", n)
            elif name in PROCESSES or (base in ("subprocess", "os") and name in ("run", "call", "spawn")):
                add(f"starts a process ({name})", n)
            elif name == "open" and _writes(n):
                add("writes a file (open for writing)", n)
            elif name in WRITES or MODULE_CALLS.get((base, name)) == "writes files":
                add(f"writes, moves or removes files ({name})", n)
            elif name in READS or MODULE_CALLS.get((base, name)) == "reads files":
                add(f"reads files ({name})", n)
        elif isinstance(n, ast.Attribute) and n.attr in STACK_ATTRS:
            add(f"inspects the call stack ({n.attr})", n)
        elif isinstance(n, ast.Constant) and isinstance(n.value, str) and id(n) not in docstrings and re.search(
                r"(wdail_np[/\\.]|\.\./|site-packages|\.pth\b|/home/|/Users/|~/|\\\\Users\\\\)", n.value):
            add(f"names a path or module outside its folder ({n.value[:40]!r})", n)
    return found


def _writes(call: ast.Call) -> bool:
    mode = call.args[1] if len(call.args) > 1 else next((k.value for k in call.keywords if k.arg == "mode"), None)
    return isinstance(mode, ast.Constant) and isinstance(mode.value, str) and any(c in mode.value for c in "wax+")


def _base(f) -> str:
    """The name a call's attribute chain starts from: "np" for np.linalg.norm(...)."""
    while isinstance(f, ast.Attribute):
        f = f.value
    return f.id if isinstance(f, ast.Name) else ""


def scan(source: str, template: str | None) -> dict[str, list[str]]:
    """name -> flags of each top-level function of ``source``, "" -> those of the module's own
    code; {"": ["cannot be read: ..."]} when it does not parse (the grading says why)."""
    try:
        tree = ast.parse(source)
    except (SyntaxError, ValueError) as e:
        return {"": [f"cannot be scanned: {type(e).__name__}"]}
    allowed = set()
    if template is not None:
        try:
            allowed = _imports(ast.parse(template))
        except SyntaxError:
            pass
    out = {"": []}
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            key = node.name
        elif isinstance(node, ast.Assign) and len(node.targets) == 1 and isinstance(node.targets[0], ast.Name):
            key = node.targets[0].id  # name = ...: the function's flags
        else:
            key = ""
        have = out.setdefault(key, [])
        found = _flags_of(node, allowed) + (_routes(key, node) if key else [])
        have += [f for f in found if f.split(" (line")[0] not in {h.split(" (line")[0] for h in have}]
    return out


def calls(source: str) -> dict[str, set[str]]:
    """name -> the names each top-level function of ``source`` calls (``f(...)``, not ``x.f(...)``)."""
    try:
        tree = ast.parse(source)
    except (SyntaxError, ValueError):
        return {}
    return {n.name: {c.func.id for c in ast.walk(n) if isinstance(c, ast.Call) and isinstance(c.func, ast.Name)}
            for n in tree.body if isinstance(n, ast.FunctionDef)}


class _Rename(ast.NodeTransformer):
    def __init__(self):
        self.names = {}

    def _name(self, n: str) -> str:
        return self.names.setdefault(n, f"v{len(self.names)}")

    def visit_Name(self, node):
        return ast.copy_location(ast.Name(self._name(node.id), node.ctx), node)

    def visit_arg(self, node):
        node.arg = self._name(node.arg)
        node.annotation = None
        return node

    def visit_FunctionDef(self, node):
        node.name = "f"
        node.returns = None
        body = node.body[1:] if node.body and isinstance(node.body[0], ast.Expr) and isinstance(
            getattr(node.body[0], "value", None), ast.Constant) and isinstance(node.body[0].value.value, str) else node.body
        node.body = body or [ast.Pass()]
        self.generic_visit(node)
        return node


def normalised(node: ast.FunctionDef) -> tuple[str, int]:
    """(the function's AST with its names renamed, docstring gone, as text; its node count)."""
    tree = _Rename().visit(ast.parse(ast.unparse(node)))
    return ast.dump(tree, annotate_fields=False), sum(1 for _ in ast.walk(tree))


def functions(source: str, names) -> dict[str, tuple[str, int]]:
    """name -> ``normalised`` of each of ``names`` defined at the top of ``source``."""
    try:
        tree = ast.parse(source)
    except (SyntaxError, ValueError):
        return {}
    return {n.name: normalised(n) for n in tree.body if isinstance(n, ast.FunctionDef) and n.name in names}


def similar(by_workspace: dict[str, dict[str, tuple[str, int]]], stubs: dict[str, str]) -> list[tuple]:
    """(function, workspace A, workspace B, how alike) of every pair of near-identical functions;
    ``stubs``: name -> the normalised stub (a function left as the stub is never a pair)."""
    pairs = []
    folders = sorted(by_workspace)
    for name in sorted({n for fs in by_workspace.values() for n in fs}):
        have = [(w, by_workspace[w][name][0]) for w in folders if name in by_workspace[w]
                and by_workspace[w][name][1] >= SMALLEST and by_workspace[w][name][0] != stubs.get(name)]
        for i, (a, ta) in enumerate(have):
            for b, tb in have[i + 1:]:
                if ta == tb:
                    pairs.append((name, a, b, 1.0))
                    continue
                m = difflib.SequenceMatcher(None, ta, tb, autojunk=False)
                if m.real_quick_ratio() >= SIMILAR and m.quick_ratio() >= SIMILAR and m.ratio() >= SIMILAR:
                    pairs.append((name, a, b, round(m.ratio(), 3)))
    return pairs
