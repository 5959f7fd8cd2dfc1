"""ICT-FaceKit's identity modes: its PCA of head shapes, per part of the ICT head."""
from __future__ import annotations

from functools import cache
from importlib import resources

import numpy as np

from .mesh import part_numbers


@cache
def _identity_modes() -> dict[str, np.ndarray]:
    with resources.files(__package__).joinpath("data/ict_identity_modes_30.npz").open("rb") as fh, np.load(fh) as d:
        modes = d["modes"].astype(np.float32)
    out = {name: np.ascontiguousarray(modes[:, numbers]) for name, numbers in part_numbers().items()}
    for a in out.values():
        a.flags.writeable = False
    return out


def ict_identity_modes() -> dict[str, np.ndarray]:
    """ICT's first 30 identity modes per part of the ICT head: part -> (30, n, 3) cm (read-only).

    A plausible person is neutral + sum_k w_k modes[k] with w_k ~ N(0, 1) (ICT's PCA, in
    decreasing variance; shipped as `data/ict_identity_modes_30.npz`, float16, 5 um rounding).
    """
    return _identity_modes()


