"""One tiny render of the built-in head: it draws, faces the camera, and is left-right symmetric."""
from __future__ import annotations

import numpy as np
import pytest

from fapplayer.errors import BackendError


def test_front_render_is_a_symmetric_face():
    from fapplayer.heads.symmetric.head import symmetric_head
    from fapplayer.render import Renderer

    background = (0, 0, 0)
    try:
        with Renderer(symmetric_head(), size=(160, 120), view="front", background=background) as r:
            image = r.render().astype(float)
    except BackendError as exc:
        pytest.skip(f"no rendering backend: {exc}")
    drawn = image.sum(axis=2) > 0
    assert 0.15 < drawn.mean() < 0.8
    # Mirror symmetry of the model shows as a symmetric picture (the lights are not symmetric,
    # so compare the silhouette exactly and the colours loosely).
    assert np.mean(drawn != drawn[:, ::-1]) < 0.01
    assert np.mean(np.abs(image - image[:, ::-1])) < 4.5  # measured 3.7; skin shifted 6 mm: 5.2
    # Skin tone dominates the face: red above green above blue.
    r, g, b = (image[..., k][drawn].mean() for k in range(3))
    assert r > g > b
