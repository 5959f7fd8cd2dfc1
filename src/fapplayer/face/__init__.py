"""Faces: the model, its loaders, the built-in head (ICT-FaceKit's), the symmetric test head and
personalisation."""
from .load import load_face, read_fdp, read_mesh
from .model import ROLES, FaceModel, FacePart, FeaturePoint, RenderArrays

__all__ = [
    "ROLES", "FaceModel", "FacePart", "FeaturePoint", "RenderArrays", "builtin_head", "default_face", "fit_face",
    "load_face", "read_fdp", "read_mesh", "symmetric_head", "write_face",
]


def default_face() -> FaceModel:
    """The face `play`, `sheet`, `fit` and `demo` use when none is given: the ICT head."""
    from .ict import ict_head
    return ict_head()


def __getattr__(name: str):
    # The built-in head and the fitting pull in geometry generation and the DFFD engine: import
    # them on first use so that loading a face stays light.
    if name == "builtin_head":  # the default head: ICT-FaceKit's (ict.py)
        from .ict import ict_head
        return ict_head
    if name == "symmetric_head":
        from .symmetric import symmetric_head
        return symmetric_head
    if name == "fit_face":  # personalisation lives in fapplayer.fit; kept here for existing callers
        from ..fit import fit_face
        return fit_face
    if name == "write_face":
        from .export import write_face
        return write_face
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
