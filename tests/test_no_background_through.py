"""Nothing behind the head shows through it (issue 24): in profile and three-quarter views of
neutral, blink, an open jaw, the visemes and the six expressions, on a pure green background, no
background pixel is enclosed by the head.

A background pixel is enclosed when its patch of background touches no edge of the picture. Gaps
between strands (lashes, blended hair) that stand out past the head's outline enclose background
too, yet show nothing through the head: a pixel counts when it lies within the head drawn without
its strands (covered by it there, or enclosed by it: an eye opening, an open mouth seen into),
not on that head's outline (its one-pixel rim, where the antialiased edge decides); and patches
of one or two pixels are left out: where two outlines of the head meet (Song's chin over its
neck, its hair over its jaw) antialiasing pinches such a pocket off the background. Before 6a32079 the ICT head showed 53 such pixels through the eye in profile at rest
(480x480), and the Song head up to 97 into its open mouth at three-quarter.
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from conftest import named_face

from fapplayer.animate import Animator
from fapplayer.mpeg4 import EXPRESSIONS, FULL, VISEMES

GREEN = (0.0, 1.0, 0.0)
SIZE = (480, 480)
POCKET = 3  # pixels: a patch this large or larger is background through the head


def cells() -> list[tuple[str, np.ndarray, dict | None]]:
    out = [("neutral", np.zeros(68), None)]
    blink, jaw = np.zeros(68), np.zeros(68)
    blink[[18, 19]] = 1024.0
    jaw[2] = 1000.0
    out += [("blink", blink, None), ("jaw open", jaw, None)]
    out += [(e.name, np.zeros(68), {"expression_select1": e.number, "expression_intensity1": FULL}) for e in EXPRESSIONS[1:]]
    out += [(f"viseme {v.name}", np.zeros(68), {"viseme_select1": v.number, "viseme_select2": v.number,
                                                 "viseme_blend": FULL}) for v in VISEMES[1:]]
    return out


def background(image: np.ndarray, tolerance: int = 12) -> np.ndarray:
    """Pixels within `tolerance` of green per channel."""
    return np.all(np.abs(np.asarray(image).astype(int) - np.array(GREEN) * 255) <= tolerance, axis=2)


def enclosed(image: np.ndarray) -> np.ndarray:
    """Background pixels whose patch touches no edge of the picture."""
    from scipy import ndimage

    label, n = ndimage.label(background(image))
    edge = np.unique(np.concatenate([label[0], label[-1], label[:, 0], label[:, -1]]))
    return np.isin(label, np.setdiff1d(np.arange(1, n + 1), edge))


def without_strands(face):
    """The face with its lashes and blended (textured with transparency) parts left undrawn."""
    from fapplayer.render.gpu import has_transparency

    parts = {n: replace(p, role="hidden") if p.role == "lash" or (p.texture is not None and has_transparency(p.texture))
             else p for n, p in face.parts.items()}
    return replace(face, parts=parts)


@pytest.mark.parametrize("name", ["ict", "song"])
def test_no_background_pixel_is_enclosed_by_the_head(name):
    from scipy import ndimage

    from fapplayer.render import Renderer

    face = named_face(name)
    bare = without_strands(face)
    animator = Animator(face)
    poses = [(label, {n: p.copy() for n, p in animator.pose(v, high).parts.items()}) for label, v, high in cells()]
    found = {}
    for view in ("profile", "three-quarter"):
        with Renderer(face, SIZE, view=view, background=GREEN) as full, \
                Renderer(bare, SIZE, view=view, background=GREEN) as plain:
            for label, parts in poses:
                head = plain.render(parts)
                within = ndimage.binary_erosion(~background(head) | enclosed(head))
                holes = enclosed(full.render(parts)) & within
                label_of, _ = ndimage.label(holes)
                sizes = np.bincount(label_of.ravel())[1:]
                if (sizes >= POCKET).any():
                    found[(view, label)] = int(sizes[sizes >= POCKET].sum())
    assert not found, f"background through the head ({face.name}): {found}"
