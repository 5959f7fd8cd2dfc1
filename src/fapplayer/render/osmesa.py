"""OSMesa: Mesa's software renderer into a client buffer; no framebuffer objects, so no antialiasing."""
from __future__ import annotations

#: The PYOPENGL_PLATFORM value that makes PyOpenGL and pyrender use this backend.
PLATFORM = "osmesa"
#: Shared libraries tried in order; the first that loads is enough.
LIBRARIES = ("libOSMesa.so.8", "libOSMesa.so.6", "libOSMesa.so")
#: The Debian/Ubuntu package that provides them.
APT_PACKAGE = "libosmesa6"
#: pyrender draws into the OSMesa buffer directly, at the picture's own size.
SUPERSAMPLING = 1


def create_platform(width: int, height: int):
    """A pyrender OSMesa platform (each context owns its buffer: nothing shared to guard)."""
    from pyrender.platforms.osmesa import OSMesaPlatform

    return OSMesaPlatform(width, height)
