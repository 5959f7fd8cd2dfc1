"""The one rotation formula, against scipy's."""
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from fapplayer.geometry import rotation


@pytest.mark.parametrize("seed", range(5))
def test_rotation_matches_scipy_for_any_axis_length(seed):
    rng = np.random.default_rng(seed)
    axis, angle = rng.normal(size=3) * rng.uniform(0.1, 10), rng.uniform(-7, 7)
    expected = Rotation.from_rotvec(axis / np.linalg.norm(axis) * angle).as_matrix()
    np.testing.assert_allclose(rotation(axis, angle), expected, atol=1e-14)


def test_a_zero_axis_is_no_turn_and_y_turns_z_towards_x():
    np.testing.assert_array_equal(rotation((0, 0, 0), 1.0), np.eye(3))
    np.testing.assert_allclose(rotation((0, 1, 0), np.pi / 2) @ [0, 0, 1], [1, 0, 0], atol=1e-15)


def test_smoothstep_is_flat_at_both_ends_and_clipped():
    from fapplayer.geometry import smoothstep

    t = np.array([-1.0, 0.0, 0.25, 0.5, 1.0, 2.0])
    np.testing.assert_allclose(smoothstep(t), [0.0, 0.0, 0.15625, 0.5, 1.0, 1.0], atol=1e-15)
    h = 1e-6
    assert abs(smoothstep(np.array([h]))[0]) < 1e-11 and abs(1.0 - smoothstep(np.array([1.0 - h]))[0]) < 1e-11


def test_closest_on_triangles_is_the_nearest_point_of_each_triangle():
    from fapplayer.geometry import closest_on_triangles

    rng = np.random.default_rng(5)
    tri = rng.normal(size=(40, 3, 3))
    p = rng.normal(size=(40, 3)) * 2.0
    bary = closest_on_triangles(p, tri[:, 0], tri[:, 1], tri[:, 2])
    assert np.all(bary >= -1e-12) and np.allclose(bary.sum(axis=1), 1.0)
    found = np.einsum("ti,tik->tk", bary, tri)
    # Against a fine sampling of each triangle: never farther, and at most a sample's step nearer.
    u, v = np.meshgrid(np.linspace(0, 1, 201), np.linspace(0, 1, 201))
    keep = u + v <= 1
    w = np.stack([1 - u[keep] - v[keep], u[keep], v[keep]], axis=1)
    samples = np.einsum("si,tik->tsk", w, tri)
    sampled = np.linalg.norm(samples - p[:, None], axis=2).min(axis=1)
    exact = np.linalg.norm(found - p, axis=1)
    assert np.all(exact <= sampled + 1e-12) and np.all(sampled - exact < 0.05)
