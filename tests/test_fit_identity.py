"""Personalisation with ICT's identity modes: ridge-regularised weights, then DFFD on the residual."""
from __future__ import annotations

import numpy as np
import pytest
from test_fit import assert_landed

from fapplayer.geometry import rotation
from fapplayer.fit import fit_face, fit_identity, fit_person
from fapplayer.fit.identity import shaped_by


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
    shaped = shaped_by(face, {k: m[:used] for k, m in modes.items()}, w)  # free points follow the shape
    vertices = {k: move(p.vertices) for k, p in shaped.parts.items()}
    return face.deformed(vertices, {k: move(fp.position) for k, fp in shaped.feature_points.items()})


def rms(a, b) -> float:
    d = np.concatenate([a.parts[k].vertices - b.parts[k].vertices for k in a.parts])
    return float(np.sqrt(np.mean(np.sum(d * d, axis=1))))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_identity_fit_halves_the_whole_mesh_error_of_dffd_alone(head, modes, seed):
    truth = person(head, modes, seed)
    targets = {k: fp.position for k, fp in truth.feature_points.items()}
    plain = fit_face(head, targets)
    fit = fit_person(head, targets, modes=modes)
    shaped = fit.face
    assert not fit.implausible and not fit.short  # a person of the modes is plausible
    assert_landed(fit, targets)  # DFFD takes the residual: the points still land exactly
    assert rms(shaped, truth) <= 0.5 * rms(plain, truth)


def test_identity_fit_with_modes_it_does_not_hold(head, modes):
    # The person uses 30 modes, the fit knows 20: the prior keeps it from overfitting the rest.
    truth = person(head, modes, 3)
    targets = {k: fp.position for k, fp in truth.feature_points.items()}
    fewer = {k: m[:20] for k, m in modes.items()}
    assert rms(fit_face(head, targets, modes=fewer), truth) <= 0.5 * rms(fit_face(head, targets), truth)


def test_identity_weights_of_the_neutral_head_are_zero(head, modes):
    targets = {k: fp.position * 2.0 + 1.0 for k, fp in head.feature_points.items()}  # only size and place
    fit = fit_identity(head, targets, modes)
    assert np.abs(fit.weights).max() < 1e-6
    assert fit.scale == pytest.approx(2.0)
    np.testing.assert_allclose(fit.face.parts["skin"].vertices, head.parts["skin"].vertices, atol=1e-6)


def test_song_feature_points_on_the_built_in_head_make_no_monster(head):
    # Song's points read some feature points differently (2.10 lower, the cheek bones 5.3/5.4
    # lower, the brows): fitted as they were, they gave a chin spike, crumpled eyes and lip colour
    # on the nose. Now they are named, and no skin triangle changes shape beyond the bound.
    from conftest import shared_path

    from fapplayer.face.io import load_face
    from fapplayer.fit import SHAPE_BOUND, ict_identity_modes_100, shape_change

    song = load_face(shared_path("faces", "song", "song.WRL"), shared_path("faces", "song", "song.fdp"))
    fit = fit_person(head, {k: fp.position for k, fp in song.feature_points.items()}, modes=ict_identity_modes_100())
    assert {"2.10", "5.3", "5.4"} <= set(fit.implausible)
    assert any("2.10" in w and "implausible" in w for w in fit.warnings)
    assert fit.shape_change <= SHAPE_BOUND
    shaped = fit.identity.face
    for name, part in head.parts.items():
        if part.role == "skin":
            change = shape_change(fit.identity.align(shaped.parts[name].vertices), fit.face.parts[name].vertices,
                                  part.faces)
            assert np.nanmax(change) <= SHAPE_BOUND, name
    assert np.abs(fit.identity.weights).max() < 4.5  # a plausible person: no weight far out in the prior's tail
    # The mouth is closed: the inner lips keep their gap at rest, in the fitted face's frame.
    gap = (fit.face.feature_point("2.2") - fit.face.feature_point("2.3")) @ fit.rotation[:, 1] / fit.scale
    rest = (shaped.feature_point("2.2") - shaped.feature_point("2.3"))[1]
    assert gap == pytest.approx(rest, abs=1e-6)


def test_a_widened_head_is_plausible_and_a_raised_crown_is_named(head):
    """A head 15 % wider everywhere is a person (no warning, and the free points over the crown
    and in the neck follow the identity instead of standing out as implausible); a crown raised
    3 cm alone is not: it is named, moved only the plausible share, and nothing spikes."""
    from fapplayer.fit import SHAPE_BOUND, ict_identity_modes_100

    modes = ict_identity_modes_100()
    wide = fit_person(head, {k: fp.position * [1.15, 1, 1] for k, fp in head.feature_points.items()}, modes=modes)
    assert not wide.implausible and not wide.short and not wide.warnings
    assert wide.shape_change <= SHAPE_BOUND
    targets = {k: fp.position.copy() for k, fp in head.feature_points.items()}
    targets["11.4"] = targets["11.4"] + [0.0, 3.0, 0.0]
    raised = fit_person(head, targets, modes=modes)
    # named, and maybe the hair's thickness over it too (11.5, a free point the raised crown
    # carries past its target)
    assert set(raised.implausible) <= {"11.4", "11.5"} and any("11.4" in w for w in raised.warnings)
    assert raised.shape_change <= SHAPE_BOUND
    shaped = raised.identity.align(raised.identity.face.parts["skin"].vertices)
    moved = np.linalg.norm(raised.face.parts["skin"].vertices - shaped, axis=1) / raised.scale
    assert moved.max() < 0.6  # cm: the crown rises a little, smoothly, not by the 3 cm asked
