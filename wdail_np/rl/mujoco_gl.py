"""``MUJOCO_GL``, the variable that picks MuJoCo's OpenGL backend, read when mujoco is first imported.

MuJoCo refuses to be imported at all when ``MUJOCO_GL`` holds a value it does not know on this
system (a typo, ``egl`` on macOS), although only rendering reads it. Training never renders, so
``import_mujoco`` imports mujoco whatever the variable says: a value MuJoCo would refuse, or one
whose backend fails to load, is replaced by ``disable`` for the import alone, and the user's value
is put back, where a render reads it (``experiments.render`` then says which values work here).
``set_default`` picks ``egl`` on Linux (headless rendering without a display) and leaves the
variable to MuJoCo elsewhere (``cgl`` on macOS, ``glfw`` / ``wgl`` on Windows).
"""
from __future__ import annotations

import os
import platform
import sys

OFF = ("disable", "disabled", "off", "false", "0")
ON = ("enable", "enabled", "on", "true", "1", "glfw", "")
BACKENDS = {"Linux": ("egl", "osmesa", "glx"), "Darwin": ("cgl",), "Windows": ("wgl",)}
"""The backends MuJoCo knows per system besides ``glfw`` (mujoco/rendering/classic/gl_context.py)."""
RENDERERS = ("egl", "osmesa", "glfw")
"""The values gymnasium's renderer takes (``mujoco_rendering._ALL_RENDERERS``)."""


def known_values(system: str | None = None) -> tuple[str, ...]:
    """Every value of ``MUJOCO_GL`` MuJoCo accepts at import on ``system`` (default: this one)."""
    return ON + OFF + BACKENDS.get(system or platform.system(), ())


def renderable_values(system: str | None = None) -> tuple[str, ...]:
    """The values that can render a frame here if their library is installed: MuJoCo's and gymnasium's."""
    return tuple(v for v in RENDERERS if v in known_values(system))


def set_default() -> None:
    """``MUJOCO_GL=egl`` on Linux unless it is set; elsewhere MuJoCo's own choice."""
    if platform.system() == "Linux":
        os.environ.setdefault("MUJOCO_GL", "egl")


def import_mujoco():
    """mujoco, imported whatever ``MUJOCO_GL`` says (see the module docstring)."""
    set_default()
    if "mujoco" in sys.modules:
        return sys.modules["mujoco"]
    value = os.environ.get("MUJOCO_GL")
    if value is None or value.lower().strip() in known_values():
        try:
            import mujoco
            return mujoco
        except Exception:  # its backend's library fails to load in a way MuJoCo does not catch
            for name in [m for m in sys.modules if m == "mujoco" or m.startswith("mujoco.")]:
                del sys.modules[name]
    os.environ["MUJOCO_GL"] = "disable"
    try:
        import mujoco
    finally:
        if value is None:
            del os.environ["MUJOCO_GL"]
        else:
            os.environ["MUJOCO_GL"] = value
    return mujoco
