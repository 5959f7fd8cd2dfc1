"""The one atomic writer: the usual file mode, nothing left behind on failure, every writer through it."""
from __future__ import annotations

import os

import numpy as np
import pytest

from fapplayer import files, images, partials


def _umask_mode() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def test_written_files_get_the_umask_mode_and_no_partial_stays(tmp_path):
    files.write_bytes(tmp_path / "a.bin", b"x")
    files.write_text(tmp_path / "b.txt", "y\n")
    images.save_png(np.zeros((4, 4, 3), np.uint8), tmp_path / "c.png")
    for name in ("a.bin", "b.txt", "c.png"):
        assert (tmp_path / name).stat().st_mode & 0o777 == _umask_mode()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.bin", "b.txt", "c.png"]


def test_an_error_while_writing_keeps_the_old_file_and_leaves_no_partial(tmp_path):
    target = tmp_path / "keep.txt"
    target.write_text("old")
    with pytest.raises(RuntimeError):
        with files.atomic_path(target) as tmp:
            tmp.write_text("half")
            raise RuntimeError("disk gone")
    assert target.read_text() == "old" and list(tmp_path.iterdir()) == [target]


def test_partial_names_differ_within_one_process(tmp_path):
    a, b = partials.partial_path(tmp_path / "x.mp4"), partials.partial_path(tmp_path / "x.mp4")
    assert a != b and a.suffix == b.suffix == ".mp4" and f"-{os.getpid()}-" in a.name
    assert partials.parse_partial(a.name).pid == os.getpid()


def test_fit_outputs_and_fdp_json_get_the_umask_mode(tmp_path):
    """`write_face` (behind `fapplayer fit`) used to leave its files at mkstemp's 0600."""
    from fapplayer.face import FaceModel, FacePart
    from fapplayer.face.io import write_face

    part = FacePart("skin", "skin", np.eye(3), np.array([[0, 1, 2]]))
    face = FaceModel("tri", {"skin": part}, {}, fapu=None)
    for suffix in (".obj", ".glb"):  # in folders of their own: f.glb's FDP must not replace f.obj's
        mesh, fdp = write_face(face, tmp_path / suffix[1:] / f"f{suffix}")
        for p in (mesh, fdp):
            assert p.stat().st_mode & 0o777 == _umask_mode(), p


def test_one_commit_moves_all_its_files_or_none(tmp_path):
    import signal

    from fapplayer.stopping import Stopped, watch

    mesh, fdp = tmp_path / "me.glb", tmp_path / "me.fdp.json"
    mesh.write_text("old mesh")
    fdp.write_text("old fdp")
    # A write that fails after the first file was written: the first stays old too.
    with pytest.raises(RuntimeError):
        with files.one_commit():
            files.write_text(mesh, "new mesh")
            raise RuntimeError("disk gone")
    # A stop that lands between the two writes: neither moves.
    with watch(), pytest.raises(Stopped):
        with files.one_commit():
            files.write_text(mesh, "new mesh")
            try:
                signal.raise_signal(signal.SIGTERM)
            except Stopped:
                pass  # swallowed, as a library might: the stop is still remembered
            files.write_text(fdp, "new fdp")
    assert (mesh.read_text(), fdp.read_text()) == ("old mesh", "old fdp")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["me.fdp.json", "me.glb"]
    with files.one_commit():
        files.write_text(mesh, "new mesh")
        with files.one_commit():  # inside another: part of the outer one
            files.write_text(fdp, "new fdp")
        assert fdp.read_text() == "old fdp"
    assert (mesh.read_text(), fdp.read_text()) == ("new mesh", "new fdp")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["me.fdp.json", "me.glb"]


def test_a_folder_made_for_a_commit_that_fails_goes_again(tmp_path):
    with pytest.raises(RuntimeError):
        with files.one_commit():
            files.write_text(tmp_path / "new" / "deeper" / "a.txt", "x")
            raise RuntimeError("later failure")
    assert list(tmp_path.iterdir()) == []
