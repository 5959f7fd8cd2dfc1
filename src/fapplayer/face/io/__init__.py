"""Face file formats, one module each behind one entry point (`load_face`), as suffix tables.

- load.py: `load_face(mesh, fdp)`, `read_mesh`, `read_fdp`; the suffix -> reader table.
- vrml.py (VRML97, plain or gzipped), obj.py (+ MTL), trimeshio.py (PLY, OFF, STL, glTF/GLB
  through trimesh), meshfile.py (what every mesh reader returns, textures).
- fdp.py (feature points attached to a mesh), xfdp.py (Xface .fdp), fdpjson.py (JSON FDP:
  docs/fdp-json.md).
- export.py: `write_face`, the suffix -> writer table (OBJ + MTL + PNG, glTF/GLB).
"""
from .export import write_face
from .load import load_face, read_fdp, read_mesh

__all__ = ["load_face", "read_fdp", "read_mesh", "write_face"]
