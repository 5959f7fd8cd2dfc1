"""The DFFD cache never breaks a run: what is loaded is checked, writing problems are one line (issue 16, groups 9-10)."""
from __future__ import annotations

import warnings

import numpy as np
import pytest

from fapplayer.cli import main
from fapplayer.cache import CacheWarning, cache_dir
from fapplayer.dffd import Deformer
from fapplayer import cache, modules
from fapplayer.dffd import matrices


@pytest.fixture(autouse=True)
def _own_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("FAPPLAYER_CACHE_DIR", str(tmp_path / "cache"))
    cache.new_run()


def _setup(n=200, k=8):
    rng = np.random.default_rng(3)
    rest = rng.uniform(-1, 1, (n, 3))
    first = rng.uniform(-0.8, 0.8, (k, 3))
    second = rng.uniform(-0.8, 0.8, (5, 3))
    from fapplayer.dffd import bounding_lattice

    return rest, first, second, bounding_lattice(rest, margin=0.5)


def _forge(path, **changes):
    with np.load(path) as f:
        arrays = dict(f)
    arrays.update(changes)
    with open(path, "wb") as fh:
        np.savez(fh, **arrays)


@pytest.mark.parametrize("forgery", ["count", "complex", "shape", "int data"])
def test_a_well_formed_cache_file_with_the_wrong_content_is_rebuilt(forgery):
    rest, first, second, fixed = _setup()
    a = Deformer.build(rest, first, second, fixed)
    (path,) = sorted((cache_dir() / "dffd").glob("*.npz"))
    good = path.read_bytes()
    with np.load(path) as f:
        data0 = f["data0"]
    _forge(path, **{"count": {"count": np.array(1)},
                    "complex": {"data0": data0.astype(np.complex128)},
                    "shape": {"shape0": np.array([len(rest), 3])},
                    "int data": {"data0": data0.astype(np.int64)}}[forgery])
    b = Deformer.build(rest, first, second, fixed)
    assert b.matrix.dtype == np.float64 and (a.matrix != b.matrix).nnz == 0
    assert path.read_bytes() == good  # rebuilt and written again


def test_the_key_holds_the_dffd_code_and_what_it_imports(monkeypatch):
    before = matrices.matrix_key(np.zeros(3))
    assert {"fapplayer.dffd.sibson_kernel", "fapplayer.cores", "fapplayer.errors"} <= set(
        modules.dependencies("fapplayer.dffd"))
    original = modules.source_bytes
    monkeypatch.setattr(modules, "source_bytes",
                        lambda name: original(name) + (b"# another algorithm" if name.endswith("sibson_kernel") else b""))
    cache.code_hash.cache_clear()
    try:
        assert matrices.matrix_key(np.zeros(3)) != before
    finally:
        monkeypatch.undo()
        cache.code_hash.cache_clear()
    assert matrices.matrix_key(np.zeros(3)) == before


@pytest.mark.parametrize("where", ["file", "/dev/null"])
def test_an_unwritable_cache_warns_once_and_the_run_goes_on(tmp_path, monkeypatch, where):
    target = tmp_path / "file" if where == "file" else where
    if where == "file":
        (tmp_path / "file").write_text("a file where the cache folder should be")
    monkeypatch.setenv("FAPPLAYER_CACHE_DIR", str(target))
    rest, first, second, fixed = _setup()
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        for n in (200, 150, 100):
            d = Deformer.build(rest[:n], first, second, fixed)
            assert d.matrix.shape == (n, len(first))
    cache_warnings = [w for w in seen if issubclass(w.category, CacheWarning)]
    assert len(cache_warnings) == 1 and "going on without it" in str(cache_warnings[0].message)
    assert not [w for w in seen if not issubclass(w.category, CacheWarning)]


def test_the_cli_prints_an_unwritable_cache_as_one_line(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("FAPPLAYER_CACHE_DIR", "/dev/null")
    out = tmp_path / "s.png"
    assert main(["sheet", "--fap", "3", "--values", "0", "--size", "64x48", "-o", str(out), "--quiet"]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    # the DFFD matrices and the built ICT head both find the cache unwritable: said once
    assert len(err) == 1 and err[0].startswith("warning: ") and "cache" in err[0], err
    assert out.is_file()


def test_a_killed_runs_partial_cache_file_is_removed_by_the_next_write():
    from conftest import dead_runs_partial

    folder = cache_dir() / "dffd"
    folder.mkdir(parents=True)
    stale = dead_runs_partial(folder / f"{'0' * 40}.npz")
    Deformer.build(*_setup())
    assert not stale.exists() and len(list(folder.glob("*.npz"))) == 1
