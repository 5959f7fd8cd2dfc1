"""FDP files (which vertex is which MPEG-4 feature point), read into one form for every format.

A `FdpSpec` is what a file says, before it is checked against a mesh; `attach` checks it and
turns it into the FaceModel's feature points.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ...errors import FaceFormatError
from ...mpeg4.fapu import Fapu
from .meshfile import MeshFile
from ..model import ROLES, FeaturePoint


@dataclass
class FdpEntry:
    """One feature point statement: on a part's vertex, or at a position (model coordinates)."""

    name: str  # "2.1"
    part: str | None = None
    vertex: int | None = None
    position: np.ndarray | None = None
    followers: list[tuple[str, int]] = field(default_factory=list)
    where: str = ""  # how to point a user at it: "line 24" or "feature_points.2.1"
    # Xface influence zone (vertex indices and (fap, weight, type) per FAP), kept for reference:
    # deformation here is DFFD, which needs only the point itself.
    zone: np.ndarray | None = None
    influences: list[tuple[int, float, str]] = field(default_factory=list)


@dataclass
class FdpSpec:
    """The content of an FDP file."""

    path: Path
    entries: list[FdpEntry]
    fapu: Fapu | None = None
    axes: np.ndarray | None = None  # 4x4, model -> face frame
    roles: dict[str, str] = field(default_factory=dict)
    regions: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)  # part -> region -> vertices
    name: str | None = None
    mesh: str | None = None  # the mesh file the FDP was written for, when it says
    # Xface's global placement of the head in its viewer (translation, axis-angle rotation).
    placement: dict[str, np.ndarray] = field(default_factory=dict)


def fapu_from_distances(distances: dict[str, float], *, path, item: str) -> Fapu:
    """Fapu from the neutral distances ES0, IRISD0, ENS0, MNS0, MW0 (units are distance / 1024)."""
    units = {}
    for unit in ("ES", "IRISD", "ENS", "MNS", "MW"):
        key = unit + "0"
        if key not in distances:
            raise FaceFormatError(f"{item}: {key} is missing (expected ES0, IRISD0, ENS0, MNS0, MW0)", path)
        try:
            value = float(distances[key])
        except (TypeError, ValueError):
            raise FaceFormatError(f"{item}: {key} must be a number, found {distances[key]!r}", path) from None
        if not np.isfinite(value) or value <= 0:
            raise FaceFormatError(f"{item}: {key} must be a positive distance, found {value}", path)
        units[unit] = value / 1024.0
    return Fapu(**units)


def _vertex(mesh: MeshFile, spec: FdpSpec, part: str, vertex: int, what: str) -> tuple[str, int]:
    name = mesh.part_name(part)
    if name is None:
        raise FaceFormatError(
            f"{what}: part {part!r} is not in {mesh.path.name} (parts: {', '.join(mesh.parts)})", spec.path
        )
    n = len(mesh.parts[name].vertices)
    if not 0 <= vertex < n:
        raise FaceFormatError(f"{what}: vertex {vertex} is out of range (part {name} has {n} vertices)", spec.path)
    return name, vertex


def check_roles(roles: dict[str, str], mesh: MeshFile, path) -> dict[str, str]:
    """Roles keyed by part name (aliases resolved), each checked against ROLES and the mesh."""
    out = {}
    for part, role in roles.items():
        name = mesh.part_name(part)
        if name is None:
            raise FaceFormatError(f"roles: part {part!r} is not in {mesh.path.name} (parts: {', '.join(mesh.parts)})", path)
        if role not in ROLES:
            raise FaceFormatError(f"roles.{part}: {role!r} is not a role (expected one of {', '.join(ROLES)})", path)
        out[name] = role
    return out


def attach(spec: FdpSpec, mesh: MeshFile, roles: dict[str, str]) -> dict[str, FeaturePoint]:
    """The feature points of `spec` on `mesh` (model coordinates), checked.

    A name stated for several parts (Xface does this for lips on the mouth cavity and teeth,
    eyelids on the eyelashes) has one feature point: the entry on the largest skin part, else
    the first; the other entries become its followers.
    """
    from ...mpeg4 import FEATURE_POINTS

    by_name: dict[str, list[tuple[FdpEntry, str | None, int | None]]] = {}
    for e in spec.entries:
        what = f"feature point {e.name} ({e.where})" if e.where else f"feature point {e.name}"
        if e.name not in FEATURE_POINTS:
            raise FaceFormatError(f"{what}: {e.name!r} is not an MPEG-4 feature point (2.1 ... 11.6)", spec.path)
        part = vertex = None
        if e.part is not None:
            part, vertex = _vertex(mesh, spec, e.part, e.vertex, what)
        for fpart, fvertex in e.followers:
            _vertex(mesh, spec, fpart, fvertex, what + " follower")
        by_name.setdefault(e.name, []).append((e, part, vertex))

    def rank(item):
        _, part, _ = item
        if part is None:
            return (1, 0)
        return (0 if roles.get(part) == "skin" else 1, -len(mesh.parts[part].vertices))

    points = {}
    for fp_id in sorted(by_name, key=lambda k: list(FEATURE_POINTS).index(k)):
        items = sorted(by_name[fp_id], key=rank)  # stable: equal ranks keep file order
        entry, part, vertex = items[0]
        followers = [(mesh.part_name(p), v) for p, v in entry.followers]
        for other, opart, overtex in items[1:]:
            if opart is not None and (opart, overtex) != (part, vertex):
                followers.append((opart, overtex))
            followers.extend((mesh.part_name(p), v) for p, v in other.followers)
        position = mesh.parts[part].vertices[vertex].copy() if part is not None else np.asarray(entry.position, float)
        points[fp_id] = FeaturePoint(fp_id, position, part, vertex, list(dict.fromkeys(followers)))
    return points
