"""Golden images (160x120) of the built-in (ICT) head and the Song head, compared with a tolerance.

The tolerance (fapplayer.output.compare.Tolerance defaults) lets through what another Mesa
version or rasteriser changes (edge pixels: checked here by rendering the neutral head with
OSMesa, which draws without antialiasing, against the EGL golden) but not a pose that did not change (the
goldens of different poses must fail against each other) nor a broken face.
Rewrite them after a deliberate change of the look: `make golden`.
"""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import shared_path
from imagecheck import assert_images_close, updating_goldens

from fapplayer.output.compare import Tolerance, compare_images, load_rgb

GOLDEN = Path(__file__).parent / "golden"
SIZE = (160, 120)
# Measured: the Song head without antialiasing (OSMesa) against its EGL golden scores PSNR 28.2 dB,
# SSIM 0.978, worst patch 0.86; its open jaw against neutral PSNR 28.4, SSIM 0.957, worst patch
# -0.24. Mean scores cannot tell those apart; the worst patch can.
TOLERANCE = Tolerance(psnr=24.0, ssim=0.95, patch_ssim=0.5)


def values(**faps: float) -> np.ndarray:
    """A (68,) FAP value vector from FAP numbers given as f3=512, f49=..."""
    v = np.zeros(68)
    for key, value in faps.items():
        v[int(key[1:]) - 1] = value
    return v


#: name -> (FAP values, high-level fields)
BUILTIN_POSES = {
    "ict_neutral": (values(), None),
    "ict_open_jaw": (values(f3=600), None),
    "ict_joy": (values(), {"expression_select1": 1, "expression_intensity1": 63}),
    "ict_head_turned": (values(f49=35000), None),  # head yaw 0.35 rad
}
SONG_POSES = {
    "song_neutral": (values(), None),
    "song_open_jaw": (values(f3=600), None),
}


def render_poses(face, poses: dict) -> dict[str, np.ndarray]:
    from fapplayer.animate import Animator
    from fapplayer.render import Renderer

    animator = Animator(face)
    with Renderer(face, SIZE) as renderer:
        return {name: renderer.render(animator.pose(v, high).parts) for name, (v, high) in poses.items()}


@pytest.fixture(scope="module")
def builtin_images():
    from fapplayer.heads import default_face

    return render_poses(default_face(), BUILTIN_POSES)


@pytest.fixture(scope="module")
def song_images():
    from fapplayer.face.io import load_face

    song = shared_path("faces", "song")
    return render_poses(load_face(song / "song.WRL", song / "song.fdp"), SONG_POSES)


@pytest.mark.parametrize("name", list(BUILTIN_POSES))
def test_builtin_head_golden(builtin_images, name):
    assert_images_close(builtin_images[name], GOLDEN / f"{name}.png", TOLERANCE)


@pytest.mark.parametrize("name", list(SONG_POSES))
def test_song_head_golden(song_images, name):
    assert_images_close(song_images[name], GOLDEN / f"{name}.png", TOLERANCE)


@pytest.mark.parametrize("faces", [BUILTIN_POSES, SONG_POSES], ids=["builtin", "song"])
def test_tolerance_catches_a_pose_that_did_not_change(faces):
    # Each pose's golden, taken as the render of another pose, must fail: a frame that did not
    # change (a deformation not uploaded, a FAP not applied) cannot pass for the right one.
    names = list(faces)
    paths = [GOLDEN / f"{n}.png" for n in names]
    if updating_goldens() or not all(p.exists() for p in paths):
        pytest.skip("goldens are being (re)written")
    neutral = load_rgb(paths[0])
    for name, path in zip(names[1:], paths[1:]):
        result = compare_images(neutral, load_rgb(path))
        assert not result.passes(TOLERANCE), f"{name} is indistinguishable from neutral: {result.summary()}"


FACE_CODE = {
    "ict_neutral": "from fapplayer.heads import default_face as make\nargs = ()",
    "song_neutral": "from fapplayer.face.io import load_face as make\nargs = ({!r}, {!r})",
}


@pytest.mark.parametrize("name", list(FACE_CODE))
def test_neutral_golden_survives_another_rasteriser(tmp_path, name):
    # OSMesa: another Mesa driver path, and no antialiasing, so every edge differs: more than a Mesa
    # version changes. A neutral head needs no animation (Renderer.render() draws the rest pose).
    golden = GOLDEN / f"{name}.png"
    if updating_goldens() or not golden.exists():
        pytest.skip("goldens are being (re)written")
    setup = FACE_CODE[name]
    if name.startswith("song"):
        song = shared_path("faces", "song")
        setup = setup.format(str(song / "song.WRL"), str(song / "song.fdp"))
    out = tmp_path / "osmesa.png"
    code = setup + f"""
from fapplayer.images import save_png
from fapplayer.render import Renderer
with Renderer(make(*args), {SIZE!r}, backend="osmesa") as r:
    save_png(r.render(), {str(out)!r})
"""
    env = {k: v for k, v in os.environ.items() if k != "PYOPENGL_PLATFORM"}
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=300)
    assert proc.returncode == 0, proc.stderr
    result = compare_images(load_rgb(out), load_rgb(golden))
    assert result.passes(TOLERANCE), result.summary()


def test_tolerance_catches_a_broken_face():
    # Two ways a face breaks: textures upside down (the VRML/PIL trap), a few vertices flung out.
    from PIL import Image

    from fapplayer.face.io import load_face
    from fapplayer.render import Renderer

    golden = GOLDEN / "song_neutral.png"
    if updating_goldens() or not golden.exists():
        pytest.skip("goldens are being (re)written")
    song = shared_path("faces", "song")
    face = load_face(song / "song.WRL", song / "song.fdp")
    expected = load_rgb(golden)
    with Renderer(face, SIZE) as r:
        skin = face.parts["song_head"].vertices
        spiky = skin.copy()
        front = np.flatnonzero(skin[:, 2] > np.quantile(skin[:, 2], 0.7))  # on the face, in view
        picks = np.random.default_rng(0).choice(front, 12, replace=False)
        spiky[picks] += np.array([0.15, 0.15, 0.1]) * np.ptp(skin[:, 1])
        broken = r.render({"song_head": spiky})
    assert not compare_images(broken, expected).passes(TOLERANCE)
    for part in face.parts.values():
        if part.texture is not None:
            part.texture = part.texture.transpose(Image.Transpose.FLIP_TOP_BOTTOM)
    with Renderer(face, SIZE) as r:
        flipped = r.render()
    assert not compare_images(flipped, expected).passes(TOLERANCE)
