"""The real test: the Song head (VRML, Xface .fdp) loads with all its parts, textures and points."""
from __future__ import annotations

import numpy as np
import pytest
from conftest import shared_path

from fapplayer.face.io import load_face

MANIFEST = {  # part: (vertices, triangles), from ../shared/faces/song/MANIFEST.md
    "song_head": (2916, 5708), "song_eyeblow_upper": (110, 160), "song_eyeblow_lower": (90, 128),
    "song_throat": (71, 120), "song_eyeball_right": (145, 264), "song_eyeball_left": (145, 264),
    "song_hair3": (2707, 5040), "song_tongue": (117, 216), "song_teeth_upper": (39, 48),
    "song_teeth_lower": (39, 48),
}


@pytest.fixture(scope="module")
def song():
    return load_face(shared_path("faces", "song", "song.WRL"), shared_path("faces", "song", "song.fdp"))


def test_parts_and_counts(song):
    assert {k: (len(p.vertices), len(p.faces)) for k, p in song.parts.items()} == MANIFEST


def test_every_part_is_textured_with_per_corner_uvs(song):
    for name, part in song.parts.items():
        assert part.texture is not None, name
        assert part.uv_faces is not None and part.uv_faces.shape == part.faces.shape
    assert song.parts["song_head"].texture.size == (512, 512)
    assert song.parts["song_hair3"].texture.mode == "RGBA"


def test_roles(song):
    roles = {k: p.role for k, p in song.parts.items()}
    assert roles["song_head"] == "skin" and roles["song_throat"] == "skin"
    assert roles["song_eyeball_left"] == "left_eye" and roles["song_eyeball_right"] == "right_eye"
    assert roles["song_teeth_upper"] == "upper_teeth" and roles["song_teeth_lower"] == "lower_teeth"
    assert roles["song_tongue"] == "tongue"
    assert "mouth_cavity" in song.parts["song_throat"].regions


def test_feature_points(song):
    assert len(song.feature_points) == 45
    fp = song.feature_points
    # the skin entry is the point, the other parts' entries follow it
    assert (fp["2.3"].part, fp["2.3"].vertex) == ("song_head", 513)
    assert set(fp["2.3"].followers) == {("song_throat", 70), ("song_teeth_lower", 33)}
    assert (fp["3.1"].part, fp["3.1"].followers) == ("song_head", [("song_eyeblow_upper", 23)])
    assert (fp["3.5"].part, fp["3.5"].vertex) == ("song_eyeball_left", 0)
    np.testing.assert_allclose(fp["3.5"].position[0], 16.4, atol=0.05)  # MANIFEST: left pupil at x = +16.4
    np.testing.assert_array_equal(fp["2.2"].position, song.parts["song_head"].vertices[18])
    # the face frame: left points at x > 0, y up, looking along +z
    assert fp["3.5"].position[0] > 0 > fp["3.6"].position[0]
    assert fp["4.3"].position[1] > fp["3.5"].position[1] > fp["9.3"].position[1] > fp["8.1"].position[1] > fp["2.1"].position[1]
    assert fp["9.3"].position[2] > fp["10.1"].position[2]


def test_fapu_from_file_compared_with_measurement(song):
    assert song.fapu_source == "file"
    np.testing.assert_allclose(song.fapu.ES * 1024, 35.3143)
    np.testing.assert_allclose(song.fapu.MW * 1024, 24.9496)
    # Measured: IRISD 5.652 (0.2 % off), MW 25.48 (2 %), ES between the pupils 32.72 (7 %):
    # only ES is beyond the 5 % tolerance. ENS and MNS need 9.15, which Song does not define.
    fapu_warnings = [w for w in song.warnings if "FAPU" in w]
    assert len(fapu_warnings) == 1 and "FAPU ES" in fapu_warnings[0] and "7%" in fapu_warnings[0]


def test_animatable_faps_cover_the_points_it_defines(song):
    from fapplayer.animate import Animator

    faps = set(Animator(song).animatable_faps)
    assert {3, 4, 19, 23, 24, 31, 47, 48, 51, 65} <= faps


def _texel(part, vertex):
    image = np.asarray(part.texture.convert("RGB"), float)
    rows, cols = np.nonzero(part.faces == vertex)
    u, v = part.uv[part.uv_faces[rows, cols]].mean(axis=0)
    h, w = image.shape[:2]
    return image[int((1 - v) * h), int(u * w)]  # uv origin at the image's bottom-left


def test_texture_is_the_right_way_up(song):
    """Lips are red and eyebrows dark where the feature points say (upside down, 8.1 lands on skin)."""
    head, fp = song.parts["song_head"], song.feature_points
    for lip in ("8.1", "8.5", "8.6"):
        r, g, b = _texel(head, fp[lip].vertex)
        assert r - g > 70, (lip, r, g, b)
    skin = _texel(head, fp["9.3"].vertex)
    assert skin[0] - skin[1] < 60 and skin.sum() > 550
    for brow in ("4.3", "4.4"):
        assert _texel(head, fp[brow].vertex).sum() < skin.sum() - 150, brow
