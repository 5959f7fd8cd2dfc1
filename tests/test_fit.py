"""Personalisation: feature points land on their targets, the head follows smoothly."""
from __future__ import annotations

import numpy as np
import pytest

from fapplayer.errors import FaceFormatError, MissingFeaturePointsError
from fapplayer.face import FaceModel, FacePart, FeaturePoint
from fapplayer.fit import SHAPE_BOUND, fit_face, fit_person, read_targets, shape_change, similarity
from fapplayer.mpeg4 import Fapu

# Where some feature points sit on a unit-ish head (x left, y up, z forward).
SPOTS = {
    "2.1": (0, -0.95, 0.45), "2.2": (0, -0.55, 0.85), "2.3": (0, -0.6, 0.83), "8.3": (0.3, -0.57, 0.78),
    "8.4": (-0.3, -0.57, 0.78), "3.5": (0.32, 0.15, 0.92), "3.6": (-0.32, 0.15, 0.92), "3.1": (0.32, 0.22, 0.9),
    "3.3": (0.32, 0.08, 0.92), "9.15": (0, -0.3, 0.97), "9.3": (0, -0.2, 1.0), "10.1": (0.95, 0.1, 0.1),
    "10.2": (-0.95, 0.1, 0.1), "11.1": (0, 0.95, 0.35), "4.3": (0.35, 0.4, 0.85), "4.4": (-0.35, 0.4, 0.85),
}


def synthetic_head() -> FaceModel:
    """An ellipsoid head with its feature points on vertices, plus two eyeballs."""
    import trimesh

    sphere = trimesh.creation.icosphere(subdivisions=4)
    bumps = 1 + 0.02 * np.sin(7 * np.asarray(sphere.vertices)).prod(axis=1)  # not a quadric surface
    skin_v = np.asarray(sphere.vertices) * bumps[:, None] * [70.0, 95.0, 80.0]
    points = {}
    for fp_id, spot in SPOTS.items():
        direction = np.asarray(spot, float) / np.linalg.norm(spot)
        vertex = int(np.argmax(np.asarray(sphere.vertices) @ direction))
        points[fp_id] = FeaturePoint(fp_id, skin_v[vertex].copy(), "skin", vertex)
    assert len({p.vertex for p in points.values()}) == len(points)
    ball = trimesh.creation.icosphere(subdivisions=1)
    parts = {"skin": FacePart("skin", "skin", skin_v, np.asarray(sphere.faces))}
    for side, fp_id in (("left", "3.5"), ("right", "3.6")):
        centre = points[fp_id].position - [0, 0, 12]
        parts[f"eye_{side}"] = FacePart(f"eye_{side}", f"{side}_eye", np.asarray(ball.vertices) * 10 + centre, ball.faces)
    return FaceModel("synthetic", parts, points, Fapu(1, 1, 1, 1, 1), "file")


@pytest.fixture(scope="module")
def head():
    return synthetic_head()


def assert_landed(fit, targets, rtol=1e-9):
    """Every target is reached exactly: as given, or as the mouth and eye rules moved it."""
    for k, goal in targets.items():
        assert k in fit.reached, (k, fit.short, fit.implausible)
        scale = np.linalg.norm(goal)
        assert np.linalg.norm(fit.face.feature_point(k) - fit.targets[k]) <= rtol * scale, k
        if k not in fit.settled:
            assert np.linalg.norm(fit.targets[k] - goal) <= rtol * scale, k


def _normals(part: FacePart, vertices: np.ndarray) -> np.ndarray:
    tri = vertices[part.faces]
    return np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])


def test_similarity_recovers_scale_rotation_translation():
    rng = np.random.default_rng(1)
    src = rng.normal(size=(10, 3))
    angle = 0.7
    rot = np.array([[np.cos(angle), 0, np.sin(angle)], [0, 1, 0], [-np.sin(angle), 0, np.cos(angle)]])
    s, r, t = similarity(src, 2.5 * src @ rot.T + [1, 2, 3])
    assert s == pytest.approx(2.5) and np.allclose(r, rot) and np.allclose(t, [1, 2, 3])
    s, r, t = similarity(src, src * [-1, 1, 1])  # a mirror image is not a rotation
    assert np.linalg.det(r) == pytest.approx(1.0)


