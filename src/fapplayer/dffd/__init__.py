"""Dirichlet free-form deformation: exact 3D Sibson coordinates, weighted and two-level."""
from .deformer import BlendBand, ControlGroup, Deformer
from .lattice import bounding_lattice
from .sibson import (DffdError, DuplicateControlsWarning, OutsideHullError, Triangulation,
                     sibson_coordinates, triangulate)
from .weights import weighted_coordinates

__all__ = ["BlendBand", "ControlGroup", "Deformer", "DffdError", "DuplicateControlsWarning",
           "OutsideHullError", "Triangulation", "bounding_lattice",
           "sibson_coordinates", "triangulate", "weighted_coordinates"]
