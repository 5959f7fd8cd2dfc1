"""Personalisation from two photos: landmarks -> 3D targets, and the photo texture."""
from __future__ import annotations

import numpy as np
import pytest
from PIL import Image
from test_fit import synthetic_head

from fapplayer.errors import MissingFeaturePointsError
from fapplayer.fit import fit_face, similarity
from fapplayer.fit.photos import mirror_partners, photo_targets, photo_texture


@pytest.fixture(scope="module")
def head():
    return synthetic_head()


def person(p):
    """Someone else's (still symmetric) face in the head's frame."""
    x, y, z = p
    return np.array([x * (1 + 0.002 * y), y * 1.1, z * (1 + 2e-5 * x * x)])


def front_px(p):
    return np.array([320 + 2.0 * p[0], 240 - 2.0 * p[1]])


def side_px(p):  # a different camera distance, and the person looking towards the left of the photo
    return np.array([300 - 1.6 * p[2], 100 - 1.6 * p[1]])


HIDDEN = ("3.5", "3.1", "3.3", "8.3", "10.1", "4.3")  # on the far side of the head from the side camera


def landmarks(head, hide=True):
    real = {k: person(fp.position) for k, fp in head.feature_points.items()}
    front = {k: front_px(p) for k, p in real.items() if k != "9.15"}
    side = {k: side_px(p) for k, p in real.items() if not (hide and k in HIDDEN)}
    return real, front, side


def test_partners_are_left_right_pairs(head):
    partners = mirror_partners(head)
    assert partners["3.5"] == "3.6" and partners["10.2"] == "10.1" and partners["8.3"] == "8.4"
    assert "2.1" not in partners and "9.3" not in partners


def test_landmarks_give_the_persons_shape(head):
    real, front, side = landmarks(head, hide=False)
    targets, pair, warnings = photo_targets(head, front, side)
    assert set(targets) == set(real) - {"9.15"}  # 9.15 is on no photo with a partner to borrow from
    assert len(warnings) == 1 and "9.15" in warnings[0]
    ids = sorted(targets)
    src, dst = np.array([real[k] for k in ids]), np.array([targets[k] for k in ids])
    s, r, t = similarity(src, dst)  # the same shape up to a similarity
    np.testing.assert_allclose(s * src @ r.T + t, dst, atol=1e-9 * np.abs(dst).max())
    # and the projections take the targets back to where they were marked
    for k in ids:
        if k in front:
            np.testing.assert_allclose(pair.front(targets[k][None])[0], front[k], atol=1e-7)
        if k in side:
            np.testing.assert_allclose(pair.side(targets[k][None])[0], side[k], atol=1e-7)


def test_points_hidden_on_the_side_photo_borrow_their_partners_depth(head):
    _, front, side = landmarks(head)
    targets, pair, _ = photo_targets(head, front, side)
    partners = mirror_partners(head)
    for k in HIDDEN:
        q, q_partner = pair.pixel_space(np.array([targets[k], targets[partners[k]]]))
        assert q[2] == pytest.approx(q_partner[2])  # depth from the partner
        np.testing.assert_allclose(pair.front(targets[k][None])[0], front[k], atol=1e-7)  # x, y from the front


def test_too_few_shared_landmarks(head):
    _, front, side = landmarks(head)
    with pytest.raises(MissingFeaturePointsError, match="in common"):
        photo_targets(head, {"2.1": front["2.1"]}, {"2.1": side["2.1"]})


def test_photo_texture_blends_front_and_side_by_normal(head):
    _, front, side = landmarks(head)
    targets, pair, _ = photo_targets(head, front, side)
    fitted = fit_face(head, targets)
    gradient = np.zeros((480, 640, 3), np.uint8)
    gradient[:, :, 0] = np.linspace(0, 255, 640)[None, :].astype(np.uint8)  # red grows to the right
    gradient[:, :, 2] = 60
    green = Image.new("RGB", (600, 400), (0, 200, 0))
    textured = photo_texture(fitted, pair, Image.fromarray(gradient), green, size=(256, 128))
    skin = textured.parts["skin"]
    assert skin.texture.size == (256, 128) and skin.uv_faces.shape == skin.faces.shape
    assert textured.parts["eye_left"].texture is None  # eyes are not skin
    atlas = np.asarray(skin.texture, float)

    def texel(vertex):
        corner = np.argwhere(skin.faces == vertex)[0]
        u, v = skin.uv[skin.uv_faces[corner[0], corner[1]]]
        return atlas[min(int((1 - v) * 128), 127), int(u * 256) % 256]

    nose = texel(head.feature_points["9.3"].vertex)  # faces the front camera
    expected_red = pair.front(fitted.feature_point("9.3")[None])[0, 0] / 639 * 255
    assert nose[1] < 40 and abs(nose[0] - expected_red) < 20 and abs(nose[2] - 60) < 15
    for ear in ("10.1", "10.2"):  # face the side camera (the far one through symmetry)
        r, g, b = texel(head.feature_points[ear].vertex)
        assert g > 150 and r < 40, (ear, r, g, b)
