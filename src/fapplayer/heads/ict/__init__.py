"""The ICT-FaceKit head (MIT, USC Institute for Creative Technologies): mesh, rig, look, identity modes.

- mesh.py: the packaged mesh, its parts and ICT's vertex numbering (`ict_number`, `ict_part_vertex`).
- rig.py: its 84 feature points, regions and FAPU; look.py: its textures; build.py: the built,
  cached FaceModel (`ict_head`); identity.py: ICT's identity modes per part.
"""
from .build import ict_head
from .identity import ict_identity_modes
from .mesh import ICT_PIECES, N_VERTICES, ict_mesh, ict_number, ict_part_vertex, ict_vertices

__all__ = ["ICT_PIECES", "N_VERTICES", "ict_head", "ict_identity_modes", "ict_mesh", "ict_number", "ict_part_vertex",
           "ict_vertices"]
