"""Test helpers: the read-only `../shared` data beside the project, skipped when absent."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

PROJECT = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("FAPPLAYER_SHARED", PROJECT.parent / "shared"))


def shared_path(*parts: str) -> Path:
    """A path under ../shared, or skip the test saying what is missing."""
    p = SHARED.joinpath(*parts)
    if not p.exists():
        pytest.skip(f"{p} is absent (the shared test data beside the project)")
    return p



@pytest.fixture(scope="session")
def face_and_animator():
    """The default face (what `fapplayer play` uses without --face) and an Animator of it."""
    from fapplayer.animate import Animator
    from fapplayer.heads import default_face

    face = default_face()
    return face, Animator(face)


def named_face(name: str):
    """A test face by name: "ict" (the built-in head), "song" (../shared) or "symmetric"."""
    if name == "song":
        from fapplayer.face.io import load_face
        return load_face(shared_path("faces", "song", "song.WRL"), shared_path("faces", "song", "song.fdp"))
    if name == "symmetric":
        from fapplayer.heads.symmetric import symmetric_head
        return symmetric_head()
    from fapplayer.heads import default_face
    return default_face()


_ANIMATORS: dict = {}


def named_animator(name: str):
    """An Animator of `named_face(name)`, built once for the whole run (the rig's tests share it)."""
    from fapplayer.animate import Animator

    if name not in _ANIMATORS:
        _ANIMATORS[name] = Animator(named_face(name))
    return _ANIMATORS[name]


def fap_values(**faps: float):
    """68 FAP values from keywords f1..f68 (`fap_values(f3=800, f14=-600)`), the others 0."""
    import numpy as np

    v = np.zeros(68)
    for k, value in faps.items():
        v[int(k[1:]) - 1] = value
    return v


@pytest.fixture(autouse=True, scope="session")
def _isolated_cache_dir(tmp_path_factory):
    """Every test (and every subprocess it starts) caches DFFD matrices in one temporary folder
    of this run, never in the user's ~/.cache/fapplayer: built once per run, gone afterwards."""
    old = os.environ.get("FAPPLAYER_CACHE_DIR")
    os.environ["FAPPLAYER_CACHE_DIR"] = str(tmp_path_factory.mktemp("fapplayer-cache"))
    yield
    if old is None:
        os.environ.pop("FAPPLAYER_CACHE_DIR", None)
    else:
        os.environ["FAPPLAYER_CACHE_DIR"] = old


def cli_error(argv, capsys) -> str:
    """Run the CLI on argv; assert it failed with exactly one `error:` line, exit 2; return that line."""
    from fapplayer.cli import main

    code = main([str(a) for a in argv])
    err = capsys.readouterr().err
    assert code == 2 and err.startswith("error: ") and err.count("\n") == 1, (code, err)
    return err


def source_env() -> dict:
    """The environment for a subprocess that imports the fapplayer under test."""
    import fapplayer

    src = str(Path(fapplayer.__file__).resolve().parents[1])
    return dict(os.environ, PYTHONPATH=src + os.pathsep + os.environ.get("PYTHONPATH", ""))


def dead_runs_partial(target: Path, folder: bool = False) -> Path:
    """A partial of `target` left by a run of this PID space that died (SIGKILL: its lock went with it)."""
    code = ("import os, sys; from pathlib import Path; from fapplayer.files import claim_partial; "
            f"p = claim_partial(Path(sys.argv[1]), folder={folder}); open(p, 'ab').write(b'half') if not {folder} else None; "
            "print(p, flush=True); os._exit(9)")
    out = subprocess.run([sys.executable, "-c", code, str(target)], env=source_env(), capture_output=True, text=True)
    assert out.returncode == 9, out.stderr
    return Path(out.stdout.strip())
