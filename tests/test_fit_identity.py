"""Personalisation with ICT's identity modes: ridge-regularised weights, then DFFD on the residual."""
from __future__ import annotations

import numpy as np
import pytest

from fapplayer.geometry import rotation
from fapplayer.fit import fit_face, fit_identity


@pytest.fixture(scope="module")
def head():
    from fapplayer.heads import default_face
    return default_face()


@pytest.fixture(scope="module")
def modes():
    from fapplayer.heads.ict.identity import ict_identity_modes
    return ict_identity_modes()


def person(face, modes, seed: int, used: int = 30):
    """A random identity (w ~ N(0, 1) over the first `used` modes), turned, scaled and moved."""
    rng = np.random.default_rng(seed)
    w = rng.standard_normal(used)
    rot, s, t = rotation(rng.standard_normal(3), 0.2), 1.1, rng.standard_normal(3)
    move = lambda p: s * np.asarray(p) @ rot.T + t  # noqa: E731
    vertices = {k: move(p.vertices + np.tensordot(w, modes[k][:used], axes=1)) for k, p in face.parts.items()}
    return face.deformed(vertices, {k: move(fp.position) for k, fp in face.feature_points.items()})


def rms(a, b) -> float:
    d = np.concatenate([a.parts[k].vertices - b.parts[k].vertices for k in a.parts])
    return float(np.sqrt(np.mean(np.sum(d * d, axis=1))))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_identity_fit_halves_the_whole_mesh_error_of_dffd_alone(head, modes, seed):
    truth = person(head, modes, seed)
    targets = {k: fp.position for k, fp in truth.feature_points.items()}
    plain = fit_face(head, targets)
    shaped = fit_face(head, targets, modes=modes)
    for k, goal in targets.items():  # DFFD takes the residual: the points still land exactly
        np.testing.assert_allclose(shaped.feature_point(k), goal, atol=1e-9, err_msg=k)
    assert rms(shaped, truth) <= 0.5 * rms(plain, truth)


def test_identity_fit_with_modes_it_does_not_hold(head, modes):
    # The person uses 30 modes, the fit knows 20: the prior keeps it from overfitting the rest.
    truth = person(head, modes, 3)
    targets = {k: fp.position for k, fp in truth.feature_points.items()}
    fewer = {k: m[:20] for k, m in modes.items()}
    assert rms(fit_face(head, targets, modes=fewer), truth) <= 0.5 * rms(fit_face(head, targets), truth)


def test_identity_weights_of_the_neutral_head_are_zero(head, modes):
    targets = {k: fp.position * 2.0 + 1.0 for k, fp in head.feature_points.items()}  # only size and place
    w, shaped = fit_identity(head, targets, modes)
    assert np.abs(w).max() < 1e-6
    np.testing.assert_allclose(shaped.parts["skin"].vertices, head.parts["skin"].vertices, atol=1e-6)
