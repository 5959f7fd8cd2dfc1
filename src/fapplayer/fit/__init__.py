"""Personalisation (DESIGN §1.3): a face reshaped to a person's feature points, measured in 3D or
on a front and a side photo, and textured from the photos."""
from .align import similarity
from .fit import SHAPE_BOUND, Fit, fit_face, fit_person, shape_change
from .targets import read_targets
from .identity import IdentityFit, fit_identity, ict_identity_modes_100

__all__ = ["SHAPE_BOUND", "Fit", "IdentityFit", "fit_face", "fit_identity", "fit_person", "ict_identity_modes_100",
           "read_targets", "shape_change", "similarity"]
