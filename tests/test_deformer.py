"""Weighted and two-level DFFD: composition, grouping (lips kept apart), lattice and cache."""
from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

import fapplayer.dffd.deformer as deformer_module
from fapplayer.cache import CacheWarning, cache_dir
from fapplayer.dffd import (BlendBand, ControlGroup, Deformer, DffdError, OutsideHullError,
                            bounding_lattice, sibson_coordinates, triangulate,
                            weighted_coordinates)

RNG = np.random.default_rng(7)


@pytest.fixture(autouse=True)
def _cache_in_tmp(tmp_path, monkeypatch):
    monkeypatch.setenv("FAPPLAYER_CACHE_DIR", str(tmp_path / "cache"))


def _blob(n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    u = rng.normal(size=(n, 3))
    return u / np.linalg.norm(u, axis=1)[:, None] * rng.uniform(0.7, 1.0, (n, 1))


# --- weighted coordinates ---------------------------------------------------------------------
def test_weighted_coordinates_is_equation_4():
    P = np.vstack([_blob(20), bounding_lattice(_blob(20), divisions=1)])
    X = _blob(30, 1) * 0.5
    U = sibson_coordinates(P, X)
    v = RNG.uniform(0.1, 3.0, len(P))
    W = weighted_coordinates(U, v).toarray()
    Ud = U.toarray()
    expected = v * Ud / (v * Ud).sum(1, keepdims=True)
    np.testing.assert_allclose(W, expected, rtol=1e-14, atol=1e-16)
    np.testing.assert_allclose(weighted_coordinates(U, np.full(len(P), 4.0)).toarray(), Ud,
                               atol=1e-15)


def test_weighted_coordinates_errors():
    U = sp.csr_matrix(np.array([[0.5, 0.5, 0.0], [0.0, 0.0, 1.0]]))
    with pytest.raises(DffdError, match="one value per control"):
        weighted_coordinates(U, [1.0, 1.0])
    with pytest.raises(DffdError, match=">= 0"):
        weighted_coordinates(U, [1.0, -1.0, 1.0])
    with pytest.raises(DffdError, match="zero weight.*point 1"):
        weighted_coordinates(U, [1.0, 1.0, 0.0])


# --- bounding lattice -------------------------------------------------------------------------
def test_bounding_lattice_surrounds_the_points():
    P = _blob(200) * [0.08, 0.11, 0.09]
    L = bounding_lattice(P, margin=0.5, divisions=3)
    assert L.shape == (56, 3)
    size = np.ptp(P, axis=0).max()
    d = triangulate(L).hull_distance(P)
    assert d.min() >= 0.5 * size - 1e-12
    assert len(bounding_lattice(P, divisions=1)) == 8


def test_bounding_lattice_errors():
    with pytest.raises(DffdError, match="coincide"):
        bounding_lattice(np.ones((4, 3)))
    with pytest.raises(DffdError, match="divisions"):
        bounding_lattice(_blob(5), divisions=0)
    with pytest.raises(DffdError, match="shape"):
        bounding_lattice(np.zeros((4, 2)))


# --- two-level deformer -----------------------------------------------------------------------
def _setup(n=400, k=12, s=40):
    rest = _blob(n, 3)
    first = _blob(k, 4) * 0.9
    second = _blob(s, 5) * 0.85
    return rest, first, second, bounding_lattice(rest)


def test_composition_matches_the_two_levels_by_hand():
    rest, first, second, fixed = _setup()
    k, f = len(first), len(fixed)
    d = Deformer.build(rest, first, second, fixed, cache=False)
    dq = RNG.normal(size=(k, 3))
    # Level 1: second-level controls from first-level + fixed (fixed do not move).
    U1 = sibson_coordinates(np.vstack([first, fixed]), second).toarray()
    d_second = np.vstack([dq, U1[:, :k] @ dq])
    # Level 2: vertices from first + second level + fixed.
    U2 = sibson_coordinates(np.vstack([first, second, fixed]), rest).toarray()
    expected = U2[:, :k + len(second)] @ d_second
    np.testing.assert_allclose(d.matrix @ dq, expected, atol=1e-14)
    np.testing.assert_allclose(d.deform(dq), rest + expected, atol=1e-14)
    assert d.matrix.shape == (len(rest), k) and d.matrix.format == "csr"
    assert U2.shape[1] == k + len(second) + f


def test_feature_point_vertex_moves_exactly_and_lattice_stays():
    rest, first, second, fixed = _setup()
    centre = fixed.mean(0)
    near_lattice = centre + 0.999 * (fixed[:5] - centre)
    rest = np.vstack([rest, first, near_lattice])
    d = Deformer.build(rest, first, second, fixed, cache=False)
    dq = RNG.normal(size=(len(first), 3))
    moved = d.deform(dq)
    rows = d.matrix[len(rest) - len(first) - 5:len(rest) - 5].toarray()
    np.testing.assert_array_equal(rows, np.eye(len(first)))  # exactly its control's motion
    np.testing.assert_allclose(moved[-len(first) - 5:-5] - first, dq, atol=1e-15)
    assert np.abs(moved[-5:] - near_lattice).max() < 0.01 * np.abs(dq).max()
    np.testing.assert_array_equal(d.deform(np.zeros_like(dq)), rest)


def test_deform_writes_into_out():
    rest, first, second, fixed = _setup()
    d = Deformer.build(rest, first, second, fixed, cache=False)
    dq = RNG.normal(size=(len(first), 3))
    out = np.empty_like(rest)
    assert d.deform(dq, out=out) is out
    np.testing.assert_allclose(out, rest + d.matrix @ dq, atol=1e-14)
    with pytest.raises(DffdError, match="dq must have shape"):
        d.deform(dq[:-1])
    with pytest.raises(DffdError, match="out must be"):
        d.deform(dq, out=np.empty((3, 3)))


def _mouth():
    """Upper and lower lip controls 2 mm apart, lip vertices just inside each lip."""
    xs = np.linspace(-0.025, 0.025, 7)
    upper = np.c_[xs, np.full(7, 0.001), np.zeros(7)]
    lower = np.c_[xs, np.full(7, -0.001), np.zeros(7)]
    first = np.vstack([upper, lower, [[0.0, 0.03, 0.01], [0.0, -0.04, 0.0]]])  # + nose, chin
    vx = np.linspace(-0.02, 0.02, 21)
    upper_v = np.c_[vx, np.full(21, 0.0006), np.full(21, 0.0003)]
    lower_v = np.c_[vx, np.full(21, -0.0006), np.full(21, 0.0003)]
    rest = np.vstack([upper_v, lower_v])
    second = np.c_[vx[::4], np.full(6, 0.004), np.full(6, 0.002)]  # above the upper lip
    return rest, first, second, bounding_lattice(np.vstack([rest, first]))


def test_vertex_groups_keep_the_lips_apart():
    rest, first, second, fixed = _mouth()
    upper, lower = np.arange(7), np.arange(7, 14)
    dq = np.zeros((len(first), 3))
    dq[lower, 1] = -0.01  # the jaw opens: the lower lip goes down
    plain = Deformer.build(rest, first, second, fixed, cache=False).deform(dq) - rest
    assert np.abs(plain[:21, 1]).max() > 1e-3  # without grouping the upper lip is dragged
    k = len(first)
    groups = [ControlGroup(np.arange(21), np.r_[upper, k + np.arange(len(second)), 14]),
              ControlGroup(np.arange(21, 42), np.r_[lower, 15])]
    # The extra controls above the upper lip must not follow the lower lip either.
    above = [ControlGroup(np.arange(len(second)), np.r_[upper, 14])]
    d = Deformer.build(rest, first, second, fixed, vertex_groups=groups, second_groups=above,
                       cache=False)
    moved = d.deform(dq) - rest
    assert np.all(moved[:21] == 0.0)
    assert np.all(moved[21:, 1] < -5e-3)
    assert set(d.matrix[:21].indices) <= set(upper) | {14}


def test_blend_bands_fade_a_region_into_its_neighbours():
    """A vertex of share a takes a of the region's field and 1 - a of its own; overlapping
    shares are scaled to sum to 1; rows outside the bands are untouched."""
    rest, first, second, fixed = _mouth()
    k = len(first)
    upper = np.r_[np.arange(7), k + np.arange(len(second)), 14]
    lower = np.r_[np.arange(7, 14), 15]
    free = Deformer.build(rest, first, second, fixed, cache=False).vertex_matrix.toarray()
    isolated = {name: Deformer.build(rest, first, second, fixed, cache=False,
                                     vertex_groups=[ControlGroup(np.arange(len(rest)), src)]).vertex_matrix.toarray()
                for name, src in (("upper", upper), ("lower", lower))}
    bands = [BlendBand(np.array([3, 30]), np.array([0.25, 0.8]), upper),
             BlendBand(np.array([30, 31]), np.array([0.6, 1.0]), lower)]
    blended = Deformer.build(rest, first, second, fixed, blend_bands=bands, cache=False).vertex_matrix.toarray()
    np.testing.assert_allclose(blended[3], 0.75 * free[3] + 0.25 * isolated["upper"][3], atol=1e-12)
    # vertex 30: shares 0.8 + 0.6 scaled by 1/1.4
    np.testing.assert_allclose(blended[30], (0.8 * isolated["upper"][30] + 0.6 * isolated["lower"][30]) / 1.4,
                               atol=1e-12)
    np.testing.assert_allclose(blended[31], isolated["lower"][31], atol=1e-12)
    others = np.setdiff1d(np.arange(len(rest)), [3, 30, 31])
    np.testing.assert_array_equal(blended[others], free[others])
    with pytest.raises(DffdError, match="shares"):
        BlendBand(np.array([1]), np.array([1.5]), upper)
    with pytest.raises(DffdError, match="repeat"):
        BlendBand(np.array([1, 1]), np.array([0.5, 0.5]), upper)


def test_second_groups_limit_which_feature_points_drive_a_control():
    rest, first, second, fixed = _setup()
    groups = [ControlGroup(np.arange(10), np.array([0, 1, 2])),
              ControlGroup(np.arange(10, 20), np.array([3, 4, 5, 6]))]
    d = Deformer.build(rest, first, second, fixed, second_groups=groups, cache=False)
    k = len(first)
    Ws = d.second_matrix.toarray()
    np.testing.assert_array_equal(Ws[:k], np.eye(k))
    assert np.all(Ws[k:k + 10][:, 3:] == 0) and np.all(Ws[k + 10:k + 20][:, [0, 1, 2]] == 0)
    assert np.all(Ws[k + 10:k + 20][:, 7:] == 0)
    assert np.count_nonzero(Ws[k + 20:]) > 0


def test_one_triangulation_per_distinct_source_set(monkeypatch):
    rest, first, second, fixed = _setup()
    calls = []

    def counting(controls, points, **kw):
        calls.append(len(controls))
        return sibson_coordinates(controls, points, **kw)

    monkeypatch.setattr(deformer_module, "sibson_coordinates", counting)
    same = np.array([0, 1, 2, 3, 4])
    groups = [ControlGroup(np.arange(0, 50), same), ControlGroup(np.arange(50, 100), same[::-1]),
              ControlGroup(np.arange(100, 150), np.array([5, 6, 7, 8]))]
    Deformer.build(rest, first, second, fixed, vertex_groups=groups, cache=False)
    # level 1: all first-level controls; level 2: {0..4}, {5..8}, everything for the rest.
    assert len(calls) == 4


def test_first_weights_change_the_pull():
    rest, first, second, fixed = _setup()
    a = Deformer.build(rest, first, second, fixed, cache=False)
    v = np.ones(len(first))
    v[0] = 5.0
    b = Deformer.build(rest, first, second, fixed, first_weights=v, cache=False)
    assert b.matrix[:, 0].sum() > a.matrix[:, 0].sum()
    w2 = np.ones(len(first) + len(second))
    w2[:len(first)] = 0.0
    c = Deformer.build(rest, first, second, fixed, second_weights=w2, cache=False)
    np.testing.assert_array_equal(c.vertex_matrix[:, :len(first)].toarray(), 0)


def test_build_errors_are_clear():
    rest, first, second, fixed = _setup()
    with pytest.raises(DffdError, match=r"target 3 is in group 0 and in group 1"):
        Deformer.build(rest, first, second, fixed, cache=False, vertex_groups=[
            ControlGroup(np.arange(5), np.arange(4)), ControlGroup(np.array([3]), np.arange(3))])
    with pytest.raises(DffdError, match=r"second_groups\[0\].sources has index 99"):
        Deformer.build(rest, first, second, fixed, cache=False,
                       second_groups=[ControlGroup(np.arange(3), np.array([99]))])
    with pytest.raises(DffdError, match="first_weights must have shape"):
        Deformer.build(rest, first, second, fixed, first_weights=np.ones(3), cache=False)
    with pytest.raises(DffdError, match="1-D array of integers"):
        ControlGroup(np.array([0.5]), np.array([1]))
    with pytest.raises(OutsideHullError, match="vertex_groups"):
        Deformer.build(rest * 3, first, second, fixed, cache=False)


# --- cache -----------------------------------------------------------------------------------
def _files():
    return sorted((cache_dir() / "dffd").glob("*.npz"))


def test_cache_dir_follows_the_environment(monkeypatch, tmp_path):
    assert cache_dir() == tmp_path / "cache"
    monkeypatch.delenv("FAPPLAYER_CACHE_DIR")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cache_dir() == tmp_path / "xdg" / "fapplayer"
    monkeypatch.delenv("XDG_CACHE_HOME")
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert cache_dir() == tmp_path / "home" / ".cache" / "fapplayer"


def test_second_build_loads_from_cache(monkeypatch):
    rest, first, second, fixed = _setup()
    a = Deformer.build(rest, first, second, fixed)
    assert len(_files()) == 1

    def no_rebuild(*args, **kw):
        raise AssertionError("rebuilt although cached")

    monkeypatch.setattr(deformer_module, "_level", no_rebuild)
    b = Deformer.build(rest, first, second, fixed)
    assert (a.matrix != b.matrix).nnz == 0
    with pytest.raises(AssertionError, match="rebuilt"):  # any input change is a new key
        Deformer.build(rest, first, second, fixed,
                       vertex_groups=[ControlGroup(np.arange(3), np.arange(5))])
    with pytest.raises(AssertionError, match="rebuilt"):
        Deformer.build(rest + 1e-12, first, second, fixed)


def test_corrupt_or_stale_cache_is_rebuilt():
    rest, first, second, fixed = _setup()
    a = Deformer.build(rest, first, second, fixed)
    (path,) = _files()
    good = path.read_bytes()
    path.write_bytes(good[: len(good) // 2])  # truncated
    b = Deformer.build(rest, first, second, fixed)
    assert (a.matrix != b.matrix).nnz == 0
    assert path.read_bytes() == good  # rewritten whole
    # A file under the right name holding another input's matrices is stale, not trusted.
    other = _files()[0]
    Deformer.build(rest[:100], first, second, fixed)
    stale = [p for p in _files() if p != other][0]
    other.write_bytes(stale.read_bytes())
    c = Deformer.build(rest, first, second, fixed)
    assert c.matrix.shape == (len(rest), len(first)) and (a.matrix != c.matrix).nnz == 0


def test_no_cache_and_unwritable_cache(monkeypatch, tmp_path):
    rest, first, second, fixed = _setup()
    Deformer.build(rest, first, second, fixed, cache=False)
    assert _files() == []
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    monkeypatch.setenv("FAPPLAYER_CACHE_DIR", str(blocker))
    from fapplayer import cache

    cache.new_run()  # said once a run: let this test see it
    with pytest.warns(CacheWarning, match="cannot be written"):
        d = Deformer.build(rest, first, second, fixed)
    assert d.matrix.shape == (len(rest), len(first))


def test_empty_levels_and_groups():
    rest, first, _, fixed = _setup(n=50, k=6)
    d = Deformer.build(rest, first, np.zeros((0, 3)), fixed, cache=False)
    assert d.matrix.shape == (50, 6) and d.vertex_matrix.shape == (50, 6)
    # A group with no sources follows only the fixed controls: it never moves.
    d = Deformer.build(rest, first, [], fixed, cache=False,
                       vertex_groups=[ControlGroup(np.arange(10), [])])
    np.testing.assert_array_equal(d.deform(np.ones((6, 3)))[:10], rest[:10])
    assert Deformer.build(np.zeros((0, 3)), first, [], fixed, cache=False).matrix.shape == (0, 6)
