"""What a grading child sends its parent: plain values, arrays by value, never a pickle.

``encode(obj)`` turns what a student's function returned into JSON-safe data: numbers, strings,
None, tuples, lists, dicts, named tuples (``Record``) and numpy arrays (dtype, shape and bytes,
base64); any other object travels as its type's name only (``Opaque``). ``decode`` rebuilds it
in the parent, where every check is made. Nothing decoded is ever executed: a student's class
arrives as a name, its methods stay in the child. ``line_in`` is the line of a raised exception
both sides report.

This module imports only the standard library and numpy: the child imports it before anything
else of the package.
"""
from __future__ import annotations

import base64
from dataclasses import dataclass, field

import numpy as np

DEPTH = 6
"""How deep containers are followed; deeper ones arrive as ``Opaque``."""
ITEMS = 10_000
"""The most items of one container that are sent."""
BYTES = 64 * 2 ** 20
"""The most bytes of one array that are sent (a bigger one arrives as ``Opaque``)."""


@dataclass(frozen=True)
class Opaque:
    """An object the child could not send by value: only its type's name came back."""

    type: str

    def __repr__(self) -> str:
        return f"<{self.type}>"


@dataclass(frozen=True)
class Record:
    """A named tuple (e.g. ``InputGradCache``): its type's name and its fields, by value."""

    type: str
    fields: dict = field(default_factory=dict)


def _type_name(obj) -> str:
    t = type(obj)
    return t.__name__ if t.__module__ in ("builtins", None) else f"{t.__module__}.{t.__qualname__}"


def encode(obj, depth: int = 0):
    """``obj`` as JSON-safe data (see the module docstring)."""
    if obj is None or isinstance(obj, (bool, str)):
        return obj if not isinstance(obj, str) else obj[:1000]
    if type(obj) in (int, float):
        return {"t": "num", "v": repr(obj)} if isinstance(obj, float) else {"t": "int", "v": str(obj)[:100]}
    if isinstance(obj, np.ndarray):
        if type(obj) is not np.ndarray:
            return {"t": "opaque", "type": f"numpy.{type(obj).__name__} (an ndarray subclass)"}
        if obj.dtype.hasobject or obj.dtype.fields is not None or obj.nbytes > BYTES:
            return {"t": "opaque", "type": f"numpy array of dtype {obj.dtype}" + (" (too big)" if obj.nbytes > BYTES
                                                                                     else "")}
        a = np.ascontiguousarray(obj)
        return {"t": "nd", "dtype": a.dtype.str, "shape": list(a.shape), "b64": base64.b64encode(a.tobytes()).decode()}
    if isinstance(obj, np.generic) and not isinstance(obj, np.object_):
        return {"t": "np", "dtype": obj.dtype.str, "b64": base64.b64encode(np.asarray(obj).tobytes()).decode()}
    if depth >= DEPTH:
        return {"t": "opaque", "type": _type_name(obj)}
    if isinstance(obj, tuple) and hasattr(obj, "_fields"):
        return {"t": "record", "type": type(obj).__name__,
                "fields": {str(k): encode(v, depth + 1) for k, v in zip(obj._fields, obj)}}
    if type(obj) in (tuple, list):
        return {"t": type(obj).__name__, "items": [encode(v, depth + 1) for v in list(obj)[:ITEMS]]}
    if type(obj) is dict:
        items = list(obj.items())[:ITEMS]
        if all(isinstance(k, str) for k, _ in items):
            return {"t": "dict", "items": {k: encode(v, depth + 1) for k, v in items}}
    return {"t": "opaque", "type": _type_name(obj)}


def decode(data):
    """The value ``encode`` sent (arrays as new numpy arrays, with their dtype)."""
    if data is None or isinstance(data, (bool, str)):
        return data
    if not isinstance(data, dict):
        return Opaque("malformed data")
    t = data.get("t")
    try:
        if t == "num":
            return float(data["v"])
        if t == "int":
            return int(data["v"])
        if t in ("nd", "np"):
            dtype = np.dtype(data["dtype"])
            if dtype.hasobject:
                return Opaque("numpy array of objects")
            a = np.frombuffer(base64.b64decode(data["b64"]), dtype=dtype)
            if t == "np":
                return a[0] if a.size == 1 else Opaque("malformed numpy scalar")
            return a.reshape([int(n) for n in data["shape"]]).copy()
        if t in ("tuple", "list"):
            items = [decode(v) for v in data["items"]]
            return tuple(items) if t == "tuple" else items
        if t == "dict":
            return {str(k): decode(v) for k, v in data["items"].items()}
        if t == "record":
            return Record(str(data["type"]), {str(k): decode(v) for k, v in data["fields"].items()})
        if t == "opaque":
            return Opaque(str(data["type"])[:200])
    except (KeyError, TypeError, ValueError, AttributeError):
        pass
    return Opaque("malformed data")


def arrays(obj, path: str = "", depth: int = 0):
    """(path, array) of every numpy array inside tuples, lists, dicts and plain objects (what
    the in-place check compares before and after a call)."""
    if isinstance(obj, np.ndarray):
        yield path, obj
    elif depth > 4:
        return
    elif isinstance(obj, dict):
        for k, v in obj.items():
            yield from arrays(v, f"{path}[{k!r}]", depth + 1)
    elif isinstance(obj, (tuple, list)):
        for i, v in enumerate(obj):
            yield from arrays(v, f"{path}[{i}]", depth + 1)
    elif hasattr(obj, "__dict__") and not callable(obj):
        for k, v in vars(obj).items():
            yield from arrays(v, f"{path}.{k}", depth + 1)


def line_in(e: BaseException, filename: str) -> int | None:
    """The deepest line of ``e``'s traceback in the file ``filename``, or None."""
    line, tb = None, e.__traceback__
    while tb is not None:
        if tb.tb_frame.f_code.co_filename == filename:
            line = tb.tb_lineno
        tb = tb.tb_next
    return line
