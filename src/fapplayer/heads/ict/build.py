"""The ICT head built: its parts cut from the packaged mesh, rigged (rig.py) and painted (look.py), cached on disk."""
from __future__ import annotations

import copy
from functools import cache as cache_in_process

import numpy as np

from ... import cache
from ...face.model import FaceModel, FacePart
from .look import paint_parts
from .mesh import N_VERTICES, ict_mesh, part_numbers, part_specs
from .rig import attach_rig


def _build() -> FaceModel:
    mesh = ict_mesh()
    numbers = part_numbers()
    parts = {}
    for spec in part_specs():
        index = numbers[spec.name]
        local = np.full(N_VERTICES, -1, np.int64)
        local[index] = np.arange(len(index))
        faces = local[mesh.triangles[spec.triangles]]
        if spec.inward:
            faces = faces[:, ::-1]
        parts[spec.name] = FacePart(spec.name, spec.role, mesh.vertices[index], faces, color=spec.color)
    face = FaceModel("ICT-FaceKit head", parts, {}, fapu=None)
    attach_rig(face, mesh, numbers)
    paint_parts(face, mesh, numbers, {s.name: s.triangles for s in part_specs()})
    return face


def _cache_path():
    """Where the built head is cached: named by a hash of the packaged mesh and of the source of
    every module that builds it (this one and all it imports, cache.code_hash)."""
    from importlib import resources

    mesh = resources.files(__package__).joinpath("data/ict_head.npz").read_bytes()
    key = cache.hash_parts("fapplayer-ict-head-v2", mesh, cache.code_hash(__name__))
    return cache.cache_dir() / f"ict_head_{key[:24]}.pickle"


@cache_in_process
def _cached() -> FaceModel:
    """The built head, from the on-disk cache when it holds this version (painting the skin
    and placing the points take seconds; reading them back, a few tens of milliseconds)."""
    import pickle

    path = _cache_path()
    try:
        with open(path, "rb") as fh:
            face = pickle.load(fh)
        if isinstance(face, FaceModel):
            return face
    except (OSError, EOFError, pickle.UnpicklingError, AttributeError, ValueError, ImportError):
        pass
    face = _build()

    def write(tmp):
        with open(tmp, "wb") as fh:
            pickle.dump(face, fh, protocol=pickle.HIGHEST_PROTOCOL)

    cache.store(path, write, "built ICT head")
    return face


def forget_built_head() -> None:
    """Forget the head built in this process: the next `ict_head` reads it from the disk cache (benchmarks time that)."""
    _cached.cache_clear()


def ict_head() -> FaceModel:
    """The ICT head with all 84 feature points, regions, FAPU and its look (an independent copy)."""
    return copy.deepcopy(_cached())
