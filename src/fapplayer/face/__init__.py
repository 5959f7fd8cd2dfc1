"""The face model: named parts with roles, MPEG-4 feature points and FAPU, in the standard's frame.

The formats are in `face.io` (`load_face`), the built-in heads in `fapplayer.heads`
(`default_face`), personalisation in `fapplayer.fit`.
"""
from .model import ROLES, FaceModel, FacePart, FeaturePoint, RenderArrays

__all__ = ["ROLES", "FaceModel", "FacePart", "FeaturePoint", "RenderArrays"]

#: Names that lived here before 0.2.0 -> where they are now. Kept for scripts written against
#: 0.1 (ICT's fidelity tool among them); removed in 0.3.0.
MOVED = {"builtin_head": ("fapplayer.heads", "default_face"), "default_face": ("fapplayer.heads", "default_face"),
         "symmetric_head": ("fapplayer.heads.symmetric", "symmetric_head"),
         "load_face": ("fapplayer.face.io", "load_face"), "read_fdp": ("fapplayer.face.io", "read_fdp"),
         "read_mesh": ("fapplayer.face.io", "read_mesh"), "write_face": ("fapplayer.face.io", "write_face"),
         "fit_face": ("fapplayer.fit", "fit_face")}


def __getattr__(name: str):
    if name in MOVED:
        from importlib import import_module

        module, attribute = MOVED[name]
        return getattr(import_module(module), attribute)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
