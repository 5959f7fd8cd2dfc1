"""EGL: headless GL through Mesa (llvmpipe on a CPU-only machine), with framebuffers: pictures drawn larger and shrunk (antialiased)."""
from __future__ import annotations

import os

#: The PYOPENGL_PLATFORM value that makes PyOpenGL and pyrender use this backend.
PLATFORM = "egl"
#: Shared libraries tried in order; the first that loads is enough.
LIBRARIES = ("libEGL.so.1", "libEGL.so")
#: The Debian/Ubuntu package that provides them.
APT_PACKAGE = "libegl1"
#: EGL renders into framebuffer objects: each picture is drawn at this many times its width and
#: height and shrunk as it is read back (see gpu.TimedRenderer for why not multisampling).
SUPERSAMPLING = 1.5

_live_contexts = 0  # EGL contexts alive in this process, all on one shared display


def create_platform(width: int, height: int):
    """A pyrender EGL platform whose display outlives any one renderer (see SharedDisplayEGL)."""
    from pyrender.platforms.egl import EGLPlatform, get_device_by_index

    class SharedDisplayEGL(EGLPlatform):
        """EGLPlatform that terminates the display only when its last context is gone.

        All contexts on a device share one EGLDisplay, and eglTerminate invalidates every
        context on it: pyrender's own delete_context would break the other renderers alive in
        the process (a test suite, a sheet built while a video plays).
        """

        def init_context(self):
            global _live_contexts
            super().init_context()
            _live_contexts += 1

        def make_uncurrent(self):
            # pyrender's is a no-op; a context current in one thread cannot be made current in
            # another (a renderer kept between jobs that run in different threads).
            from OpenGL.EGL import EGL_NO_CONTEXT, EGL_NO_SURFACE, eglMakeCurrent

            if self._egl_display is not None:
                eglMakeCurrent(self._egl_display, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT)

        def delete_context(self):
            global _live_contexts
            from OpenGL.EGL import eglDestroyContext

            display, context = self._egl_display, self._egl_context
            if display is None:
                return
            self.make_uncurrent()
            if context is not None:
                eglDestroyContext(display, context)
                self._egl_context = None
            _live_contexts -= 1
            if _live_contexts == 0:
                super().delete_context()
            self._egl_display = None

    device = get_device_by_index(int(os.environ.get("EGL_DEVICE_ID", "0")))
    return SharedDisplayEGL(width, height, device=device)
