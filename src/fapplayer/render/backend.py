"""Choosing the offscreen GL backend before PyOpenGL is imported.

PyOpenGL binds its platform (EGL, OSMesa, GLX) once, when `OpenGL` is first imported, from the
environment variable PYOPENGL_PLATFORM; pyrender reads the same variable. So the choice has to
be made, and its library checked, before anything imports pyrender, and it cannot change later
in the same process.
"""
from __future__ import annotations

import ctypes
import os
import sys
from types import ModuleType

from ..errors import BackendError
from ..options import BACKEND_NAMES, backend_name
from . import egl, osmesa

#: Backend modules by name (options.BACKEND_NAMES), in the shape of pyrender's platforms/.
BACKENDS: dict[str, ModuleType] = {"egl": egl, "osmesa": osmesa}
assert tuple(BACKENDS) == BACKEND_NAMES


def backend_module(name: str | None = None) -> ModuleType:
    """The module (egl, osmesa) describing a backend."""
    return BACKENDS[backend_name(name)]


def _load_library(module: ModuleType) -> None:
    """Load the backend's shared library or say which apt package provides it."""
    for lib in module.LIBRARIES:
        try:
            ctypes.CDLL(lib)
            return
        except OSError:
            continue
    raise BackendError(
        f"the {module.PLATFORM} backend needs {module.LIBRARIES[0]}, which is not installed "
        f"(install it with: sudo apt-get install {module.APT_PACKAGE})"
    )


def _platform_in_use() -> str | None:
    """The platform PyOpenGL was already imported with, or None if it was not imported."""
    if "OpenGL" not in sys.modules and "pyrender" not in sys.modules:
        return None
    return os.environ.get("PYOPENGL_PLATFORM", "")


def ensure_backend() -> str:
    """The platform a backend was already chosen with in this process, else the default chosen now.

    For modules that import pyrender themselves (gpu.py): they must not start OpenGL on a
    platform nobody chose, nor choose another one than the renderer did.
    """
    chosen = os.environ.get("PYOPENGL_PLATFORM")
    if chosen in {m.PLATFORM for m in BACKENDS.values()}:
        return chosen
    return select_backend()


def select_backend(name: str | None = None) -> str:
    """Set PYOPENGL_PLATFORM for backend `name` (None: env or "egl"); returns the name chosen."""
    module = backend_module(name)
    in_use = _platform_in_use()
    if in_use is not None:
        if in_use != module.PLATFORM:
            raise BackendError(
                f"cannot use the {module.PLATFORM} backend: OpenGL was already started with "
                f"{in_use or 'its default platform (imported before a backend was chosen)'} in this "
                f"process (EGL and OSMesa cannot be mixed)"
            )
        return module.PLATFORM
    _load_library(module)
    os.environ["PYOPENGL_PLATFORM"] = module.PLATFORM
    return module.PLATFORM