def test_targets_are_reached_exactly_and_the_fit_is_smooth(head):
    rng = np.random.default_rng(7)
    scale = np.abs(head.bounds()).max()
    # Points that must move together (lips that touch, an eye's lids) share their noise: fit keeps
    # them together, so only then can they land exactly.
    together = {"2.3": "2.2", "3.3": "3.1", "3.5": "3.1"}
    noise = {k: rng.normal(scale=0.01 * scale, size=3) for k in head.feature_points}
    targets = {k: p.position * 1.2 + [5, -3, 2] + noise[together.get(k, k)] for k, p in head.feature_points.items()}
    fit = fit_person(head, targets)
    fitted = fit.face
    assert_landed(fit, targets)
    assert set(fit.settled) <= {"2.2", "2.3", "3.1", "3.3", "3.5"}
    assert fit.shape_change <= SHAPE_BOUND
    for k in targets:
        np.testing.assert_array_equal(fitted.feature_point(k), fitted.parts["skin"].vertices[head.feature_points[k].vertex])
    before = _normals(head.parts["skin"], head.parts["skin"].vertices)
    after = _normals(head.parts["skin"], fitted.parts["skin"].vertices)
    assert np.all(np.einsum("ij,ij->i", before, after) > 0), "a skin triangle flipped"
    assert fitted.parts["skin"].vertices.shape == head.parts["skin"].vertices.shape
    assert not np.allclose(fitted.parts["eye_left"].vertices, head.parts["eye_left"].vertices)  # the whole head moves


def test_lips_stay_closed_and_eyes_round(head):
    targets = {k: p.position for k, p in head.feature_points.items()}
    targets["2.3"] = targets["2.3"] + [0, -8, 0]  # the lower lip pulled down: an open mouth
    targets["3.1"] = targets["3.1"] + [0, 2, 0]  # the upper lid pulled up alone
    fit = fit_person(head, targets)
    fitted = fit.face
    gap = lambda f, up: (f.feature_point("2.2") - f.feature_point("2.3")) @ up  # noqa: E731
    # both lips moved down (in the fitted face's frame): the mouth is still closed
    assert gap(fitted, fit.rotation[:, 1]) / fit.scale == pytest.approx(gap(head, [0, 1, 0]), abs=1e-9)
    assert fitted.feature_point("2.3")[1] < fit.scale * head.feature_point("2.3")[1] - 1  # but they did move
    eye = ["3.1", "3.3", "3.5"]
    s, r, t = similarity(np.array([head.feature_point(k) for k in eye]), np.array([fitted.feature_point(k) for k in eye]))
    np.testing.assert_allclose(s * np.array([head.feature_point(k) for k in eye]) @ r.T + t,
                               [fitted.feature_point(k) for k in eye], atol=1e-9)  # a similar eye


def test_fitting_to_its_own_points_changes_nothing(head):
    fitted = fit_face(head, {k: p.position for k, p in head.feature_points.items()})
    for k, part in head.parts.items():
        np.testing.assert_allclose(fitted.parts[k].vertices, part.vertices, atol=1e-9 * 100)


def test_a_subset_moves_those_points_and_pose_is_not_shape(head):
    subset = ("2.1", "3.5", "3.6", "10.1", "10.2", "11.1")
    # the same head pitched and scaled: the similarity absorbs it, nothing is deformed
    angle = 0.3
    rot = np.array([[1, 0, 0], [0, np.cos(angle), -np.sin(angle)], [0, np.sin(angle), np.cos(angle)]])
    targets = {k: 0.5 * rot @ head.feature_point(k) + 7 for k in subset}
    fitted = fit_face(head, targets)
    expected = 0.5 * head.parts["skin"].vertices @ rot.T + 7
    np.testing.assert_allclose(fitted.parts["skin"].vertices, expected, atol=1e-8)
    assert fitted.fapu.ES == pytest.approx(0.5 * (head.feature_point("3.5") - head.feature_point("3.6"))[0] / 1024)


def test_bad_targets(head):
    with pytest.raises(MissingFeaturePointsError, match="at least 3"):
        fit_face(head, {"2.1": [0, 0, 0], "3.5": [1, 0, 0], "6.1": [0, 0, 1]})
    with pytest.raises(FaceFormatError, match="'1.1' is not an MPEG-4 feature point"):
        fit_face(head, {"1.1": [0, 0, 0]})


