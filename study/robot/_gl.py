"""Choose MuJoCo's OpenGL backend before MuJoCo is imported: OSMesa by default, EGL as the fallback.

MuJoCo reads ``MUJOCO_GL`` once, when it is first imported, so :mod:`study.robot` imports
this module before anything imports ``mujoco``. A backend the user set is respected.
"""

from __future__ import annotations

import ctypes.util
import logging
import os
import sys

log = logging.getLogger("study")


def choose_backend() -> str:
    """Set ``MUJOCO_GL`` (unless set, or MuJoCo already imported) and return the backend asked for.

    OSMesa (software rendering) is the default because it needs no GPU and renders the same
    pixels everywhere; EGL is used when libOSMesa is missing but libEGL is present.
    """
    if "mujoco" in sys.modules or os.environ.get("MUJOCO_GL"):
        return os.environ.get("MUJOCO_GL", "") or "glfw"
    platform = os.environ.get("PYOPENGL_PLATFORM", "").lower()
    if platform in ("osmesa", "egl"):
        backend = platform
    elif ctypes.util.find_library("OSMesa"):
        backend = "osmesa"
    elif ctypes.util.find_library("EGL"):
        backend = "egl"
    else:
        backend = "osmesa"  # fails with MuJoCo's own message naming the missing library
    os.environ["MUJOCO_GL"] = backend
    return backend


def backend_in_use() -> str:
    """The OpenGL backend MuJoCo actually loaded (``osmesa``, ``egl``, ``glfw``) or ``none``."""
    import mujoco

    context = getattr(mujoco, "GLContext", None)
    if context is None:
        return "none"
    if context.__name__.startswith("_Missing"):
        return "none"
    return context.__module__.rsplit(".", 1)[-1]


choose_backend()
