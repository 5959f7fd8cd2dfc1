"""Personalisation (DESIGN §1.3): a face reshaped to a person's feature points, measured in 3D or
on a front and a side photo, and textured from the photos."""
from .fit import fit_face, fit_identity, read_targets, similarity

__all__ = ["fit_face", "fit_identity", "read_targets", "similarity"]