def test_a_targets_file_that_is_not_text_is_a_format_error(tmp_path):
    path = tmp_path / "targets.json"
    path.write_bytes(b"\xff\xfe{\x00")
    with pytest.raises(FaceFormatError, match="not valid JSON"):
        read_targets(path)


@pytest.fixture(scope="module")
def generic():
    from fapplayer.heads import default_face
    return default_face()


def _warp(face):
    """A smooth change of shape (wider jaw, fuller cheeks, longer face) plus scale and shift."""
    lo, hi = face.bounds()
    size, centre = np.ptp(face.bounds(), axis=0).max(), (lo + hi) / 2

    def warp(p):
        q = (np.asarray(p, float) - centre) / size
        return 1.05 * (p + size * np.array([0.06 * q[0] * -q[1], 0.03 * q[2] ** 2, 0.05 * q[1] * q[2]])) + [2, -1, 3]
    return warp


def test_the_generic_head_fits_exactly_and_smoothly(generic):
    warp = _warp(generic)
    targets = {k: warp(p.position) for k, p in generic.feature_points.items()}
    fit = fit_person(generic, targets)
    fitted = fit.face
    assert_landed(fit, {k: v for k, v in targets.items() if k not in fit.short})
    assert not fit.implausible and fit.shape_change <= SHAPE_BOUND
    for name, part in generic.parts.items():
        if part.role == "skin":
            change = shape_change(fit.scale * part.vertices @ fit.rotation.T + fit.translation,
                                  fitted.parts[name].vertices, part.faces)
            assert np.nanmax(change) <= SHAPE_BOUND, name
    for name, part in generic.parts.items():
        if part.role == "skin":
            flips = np.einsum("ij,ij->i", _normals(part, part.vertices), _normals(part, fitted.parts[name].vertices)) <= 0
            assert not flips.any(), f"{flips.sum()} triangles of {name} flipped"
    assert fitted.parts["skin"].regions.keys() == generic.parts["skin"].regions.keys()
    for side in ("left_eye", "right_eye"):  # eyes move as a whole, by a similarity: still balls
        before = np.concatenate([p.vertices for p in generic.parts_with_role(side)])
        after = np.concatenate([fitted.parts[p.name].vertices for p in generic.parts_with_role(side)])
        s, r, t = similarity(before, after)
        np.testing.assert_allclose(s * before @ r.T + t, after, atol=1e-9 * np.abs(after).max())


def test_the_generic_head_fitted_to_itself_is_unchanged(generic):
    fitted = fit_face(generic, {k: p.position for k, p in generic.feature_points.items()})
    size = np.ptp(generic.bounds(), axis=0).max()
    for name, part in generic.parts.items():
        np.testing.assert_allclose(fitted.parts[name].vertices, part.vertices, atol=1e-9 * size)
    for unit in ("ES", "IRISD", "ENS", "MNS", "MW"):
        assert fitted.fapu.unit(unit) == pytest.approx(generic.fapu.unit(unit), rel=1e-9)


def test_song_fits_with_its_shared_vertices_and_many_parts():
    from conftest import shared_path

    from fapplayer.face.io import load_face

    song = load_face(shared_path("faces", "song", "song.WRL"), shared_path("faces", "song", "song.fdp"))
    assert song.feature_points["2.4"].vertex == song.feature_points["8.3"].vertex  # one control for both
    warp = _warp(song)
    targets = {k: warp(p.position) for k, p in song.feature_points.items()}
    fit = fit_person(song, targets)
    fitted = fit.face
    assert_landed(fit, {k: v for k, v in targets.items() if k not in fit.short})
    for name, part in song.parts.items():
        before = _normals(part, part.vertices)
        solid = np.linalg.norm(before, axis=1) > 1e-9  # Song has a few zero-area triangles at the ears
        after = _normals(part, fitted.parts[name].vertices)
        assert np.all(np.einsum("ij,ij->i", before, after)[solid] > 0), name
    assert "ENS, MNS estimated from the original face's proportions" in fitted.warnings[0]
