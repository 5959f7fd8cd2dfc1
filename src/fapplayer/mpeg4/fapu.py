"""FAPU: the face animation parameter units, distances on the neutral face divided by 1024."""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # numpy.typing costs `fapplayer info` a millisecond of start-up
    from numpy.typing import ArrayLike

from ..errors import FaceFormatError, MissingFeaturePointsError

#: Angle unit of rotation FAPs, in radians.
AU = 1e-5


@dataclass(frozen=True)
class Fapu:
    """The five distance units of one face (model units per FAPU), plus the angle unit AU."""

    ES: float
    IRISD: float
    ENS: float
    MNS: float
    MW: float
    AU: float = AU

    def unit(self, name: str) -> float:
        """Size of one unit named as in the FAP table ("MNS", "AU", ...)."""
        try:
            return float(getattr(self, name))
        except AttributeError:
            raise KeyError(f"unknown FAPU {name!r}") from None

    def as_dict(self) -> dict[str, float]:
        """The six units by name."""
        return {k: self.unit(k) for k in ("ES", "IRISD", "ENS", "MNS", "MW", "AU")}


@dataclass(frozen=True)
class FapuDefinition:
    """How one FAPU is measured: `first.axis - second.axis` on the neutral face, divided by 1024."""

    name: str  # "ES"
    neutral_distance: str  # "ES0"
    first: str  # feature point id
    second: str
    axis: int  # 0 = x, 1 = y
    description: str

    @property
    def points(self) -> tuple[str, str]:
        """The two feature points whose coordinate difference is the neutral distance."""
        return (self.first, self.second)


# The standard's definitions (ISO/IEC 14496-2, table C-2). Some players measure other points
# (vAcademia: ES0 between the eyelids 3.1-3.2, ENS0 from the eye corner 3.11; Elckerlyc: MNS0 to
# the outer lip 8.1); we keep the standard's. IRISD0 is measured on the left eye, as written;
# on a symmetric face 3.2.y - 3.4.y is the same.
FAPU_DEFINITIONS: dict[str, FapuDefinition] = {
    d.name: d
    for d in (
        FapuDefinition("IRISD", "IRISD0", "3.1", "3.3", 1,
                       "iris diameter: upper to lower eyelid (eyelids tangent to the iris)"),
        FapuDefinition("ES", "ES0", "3.5", "3.6", 0, "eye separation: distance between the pupils"),
        FapuDefinition("ENS", "ENS0", "3.5", "9.15", 1, "eye - nose separation: eye level to nose bottom"),
        FapuDefinition("MNS", "MNS0", "9.15", "2.2", 1, "mouth - nose separation: nose bottom to upper inner lip"),
        FapuDefinition("MW", "MW0", "8.3", "8.4", 0, "mouth width: between the outer lip corners"),
    )
}


def _coordinates(value) -> np.ndarray | None:
    xyz = None if value is None else np.asarray(value, dtype=float).reshape(-1)
    return xyz if xyz is not None and xyz.shape == (3,) and np.isfinite(xyz).all() else None


def neutral_distance(d: FapuDefinition, points: Mapping[str, ArrayLike]) -> float | None:
    """`d`'s neutral distance on `points` (first.axis - second.axis), None when a point is missing."""
    first, second = _coordinates(points.get(d.first)), _coordinates(points.get(d.second))
    if first is None or second is None:
        return None
    return float(first[d.axis] - second[d.axis])


def measure_units(points: Mapping[str, ArrayLike]) -> dict[str, float]:
    """The FAPU (model units per FAPU) that `points` can measure, by name; the rest are absent."""
    out = {}
    for name, d in FAPU_DEFINITIONS.items():
        distance = neutral_distance(d, points)
        if distance is not None and distance > 0:
            out[name] = distance / 1024.0
    return out


def measure_fapu(points: Mapping[str, ArrayLike]) -> Fapu:
    """The five FAPU of a neutral face from its feature points (face frame: x left, y up, z forward)."""
    needed = sorted({p for d in FAPU_DEFINITIONS.values() for p in d.points},
                    key=lambda p: tuple(int(n) for n in p.split(".")))
    missing = [p for p in needed if _coordinates(points.get(p)) is None]
    if missing:
        units = [d.name for d in FAPU_DEFINITIONS.values() if set(d.points) & set(missing)]
        raise MissingFeaturePointsError(
            f"cannot measure FAPU {', '.join(units)}: missing feature point(s) {', '.join(missing)}")
    units = {}
    for d in FAPU_DEFINITIONS.values():
        distance = neutral_distance(d, points)
        if not distance > 0:
            axis = "xy"[d.axis]
            raise FaceFormatError(
                f"FAPU {d.name}: {d.neutral_distance} = {d.first}.{axis} - {d.second}.{axis} should be "
                f"positive ({d.description}), found {distance:g}; is the face in the MPEG-4 frame "
                "(x to the face's left, y up)?")
        units[d.name] = distance / 1024.0
    return Fapu(**units)
