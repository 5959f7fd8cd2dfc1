"""Offscreen rendering of a face with pyrender.

- backend.py + egl.py / osmesa.py (the shape of pyrender's platforms/): `select_backend()` sets
  PYOPENGL_PLATFORM before anything imports pyrender, and names the apt package of a missing
  library. Importing this package does not import pyrender or OpenGL.
- renderer.py: `Renderer`, one GL context and one scene for a whole stream; camera framed on
  the head from its feature points (camera.py); a frame of pure background is an error.
- shading.py: the CPU half of a frame, without GL (so it can run in another thread:
  `Renderer.prepare`): per part, normals, lighting and the interleaved vertex buffer.
- gpu.py: each FacePart as a pyrender primitive whose interleaved vertex buffer is re-sent with
  glBufferSubData when (and only when) the part moved; textures and index buffers stay resident.
  A frame where nothing moved is not drawn again.
- lighting.py + kernels.py: soft three-point lighting computed per vertex (numba), drawn with
  pyrender's FLAT pass, which costs a fifth of its PBR shader on Mesa's software rasteriser.
"""
from .backend import BACKENDS, select_backend
from .renderer import Renderer

__all__ = ["BACKENDS", "Renderer", "select_backend"]
